//! Sweeps: a grid of methods × iterations × time steps × stiffnesses × rope sizes, run
//! in parallel, rows in a deterministic order that does not depend on the thread count.
//!
//! For each (stiffness, scene) the sweep first computes what every row is compared with:
//! the exact equilibrium, the study's base solution (backward Euler, 5 iterations,
//! dt = 0.001 s, run to rest) and a `reference` trajectory over `reference_window`.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::energy::{elastic_energy, gravity_energy};
use crate::error::{Error, positive};
use crate::method::{MethodOptions, build_integrator, method_info, study_methods};
use crate::metrics::{Peak, energy_loss_per_oscillation, finite, mean_period, peaks, shape_error, static_fixed_point};
use crate::run::{Divergence, Limits, OutcomeKind, RunOptions, RunResult, run};
use crate::scene::{AnyScene, Rope, Scene, Vector};

/// The grid of a sweep. `Default` is the study's preset (docs/STUDY.md §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SweepGrid {
    /// Methods, in row order.
    pub methods: Vec<String>,
    /// Iteration counts per method (methods with an `iterations` option only); a
    /// method not listed uses its default count.
    pub iterations: BTreeMap<String, Vec<usize>>,
    /// Time steps (s).
    pub time_steps: Vec<f64>,
    /// Spring stiffnesses (N/m), applied to every spring.
    pub stiffnesses: Vec<f64>,
    /// Rope sizes (nodes); ignored when the sweep is given a scene.
    pub nodes: Vec<usize>,
    /// Simulated time limit of each run (s).
    pub horizon: f64,
    /// Rest threshold on the kinetic energy (J).
    pub rest_threshold: f64,
    /// How long Ek must stay below the threshold (s).
    pub settle: f64,
    /// Length of the reference trajectory the dynamic metrics compare with (s); 0
    /// skips the reference (its columns are then empty).
    pub reference_window: f64,
    /// Compute each row's static bias (its quasi-static fixed point).
    pub static_bias: bool,
    /// Divergence bound, in units of the scene's energy scale (see [`RunOptions`]).
    pub blow_up_factor: f64,
    /// Compute the study's base solution and the `error_vs_study_base_*` columns.
    pub study_base: bool,
    /// Resource limits every run is checked against before the sweep starts.
    #[serde(skip)]
    pub limits: Limits,
}

impl Default for SweepGrid {
    /// The study's preset, read from the registry ([`crate::MethodInfo::study`]).
    fn default() -> Self {
        let study: Vec<&crate::MethodInfo> = study_methods().collect();
        Self {
            methods: study.iter().map(|m| m.name.to_string()).collect(),
            iterations: study
                .iter()
                .filter_map(|m| m.study.filter(|c| !c.is_empty()).map(|c| (m.name.to_string(), c.to_vec())))
                .collect(),
            time_steps: vec![0.1, 0.01, 0.001],
            stiffnesses: vec![1e3, 1e6],
            nodes: vec![10],
            horizon: 60.0,
            rest_threshold: 1e-3,
            settle: 1.0,
            reference_window: 10.0,
            static_bias: true,
            blow_up_factor: RunOptions::default().blow_up_factor,
            study_base: true,
            limits: Limits::default(),
        }
    }
}

/// A partial grid: what a sweep file, the CLI's flags or Python's arguments set. Every
/// source goes through [`GridOverrides::apply`], so the same request gives the same grid
/// whichever way it is made: a field given replaces the preset's; `methods` drops the
/// iteration counts of methods no longer listed; `iterations` replaces the counts of the
/// methods it names and leaves the others' (the preset's, or the method's default).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridOverrides {
    /// Methods, in row order.
    pub methods: Option<Vec<String>>,
    /// Iteration counts per method.
    pub iterations: Option<BTreeMap<String, Vec<usize>>>,
    /// Time steps (s).
    pub time_steps: Option<Vec<f64>>,
    /// Stiffnesses (N/m).
    pub stiffnesses: Option<Vec<f64>>,
    /// Rope sizes (nodes).
    pub nodes: Option<Vec<usize>>,
    /// Simulated time limit of each run (s).
    pub horizon: Option<f64>,
    /// Rest threshold on Ek (J).
    pub rest_threshold: Option<f64>,
    /// Settle window (s).
    pub settle: Option<f64>,
    /// Reference window (s).
    pub reference_window: Option<f64>,
    /// Compute the static bias.
    pub static_bias: Option<bool>,
    /// Divergence bound (scene energy scales).
    pub blow_up_factor: Option<f64>,
    /// Compute the study's base solution.
    pub study_base: Option<bool>,
}

impl GridOverrides {
    /// Parses a sweep file (TOML with the fields of [`SweepGrid`], all optional).
    pub fn from_toml_str(text: &str) -> Result<Self, Error> {
        toml::from_str(text).map_err(|e| Error::parameter("sweep file", "", e.to_string().trim_end()))
    }

    /// `self` with every field that `other` sets replaced by `other`'s (flags over a file),
    /// iteration counts merged per method.
    pub fn then(mut self, other: GridOverrides) -> Self {
        macro_rules! take {
            ($($f:ident),*) => { $(if other.$f.is_some() { self.$f = other.$f; })* };
        }
        if let Some(m) = other.methods {
            if let Some(i) = &mut self.iterations {
                i.retain(|k, _| m.contains(k));
            }
            self.methods = Some(m);
        }
        if let Some(i) = other.iterations {
            self.iterations.get_or_insert_with(BTreeMap::new).extend(i);
        }
        take!(
            time_steps,
            stiffnesses,
            nodes,
            horizon,
            rest_threshold,
            settle,
            reference_window,
            static_bias,
            blow_up_factor,
            study_base
        );
        self
    }

    /// The grid `base` with these overrides applied (the one rule above).
    pub fn apply(&self, mut base: SweepGrid) -> SweepGrid {
        if let Some(m) = &self.methods {
            base.methods = m.iter().map(|s| s.trim().to_string()).collect();
            base.iterations.retain(|k, _| base.methods.contains(k));
        }
        if let Some(i) = &self.iterations {
            base.iterations.extend(i.iter().map(|(k, v)| (k.trim().to_string(), v.clone())));
        }
        macro_rules! set {
            ($($f:ident),*) => { $(if let Some(v) = &self.$f { base.$f = v.clone(); })* };
        }
        set!(
            time_steps,
            stiffnesses,
            nodes,
            horizon,
            rest_threshold,
            settle,
            reference_window,
            static_bias,
            blow_up_factor,
            study_base
        );
        base
    }
}

/// One cell of the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// Method name.
    pub method: String,
    /// Iteration count, for methods that have one.
    pub iterations: Option<usize>,
    /// Time step (s).
    pub time_step: f64,
    /// Stiffness (N/m).
    pub stiffness: f64,
    /// Nodes of the scene.
    pub nodes: usize,
}

impl SweepGrid {
    /// Parses a sweep file (TOML, the fields of [`SweepGrid`]; missing ones take the
    /// study's values, by the rule of [`GridOverrides::apply`]).
    pub fn from_toml_str(text: &str) -> Result<Self, Error> {
        Ok(GridOverrides::from_toml_str(text)?.apply(Self::default()))
    }

    /// Checks every axis before anything runs.
    pub fn validate(&self) -> Result<(), Error> {
        if self.methods.is_empty() {
            return Err(Error::parameter("methods", "[]", "at least one method is needed"));
        }
        for m in &self.methods {
            method_info(m)?;
        }
        for (m, counts) in &self.iterations {
            let info = method_info(m)?;
            if !self.methods.contains(m) {
                return Err(Error::parameter(
                    &format!("iterations.{m}"),
                    format!("{counts:?}"),
                    "method is not in the sweep",
                ));
            }
            if !info.has_option("iterations") {
                return Err(Error::parameter(
                    &format!("iterations.{m}"),
                    format!("{counts:?}"),
                    "method has no iterations",
                ));
            }
            if counts.is_empty() || counts.contains(&0) {
                return Err(Error::parameter(&format!("iterations.{m}"), format!("{counts:?}"), "counts must be >= 1"));
            }
        }
        if self.time_steps.is_empty() {
            return Err(Error::parameter("time_steps", "[]", "at least one time step is needed"));
        }
        for &dt in &self.time_steps {
            positive("time_step", dt)?;
        }
        if self.stiffnesses.is_empty() {
            return Err(Error::parameter("stiffnesses", "[]", "at least one stiffness is needed"));
        }
        for &k in &self.stiffnesses {
            positive("stiffness", k)?;
        }
        if self.nodes.is_empty() {
            return Err(Error::parameter("nodes", "[]", "at least one rope size is needed"));
        }
        for &n in &self.nodes {
            if n < 3 {
                return Err(Error::parameter("nodes", n, "a rope with both ends pinned needs at least 3 nodes"));
            }
        }
        if !(self.reference_window.is_finite() && self.reference_window >= 0.0) {
            return Err(Error::parameter("reference_window", self.reference_window, "must be finite and >= 0"));
        }
        let options = self.run_options();
        options.validate()?;
        // Every run is checked before any starts: the smallest dt and the largest rope.
        let largest = *self.nodes.iter().max().expect("nodes checked non-empty");
        self.limits.check_memory(
            "largest rope",
            Limits::integrator_bytes(largest, largest - 1, 2) + self.time_steps.len() as f64,
        )?;
        for &dt in &self.time_steps {
            self.limits.check_steps(options.max_steps(dt), self.horizon, dt)?;
        }
        Ok(())
    }

    /// The run options every cell uses.
    pub fn run_options(&self) -> RunOptions {
        RunOptions {
            horizon: self.horizon,
            rest_threshold: self.rest_threshold,
            settle: self.settle,
            blow_up_factor: self.blow_up_factor,
            // Rows read the final state and the energies only.
            record_frames: false,
            limits: self.limits,
            ..RunOptions::default()
        }
    }

    /// The cells in row order: stiffness, nodes, method, iterations, time step.
    pub fn cells(&self, scene_nodes: Option<usize>) -> Vec<Cell> {
        let nodes = scene_nodes.map_or_else(|| self.nodes.clone(), |n| vec![n]);
        let mut cells = Vec::new();
        for &stiffness in &self.stiffnesses {
            for &n in &nodes {
                for method in &self.methods {
                    let counts: Vec<Option<usize>> = match self.iterations.get(method) {
                        Some(c) => c.iter().map(|&c| Some(c)).collect(),
                        None => vec![method_info(method).ok().and_then(|m| m.default_iterations())],
                    };
                    for &iterations in &counts {
                        for &time_step in &self.time_steps {
                            cells.push(Cell { method: method.clone(), iterations, time_step, stiffness, nodes: n });
                        }
                    }
                }
            }
        }
        cells
    }
}

/// One row of `sweep.csv`. Units are in the column names; empty cells mean "not
/// defined" (e.g. no Ek peak), never NaN.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// Method name.
    pub method: String,
    /// Iterations per step (empty for methods without).
    pub iterations: Option<usize>,
    /// Time step (s).
    pub time_step_s: f64,
    /// Spring stiffness (N/m).
    pub stiffness_n_per_m: f64,
    /// Nodes in the scene.
    pub nodes: usize,
    /// `rest`, `horizon` or `diverged`.
    pub outcome: OutcomeKind,
    /// When the run diverged (s).
    pub diverged_at_s: Option<f64>,
    /// How it diverged.
    pub divergence: Option<Divergence>,
    /// Start of the final below-threshold window (s).
    pub time_to_rest_s: Option<f64>,
    /// Simulated time (s).
    pub simulated_s: f64,
    /// Steps taken.
    pub steps: usize,
    /// Max distance of the final shape to the exact equilibrium (m). At rest, or at the
    /// horizon / divergence (see `outcome`).
    pub error_max_m: Option<f64>,
    /// RMS distance of the final shape to the exact equilibrium (m).
    pub error_rms_m: Option<f64>,
    /// Max distance to the study's base solution (BE, 5 iterations, dt 0.001) (m).
    pub error_vs_study_base_max_m: Option<f64>,
    /// RMS distance to the study's base solution (m).
    pub error_vs_study_base_rms_m: Option<f64>,
    /// Max distance of the method's quasi-static fixed point to the exact equilibrium (m).
    pub static_bias_max_m: Option<f64>,
    /// Height of the first Ek maximum (J).
    pub ek_first_peak_j: Option<f64>,
    /// Time of the first Ek maximum (s).
    pub ek_first_peak_time_s: Option<f64>,
    /// Second Ek maximum (J).
    pub ek_peak_2_j: Option<f64>,
    /// Time of the second Ek maximum (s).
    pub ek_peak_2_time_s: Option<f64>,
    /// Third Ek maximum (J).
    pub ek_peak_3_j: Option<f64>,
    /// Time of the third Ek maximum (s).
    pub ek_peak_3_time_s: Option<f64>,
    /// Ek maxima before rest (prominence ≥ 5 % of the largest).
    pub ek_peak_count: usize,
    /// Mean spacing of the Ek maxima before rest, the study's "Ek period" (s).
    pub ek_period_s: Option<f64>,
    /// The same, over the reference window, for this row (s); compared with the
    /// reference trajectory sampled at the same time step.
    pub ek_period_window_s: Option<f64>,
    /// The reference trajectory's Ek period over the window (s).
    pub ek_period_reference_s: Option<f64>,
    /// (window period − reference period)/reference period.
    pub period_error: Option<f64>,
    /// The reference's first Ek maximum (J).
    pub ek_first_peak_reference_j: Option<f64>,
    /// (first peak − reference first peak)/reference first peak.
    pub ek_first_peak_error: Option<f64>,
    /// Fraction of the energy above equilibrium lost per Ek period (first ≤ 10 periods).
    pub energy_loss_per_oscillation: Option<f64>,
    /// The same for the reference trajectory (≈ 0).
    pub energy_loss_per_oscillation_reference: Option<f64>,
    /// Mean iterations per step actually used.
    pub mean_iterations: f64,
    /// Wall time of the run (s). Differs between reruns.
    pub wall_s: f64,
    /// Wall time per step (s). Differs between reruns.
    pub wall_per_step_s: f64,
    /// Wall time per simulated second (s/s). Differs between reruns.
    pub wall_per_simulated_s: f64,
}

/// The comparison data of one (stiffness, scene).
struct Context<const D: usize> {
    scene: Scene<D>,
    exact: Vec<Vector<D>>,
    exact_potential: f64,
    base: Option<Vec<Vector<D>>>,
    /// The reference trajectory's metrics, sampled at each of the grid's time steps (so
    /// that sampling errors cancel in the comparison).
    references: Vec<(f64, ReferenceData)>,
}

struct ReferenceData {
    first_peak: Option<Peak>,
    period: Option<f64>,
    loss: Option<f64>,
}

/// Kinetic-energy maxima have at least this fraction of the largest as prominence.
pub const PEAK_PROMINENCE: f64 = 0.05;
/// Periods used by the energy-loss measure.
pub const LOSS_PERIODS: usize = 10;

/// Ek maxima of the first `samples` samples of a run (the prominence threshold depends on
/// the largest Ek among them, so a window must be cut before, not after, finding peaks).
fn ek_peaks<const D: usize>(r: &RunResult<D>, samples: usize) -> Vec<Peak> {
    let ek: Vec<f64> = r.energies[..samples].iter().map(|e| e.kinetic).collect();
    peaks(&r.time[..samples], &ek, PEAK_PROMINENCE)
}

fn loss<const D: usize>(r: &RunResult<D>, exact_potential: f64, p: &[Peak]) -> Option<f64> {
    let total: Vec<f64> = r.energies.iter().map(|e| e.total()).collect();
    energy_loss_per_oscillation(&r.time, &total, exact_potential, p, LOSS_PERIODS).and_then(finite)
}

fn options_for(method: &str, iterations: Option<usize>) -> Result<MethodOptions, Error> {
    let mut o = MethodOptions::new();
    if let Some(n) = iterations {
        crate::method::set_iterations(method, n, &mut o)?;
    }
    Ok(o)
}

fn context<const D: usize>(grid: &SweepGrid, scene: Scene<D>) -> Result<Context<D>, Error> {
    let exact = crate::equilibrium(&scene)?.positions;
    let exact_potential = elastic_energy(&scene, &exact) + gravity_energy(&scene, &exact);
    let base = if !grid.study_base {
        None
    } else {
        let mut be = build_integrator("backward-euler", &scene, 0.001, &options_for("backward-euler", Some(5))?)?;
        let r = run(&scene, be.as_mut(), None, &grid.run_options())?;
        (r.outcome == crate::Outcome::Rest).then_some(r.final_state.positions)
    };
    let mut references = Vec::new();
    if grid.reference_window > 0.0 {
        for &dt in &grid.time_steps {
            let mut it = build_integrator("reference", &scene, dt, &MethodOptions::new())?;
            let opts = RunOptions { horizon: grid.reference_window, stop_at_rest: false, ..grid.run_options() };
            let r = run(&scene, it.as_mut(), None, &opts)?;
            let p = ek_peaks(&r, r.time.len());
            let data = ReferenceData {
                first_peak: p.first().copied(),
                period: mean_period(&p),
                loss: loss(&r, exact_potential, &p),
            };
            references.push((dt, data));
        }
    }
    Ok(Context { scene, exact, exact_potential, base, references })
}

fn row<const D: usize>(grid: &SweepGrid, ctx: &Context<D>, cell: &Cell) -> Result<SweepRow, Error> {
    let scene = &ctx.scene;
    let options = options_for(&cell.method, cell.iterations)?;
    let mut integrator = build_integrator(&cell.method, scene, cell.time_step, &options)?;
    let r = run(scene, integrator.as_mut(), None, &grid.run_options())?;
    let last = &r.final_state.positions;
    let (error_max, error_rms) = shape_error(last, &ctx.exact);
    let base_error = ctx.base.as_ref().map(|b| shape_error(last, b));
    let static_bias = if grid.static_bias {
        let mut fresh = build_integrator(&cell.method, scene, cell.time_step, &options)?;
        static_fixed_point(scene, fresh.as_mut(), &ctx.exact, 1e-14, 100_000)
            .ok()
            .map(|(x, _)| shape_error(&x, &ctx.exact).0)
    } else {
        None
    };
    let all = ek_peaks(&r, r.time.len());
    let before_rest: Vec<Peak> = match r.time_to_rest {
        Some(t) => all.iter().copied().filter(|p| p.time <= t).collect(),
        None => all.clone(),
    };
    // The row's own trajectory cut to the reference window, its peaks found as the reference's.
    let in_window = ek_peaks(&r, r.time.partition_point(|&t| t <= grid.reference_window * (1.0 + 1e-12)));
    let peak = |k: usize| before_rest.get(k).copied();
    let window_period = mean_period(&in_window);
    let reference = ctx.references.iter().find(|(dt, _)| *dt == cell.time_step).map(|(_, r)| r);
    let reference_period = reference.and_then(|x| x.period);
    let reference_first = reference.and_then(|x| x.first_peak);
    let (diverged_at_s, divergence) = r.outcome.divergence();
    let steps = r.steps.max(1) as f64;
    Ok(SweepRow {
        method: cell.method.clone(),
        iterations: cell.iterations,
        time_step_s: cell.time_step,
        stiffness_n_per_m: cell.stiffness,
        nodes: scene.len(),
        outcome: r.outcome.kind(),
        diverged_at_s,
        divergence,
        time_to_rest_s: r.time_to_rest,
        simulated_s: r.simulated,
        steps: r.steps,
        error_max_m: finite(error_max),
        error_rms_m: finite(error_rms),
        error_vs_study_base_max_m: base_error.and_then(|e| finite(e.0)),
        error_vs_study_base_rms_m: base_error.and_then(|e| finite(e.1)),
        static_bias_max_m: static_bias.and_then(finite),
        ek_first_peak_j: peak(0).and_then(|p| finite(p.value)),
        ek_first_peak_time_s: peak(0).map(|p| p.time),
        ek_peak_2_j: peak(1).and_then(|p| finite(p.value)),
        ek_peak_2_time_s: peak(1).map(|p| p.time),
        ek_peak_3_j: peak(2).and_then(|p| finite(p.value)),
        ek_peak_3_time_s: peak(2).map(|p| p.time),
        ek_peak_count: before_rest.len(),
        ek_period_s: mean_period(&before_rest),
        ek_period_window_s: window_period,
        ek_period_reference_s: reference_period,
        period_error: window_period.zip(reference_period).and_then(|(p, q)| finite((p - q) / q)),
        ek_first_peak_reference_j: reference_first.map(|p| p.value),
        ek_first_peak_error: all.first().zip(reference_first).and_then(|(p, q)| finite((p.value - q.value) / q.value)),
        energy_loss_per_oscillation: loss(&r, ctx.exact_potential, &all),
        energy_loss_per_oscillation_reference: reference.and_then(|x| x.loss),
        mean_iterations: r.total_iterations as f64 / steps,
        wall_s: r.wall_s,
        wall_per_step_s: r.wall_s / steps,
        wall_per_simulated_s: if r.simulated > 0.0 { r.wall_s / r.simulated } else { 0.0 },
    })
}

/// Runs the sweep on ropes (the grid's `nodes` axis) or on a given scene, with `jobs`
/// threads (all cores if `None`), calling `progress(done, total)` after each row.
pub fn sweep(
    grid: &SweepGrid,
    scene: Option<&AnyScene>,
    jobs: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<SweepRow>, Error> {
    grid.validate()?;
    if jobs == Some(0) {
        return Err(Error::parameter("jobs", 0, "must be at least 1"));
    }
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        builder = builder.num_threads(j);
    }
    let pool = builder.build().map_err(|e| Error::parameter("jobs", jobs.unwrap_or(0), e.to_string()))?;
    pool.install(|| match scene {
        Some(AnyScene::Planar(s)) => sweep_scenes(grid, Some(s.len()), |k, _| s.with_stiffness(k), progress),
        Some(AnyScene::Spatial(s)) => sweep_scenes(grid, Some(s.len()), |k, _| s.with_stiffness(k), progress),
        None => sweep_scenes::<2>(grid, None, |k, n| Rope { stiffness: k, ..Rope::with_nodes(n) }.build(), progress),
    })
}

fn sweep_scenes<const D: usize>(
    grid: &SweepGrid,
    scene_nodes: Option<usize>,
    make: impl Fn(f64, usize) -> Result<Scene<D>, Error> + Sync,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<SweepRow>, Error> {
    let cells = grid.cells(scene_nodes);
    let mut keys: Vec<(f64, usize)> = Vec::new();
    for c in &cells {
        if !keys.contains(&(c.stiffness, c.nodes)) {
            keys.push((c.stiffness, c.nodes));
        }
    }
    let total = cells.len() + keys.len();
    let done = AtomicUsize::new(0);
    let tick = || progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
    let contexts: Vec<Context<D>> = keys
        .par_iter()
        .with_max_len(1)
        .map(|&(k, n)| {
            let c = context(grid, make(k, n)?);
            tick();
            c
        })
        .collect::<Result<_, Error>>()?;
    // Start the costliest runs first so that no thread is left with a long one at the end;
    // the rows are put back in grid order afterwards.
    let mut order: Vec<usize> = (0..cells.len()).collect();
    order.sort_by(|&a, &b| expected_cost(&cells[b]).total_cmp(&expected_cost(&cells[a])));
    // One job per cell: run times differ by orders of magnitude, and rayon's default
    // splitting would leave a long sequential chunk that the idle thread cannot steal.
    let mut rows: Vec<(usize, Result<SweepRow, Error>)> = order
        .par_iter()
        .with_max_len(1)
        .map(|&c| {
            let cell = &cells[c];
            let i = keys.iter().position(|&key| key == (cell.stiffness, cell.nodes)).expect("context of every cell");
            let r = row(grid, &contexts[i], cell);
            tick();
            (c, r)
        })
        .collect();
    rows.sort_by_key(|(c, _)| *c);
    rows.into_iter().map(|(_, r)| r).collect()
}

/// A rough relative cost of a cell, for scheduling only: steps × iterations, and for the
/// reference its internal RK4 steps (dt·ω̂/accuracy per step).
fn expected_cost(cell: &Cell) -> f64 {
    let steps = 1.0 / cell.time_step;
    if cell.method == "reference" {
        // ω̂ ≈ 2√(k/m) for a chain of 0.1 kg nodes; accuracy 0.02 (the default).
        steps * (cell.time_step * 2.0 * (cell.stiffness / 0.1).sqrt() / 0.02).max(1.0) * 4.0
    } else {
        steps * cell.iterations.unwrap_or(1) as f64
    }
}
