//! "Which method for my scene?": the sweep that answers it ([`grid`]) and the ranked answer
//! read from its rows ([`rank`]) — for each accuracy measure, the cheapest method and
//! iteration count that reaches the target, and the methods that do not (docs/advise.md).
//!
//! The ranking reads rows only, so the same rows (from the printed `sweep` command, a
//! resumed sweep, Dask workers) give the same answer.

use serde::{Deserialize, Serialize};

use crate::analysis::AccuracyMeasure;
use crate::run::OutcomeKind;
use crate::sweep::{SweepGrid, SweepRow};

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

/// The question: a scene, its time step and stiffness, and the accuracy wanted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Question {
    /// The scene's builder spec or file (`cloth:nx=30,ny=30`).
    pub scene: String,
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
            let iterative = crate::custom::MethodSet::registry().has_iterations(&m);
            (m, iterative.then(|| LADDER.to_vec()))
        })
        .collect()
}

/// The sweep grid of the question (what `springbench advise` runs, as the `sweep`
/// arguments it prints): [`methods`] on the question's scene (a builder spec) at its time
/// step and stiffness, the sweep's other defaults, no study base (no measure uses it), and
/// `reference_window` if given.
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
    g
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
    /// Wall time per simulated second (s/s): the cost ranked.
    pub wall_per_simulated_s: f64,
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
    /// simulated second first; the first is the answer.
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
}

fn candidate(row: &SweepRow, value_m: f64) -> Candidate {
    Candidate {
        method: row.method.clone(),
        iterations: row.iterations,
        value_m,
        wall_per_step_s: row.wall_per_step_s,
        wall_per_simulated_s: row.wall_per_simulated_s,
        numerical_damping_mode1: row.numerical_damping_mode1,
        outcome: row.outcome,
    }
}

/// Ranks `rows` (one scene, time step and stiffness; `reference` rows are ignored) against
/// `accuracy` (m) for every measure.
pub fn rank(rows: &[SweepRow], accuracy: f64) -> Advice {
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
                    .min_by(|a, b| {
                        a.iterations.cmp(&b.iterations).then(a.wall_per_simulated_s.total_cmp(&b.wall_per_simulated_s))
                    });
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
            ranked.sort_by(|a, b| a.wall_per_simulated_s.total_cmp(&b.wall_per_simulated_s));
            Answer { measure, column: measure.column().to_string(), target_m: accuracy, ranked, failures }
        })
        .collect();
    Advice { answers, damping_measured: rows.iter().any(|r| r.numerical_damping_mode1.is_some()) }
}
