//! The study's conclusions (docs/STUDY.md §6) checked against a sweep.
//!
//! Every function here is pure: rows in, verdicts out. A conclusion is split into
//! [`Check`]s, one per claim it makes; each check compares rows of the same cell
//! (stiffness, rope size, time step) or pairs of rows that differ in one work knob, and
//! counts how many comparisons agree with the claim. The rules and their thresholds are
//! constants of this module, so that the verdicts can be tested and argued with:
//!
//! - two errors differ **clearly** when the larger is at least [`CLEAR_RATIO`] times the
//!   smaller and they are more than a resolution apart ([`RESOLUTION_M`] for shapes,
//!   [`DYNAMICS_MARGIN`] for relative dynamic errors, [`DAMPING_MARGIN`] for damping);
//! - a diverged row has an infinite error (its rest state does not exist);
//! - a check is **supported** when at least [`SUPPORT_FRACTION`] of its decisive
//!   comparisons agree, **not supported** when at most [`REJECT_FRACTION`] do, **mixed**
//!   in between, and **not tested** when the sweep holds no comparison for it;
//! - a conclusion is supported (not supported) when all its tested checks are, mixed
//!   otherwise.
//!
//! Static accuracy is read from one [`StaticMeasure`]; [`default_measure`] picks the
//! static bias (the method's own rest shape, free of the motion the study's rest rule
//! still allows) when the sweep has it. Every sentence names the measure it read, by the
//! [`AccuracyMeasure`] names (`static bias`, `final error`); the study's claims about
//! dynamics read the "dynamic error" ([`dynamic_error`]: period, first Ek peak, energy
//! loss), never the trajectory error, and say so.
//!
//! The module by concern: this file holds the rules' thresholds and the verdict types
//! ([`Verdict`], [`Check`], [`Conclusion`], [`StaticMeasure`]); `cells.rs` the cells of a
//! sweep and the shared comparisons; `checks.rs` the five conclusions and [`check_all`]; `damping_target.rs` the damping-target verdicts. Every item is re-exported
//! here, so the `conclusions::*` paths are unchanged.

use serde::Serialize;

use crate::method::Family;
use crate::study::analysis::AccuracyMeasure;
use crate::study::sweep::SweepRow;

mod cells;
mod checks;
mod damping_target;

pub use cells::{Cell, Compare, cells, compare, dynamic_error, fmt_axis, fmt_m, row_label};
pub use checks::{
    check_all, check_all_with, combined_sides, fast_mass_spring_damping, interpolate_iterations, more_work_less_error,
    projective_more_precise, xpbd_less_precise,
};
pub use damping_target::{
    DAMPING_TARGET_TOLERANCE, DampingTarget, DampingTargetRow, UNDAMPED_TOLERANCE, damping_targets,
};

/// A larger error must be at least this many times the smaller to count as clearly larger.
pub const CLEAR_RATIO: f64 = 1.5;
/// Shape errors closer than this are the same (m): a micrometre on a metre-long rope.
pub const RESOLUTION_M: f64 = 1e-6;
/// "Little error": at most this much (m) above backward Euler's error in the same cell,
/// 0.1 % of the default rope's span.
pub const LITTLE_ERROR_M: f64 = 1e-3;
/// Energy lost per oscillation must differ by more than this fraction to count.
pub const DAMPING_MARGIN: f64 = 0.02;
/// Relative dynamic errors (period, first Ek peak, damping) closer than this are the same.
pub const DYNAMICS_MARGIN: f64 = 0.02;
/// A check is supported when at least this fraction of its comparisons agree.
pub const SUPPORT_FRACTION: f64 = 0.75;
/// A check is not supported when at most this fraction of its comparisons agree.
pub const REJECT_FRACTION: f64 = 0.25;

/// The implicit methods of the study (backward Euler and the Projective Dynamics family):
/// the study's plain methods of the implicit and local/global families, built-in or
/// registered ([`Methods::study_family`](crate::Methods::study_family)).
pub const IMPLICIT: &[Family] = &[Family::Implicit, Family::LocalGlobal];
/// The Projective Dynamics family: the study's local/global methods.
pub const PROJECTIVE: &[Family] = &[Family::LocalGlobal];
/// The position-based family: the study's position-based methods.
pub const POSITION_BASED: &[Family] = &[Family::PositionBased];

/// What the numbers say about one claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// At least [`SUPPORT_FRACTION`] of the comparisons agree.
    Supported,
    /// At most [`REJECT_FRACTION`] of the comparisons agree.
    NotSupported,
    /// In between, or the checks of a conclusion disagree.
    Mixed,
    /// The sweep holds no comparison for the claim (e.g. a one-row sweep).
    Untested,
}

impl Verdict {
    /// `supported`, `not supported`, `mixed` or `not tested`.
    pub fn label(self) -> &'static str {
        match self {
            Verdict::Supported => "supported",
            Verdict::NotSupported => "not supported",
            Verdict::Mixed => "mixed",
            Verdict::Untested => "not tested",
        }
    }

    /// The verdict of `agree` agreeing comparisons out of `agree + disagree`.
    pub fn from_counts(agree: usize, disagree: usize) -> Self {
        let n = agree + disagree;
        if n == 0 {
            return Verdict::Untested;
        }
        let f = agree as f64 / n as f64;
        if f >= SUPPORT_FRACTION {
            Verdict::Supported
        } else if f <= REJECT_FRACTION {
            Verdict::NotSupported
        } else {
            Verdict::Mixed
        }
    }

    /// The verdict of a conclusion from those of its checks (untested ones ignored).
    pub fn combine(verdicts: impl IntoIterator<Item = Verdict>) -> Self {
        let tested: Vec<Verdict> = verdicts.into_iter().filter(|v| *v != Verdict::Untested).collect();
        match tested.first() {
            None => Verdict::Untested,
            Some(&first) if tested.iter().all(|v| *v == first) => first,
            Some(_) => Verdict::Mixed,
        }
    }
}

/// Which column measures static accuracy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StaticMeasure {
    /// `static_bias_max_m`: the method's quasi-static fixed point against the exact equilibrium.
    StaticBias,
    /// `error_max_m`: the final (rest) shape against the exact equilibrium.
    ErrorVsExact,
    /// `error_vs_study_base_max_m`: the final shape against the study's base solution.
    ErrorVsStudyBase,
}

impl StaticMeasure {
    /// Every measure, the default first.
    pub const ALL: [StaticMeasure; 3] =
        [StaticMeasure::StaticBias, StaticMeasure::ErrorVsExact, StaticMeasure::ErrorVsStudyBase];

    /// The column of `sweep.csv` it reads.
    pub fn column(self) -> &'static str {
        match self {
            StaticMeasure::StaticBias => "static_bias_max_m",
            StaticMeasure::ErrorVsExact => "error_max_m",
            StaticMeasure::ErrorVsStudyBase => "error_vs_study_base_max_m",
        }
    }

    /// A short name for sentences, the [`AccuracyMeasure`]'s human name where it is one:
    /// `static bias`, `final error`, `final error against the study's base solution`.
    pub fn describe(self) -> &'static str {
        match self {
            StaticMeasure::StaticBias => AccuracyMeasure::Static.name(),
            StaticMeasure::ErrorVsExact => AccuracyMeasure::Final.name(),
            StaticMeasure::ErrorVsStudyBase => "final error against the study's base solution",
        }
    }

    /// The accuracy measure it is, if one ([`StaticMeasure::ErrorVsStudyBase`] is the final
    /// error against another shape).
    pub fn accuracy(self) -> Option<AccuracyMeasure> {
        match self {
            StaticMeasure::StaticBias => Some(AccuracyMeasure::Static),
            StaticMeasure::ErrorVsExact => Some(AccuracyMeasure::Final),
            StaticMeasure::ErrorVsStudyBase => None,
        }
    }

    /// What it measures, in one clause.
    pub fn explain(self) -> &'static str {
        match self {
            StaticMeasure::StaticBias => {
                "the method's own rest shape, its step repeated with zero velocity until nothing moves, against \
                 the exact equilibrium: free of leftover motion"
            }
            StaticMeasure::ErrorVsExact => "the shape at the end of the run against the exact equilibrium",
            StaticMeasure::ErrorVsStudyBase => {
                "the shape at the end of the run against the study's base solution, backward Euler with 5 \
                 iterations at dt = 0.001 s"
            }
        }
    }

    /// The row's error under this measure (m): infinite if the run diverged, `None` if
    /// the cell is empty.
    pub fn value(self, row: &SweepRow) -> Option<f64> {
        if diverged(row) {
            return Some(f64::INFINITY);
        }
        match self {
            StaticMeasure::StaticBias => row.static_bias_max_m,
            StaticMeasure::ErrorVsExact => row.error_max_m,
            StaticMeasure::ErrorVsStudyBase => row.error_vs_study_base_max_m,
        }
    }
}

/// The static bias if any converged row has one, the error against the exact
/// equilibrium otherwise (a sweep run with `--no-static-bias`).
pub fn default_measure(rows: &[SweepRow]) -> StaticMeasure {
    if rows.iter().any(|r| !diverged(r) && r.static_bias_max_m.is_some()) {
        StaticMeasure::StaticBias
    } else {
        StaticMeasure::ErrorVsExact
    }
}

/// One comparison behind a check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evidence {
    /// `Some(true)` agrees with the claim, `Some(false)` disagrees, `None` was not counted
    /// (e.g. both errors below the resolution).
    pub agrees: Option<bool>,
    /// The cell or pair and its numbers.
    pub text: String,
}

/// One claim of a conclusion, tested.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// The claim, in a few words.
    pub claim: String,
    /// How it is decided.
    pub rule: String,
    /// The verdict of the counts.
    pub verdict: Verdict,
    /// Comparisons that agree.
    pub agree: usize,
    /// Comparisons that disagree.
    pub disagree: usize,
    /// Comparisons not counted.
    pub excluded: usize,
    /// Every comparison, disagreements first.
    pub evidence: Vec<Evidence>,
}

impl Check {
    fn new(claim: impl Into<String>, rule: impl Into<String>, mut evidence: Vec<Evidence>) -> Self {
        let agree = evidence.iter().filter(|e| e.agrees == Some(true)).count();
        let disagree = evidence.iter().filter(|e| e.agrees == Some(false)).count();
        let excluded = evidence.len() - agree - disagree;
        evidence.sort_by_key(|e| match e.agrees {
            Some(false) => 0,
            Some(true) => 1,
            None => 2,
        });
        Check {
            claim: claim.into(),
            rule: rule.into(),
            verdict: Verdict::from_counts(agree, disagree),
            agree,
            disagree,
            excluded,
            evidence,
        }
    }

    /// "a of n" (agreeing of decisive comparisons).
    pub fn tally(&self) -> String {
        format!("{} of {}", self.agree, self.agree + self.disagree)
    }
}

/// One conclusion of docs/STUDY.md §6, checked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Conclusion {
    /// Its number in docs/STUDY.md §6.
    pub number: usize,
    /// What the study says.
    pub study: &'static str,
    /// The static measure the checks used (`None` when none is involved).
    pub measure: Option<StaticMeasure>,
    /// Combined verdict of the checks.
    pub verdict: Verdict,
    /// The claims, tested.
    pub checks: Vec<Check>,
    /// One sentence why.
    pub why: String,
}

impl Conclusion {
    fn new(
        number: usize,
        study: &'static str,
        measure: Option<StaticMeasure>,
        checks: Vec<Check>,
        why: String,
    ) -> Self {
        let verdict = Verdict::combine(checks.iter().map(|c| c.verdict));
        Conclusion { number, study, measure, verdict, checks, why }
    }
}

/// The study's words, docs/STUDY.md §6.
pub const STUDY_CONCLUSIONS: [&str; 5] = [
    "In general, more work by the system (iterations, smaller dt) means less error.",
    "XPBD is not as precise; adding iterations may not make it converge.",
    "Projective Dynamics reaches higher precision. Fast mass-spring is limited; ADMM is good.",
    "Fast mass-spring: fewer iterations → more damping.",
    "XPBD has good dynamic behaviour but more error. Fast mass-spring, derived directly from implicit Euler, \
     reaches the solution with little error. ADMM combines the good sides of both.",
];

/// Did the run diverge?
pub fn diverged(row: &SweepRow) -> bool {
    row.outcome == crate::OutcomeKind::Diverged
}
