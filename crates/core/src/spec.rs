//! Scene specs: one way to name a scene everywhere — a builder with parameters,
//! `rope`, `cloth:nx=20,ny=20,pins=edge`, `block:n=8` — parsed into the builders of
//! [`crate::scene`] and [`crate::builders`]. Unknown builders and parameters are errors
//! that list the valid ones.

use crate::builders::{Block, Cloth, ClothPins};
use crate::error::{Error, SceneError};
use crate::run::Limits;
use crate::scene::{AnyScene, Rope, RopeMass};

/// The builders a spec may name.
pub const BUILDERS: &[&str] = &["rope", "cloth", "block"];

const ROPE_PARAMETERS: &[&str] =
    &["nodes", "length", "mass", "total_mass", "stiffness", "span", "gravity", "pins", "dim"];
const CLOTH_PARAMETERS: &[&str] =
    &["nx", "ny", "width", "depth", "total_mass", "stiffness", "shear", "bend", "pins", "gravity"];
const BLOCK_PARAMETERS: &[&str] = &["n", "nx", "ny", "nz", "size", "total_mass", "stiffness", "pins", "gravity"];

/// Whether `text` names a builder (`rope`, `cloth:…`): otherwise it is a scene file path.
pub fn is_builder_spec(text: &str) -> bool {
    let name = text.split(':').next().unwrap_or("");
    BUILDERS.contains(&name.trim()) || (text.contains(':') && !text.contains('/') && !text.ends_with(".toml"))
}

fn number<T: std::str::FromStr>(builder: &str, key: &str, value: &str) -> Result<T, Error> {
    value.trim().parse().map_err(|_| SceneError::new(format!("{builder}.{key}"), value, "is not a number").into())
}

fn indices(builder: &str, value: &str) -> Result<Vec<usize>, Error> {
    value.split(';').filter(|v| !v.trim().is_empty()).map(|v| number(builder, "pins", v)).collect()
}

/// Builds the scene a builder spec names. `stiffness` (N/m), if given, replaces the
/// builder's structural stiffness; the other kinds keep their ratios to it.
pub fn build_spec(spec: &str, stiffness: Option<f64>, limits: &Limits) -> Result<AnyScene, Error> {
    let (name, params) = spec.split_once(':').unwrap_or((spec, ""));
    let name = name.trim();
    let pairs: Vec<(&str, &str)> = params
        .split(',')
        .filter(|p| !p.trim().is_empty())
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
        other => {
            let reason = format!("unknown scene builder (known: {}; or a scene file path)", BUILDERS.join(", "));
            return Err(SceneError::new("scene", other, reason).into());
        }
    };
    for (k, v) in &pairs {
        if !known.contains(k) {
            let reason = format!("unknown parameter of `{name}` (known: {})", known.join(", "));
            return Err(SceneError::new(format!("{name}.{k}"), v, reason).into());
        }
    }
    match name {
        "rope" => {
            let mut rope = Rope::default();
            let mut dim = 2usize;
            let mut pins = None;
            for &(k, v) in &pairs {
                match k {
                    "nodes" => rope.nodes = number(name, k, v)?,
                    "length" => rope.length = number(name, k, v)?,
                    "mass" => rope.mass = RopeMass::PerNode(number(name, k, v)?),
                    "total_mass" => rope.mass = RopeMass::Total(number(name, k, v)?),
                    "stiffness" => rope.stiffness = number(name, k, v)?,
                    "span" => rope.span = Some(number(name, k, v)?),
                    "gravity" => rope.gravity = number(name, k, v)?,
                    "pins" => pins = Some(indices(name, v)?),
                    _ => dim = number(name, k, v)?,
                }
            }
            rope.pinned = pins.unwrap_or_else(|| vec![0, rope.nodes.saturating_sub(1)]);
            if let Some(k) = stiffness {
                rope.stiffness = k;
            }
            match dim {
                2 => Ok(AnyScene::Planar(rope.build_within(limits)?)),
                3 => Ok(AnyScene::Spatial(rope.build_within(limits)?)),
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
            }
            Ok(AnyScene::Spatial(cloth.build_within(limits)?))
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
}
