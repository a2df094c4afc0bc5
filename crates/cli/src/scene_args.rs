//! Scene selection shared by every subcommand: a scene file, or the rope builder's flags.

use clap::Args;
use springbench_core::scene::RopeMass;
use springbench_core::spec::SceneSpec;
use springbench_core::sweep::SweepScene;
use springbench_core::{AnyScene, Limits, Rope};

use crate::Failure;

/// One scene of a sweep or a chart, as the commands take it: a spec or a scene file's
/// path ([`springbench_core::spec::SceneSpec`], parsed once: a mesh's OBJ or the file read
/// now), built at each stiffness ([`SweepScene::at_stiffness`]: `sweep`, `chart`, `report`
/// and the sweep's own charts all go through it). A builder's name always names the
/// builder; a file named like one is `./rope`.
pub fn resolve_scene(item: &str) -> Result<SweepScene, Failure> {
    Ok(SweepScene::Spec(parse_spec(item)?))
}

/// `item` parsed as a scene spec; a missing file says it is not a builder either.
pub fn parse_spec(item: &str) -> Result<SceneSpec, Failure> {
    let item = item.trim();
    if !springbench_core::spec::is_builder_spec(item) && !std::path::Path::new(item).exists() {
        return Err(Failure::input(format!(
            "cannot read scene file {item}: no such file, and not a scene builder (known: {}; e.g. cloth:nx=20,ny=20)",
            springbench_core::spec::BUILDERS.join(", ")
        )));
    }
    Ok(SceneSpec::parse(item)?)
}

/// Which scene to use.
#[derive(Args, Debug, Clone)]
pub struct SceneArgs {
    /// A scene file (TOML; `springbench scene` writes one) or a builder spec: `rope`,
    /// `rope:nodes=20,pins=0;19` (`total_mass=1,axial_stiffness=111.1`: one physical rope
    /// at any `nodes`, k = EA/l₀), `cloth` (10 × 10, 1 m, 1 kg, corners pinned),
    /// `cloth:nx=20,ny=20,pins=edge|boundary|corners,shear=1,bend=0.1` (square cells of
    /// one k: C11 = 2k, C12 = C66 = k, anisotropic, fixed under refinement;
    /// `membrane_stiffness=` N/m keeps them for cells with hx ≠ hz; `young_modulus=E,thickness=t`
    /// an isotropic sheet, ν = 1/3), `block` (5³, 0.5 m,
    /// top face pinned), `block:n=8`, `mesh:model.obj` (an OBJ mesh: its edges as springs;
    /// `shear=true` adds the diagonals of non-triangle faces, `bend=true` springs across
    /// edges shared by two triangles, `mass=1` kg total or `vertex_mass=` kg,
    /// `pins=top|box:x0;y0;z0;x1;y1;z1|0;5;7`, `pin_tolerance=1e-6` m, `stiffness=1e3`,
    /// `gravity=9.81`). Rope flags other than --stiffness cannot be combined
    /// with it. --stiffness sets a builder's structural stiffness (other kinds keep their
    /// ratios) and overrides every spring of a file.
    #[arg(long, value_name = "FILE|SPEC")]
    pub scene: Option<String>,
    /// Rope: number of nodes [default: 10].
    #[arg(long, allow_negative_numbers = true)]
    pub nodes: Option<usize>,
    /// Spring stiffness k (N/m) [default: 1e3].
    #[arg(long, allow_negative_numbers = true)]
    pub stiffness: Option<f64>,
    /// Rope: total rest length (m) [default: 1].
    #[arg(long, allow_negative_numbers = true)]
    pub length: Option<f64>,
    /// Rope: mass of each node (kg) [default: 0.1].
    #[arg(long, allow_negative_numbers = true, conflicts_with = "total_mass")]
    pub mass: Option<f64>,
    /// Rope: total mass, shared equally by the nodes (kg). With --axial-stiffness, the rope
    /// is one physical rope at every --nodes (its sag converges as nodes grow); the default
    /// 0.1 kg per node and k per spring make more nodes a heavier, stiffer rope.
    #[arg(long, allow_negative_numbers = true)]
    pub total_mass: Option<f64>,
    /// Rope: axial stiffness EA (N): every spring gets k = EA/l₀, l₀ = length/(nodes − 1),
    /// so the stretch under a given tension does not depend on --nodes (the default k = 1e3
    /// N/m of 10 nodes is EA = 1e3/9 ≈ 111 N).
    #[arg(long, allow_negative_numbers = true, conflicts_with = "stiffness", value_name = "EA")]
    pub axial_stiffness: Option<f64>,
    /// Rope: distance between the anchors at the start (m) [default: the length].
    #[arg(long, allow_negative_numbers = true)]
    pub span: Option<f64>,
    /// Rope: pinned node indices, comma separated [default: the two ends].
    #[arg(long, value_delimiter = ',')]
    pub pinned: Option<Vec<usize>>,
    /// Rope: gravity, a magnitude along −y (m/s², ≥ 0) or a vector X,Y[,Z] (m/s²)
    /// [default: 9.81, i.e. 0,-9.81]. A negative magnitude is refused: it would turn
    /// gravity upward; write the vector (e.g. 0,9.81) if that is meant.
    #[arg(long, allow_negative_numbers = true, value_name = "G|X,Y[,Z]")]
    pub gravity: Option<String>,
    /// Refuse scenes and runs whose estimated memory exceeds this (GiB), sparse factors'
    /// fill-in and option-sized buffers included [default: 8].
    #[arg(long, allow_negative_numbers = true, value_name = "GiB")]
    pub max_memory: Option<f64>,
    /// Rope: every spring's axial dashpot c (N·s/m, ≥ 0) [default: 0] (docs/damping.md).
    /// Builder specs take `damping=` instead (e.g. `--scene cloth:damping=0.5`).
    #[arg(long, allow_negative_numbers = true, value_name = "C")]
    pub damping: Option<f64>,
    /// Rope: mass-proportional Rayleigh damping α (1/s, ≥ 0) [default: 0]; it also
    /// resists rigid motion such as free fall (docs/damping.md).
    #[arg(long, allow_negative_numbers = true, value_name = "ALPHA")]
    pub rayleigh_mass: Option<f64>,
    /// Rope: stiffness-proportional Rayleigh damping β (s, ≥ 0) [default: 0].
    #[arg(long, allow_negative_numbers = true, value_name = "BETA")]
    pub rayleigh_stiffness: Option<f64>,
    /// Refuse runs of more steps than this (horizon / dt) [default: 1e8].
    #[arg(long, allow_negative_numbers = true)]
    pub max_steps: Option<f64>,
    /// Refuse runs of more work than this: iterations summed over all steps (XPBD's
    /// iterations x substeps, the reference's internal RK4 steps) [default: 1e10].
    #[arg(long, allow_negative_numbers = true)]
    pub max_work: Option<f64>,
    /// Rope: dimension, 2 (planar) or 3 [default: 2].
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(["2", "3"]))]
    pub dim: Option<String>,
}

/// `--gravity G` (a magnitude) or `--gravity X,Y[,Z]` (a vector) on a rope.
fn set_gravity(rope: &mut Rope, text: &str) -> Result<(), Failure> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let numbers = parts
        .iter()
        .map(|p| p.parse::<f64>().map_err(|_| Failure::input(format!("--gravity {text}: `{p}` is not a number"))))
        .collect::<Result<Vec<f64>, _>>()?;
    match numbers.as_slice() {
        [g] => rope.gravity = *g,
        [x, y] => rope.gravity_vector = Some([*x, *y, 0.0]),
        [x, y, z] => rope.gravity_vector = Some([*x, *y, *z]),
        _ => return Err(Failure::input(format!("--gravity {text}: expected a magnitude or 2 or 3 components"))),
    }
    Ok(())
}

/// `--max-memory GiB`, `--max-steps N` and `--max-work N` as resource limits (the
/// defaults otherwise).
pub fn limits_from(
    max_memory_gib: Option<f64>,
    max_steps: Option<f64>,
    max_work: Option<f64>,
) -> Result<Limits, Failure> {
    let mut limits = Limits::default();
    if let Some(g) = max_memory_gib {
        if !(g.is_finite() && g > 0.0) {
            return Err(Failure::input(format!("--max-memory {g}: must be a finite number of GiB > 0")));
        }
        limits.max_memory = g * (1u64 << 30) as f64;
    }
    if let Some(n) = max_steps {
        if !(n.is_finite() && n >= 1.0) {
            return Err(Failure::input(format!("--max-steps {n}: must be a finite number >= 1")));
        }
        limits.max_steps = n;
    }
    if let Some(n) = max_work {
        if !(n.is_finite() && n >= 1.0) {
            return Err(Failure::input(format!("--max-work {n}: must be a finite number >= 1")));
        }
        limits.max_work = n;
    }
    Ok(limits)
}

impl SceneArgs {
    /// The resource limits of `--max-memory`, `--max-steps` and `--max-work`.
    pub fn limits(&self) -> Result<Limits, Failure> {
        limits_from(self.max_memory, self.max_steps, self.max_work)
    }

    /// Loads or builds the scene.
    pub fn load(&self) -> Result<AnyScene, Failure> {
        match &self.scene {
            Some(path) => {
                let rope_flags = [
                    ("--nodes", self.nodes.is_some()),
                    ("--length", self.length.is_some()),
                    ("--mass", self.mass.is_some()),
                    ("--total-mass", self.total_mass.is_some()),
                    ("--axial-stiffness", self.axial_stiffness.is_some()),
                    ("--span", self.span.is_some()),
                    ("--pinned", self.pinned.is_some()),
                    ("--gravity", self.gravity.is_some()),
                    ("--dim", self.dim.is_some()),
                    ("--damping", self.damping.is_some()),
                    ("--rayleigh-mass", self.rayleigh_mass.is_some()),
                    ("--rayleigh-stiffness", self.rayleigh_stiffness.is_some()),
                ];
                if let Some((flag, _)) = rope_flags.iter().find(|(_, set)| *set) {
                    return Err(Failure::input(format!("{flag} builds a rope and cannot be combined with --scene")));
                }
                // A builder spec takes --stiffness as its structural stiffness, a file as
                // every spring's.
                Ok(parse_spec(path)?.build(self.stiffness, &self.limits()?)?)
            }
            None => {
                let mut rope = Rope::with_nodes(self.nodes.unwrap_or(10));
                if let Some(v) = self.length {
                    rope.length = v;
                }
                if let Some(m) = self.mass {
                    rope.mass = RopeMass::PerNode(m);
                }
                if let Some(m) = self.total_mass {
                    rope.mass = RopeMass::Total(m);
                }
                if let Some(k) = self.stiffness {
                    rope.stiffness = k;
                }
                if let Some(ea) = self.axial_stiffness {
                    if !(ea.is_finite() && ea > 0.0) {
                        return Err(Failure::input(format!(
                            "--axial-stiffness {ea}: must be a finite number of N > 0"
                        )));
                    }
                    rope.set_axial_stiffness(ea);
                }
                rope.span = self.span;
                if let Some(p) = &self.pinned {
                    rope.pinned = p.clone();
                }
                if let Some(g) = &self.gravity {
                    set_gravity(&mut rope, g)?;
                }
                let limits = self.limits()?;
                let damping = springbench_core::spec::Damping {
                    damping: self.damping.unwrap_or(0.0),
                    rayleigh: springbench_core::Rayleigh {
                        mass: self.rayleigh_mass.unwrap_or(0.0),
                        stiffness: self.rayleigh_stiffness.unwrap_or(0.0),
                    },
                };
                damping.validate("rope")?;
                let rope = match self.dim.as_deref() {
                    Some("3") => AnyScene::Spatial(rope.build_within(&limits)?),
                    _ => AnyScene::Planar(rope.build_within(&limits)?),
                };
                Ok(damping.apply_any(rope)?)
            }
        }
    }
}

/// The `--cost` parser (`cpu` or `wall`, [`springbench_core::CostMeasure`]).
pub fn parse_cost(text: &str) -> Result<springbench_core::CostMeasure, String> {
    text.parse().map_err(|_| format!("{text}: expected cpu or wall"))
}

/// The help of every `--cost` flag.
pub const COST_HELP: &str = "Which time the cost-accuracy charts, their Pareto fronts and the \
    fastest-to-accuracy rankings use: cpu (cpu_s, cpu_per_simulated_s: the CPU time of the threads that ran \
    each run, which load inflates far less than wall time) or wall (wall_s, wall_per_simulated_s: what you \
    wait, load included) [default: cpu; wall for a table written before cpu_s existed, and in a report of a \
    table with peer rows, whose work may run outside the threads springbench measures]";

/// The `--dt` parser of every subcommand: seconds (`0.01`), a fraction (`1/60`) or a frame
/// rate (`60fps`), [`springbench_core::units::parse_time_step`]; lists are split at commas
/// first.
pub fn parse_dt(text: &str) -> Result<f64, String> {
    springbench_core::units::parse_time_step("time_step", text).map_err(|e| e.to_string())
}
