//! Scene specs: one way to name a scene everywhere — a builder with parameters,
//! `rope`, `cloth:nx=20,ny=20,pins=edge`, `block:n=8`, `mesh:model.obj,pins=top` —
//! parsed into the builders of [`crate::scene`], [`crate::builders`] and [`crate::mesh`].
//! Unknown builders and parameters are errors that list the valid ones.

use crate::error::{Error, SceneError};
use crate::model::builders::{Block, Cloth, ClothPins};
use crate::model::limits::Limits;
use crate::model::mesh::{Mesh, MeshMass, MeshPins, ObjMesh};
use crate::model::scene::{AnyScene, Rayleigh, Rope, RopeMass, Scene};

/// The builders a spec may name.
pub const BUILDERS: &[&str] = &["rope", "cloth", "block", "mesh"];

const ROPE_PARAMETERS: &[&str] = &[
    "nodes",
    "length",
    "mass",
    "total_mass",
    "stiffness",
    "axial_stiffness",
    "span",
    "gravity",
    "pins",
    "dim",
    "damping_ratio",
];
const CLOTH_PARAMETERS: &[&str] = &[
    "nx",
    "ny",
    "width",
    "depth",
    "total_mass",
    "stiffness",
    "membrane_stiffness",
    "young_modulus",
    "thickness",
    "poisson_ratio",
    "shear",
    "bend",
    "pins",
    "gravity",
];
const MESH_PARAMETERS: &[&str] =
    &["path", "stiffness", "shear", "bend", "mass", "vertex_mass", "pins", "pin_tolerance", "gravity"];
const BLOCK_PARAMETERS: &[&str] = &["n", "nx", "ny", "nz", "size", "total_mass", "stiffness", "pins", "gravity"];

/// Parameters every builder takes: its springs' dashpot `damping` (N·s/m) and the scene's
/// Rayleigh `rayleigh_mass` α (1/s) and `rayleigh_stiffness` β (s), all default 0
/// (docs/damping.md). They are applied after the build, so a spec rebuilt at another
/// stiffness (a sweep) keeps them.
pub const DAMPING_PARAMETERS: &[&str] = &["damping", "rayleigh_mass", "rayleigh_stiffness"];

/// Physical damping to add to a built scene: every spring's dashpot c (N·s/m) and the
/// scene's Rayleigh damping (docs/damping.md). The default adds none.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Damping {
    /// Every spring's dashpot coefficient c (N·s/m, ≥ 0).
    pub damping: f64,
    /// Rayleigh damping (α 1/s, β s, ≥ 0).
    pub rayleigh: Rayleigh,
}

impl Damping {
    /// Checks every coefficient is finite and ≥ 0; `prefix` names the builder in the error
    /// (`rope.damping = -1: must be finite and >= 0`).
    pub fn validate(&self, prefix: &str) -> Result<(), Error> {
        let r = self.rayleigh;
        for (key, value) in [("damping", self.damping), ("rayleigh_mass", r.mass), ("rayleigh_stiffness", r.stiffness)]
        {
            if !(value.is_finite() && value >= 0.0) {
                let field = if prefix.is_empty() { key.to_string() } else { format!("{prefix}.{key}") };
                return Err(SceneError::new(field, value, "must be finite and >= 0").into());
            }
        }
        Ok(())
    }

    /// `scene` with this damping: every spring's dashpot set to `damping` (when non-zero)
    /// and the Rayleigh coefficients set (when non-zero); an all-zero damping returns the
    /// scene unchanged.
    pub fn apply<const D: usize>(&self, scene: Scene<D>) -> Result<Scene<D>, Error> {
        self.validate("")?;
        let scene = if self.damping != 0.0 { scene.with_spring_damping(self.damping)? } else { scene };
        if self.rayleigh.is_damped() { scene.with_rayleigh(self.rayleigh) } else { Ok(scene) }
    }

    /// [`Damping::apply`] on a scene of either dimension.
    pub fn apply_any(&self, scene: AnyScene) -> Result<AnyScene, Error> {
        Ok(match scene {
            AnyScene::Planar(s) => AnyScene::Planar(self.apply(s)?),
            AnyScene::Spatial(s) => AnyScene::Spatial(self.apply(s)?),
        })
    }
}

/// Whether `text` names a builder (`rope`, `cloth:…`): otherwise it is a scene file path.
pub fn is_builder_spec(text: &str) -> bool {
    let name = text.split(':').next().unwrap_or("");
    BUILDERS.contains(&name.trim()) || (text.contains(':') && !text.contains('/') && !text.ends_with(".toml"))
}

fn number<T: std::str::FromStr>(builder: &str, key: &str, value: &str) -> Result<T, Error> {
    value.trim().parse().map_err(|_| SceneError::new(format!("{builder}.{key}"), value, "is not a number").into())
}

fn boolean(builder: &str, key: &str, value: &str) -> Result<bool, Error> {
    value.trim().parse().map_err(|_| SceneError::new(format!("{builder}.{key}"), value, "must be true or false").into())
}

/// Mesh pins as a spec writes them: `top`, `none`, `box:x0;y0;z0;x1;y1;z1` (m) or node
/// indices `a;b;c`.
pub fn mesh_pins(value: &str) -> Result<MeshPins, Error> {
    match value {
        "top" => Ok(MeshPins::Top),
        "none" => Ok(MeshPins::None),
        _ => match value.strip_prefix("box:") {
            Some(corners) => {
                let c: Vec<f64> = corners.split(';').map(|v| number("mesh", "pins", v)).collect::<Result<_, _>>()?;
                if c.len() != 6 || c.iter().any(|v| !v.is_finite()) {
                    let reason = "a box is box:x0;y0;z0;x1;y1;z1, six finite numbers (m)";
                    return Err(SceneError::new("mesh.pins", value, reason).into());
                }
                Ok(MeshPins::Box { min: [c[0], c[1], c[2]], max: [c[3], c[4], c[5]] })
            }
            None => Ok(MeshPins::Nodes(indices("mesh", value)?)),
        },
    }
}

fn indices(builder: &str, value: &str) -> Result<Vec<usize>, Error> {
    value.split(';').filter(|v| !v.trim().is_empty()).map(|v| number(builder, "pins", v)).collect()
}

/// Builds the scene a builder spec names. `stiffness` (N/m), if given, replaces the
/// builder's structural stiffness; the other kinds keep their ratios to it.
pub fn build_spec(spec: &str, stiffness: Option<f64>, limits: &Limits) -> Result<AnyScene, Error> {
    let (name, params) = spec.split_once(':').unwrap_or((spec, ""));
    let name = name.trim();
    let mut items: Vec<&str> = params.split(',').filter(|p| !p.trim().is_empty()).collect();
    // A mesh's first item is its OBJ path (`mesh:model.obj,pins=top`); `path=` works too.
    let mut mesh_path = None;
    if name == "mesh" && items.first().is_some_and(|p| !p.contains('=')) {
        mesh_path = Some(items.remove(0).trim());
    }
    let pairs: Vec<(&str, &str)> = items
        .into_iter()
        .map(|p| {
            p.split_once('=')
                .map(|(k, v)| (k.trim(), v.trim()))
                .ok_or_else(|| Error::from(SceneError::new(format!("scene spec `{spec}`"), p, "expected KEY=VALUE")))
        })
        .collect::<Result<_, _>>()?;
    let known = match name {
        "rope" => ROPE_PARAMETERS,
        "cloth" => CLOTH_PARAMETERS,
        "block" => BLOCK_PARAMETERS,
        "mesh" => MESH_PARAMETERS,
        other => {
            let reason = format!("unknown scene builder (known: {}; or a scene file path)", BUILDERS.join(", "));
            return Err(SceneError::new("scene", other, reason).into());
        }
    };
    for (n, (k, v)) in pairs.iter().enumerate() {
        // A key given twice used to take its last value silently (`rope:nodes=10,nodes=20`).
        if pairs[..n].iter().any(|(earlier, _)| earlier == k) || (*k == "path" && mesh_path.is_some()) {
            let reason = "given twice; give each parameter once";
            return Err(SceneError::new(format!("{name}.{k}"), v, reason).into());
        }
        if !known.contains(k) && !DAMPING_PARAMETERS.contains(k) {
            let reason = format!(
                "unknown parameter of `{name}` (known: {}, {})",
                known.join(", "),
                DAMPING_PARAMETERS.join(", ")
            );
            return Err(SceneError::new(format!("{name}.{k}"), v, reason).into());
        }
    }
    let mut damping = Damping::default();
    for &(k, v) in &pairs {
        match k {
            "damping" => damping.damping = number(name, k, v)?,
            "rayleigh_mass" => damping.rayleigh.mass = number(name, k, v)?,
            "rayleigh_stiffness" => damping.rayleigh.stiffness = number(name, k, v)?,
            _ => {}
        }
    }
    damping.validate(name)?;
    let pairs: Vec<(&str, &str)> = pairs.into_iter().filter(|(k, _)| !DAMPING_PARAMETERS.contains(k)).collect();
    let scene = build_undamped(name, pairs, mesh_path, stiffness, limits)?;
    damping.apply_any(scene)
}

/// The builder `name` with its (non-damping) parameters `pairs`.
fn build_undamped<'a>(
    name: &str,
    pairs: Vec<(&'a str, &'a str)>,
    mut mesh_path: Option<&'a str>,
    stiffness: Option<f64>,
    limits: &Limits,
) -> Result<AnyScene, Error> {
    match name {
        "rope" => {
            let mut rope = Rope::default();
            let mut dim = 2usize;
            let mut pins = None;
            let mut axial: Option<f64> = None;
            let mut ratio: Option<f64> = None;
            for &(k, v) in &pairs {
                match k {
                    "nodes" => rope.nodes = number(name, k, v)?,
                    "length" => rope.length = number(name, k, v)?,
                    "mass" => rope.mass = RopeMass::PerNode(number(name, k, v)?),
                    "total_mass" => rope.mass = RopeMass::Total(number(name, k, v)?),
                    "stiffness" => rope.stiffness = number(name, k, v)?,
                    "axial_stiffness" => axial = Some(number(name, k, v)?),
                    "span" => rope.span = Some(number(name, k, v)?),
                    "gravity" => rope.gravity = number(name, k, v)?,
                    "pins" => pins = Some(indices(name, v)?),
                    "damping_ratio" => ratio = Some(number(name, k, v)?),
                    _ => dim = number(name, k, v)?,
                }
            }
            rope.pinned = pins.unwrap_or_else(|| vec![0, rope.nodes.saturating_sub(1)]);
            if let Some(ea) = axial {
                if pairs.iter().any(|(k, _)| *k == "stiffness") {
                    let reason = "give either stiffness (N/m per spring) or axial_stiffness (EA, N), not both";
                    return Err(SceneError::new("rope.axial_stiffness", ea, reason).into());
                }
                if !(ea.is_finite() && ea > 0.0) {
                    return Err(SceneError::new("rope.axial_stiffness", ea, "must be finite and > 0").into());
                }
                rope.set_axial_stiffness(ea);
            }
            if let Some(k) = stiffness {
                rope.stiffness = k;
            }
            // `damping_ratio`: mass-proportional Rayleigh damping α = 2·ζ₁·ω₁ from the modal
            // analysis of the rope as built (at this stiffness), so that its lowest mode has
            // damping ratio ζ₁ (crate::physics::modal::rayleigh_mass_for_ratio).
            fn damped<const D: usize>(scene: Scene<D>, ratio: Option<f64>) -> Result<Scene<D>, Error> {
                let Some(ratio) = ratio else { return Ok(scene) };
                if !(ratio.is_finite() && ratio >= 0.0) {
                    return Err(SceneError::new("rope.damping_ratio", ratio, "must be finite and >= 0").into());
                }
                let alpha = crate::physics::modal::rayleigh_mass_for_ratio(&scene, ratio)?;
                scene.with_rayleigh(Rayleigh { mass: alpha, ..scene.rayleigh() })
            }
            match dim {
                2 => Ok(AnyScene::Planar(damped(rope.build_within(limits)?, ratio)?)),
                3 => Ok(AnyScene::Spatial(damped(rope.build_within(limits)?, ratio)?)),
                d => Err(SceneError::new("rope.dim", d, "must be 2 or 3").into()),
            }
        }
        "cloth" => {
            let mut cloth = Cloth::default();
            for &(k, v) in &pairs {
                match k {
                    "nx" => cloth.nx = number(name, k, v)?,
                    "ny" => cloth.ny = number(name, k, v)?,
                    "width" => cloth.width = number(name, k, v)?,
                    "depth" => cloth.depth = number(name, k, v)?,
                    "total_mass" => cloth.total_mass = number(name, k, v)?,
                    "stiffness" => cloth.stiffness = number(name, k, v)?,
                    "membrane_stiffness" => cloth.membrane_stiffness = Some(number(name, k, v)?),
                    "young_modulus" => cloth.young_modulus = Some(number(name, k, v)?),
                    "thickness" => cloth.thickness = Some(number(name, k, v)?),
                    "poisson_ratio" => cloth.poisson_ratio = Some(number(name, k, v)?),
                    "shear" => cloth.shear_ratio = number(name, k, v)?,
                    "bend" => cloth.bend_ratio = number(name, k, v)?,
                    "gravity" => cloth.gravity = number(name, k, v)?,
                    _ => {
                        cloth.pins = match v {
                            "corners" => ClothPins::Corners,
                            "edge" => ClothPins::Edge,
                            "boundary" => ClothPins::Boundary,
                            list => ClothPins::Nodes(indices(name, list)?),
                        }
                    }
                }
            }
            if let Some(k) = stiffness {
                cloth.stiffness = k;
                cloth.membrane_stiffness = None;
                cloth.young_modulus = None;
                cloth.thickness = None;
                cloth.poisson_ratio = None;
            }
            Ok(AnyScene::Spatial(cloth.build_within(limits)?))
        }
        "mesh" => {
            let mut mesh = Mesh::default();
            let (mut mass, mut vertex_mass) = (None, None);
            for &(k, v) in &pairs {
                match k {
                    "path" => mesh_path = Some(v),
                    "stiffness" => mesh.stiffness = number(name, k, v)?,
                    "shear" => mesh.shear = boolean(name, k, v)?,
                    "bend" => mesh.bend = boolean(name, k, v)?,
                    "mass" => mass = Some(number(name, k, v)?),
                    "vertex_mass" => vertex_mass = Some(number(name, k, v)?),
                    "pin_tolerance" => mesh.pin_tolerance = number(name, k, v)?,
                    "gravity" => mesh.gravity = number(name, k, v)?,
                    _ => mesh.pins = mesh_pins(v)?,
                }
            }
            mesh.mass = match (mass, vertex_mass) {
                (Some(_), Some(m)) => {
                    let reason = "give either mass (the total, kg) or vertex_mass (kg per vertex), not both";
                    return Err(SceneError::new("mesh.vertex_mass", m, reason).into());
                }
                (_, Some(m)) => MeshMass::PerVertex(m),
                (Some(m), None) => MeshMass::Total(m),
                (None, None) => MeshMass::Total(1.0),
            };
            if let Some(k) = stiffness {
                mesh.stiffness = k;
            }
            let Some(path) = mesh_path.filter(|p| !p.is_empty()) else {
                let reason = "a mesh needs an OBJ file: mesh:path/to/model.obj[,KEY=VALUE...]";
                return Err(SceneError::new("mesh.path", "(none)", reason).into());
            };
            let obj = ObjMesh::read(std::path::Path::new(path))?;
            Ok(AnyScene::Spatial(mesh.build_within(&obj, limits)?))
        }
        _ => {
            let mut block = Block::default();
            for &(k, v) in &pairs {
                match k {
                    "n" => {
                        let n = number(name, k, v)?;
                        (block.nx, block.ny, block.nz) = (n, n, n);
                    }
                    "nx" => block.nx = number(name, k, v)?,
                    "ny" => block.ny = number(name, k, v)?,
                    "nz" => block.nz = number(name, k, v)?,
                    "size" => block.size = number(name, k, v)?,
                    "total_mass" => block.total_mass = number(name, k, v)?,
                    "stiffness" => block.stiffness = number(name, k, v)?,
                    "gravity" => block.gravity = number(name, k, v)?,
                    _ => block.pins = if v == "top" { None } else { Some(indices(name, v)?) },
                }
            }
            if let Some(k) = stiffness {
                block.stiffness = k;
            }
            Ok(AnyScene::Spatial(block.build_within(limits)?))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_parameter_given_twice_is_refused_not_overwritten() {
        for (spec, field) in [
            ("rope:nodes=10,nodes=20", "rope.nodes"),
            ("cloth:nx=4,ny=4,nx=5", "cloth.nx"),
            ("block:n=3,n=4", "block.n"),
            ("mesh:a.obj,path=b.obj", "mesh.path"),
        ] {
            let e = build_spec(spec, None, &Limits::default()).unwrap_err().to_string();
            assert!(e.contains(field) && e.contains("given twice"), "{spec}: {e}");
        }
    }

    #[test]
    fn specs_build_the_named_scenes_and_refuse_unknown_names() {
        let l = Limits::default();
        let AnyScene::Spatial(c) = build_spec("cloth:nx=20,ny=20,pins=edge", Some(5e3), &l).unwrap() else {
            panic!("a cloth is 3-D")
        };
        assert_eq!((c.len(), (0..400).filter(|&n| c.is_pinned(n)).count()), (400, 20));
        assert!(c.springs().iter().all(|s| s.stiffness == 5e3));
        let AnyScene::Spatial(b) = build_spec("block:n=3", None, &l).unwrap() else { panic!() };
        assert_eq!(b.len(), 27);
        let AnyScene::Planar(r) = build_spec("rope:nodes=20", None, &l).unwrap() else { panic!() };
        assert_eq!(r.len(), 20);
        assert!(r.is_pinned(19));
        let e = build_spec("clth:nx=3", None, &l).unwrap_err().to_string();
        assert!(e.contains("clth") && e.contains("rope, cloth, block"), "{e}");
        let e = build_spec("cloth:nz=3", None, &l).unwrap_err().to_string();
        assert!(e.contains("cloth.nz") && e.contains("known: nx, ny"), "{e}");
        let e = build_spec("block:n=x", None, &l).unwrap_err().to_string();
        assert!(e.contains("block.n = x"), "{e}");
        assert!(is_builder_spec("cloth") && is_builder_spec("block:n=4") && !is_builder_spec("scenes/rope.toml"));
    }

    #[test]
    fn damping_parameters_apply_to_every_builder_and_survive_a_stiffness_override() {
        let l = Limits::default();
        for spec in ["rope:damping=0.5", "cloth:nx=4,ny=4,damping=0.5", "block:n=2,damping=0.5"] {
            for k in [None, Some(1e6)] {
                let scene = build_spec(&format!("{spec},rayleigh_mass=0.1,rayleigh_stiffness=1e-3"), k, &l).unwrap();
                let (springs, r) = match &scene {
                    AnyScene::Planar(s) => (s.springs().to_vec(), s.rayleigh()),
                    AnyScene::Spatial(s) => (s.springs().to_vec(), s.rayleigh()),
                };
                assert!(springs.iter().all(|s| s.damping == 0.5 && k.is_none_or(|k| s.stiffness == k)), "{spec}");
                assert_eq!(r, Rayleigh { mass: 0.1, stiffness: 1e-3 }, "{spec}");
            }
        }
        let AnyScene::Planar(plain) = build_spec("rope", None, &l).unwrap() else { panic!() };
        assert!(!plain.is_damped());
        let e = build_spec("cloth:rayleigh_mass=-0.1", None, &l).unwrap_err().to_string();
        assert!(e.contains("cloth.rayleigh_mass = -0.1: must be finite and >= 0"), "{e}");
        let e = build_spec("rope:damping=nan", None, &l).unwrap_err().to_string();
        assert!(e.contains("rope.damping = NaN"), "{e}");
        let e = build_spec("rope:dampng=1", None, &l).unwrap_err().to_string();
        assert!(e.contains("rayleigh_stiffness"), "{e}");
    }
}
