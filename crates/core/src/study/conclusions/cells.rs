//! The cells of a sweep (rows of one scene, stiffness, rope size and time step) and the
//! helpers every check uses: clear differences, the dynamic error, sentence formatting.

use std::collections::BTreeMap;

use crate::run::custom::Methods;
use crate::study::sweep::SweepRow;

use super::{CLEAR_RATIO, diverged};
use crate::method::Family;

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

pub(super) fn fmt_rel(v: f64) -> String {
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
pub(super) fn best<'a>(rows: &[&'a SweepRow], f: impl Fn(&SweepRow) -> Option<f64>) -> Option<(f64, &'a SweepRow)> {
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
pub(super) fn worst_methods(evidence: &[(Option<bool>, String)]) -> String {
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
