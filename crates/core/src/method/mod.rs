//! The integrators and their registry.
//!
//! Every method implements [`Integrator`]: it owns its configuration, its prefactored
//! matrices and scratch buffers, and advances a [`State`] by one time step. Methods are
//! listed once, in the `registry!` line below; the CLI, the Python module and the sweep
//! grid all read [`methods`] and [`build_integrator`].

use std::collections::BTreeMap;

use crate::error::{Error, positive};
use crate::model::scene::{Scene, State};
use crate::physics::energy::{NodeSums, SpringSums};

pub mod acceleration;
pub mod catalogue;
mod constraint;
mod dop853;
pub mod global_step;
pub mod options;

pub use catalogue::{Family, Line, MethodLabel};
pub use constraint::Order;
pub(crate) use options::parse_config;
pub use options::{InitialGuess, MethodConfig};

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepReport {
    /// Iterations used (Newton, solver or local/global iterations; 1 for one-shot methods).
    pub iterations: usize,
    /// The method's own convergence measure at the end of the step (see each method's
    /// docs; for backward Euler the force imbalance in N). NaN if the method has none.
    pub residual: f64,
    /// Largest spring stretch |l − l₀| after the step (m).
    pub max_violation_m: f64,
}

/// A time integrator for one scene and one time step: state in, state out.
pub trait Integrator<const D: usize>: Send {
    /// The method's name: its registry name, or the name a [`crate::custom::CustomMethod`]
    /// was given (built-in methods return a `&'static str`).
    fn name(&self) -> &str;
    /// The time step (s).
    fn time_step(&self) -> f64;
    /// Advances `current` by one time step into `next` (same number of nodes).
    /// Pinned nodes keep their positions and zero velocity. Never allocates.
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error>;
    /// Asks the method to measure, in the force pass over the springs that its step does
    /// anyway, the [`SpringSums`] of each step's *input* positions ([`Integrator::input_sums`])
    /// and to leave [`StepReport::max_violation_m`] of its output unmeasured (NaN): the run
    /// loop ([`crate::run()`]) then judges each state one step late with those sums instead
    /// of passing over the springs again. `on = false` restores the plain behaviour.
    /// Returns whether the method measures (default: it does not; nothing changes).
    fn measure_input(&mut self, _on: bool) -> bool {
        false
    }
    /// The [`SpringSums`] of the last step's input positions while measuring
    /// ([`Integrator::measure_input`]); `None` otherwise.
    fn input_sums(&self) -> Option<SpringSums> {
        None
    }
    /// Asks the method to sum, in the node update that writes every position and velocity
    /// of its output anyway, the [`NodeSums`] of each step's *output* (kinetic energy,
    /// gravity potential, bounding box and finiteness, with exactly the bits of
    /// [`crate::physics::energy::node_sums`] of it): the run loop then reads them
    /// ([`Integrator::output_sums`]) instead of passing over the nodes itself. `on = false`
    /// restores the plain behaviour. Returns whether the method sums (default: it does
    /// not; nothing changes).
    fn measure_output(&mut self, _on: bool) -> bool {
        false
    }
    /// The [`NodeSums`] of the last step's output while summing
    /// ([`Integrator::measure_output`]); `None` otherwise.
    fn output_sums(&self) -> Option<NodeSums<D>> {
        None
    }
    /// The elastic energy of the last step's output (J), with exactly the bits of
    /// [`crate::physics::energy::elastic_energy`] of it, when the step measured it in the
    /// pass over the springs that its [`StepReport::max_violation_m`] takes anyway
    /// ([`crate::physics::energy::spring_sums`]): the run loop's check then reads it
    /// instead of passing over the springs again. Read only after a step that succeeded.
    /// Default: `None` (the check computes it).
    fn output_elastic(&self) -> Option<f64> {
        None
    }
    /// Whether the method's motion depends on the springs' stiffness k (the divergence
    /// bound then counts elastic energy, see [`MethodInfo::uses_stiffness`]). Default: the
    /// registry's entry for [`Integrator::name`], true for a name it does not know.
    fn uses_stiffness(&self) -> bool {
        method_info(self.name()).map_or(true, |m| m.uses_stiffness)
    }
}

/// A step's output measured for its report: the largest stretch of `x` (the report's
/// [`StepReport::max_violation_m`]), and its elastic energy kept in `elastic` for
/// [`Integrator::output_elastic`], from one pass over the springs
/// ([`crate::physics::energy::spring_sums`]).
pub(crate) fn output_stretch<const D: usize>(
    scene: &Scene<D>,
    x: &[crate::Vector<D>],
    elastic: &mut Option<f64>,
) -> f64 {
    let sums = crate::physics::energy::spring_sums(scene, x);
    *elastic = Some(sums.elastic_j);
    sums.max_stretch_m
}

/// What a run of a method needs, estimated from its options and the scene before anything
/// is built (see [`resources`]); [`crate::RunOptions::check_method`] checks it against the
/// [`crate::Limits`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resources {
    /// Bytes the integrator holds beyond the generic per-node and per-spring estimate
    /// ([`crate::Limits::integrator_bytes`]): sparse factors with their fill-in (exact, from
    /// the symbolic analysis) and option-sized buffers (Anderson window, L-BFGS history,
    /// colourings).
    pub bytes: f64,
    /// Work units per step: the iterations a step does at most as
    /// [`StepReport::iterations`] counts them (Newton, solver, local/global iterations;
    /// XPBD's iterations × substeps; the reference's internal RK4 steps; 1 for one-shot
    /// methods).
    pub work_per_step: f64,
}

/// The scene's factorisation sizes, shared by the resource estimates (defined in the
/// physics layer, where the equilibrium's memory check reads it too).
pub use crate::physics::blocks::Footprint;

/// A method option's value.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(untagged)]
pub enum OptionValue {
    /// A whole number.
    Int(i64),
    /// A real number.
    Float(f64),
    /// A switch.
    Bool(bool),
    /// A word.
    Text(String),
}

impl OptionValue {
    /// Parses `true`/`false`, a whole number, a real number, or else keeps the text.
    pub fn parse(text: &str) -> Self {
        let t = text.trim();
        if let Ok(b) = t.parse::<bool>() {
            OptionValue::Bool(b)
        } else if let Ok(i) = t.parse::<i64>() {
            OptionValue::Int(i)
        } else if let Ok(f) = t.parse::<f64>() {
            OptionValue::Float(f)
        } else {
            OptionValue::Text(t.to_string())
        }
    }

    fn to_toml(&self) -> toml::Value {
        match self {
            OptionValue::Int(i) => toml::Value::Integer(*i),
            OptionValue::Float(f) => toml::Value::Float(*f),
            OptionValue::Bool(b) => toml::Value::Boolean(*b),
            OptionValue::Text(s) => toml::Value::String(s.clone()),
        }
    }
}

impl std::fmt::Display for OptionValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OptionValue::Int(i) => write!(f, "{i}"),
            OptionValue::Float(x) => write!(f, "{x}"),
            OptionValue::Bool(b) => write!(f, "{b}"),
            OptionValue::Text(s) => write!(f, "{s}"),
        }
    }
}

/// Options of a method by name; missing ones take the method's defaults.
pub type MethodOptions = BTreeMap<String, OptionValue>;

/// A documented option of a method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptionInfo {
    /// Option name, as given to `--option NAME=VALUE` or as a Python keyword.
    pub name: &'static str,
    /// Default value, as text (parsed like user input).
    pub default: &'static str,
    /// Unit, or `1` for dimensionless numbers and `-` for switches and words.
    pub unit: &'static str,
    /// What it does.
    pub doc: &'static str,
    /// Other names it is accepted under (e.g. `newton_iterations` for `iterations`).
    pub aliases: &'static [&'static str],
}

/// A registered method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MethodInfo {
    /// Registry name, e.g. `xpbd`.
    pub name: &'static str,
    /// One line on what it is.
    pub summary: &'static str,
    /// The paper it implements.
    pub reference: &'static str,
    /// Its options with defaults and units.
    pub options: &'static [OptionInfo],
    /// Its place in the study's preset (docs/STUDY.md §5): `None` if the study did not run it,
    /// otherwise the iteration counts it ran (empty for methods without iterations).
    /// The default sweep, the charts' dynamics runs and the docs read this.
    pub study: Option<&'static [usize]>,
    /// What the method is for: an integrator under test, or the reference trajectory.
    pub role: Role,
    /// Whether its motion depends on the springs' stiffness k (false for PBD, whose
    /// stiffness is the dimensionless s): the divergence bound counts elastic energy,
    /// computed with k, only for methods that use it.
    pub uses_stiffness: bool,
    /// The kinds of scene damping it models (docs/damping.md); [`build_integrator`]
    /// refuses a damped scene whose damping the method does not model.
    pub damping: DampingSupport,
    /// How it computes a step; the conclusions compare the study's methods by family.
    pub family: Family,
    /// Its colour (sRGB) in every chart, animation and player; accelerated labels derive
    /// theirs from it ([`MethodLabel::color`]). Distinct from every other label's (a test
    /// checks the colour distances).
    pub color: [u8; 3],
    /// The accelerations its `acceleration` option takes besides `none`, each a label
    /// `NAME+ACCELERATION` (empty for methods without the option).
    pub accelerations: &'static [acceleration::Acceleration],
    /// Whether its iterations converge to the backward-Euler step as they grow (the
    /// convergence study's default labels are these methods).
    pub converges_to_implicit: bool,
    /// The iteration counts the extended preset runs it at, for a method outside the
    /// study (`study` is `None`); `None` leaves it out of the preset. The study's methods
    /// run their accelerated variants at their study counts.
    pub extended: Option<&'static [usize]>,
}

/// Which kinds of a scene's physical damping (docs/damping.md) a method models. A method
/// given a scene with a kind it does not model is refused by [`build_integrator`] with
/// [`Error::DampingUnsupported`], never run as if the damping were absent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DampingSupport {
    /// Per-spring axial dashpots (`Spring::damping`).
    pub dashpots: bool,
    /// Mass-proportional Rayleigh damping α·M.
    pub rayleigh_mass: bool,
    /// Stiffness-proportional Rayleigh damping β·K(x).
    pub rayleigh_stiffness: bool,
}

impl DampingSupport {
    /// Models no damping: refuses every damped scene.
    pub const NONE: Self = Self { dashpots: false, rayleigh_mass: false, rayleigh_stiffness: false };
    /// Models every kind.
    pub const ALL: Self = Self { dashpots: true, rayleigh_mass: true, rayleigh_stiffness: true };

    /// Refuses `scene` if it has a kind of damping this does not model, naming `method`,
    /// the kind and its value (for dashpots, the largest coefficient).
    pub fn check<const D: usize>(&self, method: &str, scene: &Scene<D>) -> Result<(), Error> {
        let r = scene.rayleigh();
        let dashpot = scene.springs().iter().map(|s| s.damping).fold(0.0, f64::max);
        let refusals = [
            (self.dashpots, dashpot, "spring dashpot damping", "damping"),
            (self.rayleigh_mass, r.mass, "Rayleigh mass damping", "rayleigh_mass"),
            (self.rayleigh_stiffness, r.stiffness, "Rayleigh stiffness damping", "rayleigh_stiffness"),
        ];
        for (supported, value, kind, field) in refusals {
            if !supported && value != 0.0 {
                return Err(Error::DampingUnsupported { method: method.to_string(), kind, field, value });
            }
        }
        Ok(())
    }
}

/// What a registered method is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// An integrator under test.
    Integrator,
    /// The high-accuracy "true" dynamics the others are compared with; its step follows
    /// ω_max, so stability maps leave it out by default.
    Reference,
}

impl MethodInfo {
    /// Whether the method has an option called `name`.
    pub fn has_option(&self, name: &str) -> bool {
        self.options.iter().any(|o| o.name == name)
    }

    /// The documented default of its `iterations` option, if it has one.
    pub fn default_iterations(&self) -> Option<usize> {
        self.options.iter().find(|o| o.name == "iterations")?.default.parse().ok()
    }

    /// The study's middle iteration count (its dynamics videos), else the default count.
    pub fn study_middle_iterations(&self) -> Option<usize> {
        match self.study {
            Some(counts) if !counts.is_empty() => Some(counts[counts.len() / 2]),
            _ => self.default_iterations(),
        }
    }
}

/// The methods of the study's preset, in presentation order.
pub fn study_methods() -> impl Iterator<Item = &'static MethodInfo> {
    METHODS.iter().filter(|m| m.study.is_some())
}

/// Checks an iteration count.
pub(crate) fn at_least_one(method: &str, name: &str, value: usize) -> Result<usize, Error> {
    if value >= 1 {
        Ok(value)
    } else {
        Err(Error::MethodOption {
            method: method.to_string(),
            message: format!("{name} = {value}: must be at least 1"),
        })
    }
}

/// Checks a non-negative finite real option.
pub(crate) fn non_negative(method: &str, name: &str, value: f64) -> Result<f64, Error> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(Error::MethodOption {
            method: method.to_string(),
            message: format!("{name} = {value}: must be finite and >= 0"),
        })
    }
}

// The method files (declared here, not by `registry!`, so that rustfmt and other tools
// see them); each also needs its name in the `registry!` list below.
pub mod admm_pd;
pub mod backward_euler;
pub mod bdf2;
pub mod fast_mass_spring;
pub mod implicit_midpoint;
pub mod newmark;
pub mod newton;
pub mod pbd;
pub mod quasi_newton;
pub mod reference;
pub mod substep_euler;
pub mod symplectic_euler;
pub mod vbd;
pub mod xpbd;

/// Builds the table of methods and the dispatch of [`build_integrator`] and
/// [`resources`] from the method modules (one file each, with an `INFO`, a `resources`
/// and a `build`), declared above.
macro_rules! registry {
    ($($module:ident),* $(,)?) => {
        static METHODS: &[MethodInfo] = &[$($module::INFO),*];

        /// Builds the integrator `name` for `scene` with time step `time_step` (s).
        pub fn build_integrator<const D: usize>(
            name: &str,
            scene: &Scene<D>,
            time_step: f64,
            options: &MethodOptions,
        ) -> Result<Box<dyn Integrator<D>>, Error> {
            positive("time_step", time_step)?;
            let (base, options) = resolve_label(name, options)?;
            $(if base == $module::INFO.name {
                $module::INFO.damping.check(base, scene)?;
                return Ok(Box::new($module::build(scene, time_step, &options)?));
            })*
            Err(unknown_method(name))
        }

        /// What `name` (a registry name or label) with `options` needs on `footprint`'s
        /// scene at `time_step` (s), without building it.
        pub fn resources<const D: usize>(
            name: &str,
            footprint: &Footprint<D>,
            time_step: f64,
            options: &MethodOptions,
        ) -> Result<Resources, Error> {
            positive("time_step", time_step)?;
            let (base, options) = resolve_label(name, options)?;
            $(if base == $module::INFO.name {
                return $module::resources(footprint, time_step, &options);
            })*
            Err(unknown_method(name))
        }
    };
}

// The registry: adding a method is one file in this directory, its `pub mod` line above
// and its name here.
registry!(
    backward_euler,
    pbd,
    xpbd,
    fast_mass_spring,
    admm_pd,
    symplectic_euler,
    reference,
    vbd,
    quasi_newton,
    implicit_midpoint,
    bdf2,
    newmark,
    substep_euler,
);

/// Every registered method, in presentation order.
pub fn methods() -> &'static [MethodInfo] {
    METHODS
}

/// The registered method called `name`, or the base method of a label
/// `NAME+ACCELERATION` (see [`MethodLabel::parse`]).
pub fn method_info(name: &str) -> Result<&'static MethodInfo, Error> {
    Ok(MethodLabel::parse(name)?.base)
}

/// A method label is a registry name, or `NAME+ACCELERATION` for a method with an
/// `acceleration` option (e.g. `fast-mass-spring+anderson`, `admm-pd+chebyshev`,
/// `vbd+chebyshev`): the same method with that option set, so that sweeps, charts and
/// stability maps can list accelerated variants next to the plain ones. Returns the base
/// name and the options with the acceleration added; an acceleration given both ways
/// must agree.
pub fn resolve_label(label: &str, options: &MethodOptions) -> Result<(&'static str, MethodOptions), Error> {
    let parsed = MethodLabel::parse(label)?;
    let mut options = options.clone();
    if let Some(acceleration) = parsed.acceleration {
        let value = OptionValue::Text(acceleration.name().to_string());
        match options.get("acceleration") {
            Some(given) if *given != value => {
                return Err(Error::MethodOption {
                    method: parsed.base.name.to_string(),
                    message: format!("`{label}` with acceleration = {given}: give the acceleration once"),
                });
            }
            _ => {
                options.insert("acceleration".into(), value);
            }
        }
    }
    Ok((parsed.base.name, options))
}

pub(crate) fn unknown_method(name: &str) -> Error {
    Error::UnknownMethod {
        name: name.to_string(),
        known: METHODS.iter().map(|m| m.name).collect::<Vec<_>>().join(", "),
    }
}

/// Copies `x` into `next` and sets velocities (x − xₙ)/dt, zero on pinned nodes: the
/// position-based velocity update shared by PBD, XPBD and the implicit methods. With
/// `sums` `Some` (the method measures its output, [`Integrator::measure_output`]), also
/// the [`NodeSums`] of what it wrote, with the bits of
/// [`crate::physics::energy::node_sums`] of `next`
/// ([`crate::physics::energy::update_nodes_summing`]); `None` stays `None`.
pub(crate) fn finish_step<const D: usize>(
    scene: &Scene<D>,
    current: &State<D>,
    x: &[crate::Vector<D>],
    dt: f64,
    next: &mut State<D>,
    sums: &mut Option<NodeSums<D>>,
) {
    let (nodes, g, x0) = (scene.nodes(), scene.gravity(), &current.positions[..]);
    let measured = crate::physics::energy::update_nodes_summing(
        &mut next.positions,
        &mut next.velocities,
        sums.is_some(),
        |first, xs, vs, chunk_sums| {
            let r = first..first + xs.len();
            let inputs = (&nodes[r.clone()], &x0[r.clone()], &x[r]);
            match chunk_sums {
                Some(chunk_sums) => *chunk_sums = finish_chunk::<D, true>(inputs, g, dt, xs, vs),
                None => _ = finish_chunk::<D, false>(inputs, g, dt, xs, vs),
            }
        },
    );
    if sums.is_some() {
        *sums = measured;
    }
}

/// [`finish_step`] on one run of nodes (their nodes, xₙ and new positions), with their
/// [`NodeSums`] if `SUM` (added node by node in order from [`NodeSums::empty`]).
#[inline(always)]
fn finish_chunk<const D: usize, const SUM: bool>(
    (nodes, x0, x): (&[crate::Node<D>], &[crate::Vector<D>], &[crate::Vector<D>]),
    g: crate::Vector<D>,
    dt: f64,
    xs: &mut [crate::Vector<D>],
    vs: &mut [crate::Vector<D>],
) -> NodeSums<D> {
    let mut sums = NodeSums::<D>::empty();
    for ((((node, x0), x), p), v) in nodes.iter().zip(x0).zip(x).zip(xs.iter_mut()).zip(vs.iter_mut()) {
        if node.pinned {
            *p = *x0;
            *v = crate::Vector::<D>::zeros();
        } else {
            *p = *x;
            *v = (x - x0) / dt;
        }
        if SUM {
            sums.add(node.mass, &g, p, v);
        }
    }
    sums
}

/// Writes `next` node by node: pinned nodes keep their positions in `current` with zero
/// velocity, a free node `n` gets `free(n)` = (position, velocity).
pub(crate) fn write_state<const D: usize>(
    scene: &Scene<D>,
    current: &State<D>,
    next: &mut State<D>,
    free: impl Fn(usize) -> (crate::Vector<D>, crate::Vector<D>),
) {
    for n in 0..scene.len() {
        (next.positions[n], next.velocities[n]) =
            if scene.is_pinned(n) { (current.positions[n], crate::Vector::<D>::zeros()) } else { free(n) };
    }
}

/// Inertial prediction y = xₙ + dt·vₙ + dt²·g on free nodes (pinned nodes keep xₙ).
pub(crate) fn inertial_prediction<const D: usize>(
    scene: &Scene<D>,
    current: &State<D>,
    dt: f64,
    y: &mut [crate::Vector<D>],
) {
    let g = scene.gravity();
    let predict = |n: usize| {
        if scene.is_pinned(n) {
            current.positions[n]
        } else {
            current.positions[n] + current.velocities[n] * dt + g * (dt * dt)
        }
    };
    if crate::parallel::is_large(scene.len()) {
        // Per-node map: the same bits as the serial loop on any number of threads.
        use rayon::prelude::*;
        crate::cpu::parallel(|t| {
            y.par_iter_mut()
                .enumerate()
                .with_min_len(crate::parallel::MIN_TASK_LEN)
                .for_each_init(|| t.clock(), |_, (n, yn)| *yn = predict(n))
        });
        return;
    }
    for n in 0..scene.len() {
        y[n] = if scene.is_pinned(n) {
            current.positions[n]
        } else {
            current.positions[n] + current.velocities[n] * dt + g * (dt * dt)
        };
    }
}

/// Sets `options["iterations"] = n` for `method`, refusing methods without iterations.
pub fn set_iterations(method: &str, n: usize, options: &mut MethodOptions) -> Result<(), Error> {
    if !method_info(method)?.has_option("iterations") {
        return Err(Error::MethodOption {
            method: method.to_string(),
            message: "the method has no iterations option".into(),
        });
    }
    options.insert("iterations".into(), OptionValue::Int(i64::try_from(n).unwrap_or(i64::MAX)));
    Ok(())
}

/// The iteration count `options` give `method` (the option, or the method's default);
/// `None` for methods without iterations.
pub fn iterations_in_effect(method: &str, options: &MethodOptions) -> Option<usize> {
    let default = method_info(method).ok()?.default_iterations()?;
    match options.get("iterations") {
        Some(OptionValue::Int(i)) => usize::try_from(*i).ok(),
        _ => Some(default),
    }
}
