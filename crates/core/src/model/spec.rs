//! Scene specs: one way to name a scene everywhere — a builder with parameters, `rope`,
//! `cloth:nx=20,ny=20,pins=edge`, `block:n=8`, `mesh:model.obj,pins=top`, or a scene
//! file's path — parsed once into a typed [`SceneSpec`] (at the CLI's and Python's edge),
//! which then builds the scene at any stiffness without parsing or reading a file again.
//! Unknown builders and parameters are errors that list the valid ones.

use std::path::PathBuf;
use std::sync::Arc;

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

/// Cloth pins as a spec writes them: `corners`, `edge`, `boundary` or node indices `a;b;c`
/// (shared with Python's `Scene.cloth`).
pub fn cloth_pins(value: &str) -> Result<ClothPins, Error> {
    Ok(match value.trim() {
        "corners" => ClothPins::Corners,
        "edge" => ClothPins::Edge,
        "boundary" => ClothPins::Boundary,
        list => ClothPins::Nodes(indices("cloth", list).map_err(|_| {
            Error::from(SceneError::new("cloth.pins", list, "must be corners, edge, boundary or node indices a;b;c"))
        })?),
    })
}

/// A scene named by a spec, parsed once: its builder with typed parameters (a mesh's OBJ
/// and a scene file read when parsed, not at every build), and the physical damping every
/// builder takes. [`SceneSpec::build`] makes the scene at any stiffness.
///
/// Its text (`Display`, serde) is the spec as given, trimmed: the name of the `scene`
/// column. Two specs are equal when they were parsed from the same text and read the same
/// files.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneSpec {
    text: String,
    builder: Builder,
    damping: Damping,
}

/// What a [`SceneSpec`] builds.
#[derive(Debug, Clone, PartialEq)]
pub enum Builder {
    /// `rope:…`, planar or spatial.
    Rope(RopeSpec),
    /// `cloth:…`.
    Cloth(Cloth),
    /// `block:…`.
    Block(Block),
    /// `mesh:PATH,…`, its OBJ read once.
    Mesh(MeshSpec),
    /// A scene file (TOML), read once; a build at a stiffness sets every spring to it.
    File(FileSpec),
}

/// A rope spec: the builder, its dimension and the damping ratio of its lowest mode.
#[derive(Debug, Clone, PartialEq)]
pub struct RopeSpec {
    /// The rope (its `axial_stiffness`, if given, already turned into `stiffness`).
    pub rope: Rope,
    /// 2 (planar, the default) or 3.
    pub dim: usize,
    /// `damping_ratio`: ζ₁ of the lowest mode, as mass-proportional Rayleigh damping.
    pub damping_ratio: Option<f64>,
}

/// A mesh spec: the builder and the OBJ it reads, read once when the spec is parsed.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshSpec {
    /// The builder.
    pub mesh: Mesh,
    /// The OBJ's path as the spec gives it.
    pub path: String,
    /// The OBJ, shared by every build.
    pub obj: Arc<ObjMesh>,
}

/// A scene file, read once when the spec is parsed.
#[derive(Debug, Clone, PartialEq)]
pub struct FileSpec {
    /// The path as given.
    pub path: PathBuf,
    /// The scene it holds.
    pub scene: Arc<AnyScene>,
}

/// Whether `text` names a builder or a scene file: a builder when the part before `:` is
/// a builder's name, or when it has a `:` but no `/` and does not end in `.toml` (an
/// unknown builder, refused by the parse); a file otherwise. The filesystem is not asked:
/// a file named like a builder is reached as `./rope`.
pub fn is_builder_spec(text: &str) -> bool {
    let text = text.trim();
    let name = text.split(':').next().unwrap_or("");
    BUILDERS.contains(&name.trim()) || (text.contains(':') && !text.contains('/') && !text.ends_with(".toml"))
}

impl SceneSpec {
    /// Parses `text`: a builder spec (see the module) or a scene file's path
    /// ([`is_builder_spec`] decides which). Reads a mesh's OBJ or the scene file now.
    pub fn parse(text: &str) -> Result<Self, Error> {
        let text = text.trim();
        if text.is_empty() {
            return Err(SceneError::new("scene", "\"\"", "a scene spec is empty").into());
        }
        if !is_builder_spec(text) {
            let path = PathBuf::from(text);
            // Asked only to say what is wrong: `clth` is neither a builder nor a file.
            if !path.exists() {
                let reason = format!(
                    "no such file, and not a scene builder (known: {}; e.g. cloth:nx=20,ny=20)",
                    BUILDERS.join(", ")
                );
                return Err(SceneError::new("scene", text, reason).into());
            }
            let file = crate::model::input::read_text(&path, "scene file")?;
            let scene = AnyScene::from_toml_str(&file).map_err(|e| Error::Input {
                what: "scene file".into(),
                path: text.to_string(),
                reason: e.to_string(),
            })?;
            let builder = Builder::File(FileSpec { path, scene: Arc::new(scene) });
            return Ok(Self { text: text.to_string(), builder, damping: Damping::default() });
        }
        Self::parse_builder(text)
    }

    /// Parses `text` as a builder spec only (`clth` is an unknown builder, not a file):
    /// what [`build_spec`] and Python's `Scene.from_spec` take.
    pub fn parse_builder(text: &str) -> Result<Self, Error> {
        let text = text.trim();
        let (name, params) = text.split_once(':').unwrap_or((text, ""));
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
                p.split_once('=').map(|(k, v)| (k.trim(), v.trim())).ok_or_else(|| {
                    Error::from(SceneError::new(format!("scene spec `{text}`"), p, "expected KEY=VALUE"))
                })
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
        let builder = match name {
            "rope" => Builder::Rope(parse_rope(&pairs)?),
            "cloth" => Builder::Cloth(parse_cloth(&pairs)?),
            "mesh" => Builder::Mesh(parse_mesh(&pairs, mesh_path)?),
            _ => Builder::Block(parse_block(&pairs)?),
        };
        Ok(Self { text: text.to_string(), builder, damping })
    }

    /// The spec's text, as given (trimmed): the `scene` column's name.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// What it builds.
    pub fn builder(&self) -> &Builder {
        &self.builder
    }

    /// The physical damping it adds to the built scene.
    pub fn damping(&self) -> Damping {
        self.damping
    }

    /// The scene, checked against `limits`. `stiffness` (N/m), if given, replaces the
    /// builder's structural stiffness (shear and bend keep their ratios to it; a cloth's
    /// membrane and material parameters give way to it) or every spring of a file.
    pub fn build(&self, stiffness: Option<f64>, limits: &Limits) -> Result<AnyScene, Error> {
        let scene = match &self.builder {
            Builder::Rope(spec) => {
                let mut rope = spec.rope.clone();
                if let Some(k) = stiffness {
                    rope.stiffness = k;
                }
                // `damping_ratio`: mass-proportional Rayleigh damping α = 2·ζ₁·ω₁ from the
                // modal analysis of the rope as built (at this stiffness), so that its lowest
                // mode has damping ratio ζ₁ (crate::physics::modal::rayleigh_mass_for_ratio).
                fn damped<const D: usize>(scene: Scene<D>, ratio: Option<f64>) -> Result<Scene<D>, Error> {
                    let Some(ratio) = ratio else { return Ok(scene) };
                    let alpha = crate::physics::modal::rayleigh_mass_for_ratio(&scene, ratio)?;
                    scene.with_rayleigh(Rayleigh { mass: alpha, ..scene.rayleigh() })
                }
                match spec.dim {
                    2 => AnyScene::Planar(damped(rope.build_within(limits)?, spec.damping_ratio)?),
                    _ => AnyScene::Spatial(damped(rope.build_within(limits)?, spec.damping_ratio)?),
                }
            }
            Builder::Cloth(cloth) => {
                let mut cloth = cloth.clone();
                if let Some(k) = stiffness {
                    cloth.stiffness = k;
                    cloth.membrane_stiffness = None;
                    cloth.young_modulus = None;
                    cloth.thickness = None;
                    cloth.poisson_ratio = None;
                }
                AnyScene::Spatial(cloth.build_within(limits)?)
            }
            Builder::Block(block) => {
                let block = Block { stiffness: stiffness.unwrap_or(block.stiffness), ..block.clone() };
                AnyScene::Spatial(block.build_within(limits)?)
            }
            Builder::Mesh(spec) => {
                let mesh = Mesh { stiffness: stiffness.unwrap_or(spec.mesh.stiffness), ..spec.mesh.clone() };
                AnyScene::Spatial(mesh.build_within(&spec.obj, limits)?)
            }
            Builder::File(file) => match (file.scene.as_ref(), stiffness) {
                (scene, None) => scene.clone(),
                (AnyScene::Planar(s), Some(k)) => AnyScene::Planar(s.with_stiffness(k)?),
                (AnyScene::Spatial(s), Some(k)) => AnyScene::Spatial(s.with_stiffness(k)?),
            },
        };
        self.damping.apply_any(scene)
    }
}

impl std::fmt::Display for SceneSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

impl std::str::FromStr for SceneSpec {
    type Err = Error;
    fn from_str(text: &str) -> Result<Self, Error> {
        Self::parse(text)
    }
}

impl serde::Serialize for SceneSpec {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(&self.text)
    }
}

impl<'de> serde::Deserialize<'de> for SceneSpec {
    /// Parses the text (reading a mesh's OBJ or a scene file).
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        Self::parse(&text).map_err(serde::de::Error::custom)
    }
}

/// Builds the scene a builder spec names, parsing it first ([`SceneSpec::parse_builder`]
/// and [`SceneSpec::build`]); to build one spec at several stiffnesses, parse it once.
pub fn build_spec(spec: &str, stiffness: Option<f64>, limits: &Limits) -> Result<AnyScene, Error> {
    SceneSpec::parse_builder(spec)?.build(stiffness, limits)
}

/// The rope builder's parameters.
fn parse_rope(pairs: &[(&str, &str)]) -> Result<RopeSpec, Error> {
    let name = "rope";
    let mut rope = Rope::default();
    let (mut dim, mut pins, mut axial, mut damping_ratio) = (2usize, None, None::<f64>, None::<f64>);
    for &(k, v) in pairs {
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
            "damping_ratio" => damping_ratio = Some(number(name, k, v)?),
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
    if let Some(ratio) = damping_ratio.filter(|r| !(r.is_finite() && *r >= 0.0)) {
        return Err(SceneError::new("rope.damping_ratio", ratio, "must be finite and >= 0").into());
    }
    if dim != 2 && dim != 3 {
        return Err(SceneError::new("rope.dim", dim, "must be 2 or 3").into());
    }
    Ok(RopeSpec { rope, dim, damping_ratio })
}

/// The cloth builder's parameters.
fn parse_cloth(pairs: &[(&str, &str)]) -> Result<Cloth, Error> {
    let name = "cloth";
    let mut cloth = Cloth::default();
    for &(k, v) in pairs {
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
            _ => cloth.pins = cloth_pins(v)?,
        }
    }
    Ok(cloth)
}

/// The block builder's parameters.
fn parse_block(pairs: &[(&str, &str)]) -> Result<Block, Error> {
    let name = "block";
    let mut block = Block::default();
    for &(k, v) in pairs {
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
    Ok(block)
}

/// The mesh builder's parameters; reads the OBJ.
fn parse_mesh<'a>(pairs: &[(&'a str, &'a str)], mut path: Option<&'a str>) -> Result<MeshSpec, Error> {
    let name = "mesh";
    let mut mesh = Mesh::default();
    let (mut mass, mut vertex_mass) = (None, None);
    for &(k, v) in pairs {
        match k {
            "path" => path = Some(v),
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
    let Some(path) = path.filter(|p| !p.is_empty()) else {
        let reason = "a mesh needs an OBJ file: mesh:path/to/model.obj[,KEY=VALUE...]";
        return Err(SceneError::new("mesh.path", "(none)", reason).into());
    };
    let obj = Arc::new(ObjMesh::read(std::path::Path::new(path))?);
    Ok(MeshSpec { mesh, path: path.to_string(), obj })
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
    /// A unique path in the temporary folder for this test.
    fn temp_path(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("springbench-spec-{}-{name}", std::process::id()))
    }

    #[test]
    fn a_mesh_spec_reads_its_obj_once_and_builds_at_any_stiffness_without_it() {
        let path = temp_path("quad.obj");
        std::fs::write(&path, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n").unwrap();
        let spec = SceneSpec::parse(&format!("mesh:{},shear=true,pins=0;1", path.display())).unwrap();
        // The OBJ is gone: every build reads the copy parsed once.
        std::fs::remove_file(&path).unwrap();
        for k in [1e3, 1e6] {
            let AnyScene::Spatial(s) = spec.build(Some(k), &Limits::default()).unwrap() else { panic!("3-D") };
            assert_eq!((s.len(), s.springs().len()), (4, 6));
            assert!(s.springs().iter().all(|sp| sp.stiffness == k));
        }
        let e = SceneSpec::parse(&format!("mesh:{}", path.display())).unwrap_err().to_string();
        assert!(e.contains("OBJ file") && e.contains("quad.obj"), "{e}");
    }

    #[test]
    fn a_scene_file_is_read_once_and_its_springs_set_at_each_stiffness() {
        let path = temp_path("rope.toml");
        let rope = AnyScene::Planar(Rope::with_nodes(5).build().unwrap());
        std::fs::write(&path, rope.to_toml_string()).unwrap();
        let text = path.display().to_string();
        assert!(!is_builder_spec(&text));
        let spec = SceneSpec::parse(&format!("  {text} ")).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(spec.as_str(), text);
        assert_eq!(spec.build(None, &Limits::default()).unwrap(), rope);
        let AnyScene::Planar(s) = spec.build(Some(7e4), &Limits::default()).unwrap() else { panic!("2-D") };
        assert!(s.springs().iter().all(|sp| sp.stiffness == 7e4));
        let e = SceneSpec::parse(&text).unwrap_err().to_string();
        assert!(e.contains(&format!("scene = {text}: no such file")), "{e}");
        // A file that is there but not a scene names the file.
        std::fs::write(&path, "dimension = 4").unwrap();
        let e = SceneSpec::parse(&text).unwrap_err().to_string();
        std::fs::remove_file(&path).unwrap();
        assert!(e.starts_with(&format!("scene file {text}: ")), "{e}");
        // A builder's name names the builder whatever the folder holds; a file so named is `./rope`.
        assert!(is_builder_spec("rope") && !is_builder_spec("./rope") && !is_builder_spec("scenes/a.toml"));
    }

    #[test]
    fn a_spec_keeps_its_text_and_builds_what_its_parameters_say() {
        let l = Limits::default();
        let spec: SceneSpec = " cloth:nx=4,ny=3,pins=edge,shear=0.5 ".parse().unwrap();
        assert_eq!(spec.to_string(), "cloth:nx=4,ny=3,pins=edge,shear=0.5");
        #[derive(serde::Serialize, serde::Deserialize)]
        struct File {
            scene: SceneSpec,
        }
        let text = toml::to_string(&File { scene: spec.clone() }).unwrap();
        assert_eq!(text.trim(), "scene = \"cloth:nx=4,ny=3,pins=edge,shear=0.5\"");
        assert_eq!(toml::from_str::<File>(&text).unwrap().scene, spec);
        let Builder::Cloth(cloth) = spec.builder() else { panic!("a cloth") };
        assert_eq!((cloth.nx, cloth.ny, cloth.pins.clone(), cloth.shear_ratio), (4, 3, ClothPins::Edge, 0.5));
        // A stiffness given at the build is the structural stiffness the spec could have said.
        let at = |text: &str, k| SceneSpec::parse(text).unwrap().build(k, &l).unwrap();
        assert_eq!(at("cloth:nx=4,ny=3,shear=0.5", Some(5e3)), at("cloth:nx=4,ny=3,shear=0.5,stiffness=5e3", None));
        assert_eq!(at("block:n=2", Some(9e3)), at("block:n=2,stiffness=9e3", None));
        // EA gives k = EA/l0; a build's stiffness then replaces it, as it would the spec's.
        let AnyScene::Planar(r) = at("rope:nodes=11,axial_stiffness=100", None) else { panic!("2-D") };
        assert!(r.springs().iter().all(|s| (s.stiffness - 1000.0).abs() < 1e-9));
        assert_eq!(at("rope:nodes=11,axial_stiffness=100", Some(5.0)), at("rope:nodes=11,stiffness=5", None));
        // Errors of the parameters come at the parse, before anything is built.
        for (text, field) in [("rope:dim=4", "rope.dim = 4"), ("rope:damping_ratio=-1", "rope.damping_ratio = -1")] {
            let e = SceneSpec::parse(text).unwrap_err().to_string();
            assert!(e.contains(field), "{text}: {e}");
        }
        let e = SceneSpec::parse("  ").unwrap_err().to_string();
        assert!(e.contains("a scene spec is empty"), "{e}");
        // Neither a builder nor a file; as a builder spec only, an unknown builder.
        let e = SceneSpec::parse("clth").unwrap_err().to_string();
        assert!(e.contains("scene = clth: no such file, and not a scene builder (known: rope, cloth"), "{e}");
        let e = build_spec("clth", None, &l).unwrap_err().to_string();
        assert!(e.contains("clth: unknown scene builder (known: rope, cloth, block, mesh"), "{e}");
        let e = cloth_pins("edges").unwrap_err().to_string();
        assert!(e.contains("cloth.pins = edges: must be corners, edge, boundary or node indices"), "{e}");
        assert_eq!(cloth_pins("0;3").unwrap(), ClothPins::Nodes(vec![0, 3]));
    }
}
