//! "Which method for my scene?": the sweep that answers it ([`grid`]) and the ranked answer
//! read from its rows ([`rank`]) — for each accuracy measure, the cheapest method and
//! iteration count that reaches the target, and the methods that do not (docs/advise.md).
//!
//! The ranking reads rows only, so the same rows (from the printed `sweep` command, a
//! resumed sweep, Dask workers) give the same answer.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, OnceLock};

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::run::custom::Methods;
use crate::run::{Limits, OutcomeKind};
use crate::study::analysis::{AccuracyMeasure, CostMeasure};
use crate::study::sweep::{PreparedContext, SweepGrid, SweepPlan, SweepRow, compute_context};

/// The iteration budgets every iterative method is run at.
pub const LADDER: &[usize] = &[1, 2, 5, 10, 20, 50, 100];

/// The default accuracy target (m).
pub const DEFAULT_ACCURACY: f64 = 1e-3;

/// The measures ranked, in order: all three ([`AccuracyMeasure::ALL`]: static bias,
/// final error, trajectory error), each on its own.
pub const MEASURES: &[AccuracyMeasure] = &AccuracyMeasure::ALL;

/// Whether a row must be at rest to count: the final error of a run still moving at its
/// horizon is a snapshot of its swing, not its accuracy.
fn needs_rest(measure: AccuracyMeasure) -> bool {
    measure == AccuracyMeasure::Final
}

/// The settling margin of the adaptive ladder ([`climbs_on`]): a measure not reached whose
/// last rung changed it by at most this fraction of its remaining gap to the target,
/// |v_k − v_{k−1}| ≤ SETTLED · (v_k − target), has settled.
pub const SETTLED: f64 = 0.1;

/// The agreement with its looser twin that ends the reference window of the question's
/// trajectory error, as a fraction of the target: the window ends where the reference and
/// its twin differ by more than the target itself, so that over the window the
/// reference's own error is ≈ target/99 (DOP853) — a trajectory error above the target is
/// the method's, not the reference's (docs/accuracy.md).
pub const AGREEMENT_OF_TARGET: f64 = 1.0;

/// The question: a scene, its time step and stiffness, and the accuracy wanted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Question {
    /// The scene's spec or file (`cloth:nx=30,ny=30`), parsed once.
    pub scene: crate::model::spec::SceneSpec,
    /// Time step (s).
    pub dt: f64,
    /// Structural spring stiffness (N/m).
    pub stiffness: f64,
    /// Accuracy target (m), for every measure.
    pub accuracy: f64,
}

/// The methods and iteration counts the question runs: the extended preset's methods
/// (the study's, the accelerated local/global variants, VBD, quasi-Newton) without the
/// `reference` rows, every iterative one at [`LADDER`].
pub fn methods() -> Vec<(String, Option<Vec<usize>>)> {
    SweepGrid::extended()
        .methods
        .into_iter()
        .filter(|m| m != "reference")
        .map(|m| {
            let iterative = crate::run::custom::Methods::builtin().has_iterations(&m);
            (m, iterative.then(|| LADDER.to_vec()))
        })
        .collect()
}

/// The sweep grid of the question, every rung of [`LADDER`] (what `springbench advise`
/// may run; the rungs it does run are [`Climbed::counts`]): [`methods`] on the question's
/// scene (a builder spec) at its time step and stiffness, the sweep's other defaults, no
/// study base (no measure uses it), `reference_window` if given, and the reference window
/// ended where the reference stops being trustworthy to the target
/// ([`SweepGrid::reference_agreement`] = [`AGREEMENT_OF_TARGET`] × accuracy) unless the
/// window is 0.
pub fn grid(q: &Question, reference_window: Option<f64>) -> SweepGrid {
    let list = methods();
    let mut g = SweepGrid {
        methods: list.iter().map(|(m, _)| m.clone()).collect(),
        iterations: list.into_iter().filter_map(|(m, c)| c.map(|c| (m, c))).collect(),
        time_steps: vec![q.dt],
        stiffnesses: vec![q.stiffness],
        nodes: Vec::new(),
        scenes: vec![q.scene.clone()],
        study_base: false,
        ..SweepGrid::default()
    };
    if let Some(w) = reference_window {
        g.reference_window = w;
    }
    if g.reference_window > 0.0 {
        g.reference_agreement = Some(AGREEMENT_OF_TARGET * q.accuracy);
    }
    g
}

/// Why a method stopped climbing [`LADDER`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stop {
    /// Every measure reached the target at this rung or below: a higher rung can be no
    /// method's answer ([`rank`] takes each method's fewest iterations that reach), so the
    /// ranking is the full ladder's exactly.
    Reached,
    /// Every measure not reached has settled ([`SETTLED`]): a heuristic (docs/advise.md).
    Settled,
    /// The top of the ladder (or a method without iterations: one row).
    Top,
}

/// Whether the measure `measure` has settled on `rows` (one method's rungs so far, in
/// climbing order) for `accuracy`: reached at some rung, or ranked at the last two rungs
/// with |v_k − v_{k−1}| ≤ [`SETTLED`] · (v_k − accuracy). A measure unranked at either
/// of the last two rungs (diverged, not at rest, no fixed point) has not settled: a
/// higher count may stabilise the method or bring it to rest.
fn settled(measure: AccuracyMeasure, rows: &[&SweepRow], accuracy: f64) -> bool {
    let value = |r: &SweepRow| measure.ranks(r).then(|| measure.value(r)).flatten();
    if rows.iter().any(|r| value(r).is_some_and(|v| v <= accuracy)) {
        return true;
    }
    match rows {
        [.., a, b] => match (value(a), value(b)) {
            (Some(a), Some(b)) => (b - a).abs() <= SETTLED * (b - accuracy),
            _ => false,
        },
        _ => false,
    }
}

/// The adaptive ladder's rule: after a method's `rows` (its rungs so far, in climbing
/// order), `None` to run its next rung, or why it stops — [`Stop::Reached`] when every
/// measure of [`MEASURES`] reached `accuracy` at some rung (exact), [`Stop::Settled`]
/// when every measure not reached has settled (changed by at most [`SETTLED`] of its gap
/// to the target over the last two rungs: a heuristic), [`Stop::Top`] after the last
/// rung (`last`).
pub fn climbs_on(rows: &[&SweepRow], accuracy: f64, last: bool) -> Option<Stop> {
    let reached = |m: AccuracyMeasure| rows.iter().any(|r| m.ranks(r) && m.value(r).is_some_and(|v| v <= accuracy));
    if MEASURES.iter().all(|&m| reached(m)) {
        Some(Stop::Reached)
    } else if MEASURES.iter().all(|&m| settled(m, rows, accuracy)) {
        Some(Stop::Settled)
    } else if last {
        Some(Stop::Top)
    } else {
        None
    }
}

/// One method's climb: the iteration counts it ran and why it stopped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodClimb {
    /// Method name.
    pub method: String,
    /// The rungs run, in order (empty for a method without iterations).
    pub counts: Vec<usize>,
    /// Why it stopped there.
    pub stop: Stop,
}

/// The rows of an adaptive climb ([`climb`]) and each method's rungs.
#[derive(Debug, Clone, PartialEq)]
pub struct Climbed {
    /// The rows run, in the plan's grid order.
    pub rows: Vec<SweepRow>,
    /// One per (context, method, time step) chain, in the plan's method order.
    pub climbs: Vec<MethodClimb>,
}

impl Climbed {
    /// The iteration counts run per method (what the reproducing `sweep` lists).
    pub fn counts(&self) -> BTreeMap<String, Vec<usize>> {
        let mut out: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        for c in self.climbs.iter().filter(|c| !c.counts.is_empty()) {
            let v = out.entry(c.method.clone()).or_default();
            for &n in &c.counts {
                if !v.contains(&n) {
                    v.push(n);
                }
            }
            v.sort_unstable();
        }
        out
    }
}

/// One method's climb: its chain index, its rows (with their plan cell index) and why it stopped.
type ClimbResult = (usize, Vec<(usize, SweepRow)>, Stop);

/// Runs `plan` (a grid whose iterative methods list [`LADDER`]'s rungs, e.g. [`grid`])
/// adaptively: its contexts once, then each (context, method, time step) chain rung by
/// rung from the fewest iterations, stopping where [`climbs_on`] says, with `accuracy`
/// (m) the target. Chains run in parallel on `jobs` threads (all cores if `None`),
/// costliest first; short rows are timed again at the end, as [`crate::study::sweep::run_plan`]
/// does. Every row is the one the plan's cell gives in a full sweep (the rows depend on
/// their cell only), so the sweep of the counts run ([`Climbed::counts`]) reproduces
/// them. `on_row` is called as each row finishes; `cancel` stops new runs.
pub fn climb(
    plan: &SweepPlan,
    accuracy: f64,
    jobs: Option<usize>,
    cancel: &crate::Cancel,
    on_row: &(dyn Fn(&SweepRow) + Sync),
) -> Result<Climbed, Error> {
    if !(accuracy.is_finite() && accuracy > 0.0) {
        return Err(Error::parameter("accuracy", accuracy, "must be finite and > 0 (m)"));
    }
    Limits::check_jobs(jobs)?;
    let methods = Methods::builtin();
    // Chains: the cells of one (context, method, time step), fewest iterations first.
    let mut chains: Vec<Vec<usize>> = Vec::new();
    for (c, cell) in plan.cells.iter().enumerate() {
        let same = |d: &usize| {
            let o = &plan.cells[*d];
            o.context == cell.context && o.method == cell.method && o.time_step == cell.time_step
        };
        match chains.iter_mut().find(|ch| ch.first().is_some_and(same)) {
            Some(ch) => ch.push(c),
            None => chains.push(vec![c]),
        }
    }
    for ch in &mut chains {
        ch.sort_by_key(|&c| plan.cells[c].iterations);
    }
    // Costliest first: by the plan's estimate of each chain's first cell.
    let rank_of: Vec<usize> = {
        let mut r = vec![0; plan.cells.len()];
        for (i, c) in plan.cost_order().into_iter().enumerate() {
            r[c] = i;
        }
        r
    };
    let mut order: Vec<usize> = (0..chains.len()).collect();
    order.sort_by_key(|&i| rank_of[chains[i][0]]);
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        builder = builder.num_threads(j);
    }
    let pool = builder.build().map_err(|e| Error::parameter("jobs", jobs.unwrap_or(0), e.to_string()))?;
    let failed = AtomicBool::new(false);
    let stopped = || failed.load(Ordering::SeqCst) || cancel.is_cancelled();
    pool.install(|| {
        let contexts: Vec<OnceLock<PreparedContext>> = plan.contexts.iter().map(|_| OnceLock::new()).collect();
        let errors: Mutex<Vec<(usize, Error)>> = Mutex::new(Vec::new());
        let results: Mutex<Vec<ClimbResult>> = Mutex::new(Vec::new());
        rayon::scope_fifo(|s| {
            for i in 0..plan.contexts.len() {
                let (contexts, errors, chains, order, results) = (&contexts, &errors, &chains, &order, &results);
                let (stopped, failed, methods) = (&stopped, &failed, &methods);
                s.spawn_fifo(move |s| {
                    let mut spec = plan.contexts[i].clone();
                    spec.settings.cancel = cancel.clone();
                    match compute_context(&spec).and_then(|c| c.prepare()) {
                        Ok(c) => {
                            let _ = contexts[i].set(c);
                        }
                        Err(e) => {
                            failed.store(true, Ordering::SeqCst);
                            errors.lock().expect("no panics while held").push((0, e));
                            return;
                        }
                    }
                    for &ch in order.iter().filter(|&&ch| plan.cells[chains[ch][0]].context == i) {
                        s.spawn_fifo(move |_| {
                            let ctx = contexts[i].get().expect("set before its chains are spawned");
                            let mut done: Vec<(usize, SweepRow)> = Vec::new();
                            let mut stop = Stop::Top;
                            for (rung, &c) in chains[ch].iter().enumerate() {
                                if stopped() {
                                    return;
                                }
                                match crate::study::sweep::run_cell_timed(ctx, &plan.cells[c], methods, false) {
                                    Ok(row) => {
                                        on_row(&row);
                                        done.push((c, row));
                                    }
                                    Err(e) => {
                                        failed.store(true, Ordering::SeqCst);
                                        errors.lock().expect("no panics while held").push((c + 1, e));
                                        return;
                                    }
                                }
                                let rows: Vec<&SweepRow> = done.iter().map(|(_, r)| r).collect();
                                let last = rung + 1 == chains[ch].len();
                                if let Some(why) = climbs_on(&rows, accuracy, last) {
                                    stop = why;
                                    break;
                                }
                            }
                            results.lock().expect("no panics while held").push((ch, done, stop));
                        });
                    }
                });
            }
        });
        let mut errors = errors.into_inner().expect("no panics while held");
        errors.sort_by_key(|(c, _)| *c);
        if let Some((_, e)) = errors.into_iter().next() {
            return Err(e);
        }
        cancel.check("advise")?;
        let mut results = results.into_inner().expect("no panics while held");
        results.sort_by_key(|(ch, _, _)| *ch);
        let mut out: Vec<Option<SweepRow>> = vec![None; plan.cells.len()];
        let mut climbs = Vec::new();
        for (ch, done, stop) in results {
            let first = &plan.cells[chains[ch][0]];
            climbs.push(MethodClimb {
                method: first.method.clone(),
                counts: done.iter().filter_map(|(_, r)| r.iterations).collect(),
                stop,
            });
            for (c, row) in done {
                out[c] = Some(row);
            }
        }
        let contexts: Vec<Option<PreparedContext>> = contexts.into_iter().map(OnceLock::into_inner).collect();
        crate::study::sweep::retime_short_rows(plan, &contexts, &mut out, &methods, &stopped)?;
        Ok(Climbed { rows: out.into_iter().flatten().collect(), climbs })
    })
}

/// One method at one iteration count, with what the answer reports of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Method name.
    pub method: String,
    /// Iterations per step, if it has them.
    pub iterations: Option<usize>,
    /// The measure's value (m).
    pub value_m: f64,
    /// Wall time per step (s).
    pub wall_per_step_s: f64,
    /// Wall time per simulated second (s/s): the cost ranked with [`CostMeasure::Wall`].
    pub wall_per_simulated_s: f64,
    /// CPU time per simulated second (s/s): the cost ranked with [`CostMeasure::Cpu`] (the
    /// default); `None` for a row of a table written before the column existed.
    #[serde(default)]
    pub cpu_per_simulated_s: Option<f64>,
    /// Measured numerical damping of the lowest mode (ζ measured − ζ target); `None` when
    /// there was no modal analysis or no decay fit.
    pub numerical_damping_mode1: Option<f64>,
    /// How its run ended.
    pub outcome: OutcomeKind,
}

/// Why a method never reaches the target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Failure {
    /// Every run of it diverged.
    Diverges,
    /// No run of it came to rest (the measure needs rest).
    NeverRests,
    /// It stays above the target: its best value (m) and at which iterations.
    AboveTarget {
        /// Its best value of the measure (m).
        best_m: f64,
        /// At which iteration count.
        iterations: Option<usize>,
    },
    /// The measure is not defined for any of its rows (e.g. no fixed point).
    Undefined,
}

/// A method that fails a measure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodFailure {
    /// Method name.
    pub method: String,
    /// Why.
    pub failure: Failure,
}

/// The answer for one measure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Answer {
    /// The measure.
    pub measure: AccuracyMeasure,
    /// Its column.
    pub column: String,
    /// The target (m).
    pub target_m: f64,
    /// Every method that reaches the target, at the fewest iterations that do, cheapest per
    /// simulated second first (by [`Advice::cost`]); the first is the answer.
    pub ranked: Vec<Candidate>,
    /// The methods none of whose rows reach it, in row order.
    pub failures: Vec<MethodFailure>,
}

/// The answers for every measure of [`MEASURES`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Advice {
    /// One per measure.
    pub answers: Vec<Answer>,
    /// Whether the rows carry the measured mode-1 damping (a modal analysis of the scene
    /// was possible and the decay could be fitted for some row).
    pub damping_measured: bool,
    /// The time the candidates are ranked by (CPU unless asked otherwise).
    #[serde(default)]
    pub cost: CostMeasure,
}

fn candidate(row: &SweepRow, value_m: f64) -> Candidate {
    Candidate {
        method: row.method.clone(),
        iterations: row.iterations,
        value_m,
        wall_per_step_s: row.wall_per_step_s,
        wall_per_simulated_s: row.wall_per_simulated_s,
        cpu_per_simulated_s: row.cpu_per_simulated_s,
        numerical_damping_mode1: row.numerical_damping_mode1,
        outcome: row.outcome,
    }
}

/// Ranks `rows` (one scene, time step and stiffness; `reference` rows are ignored) against
/// `accuracy` (m) for every measure, by CPU time per simulated second ([`rank_by`] with
/// the default [`CostMeasure`]).
pub fn rank(rows: &[SweepRow], accuracy: f64) -> Advice {
    rank_by(rows, accuracy, CostMeasure::default())
}

/// [`rank`] by `cost` per simulated second (a candidate without that cost, from an older
/// table, ranks last).
pub fn rank_by(rows: &[SweepRow], accuracy: f64, cost: CostMeasure) -> Advice {
    let per_simulated = |c: &Candidate| {
        match cost {
            CostMeasure::Cpu => c.cpu_per_simulated_s,
            CostMeasure::Wall => Some(c.wall_per_simulated_s),
        }
        .unwrap_or(f64::INFINITY)
    };
    let rows: Vec<&SweepRow> = rows.iter().filter(|r| r.method != "reference").collect();
    let mut methods: Vec<&str> = Vec::new();
    for r in &rows {
        if !methods.contains(&r.method.as_str()) {
            methods.push(&r.method);
        }
    }
    let answers = MEASURES
        .iter()
        .map(|&measure| {
            let mut ranked = Vec::new();
            let mut failures = Vec::new();
            for &m in &methods {
                let of: Vec<&&SweepRow> = rows.iter().filter(|r| r.method == m).collect();
                let counts = |r: &SweepRow| measure.ranks(r);
                let reach = of
                    .iter()
                    .filter(|r| counts(r))
                    .filter_map(|r| measure.value(r).filter(|v| *v <= accuracy).map(|v| candidate(r, v)))
                    // The fewest iterations that reach it: more iterations cost more per step,
                    // and the choice does not hang on timing noise between near-equal rows.
                    .min_by(|a, b| a.iterations.cmp(&b.iterations).then(per_simulated(a).total_cmp(&per_simulated(b))));
                if let Some(c) = reach {
                    ranked.push(c);
                    continue;
                }
                let failure = if of.iter().all(|r| r.outcome == OutcomeKind::Diverged) {
                    Failure::Diverges
                } else if needs_rest(measure) && !of.iter().any(|r| r.outcome == OutcomeKind::Rest) {
                    Failure::NeverRests
                } else {
                    match of
                        .iter()
                        .filter(|r| counts(r))
                        .filter_map(|r| measure.value(r).map(|v| (v, r.iterations)))
                        .min_by(|a, b| a.0.total_cmp(&b.0))
                    {
                        Some((best_m, iterations)) => Failure::AboveTarget { best_m, iterations },
                        None => Failure::Undefined,
                    }
                };
                failures.push(MethodFailure { method: m.to_string(), failure });
            }
            ranked.sort_by(|a, b| per_simulated(a).total_cmp(&per_simulated(b)));
            Answer { measure, column: measure.column().to_string(), target_m: accuracy, ranked, failures }
        })
        .collect();
    Advice { answers, damping_measured: rows.iter().any(|r| r.numerical_damping_mode1.is_some()), cost }
}
