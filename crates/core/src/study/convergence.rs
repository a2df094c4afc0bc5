//! Convergence within one time step: how fast each iterative method's iterate approaches
//! the converged backward-Euler step — the figure the acceleration papers (Wang 2015,
//! Peng et al. 2018, Liu et al. 2017, Chen et al. 2024) live on.
//!
//! The other Newton-solved integrators (`implicit-midpoint`, `bdf2`, `newmark`) solve a
//! different equation, so their iterates are measured against THEIR OWN converged step
//! (the same method with 100 iterations and tolerance 0, see [`target_method`]) and their
//! potential gap uses the backward-Euler Φ of that target step's positions. BDF2 from a
//! single state takes its backward-Euler starting step, so its target is the
//! backward-Euler step itself.
//!
//! For a state (the scene's initial state, or one in mid-fall) and a time step, each method
//! label takes one step with n iterations, n on a ladder 1, 2, 3, 5, 7, 10, 15, 20, 30, 50,
//! 70, 100, …; the iterate's max distance to the converged backward-Euler step x* (m) and its
//! relative incremental-potential gap `(Φ(x) − Φ(x*))/|Φ(x*)|` are recorded with the wall
//! time of the step (the minimum of repeated timings, construction excluded). The iterates
//! of n iterations are those of the run with more iterations cut at n (every method
//! restarts its iteration each step), so the ladder samples one convergence curve — with
//! one exception: `admm-pd+anderson` ends a step on the plain image of its last accepted
//! iterate, not on an unchecked candidate, so its point at n is that safe iterate. The
//! Chebyshev ρ is estimated from the scene's initial state whatever the study's start.

use std::time::Instant;

use crate::error::Error;
use crate::method::{MethodOptions, OptionValue, build_integrator, method_info, set_iterations};
use crate::model::scene::{AnyScene, Scene, State, Vector};
use crate::physics::energy::incremental_potential;

/// The method labels compared by default: every label whose iterations converge to the
/// backward-Euler step, plain and accelerated, in registry order
/// ([`crate::method::catalogue::implicit_converging_labels`]; PBD, whose fixed point
/// ignores k, and the one-shot methods have no such curve).
pub fn default_labels() -> Vec<String> {
    crate::method::catalogue::implicit_converging_labels().map(|l| l.to_string()).collect()
}

/// Newton iterations of the converged backward-Euler step the others are measured against.
pub(crate) const EXACT_ITERATIONS: usize = 100;
/// Each point's step is timed until this much time has passed (s) or [`MAX_REPEATS`] times.
pub(crate) const TIMING_BUDGET_S: f64 = 1e-3;
/// A point's step is timed at least 3 times (the least of them kept) unless its timings
/// already add up to this (s): a step that long is not at the mercy of a timer tick or one
/// interruption, and repeating a 300-iteration Newton step on a large scene cost more than
/// the rest of the study (the error step itself is its first timing).
pub(crate) const LONG_STEP_S: f64 = 0.05;
/// See [`TIMING_BUDGET_S`].
pub(crate) const MAX_REPEATS: usize = 50;

/// Which state a study starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StartState {
    /// The scene's initial state (at rest, springs at rest length).
    Initial,
    /// The state at t = 0.3 s of converged backward Euler at the study's time step
    /// (at least one step): moving, and stretched.
    MidFall,
}

impl StartState {
    /// Its name in tables: `initial` or `mid-fall`.
    pub fn name(self) -> &'static str {
        match self {
            StartState::Initial => "initial",
            StartState::MidFall => "mid-fall",
        }
    }
}

/// One point of a convergence curve.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ConvergencePoint {
    /// Method label (a registry name or `NAME+ACCELERATION`).
    pub method: String,
    /// Iterations of the step.
    pub iterations: usize,
    /// Max distance of the iterate to the converged step of its [`target_method`] (m).
    pub error_m: f64,
    /// (Φ(x) − Φ(x*))/|Φ(x*)|, Φ the incremental potential (may be slightly negative by round-off).
    pub potential_gap: f64,
    /// Wall time of the step (s), the minimum of repeated timings.
    pub wall_s: f64,
}

/// A study: its settings, the exact step and the points, label by label in ladder order.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ConvergenceStudy {
    /// Time step (s).
    pub time_step_s: f64,
    /// The start state.
    pub state: StartState,
    /// Newton's force residual of the converged backward-Euler step (N).
    pub exact_residual_n: f64,
    /// The points.
    pub points: Vec<ConvergencePoint>,
}

/// The iteration ladder 1, 2, 3, 5, 7, 10, 15, 20, 30, 50, 70, 100, … up to `max` (inclusive
/// when on the ladder; `max` itself is always the last rung).
pub fn ladder(max: usize) -> Vec<usize> {
    let mut rungs = Vec::new();
    let mut decade = 1usize;
    while decade <= max {
        // Tenths of the decade: 10, 15, 20, 30, 50, 70 (15 only from the decade of 10 up).
        for tenths in [10, 15, 20, 30, 50, 70] {
            let n = decade.saturating_mul(tenths) / 10;
            if n <= max && (decade >= 10 || tenths != 15) {
                rungs.push(n);
            }
        }
        decade = decade.saturating_mul(10);
        if decade == usize::MAX {
            break;
        }
    }
    if rungs.last() != Some(&max) {
        rungs.push(max);
    }
    rungs
}

pub(crate) fn with_iterations(label: &str, n: usize) -> Result<MethodOptions, Error> {
    let mut options = MethodOptions::new();
    set_iterations(label, n, &mut options)?;
    if method_info(label)?.has_option("tolerance") {
        options.insert("tolerance".into(), OptionValue::Float(0.0));
    }
    Ok(options)
}

/// The method whose converged step a label's iterates are measured against: the label's
/// own method for the Newton-solved integrators with a residual of their own
/// (`implicit-midpoint`, `newmark`, `bdf2`), backward Euler for every method that
/// iterates towards the backward-Euler step.
pub fn target_method(label: &str) -> Result<&'static str, Error> {
    let name = method_info(label)?.name;
    Ok(match name {
        "implicit-midpoint" | "newmark" | "bdf2" => name,
        _ => "backward-euler",
    })
}

/// The converged backward-Euler step from `state` and Newton's final force residual (N).
pub fn exact_step<const D: usize>(scene: &Scene<D>, dt: f64, state: &State<D>) -> Result<(State<D>, f64), Error> {
    converged_step("backward-euler", scene, dt, state)
}

/// The converged step of `method` (100 Newton iterations, tolerance 0) from `state` and its
/// final force residual (N).
fn converged_step<const D: usize>(
    method: &str,
    scene: &Scene<D>,
    dt: f64,
    state: &State<D>,
) -> Result<(State<D>, f64), Error> {
    let mut it = build_integrator(method, scene, dt, &with_iterations(method, EXACT_ITERATIONS)?)?;
    let mut next = state.clone();
    let report = it.step(state, &mut next)?;
    if !next.is_finite() {
        return Err(Error::parameter("time_step", dt, format!("the converged {method} step is not finite")));
    }
    Ok((next, report.residual))
}

/// The start state of a study.
pub fn start_state<const D: usize>(scene: &Scene<D>, dt: f64, which: StartState) -> Result<State<D>, Error> {
    let mut state = State::initial(scene);
    if which == StartState::MidFall {
        let steps = ((0.3 / dt).round() as usize).max(1);
        let mut be = build_integrator("backward-euler", scene, dt, &with_iterations("backward-euler", 50)?)?;
        let mut next = state.clone();
        for _ in 0..steps {
            be.step(&state, &mut next)?;
            std::mem::swap(&mut state, &mut next);
        }
    }
    Ok(state)
}

fn max_distance<const D: usize>(a: &[Vector<D>], b: &[Vector<D>]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max)
}

/// Runs the study for `labels` up to `max_iterations` from `which` at time step `dt`.
/// Deterministic in everything but `wall_s`.
pub fn convergence_study<const D: usize>(
    scene: &Scene<D>,
    dt: f64,
    which: StartState,
    labels: &[String],
    max_iterations: usize,
) -> Result<ConvergenceStudy, Error> {
    convergence_study_within(scene, dt, which, labels, max_iterations, &crate::Limits::default())
}

/// [`convergence_study`], refused before anything is built if it exceeds `limits`: each
/// method's memory at `max_iterations` (factors with fill-in, option-sized buffers) and
/// the study's total work — the start state's steps, the converged step, and every rung
/// of every ladder stepped once plus up to its timing repeats.
pub fn convergence_study_within<const D: usize>(
    scene: &Scene<D>,
    dt: f64,
    which: StartState,
    labels: &[String],
    max_iterations: usize,
    limits: &crate::Limits,
) -> Result<ConvergenceStudy, Error> {
    check_study(scene, dt, which, labels, max_iterations, limits)?;
    let state = start_state(scene, dt, which)?;
    let (exact, exact_residual_n) = exact_step(scene, dt, &state)?;
    let mut y = state.positions.clone();
    for &n in scene.free_nodes() {
        y[n] = state.positions[n] + state.velocities[n] * dt + scene.gravity() * (dt * dt);
    }
    let mut points = Vec::new();
    let mut next = state.clone();
    for label in labels {
        let target = target_method(label)?;
        let exact =
            if target == "backward-euler" { exact.clone() } else { converged_step(target, scene, dt, &state)?.0 };
        let phi_exact = incremental_potential(scene, &y, dt, &exact.positions);
        for n in ladder(max_iterations) {
            let mut integrator = build_integrator(label, scene, dt, &with_iterations(label, n)?)?;
            let t = Instant::now();
            integrator.step(&state, &mut next)?;
            let first = t.elapsed().as_secs_f64();
            let error_m = max_distance(&next.positions, &exact.positions);
            // Φ* = 0 only when x* = y with springs at rest (free fall): the gap is then absolute.
            let potential_gap = (incremental_potential(scene, &y, dt, &next.positions) - phi_exact)
                / phi_exact.abs().max(f64::MIN_POSITIVE);
            let mut scratch = next.clone();
            let (mut best, mut spent, mut repeats) = (first, first, 1);
            while repeats < MAX_REPEATS && ((repeats < 3 && spent < LONG_STEP_S) || spent < TIMING_BUDGET_S) {
                let t = Instant::now();
                integrator.step(&state, &mut scratch)?;
                let s = t.elapsed().as_secs_f64();
                best = best.min(s);
                spent += s;
                repeats += 1;
            }
            points.push(ConvergencePoint {
                method: label.clone(),
                iterations: n,
                error_m,
                potential_gap,
                wall_s: best,
            });
        }
    }
    Ok(ConvergenceStudy { time_step_s: dt, state: which, exact_residual_n, points })
}

/// The checks of [`convergence_study_within`] before anything is built (also made by the
/// estimate before it probes: [`crate::study::estimate::probe_convergence`]).
pub(crate) fn check_study<const D: usize>(
    scene: &Scene<D>,
    dt: f64,
    which: StartState,
    labels: &[String],
    max_iterations: usize,
    limits: &crate::Limits,
) -> Result<(), Error> {
    crate::error::positive("time_step", dt)?;
    if max_iterations == 0 {
        return Err(Error::parameter("max_iterations", max_iterations, "must be at least 1"));
    }
    for label in labels {
        if !method_info(label)?.has_option("iterations") {
            return Err(Error::parameter("method", label, "has no iterations: no convergence curve"));
        }
    }
    let one_step = crate::RunOptions { horizon: dt, limits: *limits, ..Default::default() };
    let footprint = crate::method::Footprint::new(scene);
    let mut work = EXACT_ITERATIONS as f64;
    if which == StartState::MidFall {
        work += ((0.3 / dt).round().max(1.0)) * 50.0;
    }
    for label in labels {
        one_step.check_method_on(&footprint, label, dt, &with_iterations(label, max_iterations)?)?;
        let rungs: f64 = ladder(max_iterations).iter().map(|&n| n as f64).sum();
        work += rungs * (1 + MAX_REPEATS) as f64;
    }
    limits.check_work("the convergence study (every method's ladder)", 1.0, work, dt)?;
    Ok(())
}

/// The first point of `method` within `tolerance` m of the backward-Euler step (its first
/// crossing; [`within`] says whether it stays).
pub fn first_within<'a>(study: &'a ConvergenceStudy, method: &str, tolerance: f64) -> Option<&'a ConvergencePoint> {
    study.points.iter().find(|p| p.method == method && p.error_m <= tolerance)
}

/// How a method's curve meets a target, read over its whole ladder (not its first crossing:
/// an accelerated iteration may cross the target and then diverge).
#[derive(Debug, Clone, PartialEq)]
pub enum Within<'a> {
    /// Within the target from this point to the end of the ladder (the first rung after the
    /// last one above it).
    Stays(&'a ConvergencePoint),
    /// Within at `crosses` (the first crossing), above again at `leaves` (the first rung
    /// above it after `crosses`) and still above at the end of the ladder.
    Leaves {
        /// The first point within the target.
        crosses: &'a ConvergencePoint,
        /// The first point above it after `crosses`.
        leaves: &'a ConvergencePoint,
        /// The error grows at the end of the ladder: the last point's is not finite, or above
        /// the rung before it and more than 10 times the curve's minimum — more iterations
        /// make it worse, the iteration diverges (rather than stalling above the target).
        diverges: bool,
    },
    /// Never within the target on the ladder.
    Never,
}

impl Within<'_> {
    /// `stays within from 20`, `crosses at 15, leaves at 70 (diverges)`, `not within`: the
    /// words of the summary, the chart notes and the JSON.
    pub fn describe(&self) -> String {
        match self {
            Within::Stays(p) => format!("stays within from {}", p.iterations),
            Within::Leaves { crosses, leaves, diverges } => format!(
                "crosses at {}, leaves at {} ({})",
                crosses.iterations,
                leaves.iterations,
                if *diverges { "diverges" } else { "ends above the target" }
            ),
            Within::Never => "not within".into(),
        }
    }

    /// The iteration count from which the method stays within, if it does.
    pub fn stays_from(&self) -> Option<usize> {
        match self {
            Within::Stays(p) => Some(p.iterations),
            _ => None,
        }
    }
}

/// How `method`'s curve in `study` meets `tolerance` m ([`Within`]).
pub fn within<'a>(study: &'a ConvergenceStudy, method: &str, tolerance: f64) -> Within<'a> {
    let curve: Vec<&ConvergencePoint> = study.points.iter().filter(|p| p.method == method).collect();
    // NaN compares false: a non-finite error is above every target.
    let inside = |p: &ConvergencePoint| p.error_m <= tolerance;
    let Some(first_in) = curve.iter().position(|p| inside(p)) else {
        return Within::Never;
    };
    match curve.iter().rposition(|p| !inside(p)) {
        None => Within::Stays(curve[first_in]),
        Some(last_out) if last_out + 1 < curve.len() => Within::Stays(curve[last_out + 1]),
        Some(_) => {
            let leaves = first_in + curve[first_in..].iter().position(|p| !inside(p)).unwrap_or(0);
            let last = curve[curve.len() - 1].error_m;
            let before = curve.len().checked_sub(2).map_or(f64::INFINITY, |i| curve[i].error_m);
            let least = curve.iter().map(|p| p.error_m).fold(f64::INFINITY, f64::min);
            let diverges = !last.is_finite() || (last > before && last > 10.0 * least);
            Within::Leaves { crosses: curve[first_in], leaves: curve[leaves], diverges }
        }
    }
}

/// Iterations of a sweep's convergence studies ([`sweep_studies`]; the `convergence`
/// command goes further).
pub const SWEEP_ITERATIONS: usize = 300;

/// What a sweep studies the convergence of at one stiffness: its scene there and the
/// time steps of its rows.
#[derive(Debug, Clone)]
pub struct StudySubject {
    /// The scene's name (the `scene` column, as the charts name it).
    pub scene: String,
    /// The stiffness (N/m).
    pub stiffness: f64,
    /// The scene at that stiffness.
    pub at: AnyScene,
    /// The time steps (s), in any order and with repeats: each is studied once.
    pub time_steps: Vec<f64>,
}

/// A convergence study of a named scene at one stiffness (its time step is the study's
/// own `time_step_s`): one of a sweep's ([`sweep_studies`]), or of the `convergence`
/// command.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SceneStudy {
    /// The scene's name (as in [`StudySubject::scene`]).
    pub scene: String,
    /// The stiffness (N/m).
    pub stiffness: f64,
    /// The study.
    pub study: ConvergenceStudy,
}

/// The convergence studies of a sweep, made once for its charts, report and
/// `convergence.csv`: for every subject (in the order given) and each of its time steps
/// (largest first, repeats studied once), the study within one step from the mid-fall
/// state ([`StartState::MidFall`]) of every [`default_labels`] label its scene accepts
/// ([`accepted_labels`]), up to `max_iterations` ([`SWEEP_ITERATIONS`] for a sweep),
/// refused beyond `limits`. The studies run in parallel on rayon's pool, one whole study
/// per task; the result is in that order whatever the threads, deterministic in
/// everything but the points' `wall_s`.
pub fn sweep_studies(
    subjects: &[StudySubject],
    max_iterations: usize,
    limits: &crate::Limits,
) -> Result<Vec<SceneStudy>, Error> {
    use rayon::prelude::*;
    let labels = default_labels();
    let mut jobs = Vec::new();
    for subject in subjects {
        let mut dts = subject.time_steps.clone();
        dts.sort_by(|a, b| b.total_cmp(a));
        dts.dedup();
        jobs.extend(dts.into_iter().map(|dt| (subject, dt)));
    }
    // One whole study per thread: each times its methods' steps single-threaded (the
    // minimum of repeats), and a study on another core, as light as itself, does not
    // change those minima measurably (as the sweep's short rows, re-timed side by side).
    jobs.into_par_iter()
        .map(|(subject, dt)| {
            fn one<const D: usize>(
                s: &Scene<D>,
                dt: f64,
                labels: &[String],
                n: usize,
                limits: &crate::Limits,
            ) -> Result<ConvergenceStudy, Error> {
                convergence_study_within(s, dt, StartState::MidFall, &accepted_labels(labels, s, dt), n, limits)
            }
            let study = match &subject.at {
                AnyScene::Planar(s) => one(s, dt, &labels, max_iterations, limits)?,
                AnyScene::Spatial(s) => one(s, dt, &labels, max_iterations, limits)?,
            };
            Ok(SceneStudy { scene: subject.scene.clone(), stiffness: subject.stiffness, study })
        })
        .collect()
}

/// The labels of `labels` whose method accepts `scene` at `dt`: on a damped scene a
/// method that refuses a kind of damping (or an option, e.g. fast mass-spring's Anderson
/// safeguard) is left out of a sweep's convergence study rather than failing it. An
/// undamped scene keeps every label.
pub fn accepted_labels<const D: usize>(labels: &[String], scene: &Scene<D>, dt: f64) -> Vec<String> {
    if !scene.is_damped() {
        return labels.to_vec();
    }
    let none = MethodOptions::new();
    labels.iter().filter(|l| build_integrator(l, scene, dt, &none).is_ok()).cloned().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn study(curve: &[(usize, f64)]) -> ConvergenceStudy {
        let points = curve
            .iter()
            .map(|&(iterations, error_m)| ConvergencePoint {
                method: "m".into(),
                iterations,
                error_m,
                potential_gap: 0.0,
                wall_s: 0.0,
            })
            .collect();
        ConvergenceStudy { time_step_s: 0.01, state: StartState::Initial, exact_residual_n: 0.0, points }
    }

    #[test]
    fn within_reads_the_whole_curve_not_its_first_crossing() {
        let monotone = study(&[(1, 1e-2), (2, 1e-4), (3, 1e-7), (5, 1e-9)]);
        assert_eq!(within(&monotone, "m", 1e-6).describe(), "stays within from 3");
        let back = study(&[(1, 1e-2), (2, 1e-7), (3, 1e-5), (5, 1e-8), (7, 1e-9)]);
        assert_eq!(within(&back, "m", 1e-6).describe(), "stays within from 5");
        assert_eq!(first_within(&back, "m", 1e-6).unwrap().iterations, 2);
        let diverging = study(&[(1, 1e-2), (2, 1e-7), (3, 1e-8), (5, 1e-3), (7, 1.0)]);
        assert_eq!(within(&diverging, "m", 1e-6).describe(), "crosses at 2, leaves at 5 (diverges)");
        let nan = study(&[(1, 1e-2), (2, 1e-7), (3, f64::NAN)]);
        assert_eq!(within(&nan, "m", 1e-6).describe(), "crosses at 2, leaves at 3 (diverges)");
        // vbd+chebyshev on the 30 × 30 cloth, k = 1e4, dt = 1/60 s, from its initial state
        // (`springbench convergence --scene cloth:nx=30,ny=30 --stiffness 1e4 --dt 1/60
        // --methods vbd+chebyshev --state initial`): below 1e-6 m from 150 to 300, then growing.
        let cloth = study(&[
            (50, 1.83e-6),
            (70, 1.38e-6),
            (100, 1.17e-6),
            (150, 9.29e-7),
            (200, 7.02e-7),
            (300, 4.06e-7),
            (500, 1.42e-6),
            (700, 9.78e-6),
            (1000, 1.31e-4),
        ]);
        assert_eq!(within(&cloth, "m", 1e-6).describe(), "crosses at 150, leaves at 500 (diverges)");
        // Above again but not growing: it stalls above the target.
        let above = study(&[(1, 1e-2), (2, 1e-7), (3, 1e-5), (5, 5e-6)]);
        assert_eq!(within(&above, "m", 1e-6).describe(), "crosses at 2, leaves at 3 (ends above the target)");
        assert_eq!(within(&study(&[(1, 1.0)]), "m", 1e-6), Within::Never);
    }

    #[test]
    fn a_sweeps_studies_come_per_subject_then_time_step_largest_first_each_as_if_made_alone() {
        use crate::model::scene::Rope;
        let rope = |k: f64| Rope { stiffness: k, ..Rope::with_nodes(4) }.build().unwrap();
        let subjects = [
            StudySubject {
                scene: "rope".into(),
                stiffness: 1e3,
                at: AnyScene::Planar(rope(1e3)),
                // Repeats and any order, as the rows' time steps come.
                time_steps: vec![0.01, 0.1, 0.01],
            },
            StudySubject {
                scene: "stiff".into(),
                stiffness: 1e6,
                at: AnyScene::Planar(rope(1e6)),
                time_steps: vec![0.05],
            },
        ];
        let limits = crate::Limits::default();
        let studies = sweep_studies(&subjects, 3, &limits).unwrap();
        let tags: Vec<(&str, f64, f64)> =
            studies.iter().map(|s| (s.scene.as_str(), s.stiffness, s.study.time_step_s)).collect();
        assert_eq!(tags, [("rope", 1e3, 0.1), ("rope", 1e3, 0.01), ("stiff", 1e6, 0.05)]);
        // Made in parallel, each is the study made on its own (wall times aside).
        let untimed = |mut s: ConvergenceStudy| {
            s.points.iter_mut().for_each(|p| p.wall_s = 0.0);
            s
        };
        for (of, k) in studies.iter().zip([1e3, 1e3, 1e6]) {
            let dt = of.study.time_step_s;
            let alone =
                convergence_study_within(&rope(k), dt, StartState::MidFall, &default_labels(), 3, &limits).unwrap();
            assert!(!alone.points.is_empty());
            assert_eq!(untimed(of.study.clone()), untimed(alone), "k {k} dt {dt}");
        }
    }

    #[test]
    fn the_ladder_is_one_two_three_five_seven_per_decade_with_fifteens() {
        assert_eq!(ladder(100), vec![1, 2, 3, 5, 7, 10, 15, 20, 30, 50, 70, 100]);
        assert_eq!(ladder(1), vec![1]);
        assert_eq!(ladder(12), vec![1, 2, 3, 5, 7, 10, 12]);
        assert_eq!(ladder(1000).len(), 18);
    }
}
