//! The scene model: nodes (position, mass), springs (i, j, rest length, stiffness, axial
//! dashpot), pinned nodes, gravity and Rayleigh damping (docs/damping.md), in a dimension `D` fixed at compile time (2 for the planar
//! rope, 3 for cloth), plus the rope builder and the TOML scene file format.

use std::collections::HashSet;

use serde::{Deserialize, Serialize};

use crate::error::{Error, SceneError};

/// A point or displacement in `D` dimensions (m).
pub type Vector<const D: usize> = nalgebra::SVector<f64, D>;

/// A mass point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Node<const D: usize> {
    /// Initial position (m). A pinned node stays here.
    pub position: Vector<D>,
    /// Mass (kg); must be > 0 unless the node is pinned.
    pub mass: f64,
    /// A pinned node is a boundary condition, eliminated from every linear system.
    pub pinned: bool,
}

/// A Hookean spring between two nodes, energy ½·k·(|xᵢ − xⱼ| − l₀)².
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spring {
    /// First node index.
    pub i: usize,
    /// Second node index.
    pub j: usize,
    /// Rest length l₀ (m), > 0.
    pub rest_length: f64,
    /// Stiffness k (N/m), > 0.
    pub stiffness: f64,
    /// Axial dashpot coefficient c (N·s/m), finite and ≥ 0, default 0: the force on i is
    /// −c·((vᵢ − vⱼ)·n̂)·n̂ with n̂ = (xᵢ − xⱼ)/|xᵢ − xⱼ| (as Newton's and warp's spring
    /// `kd`), the opposite on j. It acts on the spring's stretching rate only, never on a
    /// rigid motion.
    #[serde(default)]
    pub damping: f64,
}

/// Rayleigh damping C = α·M + β·K(x), K(x) the Hessian of the elastic energy at x (with
/// the PSD projection of [`crate::physics::energy::spring_hessian`], so C is never indefinite).
/// Default none (α = β = 0).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rayleigh {
    /// α (1/s), mass-proportional: the force −α·m·v on every free node, which acts on
    /// rigid motion too (it resists free fall, like air drag proportional to speed).
    #[serde(default)]
    pub mass: f64,
    /// β (s), stiffness-proportional: the force −β·K(x)·v, which damps only relative
    /// motion (K annihilates rigid translations).
    #[serde(default)]
    pub stiffness: f64,
}

impl Rayleigh {
    /// No damping.
    pub const NONE: Self = Self { mass: 0.0, stiffness: 0.0 };

    /// Whether α or β is non-zero.
    pub fn is_damped(&self) -> bool {
        self.mass != 0.0 || self.stiffness != 0.0
    }

    /// Checks both coefficients are finite and ≥ 0, naming the field (`rayleigh_mass`,
    /// `rayleigh_stiffness`) otherwise.
    pub fn validate(&self) -> Result<(), Error> {
        for (name, value) in [("rayleigh_mass", self.mass), ("rayleigh_stiffness", self.stiffness)] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(SceneError::new(name, value, "must be finite and >= 0").into());
            }
        }
        Ok(())
    }
}

/// A validated mass-spring scene. Read-only once built.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene<const D: usize> {
    nodes: Vec<Node<D>>,
    springs: Vec<Spring>,
    gravity: Vector<D>,
    /// Rayleigh damping (default none).
    rayleigh: Rayleigh,
    /// For each node, its index among the free nodes (`None` if pinned).
    free_index: Vec<Option<usize>>,
    /// Node index of each free node, in order.
    free_nodes: Vec<usize>,
}

impl<const D: usize> Scene<D> {
    /// Builds a scene, validating every field (finite numbers, positive masses on free
    /// nodes, positive stiffness and rest lengths, finite non-negative dashpots, spring
    /// indices in range and distinct, no duplicate spring, at least one free node, finite
    /// gravity). No Rayleigh damping: add it with [`Scene::with_rayleigh`].
    pub fn new(nodes: Vec<Node<D>>, springs: Vec<Spring>, gravity: Vector<D>) -> Result<Self, Error> {
        if D != 2 && D != 3 {
            return Err(SceneError::new("dimension", D, "must be 2 or 3").into());
        }
        if nodes.is_empty() {
            return Err(SceneError::new("nodes", "[]", "a scene needs at least one node").into());
        }
        for (n, node) in nodes.iter().enumerate() {
            if let Some(c) = node.position.iter().find(|c| !c.is_finite()) {
                return Err(SceneError::new(format!("nodes[{n}].position"), c, "must be finite").into());
            }
            let m = node.mass;
            if !m.is_finite() || m < 0.0 || (!node.pinned && m == 0.0) {
                let reason =
                    if node.pinned { "must be finite and >= 0" } else { "must be finite and > 0 on a free node" };
                return Err(SceneError::new(format!("nodes[{n}].mass"), m, reason).into());
            }
        }
        if !nodes.iter().any(|n| !n.pinned) {
            return Err(SceneError::new("pinned", "all nodes", "at least one node must be free").into());
        }
        let mut seen = HashSet::new();
        for (s, spring) in springs.iter().enumerate() {
            for (name, idx) in [("i", spring.i), ("j", spring.j)] {
                if idx >= nodes.len() {
                    let reason = format!("node index out of range (the scene has {} nodes)", nodes.len());
                    return Err(SceneError::new(format!("springs[{s}].{name}"), idx, reason).into());
                }
            }
            if spring.i == spring.j {
                return Err(
                    SceneError::new(format!("springs[{s}].j"), spring.j, "a spring needs two distinct nodes").into()
                );
            }
            for (name, value) in [("rest_length", spring.rest_length), ("stiffness", spring.stiffness)] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(SceneError::new(format!("springs[{s}].{name}"), value, "must be finite and > 0").into());
                }
            }
            if !(spring.damping.is_finite() && spring.damping >= 0.0) {
                return Err(SceneError::new(
                    format!("springs[{s}].damping"),
                    spring.damping,
                    "must be finite and >= 0",
                )
                .into());
            }
            let key = (spring.i.min(spring.j), spring.i.max(spring.j));
            if !seen.insert(key) {
                let value = format!("({}, {})", key.0, key.1);
                return Err(
                    SceneError::new(format!("springs[{s}]"), value, "duplicate spring between the same nodes").into()
                );
            }
        }
        if let Some(c) = gravity.iter().find(|c| !c.is_finite()) {
            return Err(SceneError::new("gravity", c, "must be finite").into());
        }
        let mut free_index = vec![None; nodes.len()];
        let mut free_nodes = Vec::new();
        for (n, node) in nodes.iter().enumerate() {
            if !node.pinned {
                free_index[n] = Some(free_nodes.len());
                free_nodes.push(n);
            }
        }
        Ok(Self { nodes, springs, gravity, rayleigh: Rayleigh::NONE, free_index, free_nodes })
    }

    /// The nodes.
    pub fn nodes(&self) -> &[Node<D>] {
        &self.nodes
    }
    /// The springs.
    pub fn springs(&self) -> &[Spring] {
        &self.springs
    }
    /// Gravitational acceleration (m/s²).
    pub fn gravity(&self) -> Vector<D> {
        self.gravity
    }
    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }
    /// Always false: a valid scene has at least one node.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
    /// Index of `node` among the free nodes, `None` if it is pinned.
    pub fn free_index(&self, node: usize) -> Option<usize> {
        self.free_index[node]
    }
    /// Node indices of the free nodes, in increasing order.
    pub fn free_nodes(&self) -> &[usize] {
        &self.free_nodes
    }
    /// Mass of node `n` (kg).
    pub fn mass(&self, n: usize) -> f64 {
        self.nodes[n].mass
    }
    /// Inverse mass of node `n`, 0 for pinned nodes (the PBD convention).
    pub fn inverse_mass(&self, n: usize) -> f64 {
        if self.nodes[n].pinned { 0.0 } else { 1.0 / self.nodes[n].mass }
    }
    /// Whether node `n` is pinned.
    pub fn is_pinned(&self, n: usize) -> bool {
        self.nodes[n].pinned
    }
    /// Initial positions of all nodes.
    pub fn initial_positions(&self) -> Vec<Vector<D>> {
        self.nodes.iter().map(|n| n.position).collect()
    }
    /// The largest spring stiffness (N/m), 0 if there is no spring.
    pub fn max_stiffness(&self) -> f64 {
        self.springs.iter().map(|s| s.stiffness).fold(0.0, f64::max)
    }

    /// The scene's Rayleigh damping (α = β = 0 unless set).
    pub fn rayleigh(&self) -> Rayleigh {
        self.rayleigh
    }

    /// The same scene with Rayleigh damping `r` (replacing any it had); α and β must be
    /// finite and ≥ 0.
    pub fn with_rayleigh(&self, r: Rayleigh) -> Result<Self, Error> {
        r.validate()?;
        Ok(Self { rayleigh: r, ..self.clone() })
    }

    /// The same scene with every spring's dashpot coefficient set to `c` (N·s/m, finite, ≥ 0).
    pub fn with_spring_damping(&self, c: f64) -> Result<Self, Error> {
        if !(c.is_finite() && c >= 0.0) {
            return Err(SceneError::new("damping", c, "must be finite and >= 0").into());
        }
        let springs = self.springs.iter().map(|s| Spring { damping: c, ..*s }).collect();
        Ok(Self { springs, ..self.clone() })
    }

    /// Whether the scene has any damping: a spring with c > 0, or α > 0, or β > 0.
    pub fn is_damped(&self) -> bool {
        self.rayleigh.is_damped() || self.springs.iter().any(|s| s.damping != 0.0)
    }

    /// Whether any spring has a dashpot (c > 0).
    pub fn has_dashpots(&self) -> bool {
        self.springs.iter().any(|s| s.damping != 0.0)
    }

    /// The same scene with every spring's stiffness set to `stiffness` (N/m); dashpots and
    /// Rayleigh damping are kept.
    pub fn with_stiffness(&self, stiffness: f64) -> Result<Self, Error> {
        let springs = self.springs.iter().map(|s| Spring { stiffness, ..*s }).collect();
        Self::new(self.nodes.clone(), springs, self.gravity)?.with_rayleigh(self.rayleigh)
    }

    /// This scene embedded in `E ≥ D` dimensions, extra coordinates zero.
    pub fn embed<const E: usize>(&self) -> Result<Scene<E>, Error> {
        let lift = |v: &Vector<D>| Vector::<E>::from_fn(|r, _| if r < D { v[r] } else { 0.0 });
        let nodes =
            self.nodes.iter().map(|n| Node { position: lift(&n.position), mass: n.mass, pinned: n.pinned }).collect();
        Scene::new(nodes, self.springs.clone(), lift(&self.gravity))?.with_rayleigh(self.rayleigh)
    }
}

/// Positions and velocities of every node (pinned ones included, their velocity zero).
#[derive(Debug, Clone, PartialEq)]
pub struct State<const D: usize> {
    /// Node positions (m).
    pub positions: Vec<Vector<D>>,
    /// Node velocities (m/s).
    pub velocities: Vec<Vector<D>>,
}

impl<const D: usize> State<D> {
    /// The scene's initial state: initial positions, zero velocity.
    pub fn initial(scene: &Scene<D>) -> Self {
        Self::at_rest(scene.initial_positions())
    }
    /// Given positions with zero velocity.
    pub fn at_rest(positions: Vec<Vector<D>>) -> Self {
        let velocities = vec![Vector::<D>::zeros(); positions.len()];
        Self { positions, velocities }
    }
    /// Whether every coordinate is finite.
    pub fn is_finite(&self) -> bool {
        self.positions.iter().chain(&self.velocities).all(|v| v.iter().all(|c| c.is_finite()))
    }
}

/// How the mass of a rope is given.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RopeMass {
    /// Every node has this mass (kg).
    PerNode(f64),
    /// The rope's total mass (kg), shared equally by the nodes.
    Total(f64),
}

/// Builder of the study's rope (docs/STUDY.md §3): a chain of nodes joined by springs between
/// consecutive nodes, starting straight and horizontal, with the listed nodes pinned
/// where they start. Every field has the study's default.
#[derive(Debug, Clone, PartialEq)]
pub struct Rope {
    /// Number of nodes (default 10).
    pub nodes: usize,
    /// Total rest length of the rope (m, default 1): each spring is `length / (nodes − 1)`.
    pub length: f64,
    /// Mass of the nodes (default 0.1 kg per node).
    pub mass: RopeMass,
    /// Stiffness of every spring (N/m, default 1e3).
    pub stiffness: f64,
    /// Pinned node indices (default the two ends).
    pub pinned: Vec<usize>,
    /// Distance between the first and last node at the start (m, default `length`): the
    /// nodes start evenly spaced on the segment from the origin to (span, 0).
    pub span: Option<f64>,
    /// Magnitude of gravity, pointing to −y (m/s², default 9.81, ≥ 0: a negative
    /// magnitude is refused, since it would silently turn gravity upward).
    pub gravity: f64,
    /// Gravity as a vector (m/s², x y z; z must be 0 for a planar rope), overriding
    /// `gravity` when set: the way to point it anywhere but −y.
    pub gravity_vector: Option<[f64; 3]>,
}

impl Default for Rope {
    fn default() -> Self {
        Self {
            nodes: 10,
            length: 1.0,
            mass: RopeMass::PerNode(0.1),
            stiffness: 1e3,
            pinned: vec![0, 9],
            span: None,
            gravity: 9.81,
            gravity_vector: None,
        }
    }
}

impl Rope {
    /// The default rope with `nodes` nodes, its two ends pinned.
    pub fn with_nodes(nodes: usize) -> Self {
        Self { nodes, pinned: vec![0, nodes.saturating_sub(1)], ..Self::default() }
    }

    /// Builds the rope as a validated scene in `D` dimensions (y up, z = 0 in 3-D),
    /// within the default resource limits.
    pub fn build<const D: usize>(&self) -> Result<Scene<D>, Error> {
        self.build_within(&crate::Limits::default())
    }

    /// Sets the spring stiffness from an axial stiffness `ea` (EA, N): every spring gets
    /// k = EA / l₀ with l₀ = length / (nodes − 1), so the rope's stretch under a given
    /// tension stays the same whatever its number of nodes. Together with
    /// [`RopeMass::Total`] this makes a rope that refines consistently (one physical rope
    /// at every resolution; its sag converges as nodes grow). Call it after `nodes` and
    /// `length` are set; a non-finite or non-positive result is refused by the build.
    pub fn set_axial_stiffness(&mut self, ea: f64) {
        self.stiffness = ea * self.nodes.saturating_sub(1) as f64 / self.length;
    }

    /// Bytes the scene of this rope needs in `dimension` dimensions (estimated).
    pub fn estimated_bytes(&self, dimension: usize) -> f64 {
        let node = (dimension * 8 + 8 + 1 + 8 + 16 + 8) as f64;
        let spring = std::mem::size_of::<Spring>() as f64 + 16.0;
        self.nodes as f64 * node + self.nodes.saturating_sub(1) as f64 * spring
    }

    /// [`Rope::build`], refusing before allocating a rope whose scene (and the smallest
    /// integrator for it) would not fit `limits`.
    pub fn build_within<const D: usize>(&self, limits: &crate::Limits) -> Result<Scene<D>, Error> {
        if self.nodes < 2 {
            return Err(SceneError::new("rope.nodes", self.nodes, "a rope needs at least 2 nodes").into());
        }
        limits.check_memory(
            &format!("rope of {} nodes", self.nodes),
            self.estimated_bytes(D) + crate::Limits::integrator_bytes(self.nodes, self.nodes - 1, D),
        )?;
        let check = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(Error::from(SceneError::new(name, v, "must be finite and > 0")))
            }
        };
        check("rope.length", self.length)?;
        check("rope.stiffness", self.stiffness)?;
        let span = check("rope.span", self.span.unwrap_or(self.length))?;
        if !(self.gravity.is_finite() && self.gravity >= 0.0) {
            return Err(SceneError::new(
                "rope.gravity",
                self.gravity,
                "a magnitude (pointing to −y) must be finite and >= 0; give a vector (e.g. 0,9.81) to point gravity elsewhere",
            )
            .into());
        }
        let mut gravity = Vector::<D>::zeros();
        match self.gravity_vector {
            None => gravity[1] = -self.gravity,
            Some(g) => {
                if let Some(c) = g.iter().find(|c| !c.is_finite()) {
                    return Err(SceneError::new("rope.gravity_vector", c, "must be finite").into());
                }
                if D == 2 && g[2] != 0.0 {
                    let value = format!("{g:?}");
                    return Err(
                        SceneError::new("rope.gravity_vector", value, "a planar rope has no z component").into()
                    );
                }
                for (a, c) in g.iter().take(D).enumerate() {
                    gravity[a] = *c;
                }
            }
        }
        let mass = match self.mass {
            RopeMass::PerNode(m) => check("rope.mass", m)?,
            RopeMass::Total(m) => check("rope.total_mass", m)? / self.nodes as f64,
        };
        for &p in &self.pinned {
            if p >= self.nodes {
                let reason = format!("node index out of range (the rope has {} nodes)", self.nodes);
                return Err(SceneError::new("rope.pinned", p, reason).into());
            }
        }
        let segments = (self.nodes - 1) as f64;
        let nodes = (0..self.nodes)
            .map(|n| {
                let mut position = Vector::<D>::zeros();
                position[0] = span * n as f64 / segments;
                Node { position, mass, pinned: self.pinned.contains(&n) }
            })
            .collect();
        let springs = (0..self.nodes - 1)
            .map(|i| Spring {
                i,
                j: i + 1,
                rest_length: self.length / segments,
                stiffness: self.stiffness,
                damping: 0.0,
            })
            .collect();
        Scene::new(nodes, springs, gravity)
    }
}

/// A scene of either dimension, as loaded from a file.
#[derive(Debug, Clone, PartialEq)]
pub enum AnyScene {
    /// A planar scene.
    Planar(Scene<2>),
    /// A spatial scene.
    Spatial(Scene<3>),
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    dimension: usize,
    gravity: Vec<f64>,
    nodes: Vec<NodeFile>,
    #[serde(default)]
    springs: Vec<SpringFile>,
    /// Scene-level Rayleigh damping, `[rayleigh] mass = α, stiffness = β` (omitted when none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rayleigh: Option<Rayleigh>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct NodeFile {
    position: Vec<f64>,
    mass: f64,
    #[serde(default)]
    pinned: bool,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpringFile {
    nodes: [usize; 2],
    rest_length: f64,
    stiffness: f64,
    /// Axial dashpot c (N·s/m), omitted when 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    damping: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn vector<const D: usize>(field: &str, values: &[f64]) -> Result<Vector<D>, Error> {
    if values.len() != D {
        let reason = format!("expected {D} coordinates (dimension = {D})");
        return Err(SceneError::new(field, format!("{values:?}"), reason).into());
    }
    Ok(Vector::<D>::from_column_slice(values))
}

impl AnyScene {
    /// The scene's dimension, 2 or 3.
    pub fn dimension(&self) -> usize {
        match self {
            AnyScene::Planar(_) => 2,
            AnyScene::Spatial(_) => 3,
        }
    }

    /// Parses and validates a scene file (TOML, format in the README).
    pub fn from_toml_str(text: &str) -> Result<Self, Error> {
        let file: SceneFile =
            toml::from_str(text).map_err(|e| Error::SceneFormat(e.to_string().trim_end().to_string()))?;
        fn build<const D: usize>(file: &SceneFile) -> Result<Scene<D>, Error> {
            let nodes = file
                .nodes
                .iter()
                .enumerate()
                .map(|(n, node)| {
                    Ok(Node {
                        position: vector::<D>(&format!("nodes[{n}].position"), &node.position)?,
                        mass: node.mass,
                        pinned: node.pinned,
                    })
                })
                .collect::<Result<Vec<_>, Error>>()?;
            let springs = file
                .springs
                .iter()
                .map(|s| Spring {
                    i: s.nodes[0],
                    j: s.nodes[1],
                    rest_length: s.rest_length,
                    stiffness: s.stiffness,
                    damping: s.damping,
                })
                .collect();
            Scene::new(nodes, springs, vector::<D>("gravity", &file.gravity)?)?
                .with_rayleigh(file.rayleigh.unwrap_or_default())
        }
        match file.dimension {
            2 => Ok(AnyScene::Planar(build::<2>(&file)?)),
            3 => Ok(AnyScene::Spatial(build::<3>(&file)?)),
            d => Err(SceneError::new("dimension", d, "must be 2 or 3").into()),
        }
    }

    /// Writes the scene as TOML; [`AnyScene::from_toml_str`] reads it back bit for bit.
    pub fn to_toml_string(&self) -> String {
        fn file<const D: usize>(scene: &Scene<D>) -> SceneFile {
            SceneFile {
                dimension: D,
                gravity: scene.gravity.iter().copied().collect(),
                nodes: scene
                    .nodes
                    .iter()
                    .map(|n| NodeFile {
                        position: n.position.iter().copied().collect(),
                        mass: n.mass,
                        pinned: n.pinned,
                    })
                    .collect(),
                springs: scene
                    .springs
                    .iter()
                    .map(|s| SpringFile {
                        nodes: [s.i, s.j],
                        rest_length: s.rest_length,
                        stiffness: s.stiffness,
                        damping: s.damping,
                    })
                    .collect(),
                rayleigh: scene.rayleigh.is_damped().then_some(scene.rayleigh),
            }
        }
        let file = match self {
            AnyScene::Planar(s) => file(s),
            AnyScene::Spatial(s) => file(s),
        };
        // Serialising plain numbers and arrays cannot fail.
        toml::to_string(&file).expect("scene serialises to TOML")
    }
}

impl From<Scene<2>> for AnyScene {
    fn from(s: Scene<2>) -> Self {
        AnyScene::Planar(s)
    }
}
impl From<Scene<3>> for AnyScene {
    fn from(s: Scene<3>) -> Self {
        AnyScene::Spatial(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_rope_matches_the_study() {
        let s: Scene<2> = Rope::default().build().unwrap();
        assert_eq!(s.len(), 10);
        assert_eq!(s.springs().len(), 9);
        assert_eq!(s.free_nodes(), &[1, 2, 3, 4, 5, 6, 7, 8]);
        assert!((s.springs()[0].rest_length - 1.0 / 9.0).abs() < 1e-15);
        assert_eq!(s.nodes()[9].position, Vector::<2>::new(1.0, 0.0));
        assert_eq!(s.gravity(), Vector::<2>::new(0.0, -9.81));
    }

    #[test]
    fn file_round_trip_is_lossless() {
        let rope = Rope { length: 1.2345678901234567, stiffness: 1234.5678e3, ..Rope::default() };
        for scene in [AnyScene::from(rope.build::<2>().unwrap()), AnyScene::from(rope.build::<3>().unwrap())] {
            let text = scene.to_toml_string();
            let back = AnyScene::from_toml_str(&text).unwrap();
            assert_eq!(back, scene, "{text}");
        }
    }

    #[test]
    fn damping_round_trips_through_the_file_and_unknown_keys_are_refused() {
        let rope: Scene<2> = Rope::default().build().unwrap();
        let plain = AnyScene::from(rope.clone()).to_toml_string();
        assert!(!plain.contains("damping") && !plain.contains("rayleigh"), "undamped files are unchanged: {plain}");
        let damped =
            rope.with_spring_damping(0.25).unwrap().with_rayleigh(Rayleigh { mass: 0.1, stiffness: 1e-3 }).unwrap();
        let text = AnyScene::from(damped.clone()).to_toml_string();
        assert!(text.contains("[rayleigh]") && text.contains("damping = 0.25"), "{text}");
        assert_eq!(AnyScene::from_toml_str(&text).unwrap(), AnyScene::from(damped));
        let bad = text.replace("[rayleigh]", "[rayleigh]\nmas = 1.0");
        let e = AnyScene::from_toml_str(&bad).unwrap_err().to_string();
        assert!(e.contains("unknown field `mas`"), "{e}");
        let bad = text.replace("[rayleigh]\nmass = 0.1", "[rayleigh]\nmass = -0.1");
        let e = AnyScene::from_toml_str(&bad).unwrap_err().to_string();
        assert!(e.contains("rayleigh_mass = -0.1"), "{e}");
    }

    #[test]
    fn damping_is_validated_and_survives_stiffness_and_embedding() {
        let scene: Scene<2> = Rope::default().build().unwrap();
        assert!(!scene.is_damped());
        assert_eq!(scene.rayleigh(), Rayleigh::NONE);
        let damped =
            scene.with_spring_damping(0.5).unwrap().with_rayleigh(Rayleigh { mass: 0.1, stiffness: 1e-3 }).unwrap();
        assert!(damped.is_damped() && damped.has_dashpots());
        for s in [damped.with_stiffness(1e6).unwrap(), damped.embed::<3>().unwrap().embed::<2>().unwrap()] {
            assert_eq!(s.rayleigh(), Rayleigh { mass: 0.1, stiffness: 1e-3 });
            assert!(s.springs().iter().all(|sp| sp.damping == 0.5));
        }
        let e = scene.with_rayleigh(Rayleigh { mass: -1.0, stiffness: 0.0 }).unwrap_err().to_string();
        assert!(e.contains("rayleigh_mass = -1"), "{e}");
        let e = scene.with_rayleigh(Rayleigh { mass: 0.0, stiffness: f64::NAN }).unwrap_err().to_string();
        assert!(e.contains("rayleigh_stiffness = NaN"), "{e}");
        let e = scene.with_spring_damping(f64::INFINITY).unwrap_err().to_string();
        assert!(e.contains("damping = inf"), "{e}");
        let mut springs = scene.springs().to_vec();
        springs[3].damping = -0.25;
        let e = Scene::new(scene.nodes().to_vec(), springs, scene.gravity()).unwrap_err().to_string();
        assert!(e.contains("springs[3].damping = -0.25"), "{e}");
        // Rayleigh with one coefficient alone counts as damped.
        assert!(scene.with_rayleigh(Rayleigh { mass: 0.0, stiffness: 1e-4 }).unwrap().is_damped());
    }
}
