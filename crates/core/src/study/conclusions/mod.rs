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

use std::collections::BTreeMap;

use serde::Serialize;

use crate::method::Family;
use crate::run::custom::Methods;
use crate::study::analysis::AccuracyMeasure;
use crate::study::sweep::SweepRow;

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
/// registered ([`Methods::study_family`]).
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

/// Every conclusion, with the [`default_measure`]; the families ([`IMPLICIT`], …) are
/// those `methods` declare, so a method registered from outside core is compared with
/// the built-in methods of its family.
pub fn check_all(rows: &[SweepRow], methods: &Methods) -> Vec<Conclusion> {
    check_all_with(rows, default_measure(rows), methods)
}

/// Every conclusion, static accuracy read from `measure`, the families from `methods`.
pub fn check_all_with(rows: &[SweepRow], measure: StaticMeasure, methods: &Methods) -> Vec<Conclusion> {
    vec![
        more_work_less_error(rows, measure),
        xpbd_less_precise(rows, measure, methods),
        projective_more_precise(rows, measure, methods),
        fast_mass_spring_damping(rows),
        combined_sides(rows, measure, methods),
    ]
}

// ---------------------------------------------------------------------------------------
// Helpers

/// Did the run diverge?
pub fn diverged(row: &SweepRow) -> bool {
    row.outcome == crate::OutcomeKind::Diverged
}

/// How two errors compare.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compare {
    /// The first is clearly smaller.
    Less,
    /// Neither is clearly smaller.
    Similar,
    /// The first is clearly larger.
    Greater,
}

/// Compares `a` with `b` (non-negative, possibly infinite): clearly different when the
/// larger is at least [`CLEAR_RATIO`] × the smaller and more than `resolution` above it.
pub fn compare(a: f64, b: f64, resolution: f64) -> Compare {
    let clearly_below = |x: f64, y: f64| {
        if x.is_infinite() {
            return false;
        }
        y.is_infinite() || (y >= CLEAR_RATIO * x && y - x > resolution)
    };
    if clearly_below(a, b) {
        Compare::Less
    } else if clearly_below(b, a) {
        Compare::Greater
    } else {
        Compare::Similar
    }
}

/// An error for sentences: `4.06e-4 m`, `0 m`, `diverged`.
pub fn fmt_m(v: f64) -> String {
    if v.is_infinite() {
        "diverged".into()
    } else if v == 0.0 {
        "0 m".into()
    } else {
        format!("{v:.2e} m")
    }
}

fn fmt_rel(v: f64) -> String {
    if v.is_infinite() { "diverged".into() } else { format!("{v:.3}") }
}

/// A stiffness or time step written shortly: 1e3, 1e6, 0.01, 0.001, 1/60, 0.0167
/// ([`crate::model::units::fmt_short`], the one short form of titles, reports and messages).
pub fn fmt_axis(v: f64) -> String {
    crate::model::units::fmt_short(v)
}

/// "xpbd 20 it" or "symplectic-euler".
pub fn row_label(row: &SweepRow) -> String {
    match row.iterations {
        Some(n) => format!("{} {n} it", row.method),
        None => row.method.clone(),
    }
}

/// The rows of one (scene, stiffness, rope size, time step).
#[derive(Debug, Clone)]
pub struct Cell<'a> {
    /// The scene (the `scene` column): rows of different scenes are never compared.
    pub scene: &'a str,
    /// Stiffness (N/m).
    pub stiffness: f64,
    /// Nodes.
    pub nodes: usize,
    /// Time step (s).
    pub time_step: f64,
    /// Its rows, in sweep order.
    pub rows: Vec<&'a SweepRow>,
    label: String,
}

impl<'a> Cell<'a> {
    /// "k=1e3 dt=0.01" (with the rope size when the sweep has several, and the scene
    /// when it has several).
    pub fn label(&self) -> &str {
        &self.label
    }

    /// The rows of `method`, by increasing iteration count.
    pub fn method(&self, method: &str) -> Vec<&'a SweepRow> {
        let mut v: Vec<&SweepRow> = self.rows.iter().copied().filter(|r| r.method == method).collect();
        v.sort_by_key(|r| r.iterations);
        v
    }

    /// The rows of the study's plain methods in any of `families`, as `methods` declare
    /// them ([`Methods::study_family`]: built-in and registered methods with
    /// [`crate::MethodInfo::study`] set; accelerated labels, methods outside the study and
    /// custom methods with a name only are in none).
    pub fn family(&self, families: &[Family], methods: &Methods) -> Vec<&'a SweepRow> {
        let names = methods.study_family(families);
        self.rows.iter().copied().filter(|r| names.contains(&r.method.as_str())).collect()
    }
}

/// The cells of a sweep, in first-appearance order.
pub fn cells(rows: &[SweepRow]) -> Vec<Cell<'_>> {
    let several_sizes = rows.iter().any(|r| r.nodes != rows[0].nodes);
    // Two scenes of the same size (a cloth and a cloth with other ratios) are different
    // cells: a comparison across scenes says nothing about a method.
    let several_scenes = rows.iter().any(|r| r.scene != rows[0].scene);
    let mut out: Vec<Cell> = Vec::new();
    for r in rows {
        match out.iter_mut().find(|c| {
            c.scene == r.scene
                && c.stiffness == r.stiffness_n_per_m
                && c.nodes == r.nodes
                && c.time_step == r.time_step_s
        }) {
            Some(c) => c.rows.push(r),
            None => {
                let mut label = format!("k={} dt={}", fmt_axis(r.stiffness_n_per_m), fmt_axis(r.time_step_s));
                if several_sizes {
                    label += &format!(" n={}", r.nodes);
                }
                if several_scenes {
                    label += &format!(" {}", r.scene);
                }
                out.push(Cell {
                    scene: &r.scene,
                    stiffness: r.stiffness_n_per_m,
                    nodes: r.nodes,
                    time_step: r.time_step_s,
                    rows: vec![r],
                    label,
                })
            }
        }
    }
    out
}

/// The row with the smallest value of `f` (values `None` skipped).
fn best<'a>(rows: &[&'a SweepRow], f: impl Fn(&SweepRow) -> Option<f64>) -> Option<(f64, &'a SweepRow)> {
    rows.iter().filter_map(|r| f(r).map(|v| (v, *r))).min_by(|a, b| a.0.total_cmp(&b.0))
}

/// The dynamic error of a row: the largest of |period error|, |first Ek peak error| and
/// |energy loss per oscillation − the reference's| (all relative). Infinite if the run
/// diverged; `None` when the period or the first peak is not defined.
pub fn dynamic_error(row: &SweepRow) -> Option<f64> {
    if diverged(row) {
        return Some(f64::INFINITY);
    }
    let mut e = row.period_error?.abs().max(row.ek_first_peak_error?.abs());
    if let (Some(l), Some(r)) = (row.energy_loss_per_oscillation, row.energy_loss_per_oscillation_reference) {
        e = e.max((l - r).abs());
    }
    Some(e)
}

/// The methods that disagree most often, "pbd (7), xpbd (2)".
fn worst_methods(evidence: &[(Option<bool>, String)]) -> String {
    let mut count: BTreeMap<&str, usize> = BTreeMap::new();
    for (a, m) in evidence {
        if *a == Some(false) {
            *count.entry(m.as_str()).or_default() += 1;
        }
    }
    let mut v: Vec<(&str, usize)> = count.into_iter().collect();
    v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(b.0)));
    v.iter().take(3).map(|(m, n)| format!("{m} ({n})")).collect::<Vec<_>>().join(", ")
}

// ---------------------------------------------------------------------------------------
// 1. More work → less error.

/// One "more work" pair: `less` and `more` are the errors with less and more work.
fn work_pair(less: Option<f64>, more: Option<f64>) -> (Option<bool>, &'static str) {
    match (less, more) {
        (Some(a), Some(b)) => {
            if a.is_infinite() && b.is_infinite() {
                (None, "both diverged")
            } else if a <= RESOLUTION_M && b <= RESOLUTION_M {
                (None, "both below the resolution")
            } else {
                match compare(b, a, RESOLUTION_M) {
                    Compare::Less => (Some(true), "less error"),
                    Compare::Greater => (Some(false), "more error"),
                    Compare::Similar => (Some(false), "no clear change"),
                }
            }
        }
        _ => (None, "not defined"),
    }
}

/// Conclusion 1: more iterations (same dt) and a smaller dt (same iterations) give
/// clearly less error, pair by pair of neighbouring values. Pairs where both errors are
/// below [`RESOLUTION_M`] are not counted (nothing left to improve); pairs with no clear
/// change count against. The `reference` is left out (its dt only samples the output).
pub fn more_work_less_error(rows: &[SweepRow], measure: StaticMeasure) -> Conclusion {
    let mut by_iter: Vec<(Option<bool>, String, String)> = Vec::new();
    let mut by_dt: Vec<(Option<bool>, String, String)> = Vec::new();
    let mut seen_methods: Vec<&str> = Vec::new();
    for r in rows {
        if r.method != "reference" && !seen_methods.contains(&r.method.as_str()) {
            seen_methods.push(&r.method);
        }
    }
    for cell in cells(rows) {
        for m in &seen_methods {
            let list: Vec<&SweepRow> = cell.method(m).into_iter().filter(|r| r.iterations.is_some()).collect();
            for w in list.windows(2) {
                let (a, b) = (measure.value(w[0]), measure.value(w[1]));
                let (agrees, what) = work_pair(a, b);
                let text = format!(
                    "{m} {}: {} → {} it: {} → {} ({what})",
                    cell.label(),
                    w[0].iterations.unwrap_or(0),
                    w[1].iterations.unwrap_or(0),
                    a.map_or("-".into(), fmt_m),
                    b.map_or("-".into(), fmt_m),
                );
                by_iter.push((agrees, m.to_string(), text));
            }
        }
    }
    // Same scene, method, iterations, stiffness and size; decreasing dt.
    let mut groups: Vec<Vec<&SweepRow>> = Vec::new();
    for r in rows.iter().filter(|r| r.method != "reference") {
        match groups.iter_mut().find(|g| {
            g[0].scene == r.scene
                && g[0].method == r.method
                && g[0].iterations == r.iterations
                && g[0].stiffness_n_per_m == r.stiffness_n_per_m
                && g[0].nodes == r.nodes
        }) {
            Some(g) => g.push(r),
            None => groups.push(vec![r]),
        }
    }
    let several_scenes = rows.iter().any(|r| r.scene != rows[0].scene);
    for g in &mut groups {
        g.sort_by(|a, b| b.time_step_s.total_cmp(&a.time_step_s));
        for w in g.windows(2) {
            let (a, b) = (measure.value(w[0]), measure.value(w[1]));
            let (agrees, what) = work_pair(a, b);
            let text = format!(
                "{} k={}{}: dt {} → {}: {} → {} ({what})",
                row_label(w[0]),
                fmt_axis(w[0].stiffness_n_per_m),
                if several_scenes { format!(" {}", w[0].scene) } else { String::new() },
                fmt_axis(w[0].time_step_s),
                fmt_axis(w[1].time_step_s),
                a.map_or("-".into(), fmt_m),
                b.map_or("-".into(), fmt_m),
            );
            by_dt.push((agrees, w[0].method.clone(), text));
        }
    }
    let rule = format!(
        "neighbouring pairs; agrees when {} falls clearly (×{CLEAR_RATIO} and > {RESOLUTION_M:e} m); \
         no clear change counts against; both below {RESOLUTION_M:e} m not counted",
        measure.column()
    );
    let check = |claim: &str, v: &[(Option<bool>, String, String)]| {
        Check::new(claim, rule.clone(), v.iter().map(|(a, _, t)| Evidence { agrees: *a, text: t.clone() }).collect())
    };
    let a = check("more iterations (same dt) → less error", &by_iter);
    let b = check("smaller dt (same iterations) → less error", &by_dt);
    let all: Vec<(Option<bool>, String)> = by_iter.iter().chain(&by_dt).map(|(a, m, _)| (*a, m.clone())).collect();
    let worst = worst_methods(&all);
    let why = if a.verdict == Verdict::Untested && b.verdict == Verdict::Untested {
        "The sweep has no pair of rows that differ only in iterations or time step.".to_string()
    } else {
        format!(
            "On the {}, more iterations clearly lowered the error in {} pairs and a smaller dt in {}{}.",
            measure.describe(),
            a.tally(),
            b.tally(),
            if worst.is_empty() { String::new() } else { format!("; the exceptions are mostly {worst}") }
        )
    };
    Conclusion::new(1, STUDY_CONCLUSIONS[0], Some(measure), vec![a, b], why)
}

// ---------------------------------------------------------------------------------------
// 2. XPBD is not as precise; more iterations may not make it converge.

/// Conclusion 2: in each cell, XPBD's best error is clearly above the best of the
/// implicit methods ([`IMPLICIT`]); and at its highest iteration count XPBD is still
/// clearly above it (more iterations did not reach the implicit precision).
pub fn xpbd_less_precise(rows: &[SweepRow], measure: StaticMeasure, methods: &Methods) -> Conclusion {
    let a = xpbd_vs_implicit(rows, measure, methods);
    let mut ev = Vec::new();
    let mut example: Option<(f64, String)> = None;
    for cell in cells(rows) {
        let x = cell.method("xpbd");
        if x.len() < 2 {
            continue;
        }
        let Some((i, ir)) = best(&cell.family(IMPLICIT, methods), |r| measure.value(r)) else { continue };
        let top = x[x.len() - 1];
        let Some(t) = measure.value(top) else { continue };
        let series: Vec<String> = x
            .iter()
            .map(|r| format!("{}: {}", r.iterations.unwrap_or(0), measure.value(r).map_or("-".into(), fmt_m)))
            .collect();
        let c = compare(t, i, RESOLUTION_M);
        let agrees = c == Compare::Greater;
        if agrees && t.is_finite() && i > 0.0 {
            let ratio = t / i;
            if example.as_ref().is_none_or(|(r, _)| ratio > *r) {
                example = Some((
                    ratio,
                    format!("{}: {} at {} it vs {}", cell.label(), fmt_m(t), top.iterations.unwrap_or(0), fmt_m(i)),
                ));
            }
        }
        ev.push(Evidence {
            agrees: Some(agrees),
            text: format!(
                "{}: xpbd {} vs implicit best {} ({}){}",
                cell.label(),
                series.join(", "),
                fmt_m(i),
                row_label(ir),
                if agrees { "" } else { " — reached it" }
            ),
        });
    }
    let b = Check::new(
        "at its highest iteration count XPBD is still clearly less precise",
        format!("per cell with ≥ 2 XPBD counts: {} of XPBD's highest count vs the implicit best", measure.column()),
        ev,
    );
    let why = if a.verdict == Verdict::Untested {
        "The sweep has no cell with both XPBD and an implicit method.".to_string()
    } else {
        format!(
            "XPBD's best {} was clearly above the implicit methods' best in {} cells, and at its highest \
             iteration count still above it in {}{}.",
            measure.describe(),
            a.tally(),
            b.tally(),
            example.map_or(String::new(), |(_, e)| format!(" (largest gap {e})"))
        )
    };
    Conclusion::new(2, STUDY_CONCLUSIONS[1], Some(measure), vec![a, b], why)
}

fn xpbd_vs_implicit(rows: &[SweepRow], measure: StaticMeasure, methods: &Methods) -> Check {
    let mut ev = Vec::new();
    for cell in cells(rows) {
        let (Some((x, xr)), Some((i, ir))) = (
            best(&cell.method("xpbd"), |r| measure.value(r)),
            best(&cell.family(IMPLICIT, methods), |r| measure.value(r)),
        ) else {
            continue;
        };
        let c = compare(x, i, RESOLUTION_M);
        ev.push(Evidence {
            agrees: Some(c == Compare::Greater),
            text: format!(
                "{}: xpbd best {} ({}) vs implicit best {} ({}){}",
                cell.label(),
                fmt_m(x),
                row_label(xr),
                fmt_m(i),
                row_label(ir),
                match c {
                    Compare::Greater => "",
                    Compare::Similar => " — as precise",
                    Compare::Less => " — more precise",
                }
            ),
        });
    }
    Check::new(
        "XPBD is less precise than the implicit methods",
        format!(
            "per cell: smallest {} over XPBD's counts vs over backward Euler, fast mass-spring and ADMM; \
             agrees when clearly larger",
            measure.column()
        ),
        ev,
    )
}

// ---------------------------------------------------------------------------------------
// 3. Projective Dynamics reaches higher precision; fast mass-spring limited, ADMM good.

/// Log-log interpolation of `(iterations, error)` points at `n`; `None` outside their
/// range or if a bracketing error is infinite. Errors are floored at 1e-300 for the log.
pub fn interpolate_iterations(points: &[(usize, f64)], n: usize) -> Option<f64> {
    let mut p: Vec<(usize, f64)> = points.to_vec();
    p.sort_by_key(|x| x.0);
    if let Some(&(_, e)) = p.iter().find(|x| x.0 == n) {
        return Some(e);
    }
    let w = p.windows(2).find(|w| w[0].0 < n && n < w[1].0)?;
    let ((n0, e0), (n1, e1)) = (w[0], w[1]);
    if !(e0.is_finite() && e1.is_finite()) {
        return None;
    }
    let (l0, l1) = ((e0.max(1e-300)).ln(), (e1.max(1e-300)).ln());
    let t = ((n as f64).ln() - (n0 as f64).ln()) / ((n1 as f64).ln() - (n0 as f64).ln());
    Some((l0 + t * (l1 - l0)).exp())
}

/// Conclusion 3: in each cell the best of the Projective Dynamics family ([`PROJECTIVE`])
/// is clearly more precise than the best position-based row ([`POSITION_BASED`]); and
/// ADMM is clearly more precise than fast mass-spring at the same iteration count (fast
/// mass-spring's error interpolated log-log between its counts).
pub fn projective_more_precise(rows: &[SweepRow], measure: StaticMeasure, methods: &Methods) -> Conclusion {
    let mut ev_a = Vec::new();
    let mut ev_b = Vec::new();
    for cell in cells(rows) {
        if let (Some((p, pr)), Some((q, qr))) = (
            best(&cell.family(PROJECTIVE, methods), |r| measure.value(r)),
            best(&cell.family(POSITION_BASED, methods), |r| measure.value(r)),
        ) {
            let c = compare(p, q, RESOLUTION_M);
            ev_a.push(Evidence {
                agrees: Some(c == Compare::Less),
                text: format!(
                    "{}: projective best {} ({}) vs position-based best {} ({}){}",
                    cell.label(),
                    fmt_m(p),
                    row_label(pr),
                    fmt_m(q),
                    row_label(qr),
                    match c {
                        Compare::Less => "",
                        Compare::Similar => " — no more precise",
                        Compare::Greater => " — less precise",
                    }
                ),
            });
        }
        let fms: Vec<(usize, f64)> =
            cell.method("fast-mass-spring").iter().filter_map(|r| Some((r.iterations?, measure.value(r)?))).collect();
        if fms.is_empty() {
            continue;
        }
        for admm in cell.method("admm-pd") {
            let (Some(n), Some(a)) = (admm.iterations, measure.value(admm)) else { continue };
            let Some(f) = interpolate_iterations(&fms, n) else {
                ev_b.push(Evidence {
                    agrees: None,
                    text: format!("{}: admm-pd {n} it outside fast mass-spring's counts", cell.label()),
                });
                continue;
            };
            let c = compare(a, f, RESOLUTION_M);
            ev_b.push(Evidence {
                agrees: Some(c == Compare::Less),
                text: format!(
                    "{}, {n} it: admm-pd {} vs fast-mass-spring {}{}",
                    cell.label(),
                    fmt_m(a),
                    fmt_m(f),
                    match c {
                        Compare::Less => "",
                        Compare::Similar => " — no better",
                        Compare::Greater => " — worse",
                    }
                ),
            });
        }
    }
    let a = Check::new(
        "Projective Dynamics is more precise than position-based methods",
        format!("per cell: smallest {} over fast mass-spring and ADMM vs over XPBD and PBD", measure.column()),
        ev_a,
    );
    let b = Check::new(
        "ADMM is more precise than fast mass-spring at the same iteration count",
        format!(
            "per ADMM row: its {} vs fast mass-spring's in the same cell, interpolated log-log to the same count",
            measure.column()
        ),
        ev_b,
    );
    let why = if a.verdict == Verdict::Untested && b.verdict == Verdict::Untested {
        "The sweep lacks the Projective Dynamics methods or the methods they are compared with.".to_string()
    } else {
        format!(
            "By the {}, the Projective Dynamics family was clearly more precise than the position-based methods \
             in {} cells; ADMM beat fast mass-spring at equal iterations in {} comparisons{}.",
            measure.describe(),
            a.tally(),
            b.tally(),
            if b.verdict == Verdict::NotSupported {
                " — per iteration they reach the same precision, so fast mass-spring is not the limited one here"
            } else {
                ""
            }
        ) + if measure == StaticMeasure::StaticBias && b.verdict != Verdict::Untested {
            // tests/warm_start.rs: from xₙ + dt·vₙ every study row's bias is ≤ 3e-14 m.
            " Their static bias is their first iterate's, not the methods': the sweep starts them at the \
             inertial prediction y, which carries dt²·g; from x_n + dt·v_n (warm_start=extrapolated, Liu et \
             al. 2013) both keep the exact equilibrium at any iteration count."
        } else {
            ""
        }
    };
    Conclusion::new(3, STUDY_CONCLUSIONS[2], Some(measure), vec![a, b], why)
}

// ---------------------------------------------------------------------------------------
// 4. Fast mass-spring: fewer iterations → more damping.

/// Conclusion 4: for fast mass-spring in each cell, neighbouring iteration counts (fewer,
/// more): `energy_loss_per_oscillation` is larger by more than [`DAMPING_MARGIN`] with
/// fewer iterations. Only rows that oscillated (an Ek period is defined) and did not
/// diverge are compared; no clear change counts against.
pub fn fast_mass_spring_damping(rows: &[SweepRow]) -> Conclusion {
    let mut ev = Vec::new();
    for cell in cells(rows) {
        let list = cell.method("fast-mass-spring");
        for w in list.windows(2) {
            let (few, many) = (w[0], w[1]);
            let loss = |r: &SweepRow| {
                if diverged(r) || r.ek_period_s.is_none() { None } else { r.energy_loss_per_oscillation }
            };
            let label =
                format!("{}: {} → {} it", cell.label(), few.iterations.unwrap_or(0), many.iterations.unwrap_or(0));
            let (Some(a), Some(b)) = (loss(few), loss(many)) else {
                ev.push(Evidence { agrees: None, text: format!("{label}: no oscillation to measure") });
                continue;
            };
            let agrees = a > b + DAMPING_MARGIN;
            let what = if agrees {
                "fewer damp more"
            } else if a < b - DAMPING_MARGIN {
                "fewer damp less"
            } else {
                "no clear change"
            };
            ev.push(Evidence {
                agrees: Some(agrees),
                text: format!("{label}: energy lost per oscillation {a:.3} → {b:.3} ({what})"),
            });
        }
    }
    let check = Check::new(
        "fewer iterations → more energy lost per oscillation",
        format!(
            "neighbouring fast mass-spring counts per cell, rows that oscillated; agrees when the loss with fewer \
             iterations is > {DAMPING_MARGIN} larger"
        ),
        ev,
    );
    let why = if check.verdict == Verdict::Untested {
        "The sweep has no cell with two fast mass-spring iteration counts that both oscillated.".to_string()
    } else {
        let less = check.evidence.iter().filter(|e| e.text.ends_with("(fewer damp less)")).count();
        let same = check.evidence.iter().filter(|e| e.text.ends_with("(no clear change)")).count();
        format!(
            "Fewer iterations lost clearly more energy per oscillation in {} pairs, clearly less in {less} and about \
             the same in {same}.",
            check.tally()
        )
    };
    Conclusion::new(4, STUDY_CONCLUSIONS[3], None, vec![check], why)
}

// ---------------------------------------------------------------------------------------
// 5. XPBD good dynamics, more error; fast mass-spring reaches the implicit solution;
//    ADMM combines both.

/// Conclusion 5, in four checks per cell: (a) XPBD's best [`dynamic_error`] is not
/// clearly worse than the implicit methods' best; (b) XPBD's static error is clearly
/// larger (as in conclusion 2); (c) fast mass-spring at its highest count is within
/// [`LITTLE_ERROR_M`] of backward Euler's best error; (d) ADMM does both: within
/// [`LITTLE_ERROR_M`] of backward Euler at its highest count and its best dynamic error
/// not clearly worse than XPBD's.
pub fn combined_sides(rows: &[SweepRow], measure: StaticMeasure, methods: &Methods) -> Conclusion {
    let mut ev_a = Vec::new();
    let mut ev_c = Vec::new();
    let mut ev_d = Vec::new();
    for cell in cells(rows) {
        let xpbd = cell.method("xpbd");
        let xd = best(&xpbd, dynamic_error);
        if let (Some((x, xr)), Some((i, ir))) = (xd, best(&cell.family(IMPLICIT, methods), dynamic_error)) {
            let c = compare(x, i, DYNAMICS_MARGIN);
            ev_a.push(Evidence {
                agrees: Some(c != Compare::Greater),
                text: format!(
                    "{}: dynamic error xpbd {} ({}) vs implicit best {} ({})",
                    cell.label(),
                    fmt_rel(x),
                    row_label(xr),
                    fmt_rel(i),
                    row_label(ir)
                ),
            });
        }
        let be = best(&cell.method("backward-euler"), |r| measure.value(r));
        let within = |r: &SweepRow, be: f64| measure.value(r).map(|e| e.is_finite() && e <= be + LITTLE_ERROR_M);
        if let (Some(fms), Some((b, _))) = (cell.method("fast-mass-spring").last().copied(), be)
            && b.is_finite()
            && let Some(ok) = within(fms, b)
        {
            ev_c.push(Evidence {
                agrees: Some(ok),
                text: format!(
                    "{}: {} {} vs backward Euler best {}",
                    cell.label(),
                    row_label(fms),
                    measure.value(fms).map_or("-".into(), fmt_m),
                    fmt_m(b)
                ),
            });
        }
        let admm = cell.method("admm-pd");
        if let (Some(top), Some((b, _))) = (admm.last().copied(), be)
            && b.is_finite()
            && let Some(static_ok) = within(top, b)
        {
            let ad = best(&admm, dynamic_error);
            let (agrees, dyn_text) = match (ad, xd) {
                (Some((a, _)), Some((x, _))) => {
                    let dyn_ok = compare(a, x, DYNAMICS_MARGIN) != Compare::Greater;
                    (Some(static_ok && dyn_ok), format!("dynamic error {} vs xpbd {}", fmt_rel(a), fmt_rel(x)))
                }
                _ => (None, "dynamic error not defined".to_string()),
            };
            ev_d.push(Evidence {
                agrees,
                text: format!(
                    "{}: {} {} vs backward Euler {}; {dyn_text}",
                    cell.label(),
                    row_label(top),
                    measure.value(top).map_or("-".into(), fmt_m),
                    fmt_m(b)
                ),
            });
        }
    }
    let a = Check::new(
        "XPBD's dynamics are as good as the implicit methods'",
        format!(
            "per cell: smallest dynamic error (max of |period error|, |first Ek peak error|, |loss − reference loss|) \
             of XPBD vs the implicit methods; agrees unless clearly larger (×{CLEAR_RATIO} and > {DYNAMICS_MARGIN})"
        ),
        ev_a,
    );
    let b = xpbd_vs_implicit(rows, measure, methods);
    let c = Check::new(
        "fast mass-spring reaches the implicit solution with little error",
        format!(
            "per cell: {} of fast mass-spring's highest count ≤ backward Euler's best + {LITTLE_ERROR_M:e} m",
            measure.column()
        ),
        ev_c,
    );
    let d = Check::new(
        format!("ADMM combines both: little {} and XPBD-like dynamics", measure.describe()),
        format!(
            "per cell: ADMM's highest count within {LITTLE_ERROR_M:e} m of backward Euler and its best dynamic error \
             not clearly above XPBD's"
        ),
        ev_d,
    );
    let why = format!(
        "XPBD's dynamic error (period, first Ek peak, energy loss) matched the implicit methods' in {} cells and its \
         {} was clearly larger in {}; fast mass-spring came within {} mm of backward Euler's {} in {} cells, ADMM \
         did that with XPBD-like dynamics in {}.",
        a.tally(),
        measure.describe(),
        b.tally(),
        LITTLE_ERROR_M * 1e3,
        measure.describe(),
        c.tally(),
        d.tally()
    );
    Conclusion::new(5, STUDY_CONCLUSIONS[4], Some(measure), vec![a, b, c, d], why)
}

/// A method meets a damping target when its measured ζ₁ is within this fraction of it.
pub const DAMPING_TARGET_TOLERANCE: f64 = 0.1;
/// For an undamped scene (target 0) a method meets it when |ζ₁| is at most this: a tenth
/// of the lightest damping the `damping` preset asks for (ζ₁ = 1 %).
pub const UNDAMPED_TOLERANCE: f64 = 1e-3;

/// Which runs of one (method, iterations) meet the damping target of one scene and
/// stiffness.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DampingTargetRow {
    /// "xpbd 20 it" or "symplectic-euler".
    pub label: String,
    /// Time steps (s) at which the measured ζ₁ is within the tolerance.
    pub meets: Vec<f64>,
    /// Time steps with the measured ζ₁ outside it, and the value.
    pub misses: Vec<(f64, f64)>,
    /// Time steps with no measured ζ₁ (diverged, over-damped).
    pub unmeasured: Vec<f64>,
}

/// The damping-target verdict of one (scene, stiffness): which methods give the damping
/// the scene asks for, within [`DAMPING_TARGET_TOLERANCE`] (or [`UNDAMPED_TOLERANCE`] for
/// an undamped scene), at which time steps.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DampingTarget {
    /// The scene (`scene` column).
    pub scene: String,
    /// Stiffness (N/m).
    pub stiffness: f64,
    /// The target ζ₁ (1).
    pub target: f64,
    /// One entry per (method, iterations), in sweep order.
    pub rows: Vec<DampingTargetRow>,
}

impl DampingTarget {
    /// Whether a measured ζ₁ meets `target`.
    pub fn meets(target: f64, measured: f64) -> bool {
        if target > 0.0 {
            (measured - target).abs() <= DAMPING_TARGET_TOLERANCE * target
        } else {
            measured.abs() <= UNDAMPED_TOLERANCE
        }
    }

    /// One sentence: "target ζ₁ = 0.01: met by reference (dt 0.1, 0.01, 0.001), …; by none at …".
    pub fn sentence(&self) -> String {
        let met: Vec<String> = self
            .rows
            .iter()
            .filter(|r| !r.meets.is_empty())
            .map(|r| {
                format!("{} (dt {})", r.label, r.meets.iter().map(|&d| fmt_axis(d)).collect::<Vec<_>>().join(", "))
            })
            .collect();
        let rule = if self.target > 0.0 {
            format!("within {:.0} % of ζ₁ = {:.4}", DAMPING_TARGET_TOLERANCE * 100.0, self.target)
        } else {
            format!("undamped scene, |ζ₁| ≤ {UNDAMPED_TOLERANCE}")
        };
        if met.is_empty() {
            format!("{rule}: no method meets it at any time step")
        } else {
            format!("{rule}: met by {}", met.join("; "))
        }
    }
}

/// The damping-target verdicts of a sweep: one per (scene, stiffness) whose rows have a
/// target (`damping_ratio_target_mode1`), in first-appearance order; empty for a table
/// without the modal columns.
pub fn damping_targets(rows: &[SweepRow]) -> Vec<DampingTarget> {
    let mut out: Vec<DampingTarget> = Vec::new();
    for r in rows {
        let Some(target) = r.damping_ratio_target_mode1 else { continue };
        let i = match out.iter().position(|t| t.scene == r.scene && t.stiffness == r.stiffness_n_per_m) {
            Some(i) => i,
            None => {
                out.push(DampingTarget {
                    scene: r.scene.clone(),
                    stiffness: r.stiffness_n_per_m,
                    target,
                    rows: Vec::new(),
                });
                out.len() - 1
            }
        };
        let label = row_label(r);
        let entry = match out[i].rows.iter().position(|e| e.label == label) {
            Some(j) => &mut out[i].rows[j],
            None => {
                out[i].rows.push(DampingTargetRow {
                    label,
                    meets: Vec::new(),
                    misses: Vec::new(),
                    unmeasured: Vec::new(),
                });
                out[i].rows.last_mut().expect("just pushed")
            }
        };
        match r.damping_ratio_mode1 {
            Some(z) if DampingTarget::meets(target, z) => entry.meets.push(r.time_step_s),
            Some(z) => entry.misses.push((r.time_step_s, z)),
            None => entry.unmeasured.push(r.time_step_s),
        }
    }
    out
}
