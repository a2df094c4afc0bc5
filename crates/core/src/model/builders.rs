//! Builders of 3-D scenes over [`Scene`]: a cloth sheet and a volumetric block (the
//! study's "increase the dimensionality"). Plain data in, a validated scene out; every
//! field's doc gives its default and unit. Rest lengths are the initial lengths, so both
//! start unstressed.

use std::collections::BTreeSet;

use crate::error::{Error, SceneError};
use crate::model::limits::Limits;
use crate::model::scene::{Node, Scene, Spring, Vector};

fn positive(field: &str, v: f64) -> Result<f64, Error> {
    if v.is_finite() && v > 0.0 { Ok(v) } else { Err(SceneError::new(field, v, "must be finite and > 0").into()) }
}

fn non_negative(field: &str, v: f64) -> Result<f64, Error> {
    if v.is_finite() && v >= 0.0 { Ok(v) } else { Err(SceneError::new(field, v, "must be finite and >= 0").into()) }
}

/// Which nodes of a cloth are pinned.
#[derive(Debug, Clone, PartialEq)]
pub enum ClothPins {
    /// The four corners (the default).
    Corners,
    /// The row j = 0.
    Edge,
    /// Every node on the boundary.
    Boundary,
    /// These node indices (node (i, j) is index j·nx + i).
    Nodes(Vec<usize>),
}

/// An `nx × ny` sheet in the x–z plane at y = 0: node (i, j) at (i·width/(nx−1), 0,
/// j·depth/(ny−1)) m, index j·nx + i. Structural springs join grid neighbours, shear
/// springs both diagonals of every cell, optional bend springs second neighbours along
/// the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Cloth {
    /// Nodes along x (default 10, ≥ 2).
    pub nx: usize,
    /// Nodes along z (default 10, ≥ 2).
    pub ny: usize,
    /// Size along x (m, default 1).
    pub width: f64,
    /// Size along z (m, default 1).
    pub depth: f64,
    /// Total mass, shared equally by the nodes (kg, default 1).
    pub total_mass: f64,
    /// Structural stiffness (N/m, default 1e3).
    pub stiffness: f64,
    /// Membrane stiffness Y (N/m), replacing `stiffness` when set (default `None`): the
    /// response of the square-cell sheet with k = Y, kept for cells hx ≠ hz and under
    /// refinement. A lattice of central springs (stiffness k, length l, direction n) under a
    /// uniform strain has the elastic constants C = (1/A) Σ k l² n⊗n⊗n⊗n per cell of area
    /// A = hx·hz (so C12 = C66, the Cauchy relation). Structural springs along x and z,
    /// both diagonals of stiffness k_d and bend springs `bend_ratio` times their direction's
    /// structural value (l_d² = hx² + hz²) give C11 = [(1 + 4b)·kx·hx² + 2·k_d·hx⁴/l_d²]/A,
    /// C22 likewise, C12 = C66 = 2·k_d·hx²·hz²/(l_d²·A).
    /// The square cell with k = Y has C11 = C22 = (1 + s + 4b)·Y and C12 = s·Y
    /// (s = `shear_ratio`, b = `bend_ratio`); solving for the same constants on hx × hz
    /// gives k_d = s·Y·(hx² + hz²)/(2·hx·hz), kx = [(1 + s + 4b)·Y·hz/hx − s·Y·hx/hz]/(1 + 4b),
    /// kz likewise with hx and hz swapped. With shear springs that needs
    /// (hx/hz)² < (1 + s + 4b)/s both ways (e.g. aspect < √2 for s = 1, b = 0): beyond it a
    /// structural spring would need a negative stiffness, so the build is refused.
    pub membrane_stiffness: Option<f64>,
    /// Young's modulus E (Pa) of an isotropic membrane material (default `None`), with
    /// `thickness`: the spring constants that give the lattice the plane-stress constants
    /// C11 = C22 = E·t/(1 − ν²), C12 = C66 = ν·E·t/(1 − ν²) by the energy equivalence of a
    /// uniform strain (as Lloyd, Székely, Harders 2007 identify spring constants, and van
    /// Gelder 1998). Central springs obey the Cauchy relation C12 = C66, and isotropy needs
    /// C66 = (C11 − C12)/2, so only ν = 1/3 is reachable (1/4 in 3-D): on square cells
    /// k = ¾·E·t, k_d = ⅜·E·t. Cells hx ≠ hz use the formulas of `membrane_stiffness`
    /// (aspect within √3 without bend springs). Replaces `stiffness`; `shear_ratio` must stay 1
    /// (the calibration sets the diagonals).
    pub young_modulus: Option<f64>,
    /// Thickness t (m) for `young_modulus` (required with it).
    pub thickness: Option<f64>,
    /// Poisson ratio ν for `young_modulus` (default 1/3, the only value a central-spring
    /// lattice reaches; anything else is refused).
    pub poisson_ratio: Option<f64>,
    /// Shear stiffness as a ratio to the structural one (default 1; 0 leaves them out).
    pub shear_ratio: f64,
    /// Bend springs' stiffness as a ratio to the structural one; 0 (the default) leaves
    /// them out.
    pub bend_ratio: f64,
    /// Pinned nodes (default the four corners).
    pub pins: ClothPins,
    /// Magnitude of gravity along −y (m/s², default 9.81, ≥ 0).
    pub gravity: f64,
}

impl Default for Cloth {
    fn default() -> Self {
        Self {
            nx: 10,
            ny: 10,
            width: 1.0,
            depth: 1.0,
            total_mass: 1.0,
            stiffness: 1e3,
            membrane_stiffness: None,
            young_modulus: None,
            thickness: None,
            poisson_ratio: None,
            shear_ratio: 1.0,
            bend_ratio: 0.0,
            pins: ClothPins::Corners,
            gravity: 9.81,
        }
    }
}

/// Nodes, springs (each once, between distinct nodes, rest length = initial length) and
/// the pinned set, made into a validated scene.
fn assemble(
    positions: Vec<Vector<3>>,
    mass: f64,
    springs: &[(usize, usize, f64)],
    pinned: &BTreeSet<usize>,
    gravity: f64,
) -> Result<Scene<3>, Error> {
    let springs = springs
        .iter()
        .map(|&(i, j, stiffness)| Spring {
            i,
            j,
            rest_length: (positions[i] - positions[j]).norm(),
            stiffness,
            damping: 0.0,
        })
        .collect();
    let nodes =
        positions.into_iter().enumerate().map(|(n, position)| Node { position, mass, pinned: pinned.contains(&n) });
    Scene::new(nodes.collect(), springs, Vector::<3>::new(0.0, -gravity, 0.0))
}

/// The spring constants (kx, kz, k_d) of a cloth lattice with cells hx × hz, structural
/// springs along x and z, both diagonals and bend springs `bend` times their direction's
/// structural value, that give it the elastic constants C11 = C22 = `c11` and C12 = C66 =
/// `c12` (N/m; see [`Cloth::membrane_stiffness`]); refused where a structural spring would
/// need a stiffness ≤ 0.
fn lattice_springs(
    field: &str,
    (c11, c12): (f64, f64),
    (hx, hz): (f64, f64),
    bend: f64,
) -> Result<(f64, f64, f64), Error> {
    let (rx, rz) = (hx / hz, hz / hx);
    let kd = c12 * 0.5 * (rx + rz);
    let kx = (c11 * rz - c12 * rx) / (1.0 + 4.0 * bend);
    let kz = (c11 * rx - c12 * rz) / (1.0 + 4.0 * bend);
    if !(kx > 0.0 && kz > 0.0) {
        let limit = (c11 / c12).sqrt();
        let reason = format!(
            "cells of {hx} m x {hz} m (aspect {:.3}) cannot have these elastic constants with central springs: \
             a structural spring would need a stiffness <= 0 (the aspect must stay below {limit:.3}; use \
             squarer cells, or shear=0 for membrane_stiffness)",
            rx.max(rz)
        );
        return Err(SceneError::new(field, c11, reason).into());
    }
    Ok((kx, kz, kd))
}

fn check_pins(field: &str, list: &[usize], nodes: usize) -> Result<BTreeSet<usize>, Error> {
    if let Some(&bad) = list.iter().find(|&&n| n >= nodes) {
        let reason = format!("node index out of range (the scene has {nodes} nodes)");
        return Err(SceneError::new(field, bad, reason).into());
    }
    Ok(list.iter().copied().collect())
}

impl Cloth {
    /// Builds the cloth within the default resource limits.
    pub fn build(&self) -> Result<Scene<3>, Error> {
        self.build_within(&Limits::default())
    }

    /// Builds the cloth, refusing before allocating one that would not fit `limits`.
    pub fn build_within(&self, limits: &Limits) -> Result<Scene<3>, Error> {
        let (nx, ny) = (self.nx, self.ny);
        for (field, n) in [("cloth.nx", nx), ("cloth.ny", ny)] {
            if n < 2 {
                return Err(SceneError::new(field, n, "a cloth needs at least 2 nodes per side").into());
            }
        }
        let nodes =
            nx.checked_mul(ny).ok_or_else(|| SceneError::new("cloth.nx * cloth.ny", "overflow", "too many nodes"))?;
        limits.check_memory(&format!("cloth of {nx} x {ny} nodes"), Limits::integrator_bytes(nodes, 6 * nodes, 3))?;
        let width = positive("cloth.width", self.width)?;
        let depth = positive("cloth.depth", self.depth)?;
        let mass = positive("cloth.total_mass", self.total_mass)? / nodes as f64;
        let k = positive("cloth.stiffness", self.stiffness)?;
        let shear_ratio = non_negative("cloth.shear_ratio", self.shear_ratio)?;
        let bend_ratio = non_negative("cloth.bend_ratio", self.bend_ratio)?;
        let (hx, hz) = (width / (nx - 1) as f64, depth / (ny - 1) as f64);
        // Structural stiffness along x and z, and of the diagonals (see membrane_stiffness).
        let (kx, kz, shear) = match (self.membrane_stiffness, self.young_modulus) {
            (None, None) => (k, k, shear_ratio * k),
            (Some(_), Some(_)) => {
                let reason = "give either membrane_stiffness or young_modulus (both set the spring constants)";
                return Err(SceneError::new("cloth.young_modulus", self.young_modulus.unwrap_or(0.0), reason).into());
            }
            (Some(y), None) => {
                let y = positive("cloth.membrane_stiffness", y)?;
                let c11 = (1.0 + shear_ratio + 4.0 * bend_ratio) * y;
                lattice_springs("cloth.membrane_stiffness", (c11, shear_ratio * y), (hx, hz), bend_ratio)?
            }
            (None, Some(e)) => {
                let e = positive("cloth.young_modulus", e)?;
                let t = match self.thickness {
                    Some(t) => positive("cloth.thickness", t)?,
                    None => {
                        return Err(SceneError::new(
                            "cloth.thickness",
                            "missing",
                            "young_modulus needs a thickness (m)",
                        )
                        .into());
                    }
                };
                // A NaN ratio fails the test too.
                if let Some(nu) = self.poisson_ratio
                    && (nu - 1.0 / 3.0).abs().partial_cmp(&5e-4) != Some(std::cmp::Ordering::Less)
                {
                    let reason = "a central-spring lattice obeys the Cauchy relation C12 = C66, so an isotropic one \
                                      has ν = 1/3 in 2-D (1/4 in 3-D); other ratios need a model with more than \
                                      springs (e.g. finite elements)";
                    return Err(SceneError::new("cloth.poisson_ratio", nu, reason).into());
                }
                if shear_ratio != 1.0 {
                    let reason = "young_modulus sets the diagonals itself (isotropy); leave shear at 1";
                    return Err(SceneError::new("cloth.shear", shear_ratio, reason).into());
                }
                let nu = 1.0 / 3.0;
                let c11 = e * t / (1.0 - nu * nu);
                lattice_springs("cloth.young_modulus", (c11, nu * c11), (hx, hz), bend_ratio)?
            }
        };
        let (bend_x, bend_z) = (bend_ratio * kx, bend_ratio * kz);
        non_negative("cloth.gravity", self.gravity)?;
        let index = |i: usize, j: usize| j * nx + i;
        let positions = (0..ny)
            .flat_map(|j| {
                (0..nx).map(move |i| {
                    Vector::<3>::new(width * i as f64 / (nx - 1) as f64, 0.0, depth * j as f64 / (ny - 1) as f64)
                })
            })
            .collect();
        let mut springs = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                if i + 1 < nx {
                    springs.push((index(i, j), index(i + 1, j), kx));
                }
                if j + 1 < ny {
                    springs.push((index(i, j), index(i, j + 1), kz));
                }
                if shear > 0.0 && i + 1 < nx && j + 1 < ny {
                    springs.push((index(i, j), index(i + 1, j + 1), shear));
                    springs.push((index(i + 1, j), index(i, j + 1), shear));
                }
                if bend_x > 0.0 && i + 2 < nx {
                    springs.push((index(i, j), index(i + 2, j), bend_x));
                }
                if bend_z > 0.0 && j + 2 < ny {
                    springs.push((index(i, j), index(i, j + 2), bend_z));
                }
            }
        }
        let pinned: BTreeSet<usize> = match &self.pins {
            ClothPins::Corners => [index(0, 0), index(nx - 1, 0), index(0, ny - 1), index(nx - 1, ny - 1)].into(),
            ClothPins::Edge => (0..nx).map(|i| index(i, 0)).collect(),
            ClothPins::Boundary => {
                (0..nodes).filter(|&n| n % nx == 0 || n % nx == nx - 1 || n < nx || n >= nodes - nx).collect()
            }
            ClothPins::Nodes(list) => check_pins("cloth.pins", list, nodes)?,
        };
        assemble(positions, mass, &springs, &pinned, self.gravity)
    }
}

/// An `nx × ny × nz` lattice filling a cube: node (i, j, l) at (i·size/(nx−1),
/// j·size/(ny−1), l·size/(nz−1)) m (y up), index (l·ny + j)·nx + i, with springs on every
/// cell's 12 edges, both diagonals of its 6 faces and its 4 body diagonals, each spring
/// once. The top face (j = ny − 1) is pinned by default, so the block hangs under gravity.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    /// Nodes along x (default 5, ≥ 2).
    pub nx: usize,
    /// Nodes along y (default 5, ≥ 2).
    pub ny: usize,
    /// Nodes along z (default 5, ≥ 2).
    pub nz: usize,
    /// Edge length of the cube (m, default 0.5).
    pub size: f64,
    /// Total mass, shared equally (kg, default 1).
    pub total_mass: f64,
    /// Stiffness of every spring (N/m, default 1e3).
    pub stiffness: f64,
    /// Pinned node indices; `None` (the default) pins the top face.
    pub pins: Option<Vec<usize>>,
    /// Magnitude of gravity along −y (m/s², default 9.81, ≥ 0).
    pub gravity: f64,
}

impl Default for Block {
    fn default() -> Self {
        Self { nx: 5, ny: 5, nz: 5, size: 0.5, total_mass: 1.0, stiffness: 1e3, pins: None, gravity: 9.81 }
    }
}

impl Block {
    /// Builds the block within the default resource limits.
    pub fn build(&self) -> Result<Scene<3>, Error> {
        self.build_within(&Limits::default())
    }

    /// Builds the block, refusing before allocating one that would not fit `limits`.
    pub fn build_within(&self, limits: &Limits) -> Result<Scene<3>, Error> {
        let (nx, ny, nz) = (self.nx, self.ny, self.nz);
        for (field, n) in [("block.nx", nx), ("block.ny", ny), ("block.nz", nz)] {
            if n < 2 {
                return Err(SceneError::new(field, n, "a block needs at least 2 nodes per side").into());
            }
        }
        let nodes = nx
            .checked_mul(ny)
            .and_then(|n| n.checked_mul(nz))
            .ok_or_else(|| SceneError::new("block.nx * ny * nz", "overflow", "too many nodes"))?;
        limits.check_memory(
            &format!("block of {nx} x {ny} x {nz} nodes"),
            Limits::integrator_bytes(nodes, 13 * nodes, 3),
        )?;
        let size = positive("block.size", self.size)?;
        let mass = positive("block.total_mass", self.total_mass)? / nodes as f64;
        let k = positive("block.stiffness", self.stiffness)?;
        non_negative("block.gravity", self.gravity)?;
        let index = |i: usize, j: usize, l: usize| (l * ny + j) * nx + i;
        let at = |n: usize, c: usize| size * c as f64 / (n - 1) as f64;
        let mut positions = Vec::with_capacity(nodes);
        for l in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    positions.push(Vector::<3>::new(at(nx, i), at(ny, j), at(nz, l)));
                }
            }
        }
        // Every pair of a cell's 8 corners (12 edges, 12 face diagonals, 4 body
        // diagonals: all 28 pairs), each pair once across the cells that share it.
        let mut pairs = BTreeSet::new();
        for l in 0..nz - 1 {
            for j in 0..ny - 1 {
                for i in 0..nx - 1 {
                    let corners: Vec<usize> =
                        (0..8).map(|c| index(i + (c & 1), j + ((c >> 1) & 1), l + (c >> 2))).collect();
                    for a in 0..8 {
                        for b in a + 1..8 {
                            pairs.insert((corners[a].min(corners[b]), corners[a].max(corners[b])));
                        }
                    }
                }
            }
        }
        let springs: Vec<(usize, usize, f64)> = pairs.into_iter().map(|(i, j)| (i, j, k)).collect();
        let pinned: BTreeSet<usize> = match &self.pins {
            None => (0..nz).flat_map(|l| (0..nx).map(move |i| index(i, ny - 1, l))).collect(),
            Some(list) => check_pins("block.pins", list, nodes)?,
        };
        assemble(positions, mass, &springs, &pinned, self.gravity)
    }
}
