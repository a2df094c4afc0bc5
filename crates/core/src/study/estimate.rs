//! Estimates before the work: what a sweep (or any list of runs) will cost, by stage,
//! from a short probe on this machine — a few timed steps of every run it plans, scaled
//! by the steps it plans (docs/estimate.md).
//!
//! The deterministic part is the step count of each stage ([`Stage::steps`]): a
//! `reference` or dynamics run takes exactly its window over its step; a run to rest
//! takes at most its horizon, expected [`REST_FRACTION`] of it; a static fixed point
//! ([`crate::run::fixed_point::static_fixed_point`]) takes the steps its measured contraction
//! needs to reach its tolerance. The probe multiplies them by measured times per step
//! (and per build). Nothing here prints: the CLI shows the stages and applies `--budget`.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::method::MethodOptions;
use crate::model::scene::{AnyScene, Scene, State, Vector};
use crate::run::RunOptions;
use crate::run::custom::Methods;
use crate::run::metrics::shape_error;
use crate::study::sweep::{ContextSpec, SweepPlan, TIMING_BUDGET_S};

/// The share of a run's horizon a run to rest is expected to take: measured on the
/// study's baseline (tests/baseline/sweep.csv), the cells' summed wall time is 0.26 of
/// what their per-step cost over the full 60 s horizon would give (runs at rest stop
/// early; undamped ones run to the horizon). An expectation, not a bound.
pub const REST_FRACTION: f64 = 0.3;

/// Steps timed per probed run (the first of them also warms the caches).
pub const PROBE_STEPS: usize = 3;

/// The fixed-point tolerance (m) and step cap of the sweep's static bias.
pub const FIXED_POINT_TOLERANCE: f64 = 1e-14;
/// See [`FIXED_POINT_TOLERANCE`].
pub const FIXED_POINT_MAX_STEPS: usize = 100_000;

/// What a stage computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StageKind {
    /// The exact equilibria (and modal analyses) of the contexts.
    Equilibrium,
    /// The reference trajectories over the reference window.
    Reference,
    /// The study's base solution (backward Euler, 5 iterations, dt = 0.001 s, to rest).
    StudyBase,
    /// The rows' static fixed points (the `static_bias_max_m` column).
    FixedPoints,
    /// The rows' runs (and the re-timing of short ones).
    Cells,
    /// The runs the charts make (dynamics traces, rest shapes).
    Charts,
    /// Convergence studies: every label's ladder of iteration counts, one step per rung
    /// timed repeatedly ([`probe_convergence`]).
    Convergence,
    /// Critical time steps by bisection (`stability --critical-dt`, [`critical_runs`]).
    CriticalDt,
    /// The runs an animation draws (its panels; the reference ghost is `Reference`).
    Panels,
    /// Rendering and encoding frames (animations).
    Frames,
}

impl StageKind {
    /// The stage's name as printed: `equilibrium`, `reference`, `study base`, …
    pub fn name(self) -> &'static str {
        match self {
            StageKind::Equilibrium => "equilibrium",
            StageKind::Reference => "reference",
            StageKind::StudyBase => "study base",
            StageKind::FixedPoints => "fixed points",
            StageKind::Cells => "cells",
            StageKind::Charts => "charts",
            StageKind::Convergence => "convergence",
            StageKind::CriticalDt => "critical dt",
            StageKind::Panels => "panels",
            StageKind::Frames => "frames",
        }
    }
}

/// One stage of a job and its estimated cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stage {
    /// What it computes.
    pub kind: StageKind,
    /// Independent jobs in it (contexts, runs).
    pub jobs: usize,
    /// Steps it takes in all (expected; integrator steps of every run summed).
    pub steps: f64,
    /// Estimated CPU time, summed over its jobs (s).
    pub seconds: f64,
    /// Its longest single job (s): a lower bound on its wall time on any number of cores.
    pub longest_s: f64,
}

/// The stages of a job, with the probe's own cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// The stages, in the order they start.
    pub stages: Vec<Stage>,
    /// Worker threads the stages share.
    pub threads: usize,
    /// Wall time the probe took (s).
    pub probe_s: f64,
}

impl Estimate {
    /// An estimate with no stage yet.
    pub fn new(threads: usize) -> Self {
        Self { stages: Vec::new(), threads: threads.max(1), probe_s: 0.0 }
    }

    /// Estimated CPU time of every stage (s).
    pub fn cpu_s(&self) -> f64 {
        self.stages.iter().map(|s| s.seconds).sum()
    }

    /// Estimated wall time (s): the CPU time shared by the threads, but no less than the
    /// longest single job of any stage.
    pub fn wall_s(&self) -> f64 {
        let longest = self.stages.iter().map(|s| s.longest_s).fold(0.0, f64::max);
        (self.cpu_s() / self.threads as f64).max(longest)
    }

    /// The stage of `kind`, if any.
    pub fn stage(&self, kind: StageKind) -> Option<&Stage> {
        self.stages.iter().find(|s| s.kind == kind)
    }

    /// Adds `seconds` of one job taking `steps` steps to the stage of `kind` (created last
    /// if missing).
    pub fn add(&mut self, kind: StageKind, steps: f64, seconds: f64) {
        let stage = match self.stages.iter().position(|s| s.kind == kind) {
            Some(i) => &mut self.stages[i],
            None => {
                self.stages.push(Stage { kind, jobs: 0, steps: 0.0, seconds: 0.0, longest_s: 0.0 });
                self.stages.last_mut().expect("just pushed")
            }
        };
        stage.jobs += 1;
        stage.steps += steps;
        stage.seconds += seconds;
        stage.longest_s = stage.longest_s.max(seconds);
    }

    /// Whether the estimate exceeds `budget` seconds of wall time.
    pub fn exceeds(&self, budget: f64) -> bool {
        self.wall_s() > budget
    }
}

/// What the probe measured of one method on one scene at one time step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepProbe {
    /// Building the integrator (factorisations, colourings) (s).
    pub build_s: f64,
    /// One step of the motion from the initial state (s).
    pub step_s: f64,
    /// Steps the static fixed point from the exact equilibrium is expected to take, if it
    /// was probed ([`fixed_point_steps`]).
    pub fixed_point_steps: Option<f64>,
    /// One step of the fixed-point iteration (s), if it was probed.
    pub fixed_point_step_s: Option<f64>,
}

/// The steps a static fixed point needs, extrapolated from the position changes `changes`
/// (m) of its first steps: `k` if the k-th change is within `tolerance`; otherwise, with
/// the contraction ρ = cₙ/cₙ₋₁ of the last two (a linearly convergent iteration), the n
/// with cₙ·ρᵐ ≤ tolerance, m more steps; `max_steps` when ρ ≥ 1 (the iteration stagnates
/// or diverges — a divergence stops sooner, so this is a bound) or ρ is unknown.
pub fn fixed_point_steps(changes: &[f64], tolerance: f64, max_steps: usize) -> f64 {
    let max = max_steps as f64;
    if let Some(k) = changes.iter().position(|&c| c <= tolerance) {
        return (k + 1) as f64;
    }
    let [.., a, b] = changes else { return max };
    let rho = b / a;
    if !(rho.is_finite() && rho > 0.0 && rho < 1.0) {
        return max;
    }
    let more = ((tolerance / b).ln() / rho.ln()).ceil();
    (changes.len() as f64 + more).min(max)
}

/// Applications of Anderson acceleration per √(plain iteration's) in
/// [`fixed_point_applications`]: an upper model of docs/fixed-points.md's measured table
/// (the 30 × 30 cloth's rows took 0.3–2 × √ of their plain prediction, plus their plain
/// phase).
pub const ANDERSON_PER_SQRT: f64 = 16.0;

/// The applications [`crate::run::fixed_point::solve`] is expected to make for a fixed point
/// whose plain iteration needs `plain` applications of `cost` element visits each:
/// `plain` while that stays within its plain budget (it keeps plain iteration there, so
/// the study's rows are exact), else its warm-up and Anderson's, modelled as
/// [`ANDERSON_PER_SQRT`] × √`plain` (Anderson on a nearly linear contraction is GMRES,
/// whose iterations grow like the square root of the condition number where plain
/// iteration's grow like the condition number itself), never more than `plain`.
pub fn fixed_point_applications(plain: f64, cost: f64) -> f64 {
    if plain * cost <= crate::run::fixed_point::PLAIN_BUDGET {
        return plain;
    }
    (crate::run::fixed_point::WARM_UP as f64 + ANDERSON_PER_SQRT * plain.sqrt()).min(plain)
}

/// Probes `method` (one of `methods`, with its `options`) on `scene` at `dt`: times its
/// build, [`PROBE_STEPS`] steps from the initial state and, if `exact` is given,
/// [`PROBE_STEPS`] steps of its static fixed point from there (whose position changes give
/// [`fixed_point_steps`]). A method that fails to build is an error; a probe step that
/// fails (a method diverging at once) ends the probe with the steps it has. Options for an
/// iteration count alone: [`Methods::iteration_options`].
pub fn probe_method<const D: usize>(
    scene: &Scene<D>,
    method: &str,
    options: &MethodOptions,
    dt: f64,
    exact: Option<&[Vector<D>]>,
    methods: &Methods,
) -> Result<StepProbe, Error> {
    let options = options.clone();
    let t = Instant::now();
    let mut integrator = methods.build(method, scene, dt, &options)?;
    let build_s = t.elapsed().as_secs_f64();
    let mut current = State::initial(scene);
    let mut next = current.clone();
    let mut times = Vec::with_capacity(PROBE_STEPS);
    for _ in 0..PROBE_STEPS {
        let t = Instant::now();
        let ok = integrator.step(&current, &mut next).is_ok() && next.is_finite();
        times.push(t.elapsed().as_secs_f64());
        if !ok {
            break;
        }
        std::mem::swap(&mut current, &mut next);
    }
    let step_s = typical(&times);
    let (mut fixed_point_steps_, mut fixed_point_step_s) = (None, None);
    if let Some(exact) = exact {
        let mut fresh = methods.build(method, scene, dt, &options)?;
        let mut current = State::at_rest(exact.to_vec());
        let mut next = current.clone();
        let mut changes = Vec::with_capacity(PROBE_STEPS);
        let mut times = Vec::with_capacity(PROBE_STEPS);
        let mut inner = 1usize;
        for _ in 0..PROBE_STEPS {
            let t = Instant::now();
            let stepped = fresh.step(&current, &mut next);
            if let Ok(report) = &stepped {
                inner = inner.max(report.iterations);
            }
            let ok = stepped.is_ok() && next.is_finite();
            times.push(t.elapsed().as_secs_f64());
            if !ok {
                changes.push(f64::INFINITY);
                break;
            }
            changes.push(shape_error(&current.positions, &next.positions).0);
            current.positions.copy_from_slice(&next.positions);
            current.velocities.iter_mut().for_each(|v| *v = Vector::<D>::zeros());
        }
        let per = typical(&times);
        // A step that failed ends the fixed point there (an error: no bias), at once.
        let steps = if changes.last() == Some(&f64::INFINITY) {
            changes.len() as f64
        } else {
            let plain = fixed_point_steps(&changes, FIXED_POINT_TOLERANCE, FIXED_POINT_MAX_STEPS);
            fixed_point_applications(plain, (inner * (scene.len() + scene.springs().len())) as f64)
        };
        fixed_point_steps_ = Some(steps);
        fixed_point_step_s = Some(per);
    }
    Ok(StepProbe { build_s, step_s, fixed_point_steps: fixed_point_steps_, fixed_point_step_s })
}

/// The time of a step from timed probe steps: the fastest after the first (which warms
/// the caches), as interference (a busy machine) only ever adds time; the first if it is
/// the only one.
fn typical(times: &[f64]) -> f64 {
    match times {
        [] => 0.0,
        [only] => *only,
        [_, rest @ ..] => rest.iter().copied().fold(f64::INFINITY, f64::min),
    }
}

/// The expected steps of a run to rest at `dt` under `options`: [`REST_FRACTION`] of its
/// horizon's steps, at least one.
pub fn expected_rest_steps(options: &RunOptions, dt: f64) -> f64 {
    (options.max_steps(dt) * REST_FRACTION).max(1.0)
}

/// The time steps at which a context runs its reference, with the steps of each run: one
/// run at the finest step shared by every time step that is a whole multiple of it (when
/// two or more are), a run of its own for each other one (as the sweep does).
pub fn reference_runs(time_steps: &[f64], window: f64) -> Vec<(f64, f64)> {
    if window <= 0.0 || time_steps.is_empty() {
        return Vec::new();
    }
    let finest = time_steps.iter().copied().fold(f64::INFINITY, f64::min);
    let steps = |dt: f64| ((window / dt) * (1.0 + 1e-12)).floor();
    let strided = |dt: f64| {
        let m = (dt / finest).round();
        m >= 1.0 && (dt - m * finest).abs() <= 1e-9 * dt && steps(dt) * m == steps(finest)
    };
    let shared = time_steps.iter().filter(|&&dt| strided(dt)).count() > 1;
    let mut runs = Vec::new();
    if shared {
        runs.push((finest, steps(finest)));
    }
    for &dt in time_steps {
        if !(shared && strided(dt)) {
            runs.push((dt, steps(dt)));
        }
    }
    runs
}

/// Probes a sweep plan: for each context its equilibrium (computed, timed: it is the start
/// of every fixed-point probe), study base and reference runs, and every cell's method at
/// its time step (with its fixed point when the plan computes static bias). `threads` is
/// the number of workers the sweep will use.
pub fn probe(plan: &SweepPlan, methods: &Methods, threads: usize) -> Result<Estimate, Error> {
    let start = Instant::now();
    let mut estimate = Estimate::new(threads);
    for spec in &plan.contexts {
        match AnyScene::from_toml_str(&spec.scene)? {
            AnyScene::Planar(s) => probe_context(&mut estimate, plan, spec, &s, methods)?,
            AnyScene::Spatial(s) => probe_context(&mut estimate, plan, spec, &s, methods)?,
        }
    }
    estimate.probe_s = start.elapsed().as_secs_f64();
    Ok(estimate)
}

fn probe_context<const D: usize>(
    estimate: &mut Estimate,
    plan: &SweepPlan,
    spec: &ContextSpec,
    scene: &Scene<D>,
    methods: &Methods,
) -> Result<(), Error> {
    let settings = &spec.settings;
    let options = settings.run_options();
    let t = Instant::now();
    let exact = crate::equilibrium(scene)?.positions;
    estimate.add(StageKind::Equilibrium, 0.0, t.elapsed().as_secs_f64());
    let registry = Methods::builtin();
    if settings.study_base {
        let five = registry.iteration_options("backward-euler", Some(5))?;
        let p = probe_method(scene, "backward-euler", &five, 0.001, None, &registry)?;
        let steps = expected_rest_steps(&options, 0.001);
        estimate.add(StageKind::StudyBase, steps, p.build_s + steps * p.step_s);
    }
    for (dt, steps) in reference_runs(&settings.time_steps, settings.reference_window) {
        let p = probe_method(scene, "reference", &MethodOptions::new(), dt, None, &registry)?;
        estimate.add(StageKind::Reference, steps, p.build_s + steps * p.step_s);
    }
    for cell in plan.cells.iter().filter(|c| c.context == spec.index) {
        // `reference` rows are the context's reference trajectory, sampled.
        if cell.method == "reference" && settings.reference_rows && settings.reference_window > 0.0 {
            continue;
        }
        let fixed = settings.static_bias.then_some(&exact[..]);
        let method_options = methods.iteration_options(&cell.method, cell.iterations)?;
        let p = probe_method(scene, &cell.method, &method_options, cell.time_step, fixed, methods)?;
        let steps = expected_rest_steps(&options, cell.time_step);
        let run = p.build_s + steps * p.step_s;
        // Short rows are timed again after all cells, up to TIMING_BUDGET_S each.
        let retime = if run < TIMING_BUDGET_S { TIMING_BUDGET_S } else { 0.0 };
        estimate.add(StageKind::Cells, steps, run + retime);
        if let (Some(n), Some(per)) = (p.fixed_point_steps, p.fixed_point_step_s) {
            estimate.add(StageKind::FixedPoints, n, p.build_s + n * per);
        }
    }
    Ok(())
}

/// A run the charts (or any other command) will make, to be probed: a method on a scene at
/// a time step for a number of steps, or its static fixed point.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedRun {
    /// Method name (registry or `methods`).
    pub method: String,
    /// Its iteration count, if it has one.
    pub iterations: Option<usize>,
    /// Time step (s).
    pub dt: f64,
    /// Steps of the motion; `None`: the static fixed point instead.
    pub steps: Option<f64>,
}

/// Probes `runs` on `scene` and adds each to the stage of `kind` (the equilibrium is
/// computed once for the fixed points among them).
pub fn probe_runs(
    estimate: &mut Estimate,
    kind: StageKind,
    scene: &AnyScene,
    runs: &[PlannedRun],
    methods: &Methods,
) -> Result<(), Error> {
    fn typed<const D: usize>(
        estimate: &mut Estimate,
        kind: StageKind,
        scene: &Scene<D>,
        runs: &[PlannedRun],
        methods: &Methods,
    ) -> Result<(), Error> {
        let exact =
            if runs.iter().any(|r| r.steps.is_none()) { Some(crate::equilibrium(scene)?.positions) } else { None };
        for r in runs {
            let fixed = if r.steps.is_none() { exact.as_deref() } else { None };
            let options = methods.iteration_options(&r.method, r.iterations)?;
            let p = probe_method(scene, &r.method, &options, r.dt, fixed, methods)?;
            match (r.steps, p.fixed_point_steps, p.fixed_point_step_s) {
                (Some(n), _, _) => estimate.add(kind, n, p.build_s + n * p.step_s),
                (None, Some(n), Some(per)) => estimate.add(kind, n, p.build_s + n * per),
                _ => {}
            }
        }
        Ok(())
    }
    let start = Instant::now();
    match scene {
        AnyScene::Planar(s) => typed(estimate, kind, s, runs, methods)?,
        AnyScene::Spatial(s) => typed(estimate, kind, s, runs, methods)?,
    }
    estimate.probe_s += start.elapsed().as_secs_f64();
    Ok(())
}

/// The rung cost of a convergence study: a step of `n` iterations taking `step_s`, timed
/// as [`crate::convergence`] times it — the point's own step is the first timing, then
/// repeated until its timing budget is spent, 3 times in all unless they reach
/// its long-step mark first, at most its cap of repeats.
pub fn convergence_rung_s(step_s: f64) -> f64 {
    use crate::study::convergence::{LONG_STEP_S, MAX_REPEATS, TIMING_BUDGET_S};
    if step_s <= 0.0 {
        return 0.0;
    }
    let at_least = (LONG_STEP_S / step_s).ceil().clamp(1.0, 3.0);
    let steps = (TIMING_BUDGET_S / step_s).ceil().max(at_least).min(MAX_REPEATS as f64);
    step_s * steps
}

/// Probes a convergence study ([`crate::study::convergence::convergence_study_within`]) of
/// `labels` up to `max_iterations` at `dt` from `which` and adds it to `kind` as one job:
/// the start state's converged backward-Euler steps (50 iterations each, 0.3 s of them
/// for `mid-fall`) and the converged step (100 iterations), both from one timed step;
/// each label's build and step timed at 1 and 10 iterations (tolerance 0, as the study
/// runs them), a step of n iterations taken as the line through those two, and every
/// rung of the ladder costed by [`convergence_rung_s`]. The study's checks against
/// `limits` are made first.
#[allow(clippy::too_many_arguments)] // the study's own six, plus where to add it
pub fn probe_convergence<const D: usize>(
    estimate: &mut Estimate,
    kind: StageKind,
    scene: &Scene<D>,
    dt: f64,
    which: crate::study::convergence::StartState,
    labels: &[String],
    max_iterations: usize,
    limits: &crate::Limits,
) -> Result<(), Error> {
    use crate::study::convergence::{EXACT_ITERATIONS, StartState, check_study, ladder, with_iterations};
    // The study's own checks first (its inputs, memory and work): nothing is built for a
    // study that would be refused.
    check_study(scene, dt, which, labels, max_iterations, limits)?;
    let start = Instant::now();
    let timed = |label: &str, n: usize| -> Result<(f64, f64), Error> {
        let t = Instant::now();
        let mut integrator = crate::method::build_integrator(label, scene, dt, &with_iterations(label, n)?)?;
        let build_s = t.elapsed().as_secs_f64();
        let state = State::initial(scene);
        let mut next = state.clone();
        let mut times = Vec::with_capacity(PROBE_STEPS);
        for _ in 0..PROBE_STEPS {
            let t = Instant::now();
            let ok = integrator.step(&state, &mut next).is_ok();
            times.push(t.elapsed().as_secs_f64());
            if !ok {
                break;
            }
        }
        Ok((build_s, typical(&times)))
    };
    let (mut seconds, mut steps) = (0.0, 0.0);
    let (be_build, be_step) = timed("backward-euler", 10)?;
    // Newton's step cost grows with its iterations: 10 timed, scaled to 50 and 100.
    let per_newton = be_step / 10.0;
    if which == StartState::MidFall {
        let n = ((0.3 / dt).round()).max(1.0);
        seconds += be_build + n * 50.0 * per_newton;
        steps += n;
    }
    seconds += be_build + EXACT_ITERATIONS as f64 * per_newton;
    steps += 1.0;
    let rungs = ladder(max_iterations);
    for label in labels {
        let (build_1, one) = timed(label, 1)?;
        let (_, ten) = timed(label, 10)?;
        let per = ((ten - one) / 9.0).max(0.0);
        for &n in &rungs {
            let step_s = one + per * (n as f64 - 1.0);
            seconds += build_1 + convergence_rung_s(step_s);
            steps += 1.0;
        }
    }
    estimate.add(kind, steps, seconds);
    estimate.probe_s += start.elapsed().as_secs_f64();
    Ok(())
}

/// The runs a bisection of the critical time step in [`lo`, `hi`] to relative precision
/// `precision` makes at most: the two ends, then one per halving of ln(hi/lo) down to
/// ln(1 + precision) ([`crate::study::stability::critical_time_step`]).
pub fn critical_runs(lo: f64, hi: f64, precision: f64) -> f64 {
    if !(lo > 0.0 && hi > lo && precision > 0.0) {
        return 2.0;
    }
    2.0 + ((hi / lo).ln() / precision.ln_1p()).log2().ceil().max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_point_steps_extrapolate_a_linear_contraction() {
        // cₖ = 0.5ᵏ: ρ = 0.5, 0.5ⁿ ≤ 1e-14 first at n = 47 (0.5⁴⁷ = 7.1e-15, 0.5⁴⁶ = 1.4e-14).
        let c: Vec<f64> = (1..=3).map(|k| 0.5f64.powi(k)).collect();
        assert_eq!(fixed_point_steps(&c, 1e-14, 100_000), 47.0);
        // Converged within the probe: the step it converged at.
        assert_eq!(fixed_point_steps(&[1e-3, 1e-15, 0.0], 1e-14, 100_000), 2.0);
        // Stagnating or growing: the cap.
        assert_eq!(fixed_point_steps(&[1e-3, 1e-3, 1e-3], 1e-14, 100_000), 100_000.0);
        assert_eq!(fixed_point_steps(&[1e-3, 2e-3], 1e-14, 500), 500.0);
        // ρ = 0.999 999: beyond the cap.
        assert_eq!(fixed_point_steps(&[1.0, 0.999_999], 1e-14, 100_000), 100_000.0);
    }

    #[test]
    fn reference_runs_share_one_run_across_whole_multiples() {
        // The study: 0.1, 0.01, 0.001 over 10 s share the run at 0.001 (10 000 steps).
        assert_eq!(reference_runs(&[0.1, 0.01, 0.001], 10.0), vec![(0.001, 10_000.0)]);
        // A lone step runs alone; a step that is no multiple runs on its own.
        assert_eq!(reference_runs(&[0.01], 10.0), vec![(0.01, 1000.0)]);
        assert_eq!(reference_runs(&[0.01, 0.005, 0.003], 3.0), vec![(0.01, 300.0), (0.005, 600.0), (0.003, 1000.0)]);
        assert!(reference_runs(&[0.01], 0.0).is_empty());
    }

    #[test]
    fn a_counting_flag_counts_the_steps_of_the_runs_that_hold_it() {
        use std::sync::Arc;
        use std::sync::atomic::{AtomicU64, Ordering};
        let scene: Scene<2> = crate::Rope::default().build().unwrap();
        let steps = Arc::new(AtomicU64::new(0));
        let dt = 0.01;
        let options = RunOptions {
            horizon: 100.0 * dt,
            stop_at_rest: false,
            cancel: crate::Cancel::never().counting(steps.clone()),
            ..RunOptions::default()
        };
        for _ in 0..2 {
            let mut it = crate::build_integrator("symplectic-euler", &scene, dt, &MethodOptions::new()).unwrap();
            let r = crate::run(&scene, it.as_mut(), None, &options).unwrap();
            assert_eq!(r.steps, 100);
        }
        // Counted at each poll, every 16 steps: 6 polls (96 steps) per run of 100, summed.
        assert_eq!(steps.load(Ordering::Relaxed), 2 * 96);
        // Counting is not cancelling.
        assert!(!options.cancel.is_cancelled());
    }

    #[test]
    fn a_fixed_point_within_the_plain_budget_stays_plain_and_one_beyond_it_is_andersons() {
        // 1000 applications of 100 element visits: 1e5 ≤ the plain budget, plain.
        assert_eq!(fixed_point_applications(1000.0, 100.0), 1000.0);
        // 1e4 applications of 1e5: 1e9 > 5e7, Anderson: 16 + 16·√1e4 = 1616.
        assert_eq!(fixed_point_applications(1e4, 1e5), 1616.0);
        // Never more than plain iteration itself: 100 applications of 1e6.
        assert_eq!(fixed_point_applications(100.0, 1e6), 100.0);
    }

    #[test]
    fn convergence_rungs_repeat_their_step_within_the_timing_budget() {
        // 1 µs: 1e-3 / 1e-6 = 1000 steps, capped at 50 (the point's own step the first).
        assert!((convergence_rung_s(1e-6) - 50e-6).abs() < 1e-15);
        // 1 ms: the budget is one step, but at least 3 timings: 3 steps.
        assert!((convergence_rung_s(1e-3) - 3e-3).abs() < 1e-15);
        // 0.3 ms: ⌈3.3⌉ = 4 steps.
        assert!((convergence_rung_s(3e-4) - 12e-4).abs() < 1e-15);
        // 30 ms: two timings reach the 50 ms long-step mark; 0.1 s: one.
        assert!((convergence_rung_s(0.03) - 0.06).abs() < 1e-15);
        assert!((convergence_rung_s(0.1) - 0.1).abs() < 1e-15);
    }

    #[test]
    fn a_bisection_halves_the_log_range_to_its_precision() {
        // [1e-3, 10]: ln(1e4) = 9.21; / ln(1.001) = 9215 → 14 halvings (2^14 = 16384), + 2 ends.
        assert_eq!(critical_runs(1e-3, 10.0, 1e-3), 16.0);
        // Already within the precision: the two ends only.
        assert_eq!(critical_runs(1.0, 1.0005, 1e-3), 2.0);
        assert_eq!(critical_runs(1.0, 0.5, 1e-3), 2.0);
    }

    #[test]
    fn wall_time_is_shared_cpu_time_but_no_less_than_the_longest_job() {
        let mut e = Estimate::new(2);
        e.add(StageKind::Cells, 10.0, 1.0);
        e.add(StageKind::Cells, 10.0, 1.0);
        e.add(StageKind::Reference, 100.0, 5.0);
        assert_eq!(e.cpu_s(), 7.0);
        assert_eq!(e.wall_s(), 5.0);
        e.add(StageKind::Cells, 10.0, 8.0);
        assert_eq!(e.wall_s(), 8.0);
        assert_eq!(e.stage(StageKind::Cells).map(|s| s.jobs), Some(3));
        assert!(e.exceeds(7.9) && !e.exceeds(8.0));
    }
}
