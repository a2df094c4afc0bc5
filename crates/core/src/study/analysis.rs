//! Analysis of finished tables that the CLI, its charts and Python share.
//!
//! Accuracy is measured three ways ([`AccuracyMeasure`], docs/accuracy.md); everything that
//! ranks runs by accuracy (the cost–accuracy charts, their Pareto fronts, "fastest to a
//! given accuracy", the conclusions) reads one of them and says which.

use serde::{Deserialize, Serialize};

use crate::run::OutcomeKind;
use crate::study::sweep::SweepRow;

/// One of the three ways a sweep row's accuracy is measured (m), each a column of
/// `sweep.csv`:
/// - [`AccuracyMeasure::Static`], the **static bias** `static_bias_max_m`: the method's own
///   rest shape (its step repeated with zero velocity until nothing moves) against the
///   exact equilibrium; what the method converges to, free of leftover motion;
/// - [`AccuracyMeasure::Final`], the **final error** `error_max_m`: the shape at the end
///   of the run (at rest) against the exact equilibrium; leftover swing included, and
///   numerical damping helps it (a method that damps fast is at rest sooner and closer);
/// - [`AccuracyMeasure::Trajectory`], the **trajectory error** `trajectory_error_max_m`:
///   the motion against the reference trajectory over the reference window, max over
///   samples and nodes; numerical damping counts against it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AccuracyMeasure {
    /// `static_bias_max_m`, "static bias".
    Static,
    /// `error_max_m`, "final error".
    Final,
    /// `trajectory_error_max_m`, "trajectory error".
    Trajectory,
}

impl AccuracyMeasure {
    /// The three, in the order charts and reports show them.
    pub const ALL: [AccuracyMeasure; 3] =
        [AccuracyMeasure::Static, AccuracyMeasure::Final, AccuracyMeasure::Trajectory];

    /// The column of `sweep.csv` it reads.
    pub fn column(self) -> &'static str {
        match self {
            AccuracyMeasure::Static => "static_bias_max_m",
            AccuracyMeasure::Final => "error_max_m",
            AccuracyMeasure::Trajectory => "trajectory_error_max_m",
        }
    }

    /// Its human name, for titles and sentences: `static bias`, `final error`,
    /// `trajectory error`.
    pub fn name(self) -> &'static str {
        match self {
            AccuracyMeasure::Static => "static bias",
            AccuracyMeasure::Final => "final error",
            AccuracyMeasure::Trajectory => "trajectory error",
        }
    }

    /// A short word for file names: `static`, `final`, `trajectory`.
    pub fn key(self) -> &'static str {
        match self {
            AccuracyMeasure::Static => "static",
            AccuracyMeasure::Final => "final",
            AccuracyMeasure::Trajectory => "trajectory",
        }
    }

    /// What it measures, in one clause.
    pub fn explain(self) -> &'static str {
        match self {
            AccuracyMeasure::Static => {
                "max distance of the method's own rest shape (its step repeated with zero velocity until nothing moves) to the exact equilibrium"
            }
            AccuracyMeasure::Final => "max distance of the shape at the end of the run to the exact equilibrium",
            AccuracyMeasure::Trajectory => {
                "max distance, over every step of the reference window and every node, of the run's positions to the reference trajectory's at the same time"
            }
        }
    }

    /// The row's value of the measure (m), `None` if its cell is empty.
    pub fn value(self, row: &SweepRow) -> Option<f64> {
        match self {
            AccuracyMeasure::Static => row.static_bias_max_m,
            AccuracyMeasure::Final => row.error_max_m,
            AccuracyMeasure::Trajectory => row.trajectory_error_max_m,
        }
    }

    /// Whether a row may be ranked by this measure (drawn on a Pareto front, named the
    /// fastest to an accuracy): a finite value and a run that delivered what the measure
    /// is about. Final error: the run came to rest (a run still moving at the horizon has
    /// no final shape, a diverged one only its last finite state). Static bias: the run
    /// did not diverge (the bias exists either way, but a method that blows up at this
    /// step is no answer). Trajectory error: the run did not diverge, so its error is over
    /// the whole compared window (a diverged run's is over the time before it blew up), and
    /// it is not the `reference` itself (0 by construction: it is what the others are
    /// compared with).
    pub fn ranks(self, row: &SweepRow) -> bool {
        let usable = match self {
            AccuracyMeasure::Final => row.outcome == OutcomeKind::Rest,
            AccuracyMeasure::Static => row.outcome != OutcomeKind::Diverged,
            AccuracyMeasure::Trajectory => row.outcome != OutcomeKind::Diverged && row.method != "reference",
        };
        usable && self.value(row).is_some_and(f64::is_finite)
    }
}

impl std::fmt::Display for AccuracyMeasure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Which time a cost axis, a Pareto front or a ranking reads: the run's CPU time
/// (`cpu_s`, `cpu_per_simulated_s`: the threads that ran it, [`crate::cpu`]) or its wall
/// time (`wall_s`, `wall_per_simulated_s`). CPU time is the default everywhere: the
/// machine's load does not inflate it, so a front ranked by it is the same on a busy
/// machine as on an idle one; wall time is what a user waits, load included.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CostMeasure {
    /// `cpu_s` / `cpu_per_simulated_s`.
    #[default]
    Cpu,
    /// `wall_s` / `wall_per_simulated_s`.
    Wall,
}

impl CostMeasure {
    /// Both, the default first.
    pub const ALL: [CostMeasure; 2] = [CostMeasure::Cpu, CostMeasure::Wall];

    /// The name `--cost` takes: `cpu` or `wall`.
    pub fn key(self) -> &'static str {
        match self {
            CostMeasure::Cpu => "cpu",
            CostMeasure::Wall => "wall",
        }
    }

    /// The unit of an axis or a column header: `CPU s` or `wall s`.
    pub fn seconds(self) -> &'static str {
        match self {
            CostMeasure::Cpu => "CPU s",
            CostMeasure::Wall => "wall s",
        }
    }

    /// The column of the run's total time: `cpu_s` or `wall_s`.
    pub fn column(self) -> &'static str {
        match self {
            CostMeasure::Cpu => "cpu_s",
            CostMeasure::Wall => "wall_s",
        }
    }

    /// The column of the time per simulated second: `cpu_per_simulated_s` or
    /// `wall_per_simulated_s`.
    pub fn per_simulated_column(self) -> &'static str {
        match self {
            CostMeasure::Cpu => "cpu_per_simulated_s",
            CostMeasure::Wall => "wall_per_simulated_s",
        }
    }

    /// The row's time of the run (s); `None` for CPU time in a table written before
    /// `cpu_s` existed.
    pub fn total(self, row: &SweepRow) -> Option<f64> {
        match self {
            CostMeasure::Cpu => row.cpu_s,
            CostMeasure::Wall => Some(row.wall_s),
        }
    }

    /// The row's time per simulated second (s/s); `None` as for [`Self::total`].
    pub fn per_simulated(self, row: &SweepRow) -> Option<f64> {
        match self {
            CostMeasure::Cpu => row.cpu_per_simulated_s,
            CostMeasure::Wall => Some(row.wall_per_simulated_s),
        }
    }

    /// Refuses a table none of whose rows has this cost (CPU time asked of a table
    /// written before the `cpu_s` column): an error naming the column and the way out,
    /// rather than a chart or ranking with nothing on it.
    pub fn check(self, rows: &[SweepRow]) -> Result<(), crate::Error> {
        if rows.is_empty() || rows.iter().any(|r| self.total(r).is_some()) {
            return Ok(());
        }
        Err(crate::Error::parameter(
            "cost",
            self.key(),
            format!(
                "no row has {} (a table written before the column existed): run the sweep again, or rank by \
                 wall time (--cost wall)",
                self.column()
            ),
        ))
    }

    /// The cost to use for `rows`: `requested` if given (refused, [`Self::check`], when no
    /// row has it); otherwise CPU time, or wall time for a table written before `cpu_s`
    /// existed (no row has it), so that older tables still chart and rank as they did.
    pub fn resolve(requested: Option<CostMeasure>, rows: &[SweepRow]) -> Result<CostMeasure, crate::Error> {
        match requested {
            Some(c) => c.check(rows).map(|()| c),
            None if CostMeasure::Cpu.check(rows).is_ok() => Ok(CostMeasure::Cpu),
            None => Ok(CostMeasure::Wall),
        }
    }
}

impl std::fmt::Display for CostMeasure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

impl std::str::FromStr for CostMeasure {
    type Err = crate::Error;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        CostMeasure::ALL
            .into_iter()
            .find(|c| c.key() == s)
            .ok_or_else(|| crate::Error::parameter("cost", s, "expected cpu or wall"))
    }
}

/// The Pareto front of `rows` under `measure` against `cost` (both minimised; a row's cost
/// must be finite and > 0): of the rows the measure ranks ([`AccuracyMeasure::ranks`]),
/// those no other beats on both. Indices into `rows`, cheapest first.
pub fn accuracy_front(rows: &[&SweepRow], measure: AccuracyMeasure, cost: impl Fn(&SweepRow) -> f64) -> Vec<usize> {
    let candidates: Vec<usize> = (0..rows.len())
        .filter(|&i| measure.ranks(rows[i]) && cost(rows[i]).is_finite() && cost(rows[i]) > 0.0)
        .collect();
    let points: Vec<(f64, f64)> =
        candidates.iter().map(|&i| (cost(rows[i]), measure.value(rows[i]).unwrap_or(f64::INFINITY))).collect();
    pareto_front(&points).into_iter().map(|j| candidates[j]).collect()
}

/// The row of `rows` with the least `cost` whose `measure` is within `tolerance` (m), of
/// those the measure ranks: its index, or `None` when none is.
pub fn fastest_within(
    rows: &[&SweepRow],
    measure: AccuracyMeasure,
    tolerance: f64,
    cost: impl Fn(&SweepRow) -> f64,
) -> Option<usize> {
    let points: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| if measure.ranks(r) { (measure.value(r).unwrap_or(f64::NAN), cost(r)) } else { (f64::NAN, f64::NAN) })
        .collect();
    cheapest_within(&points, tolerance)
}

/// The points no other point beats on both coordinates (both minimised): by increasing
/// cost, each one with less error than every cheaper one. `points` are (cost, error);
/// returns their indices, cheapest first.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| points[a].0.total_cmp(&points[b].0).then(points[a].1.total_cmp(&points[b].1)));
    let mut front = Vec::new();
    let mut best = f64::INFINITY;
    for i in order {
        if points[i].1 < best {
            best = points[i].1;
            front.push(i);
        }
    }
    front
}

/// Which of `points` (error, cost) reaches `tolerance` (error ≤ tolerance) at the least
/// cost: the index, or `None` when none does. Ties go to the earlier point.
pub fn cheapest_within(points: &[(f64, f64)], tolerance: f64) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, &(error, cost)) in points.iter().enumerate() {
        if error.is_finite() && error <= tolerance && cost.is_finite() && best.is_none_or(|b| cost < points[b].1) {
            best = Some(i);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cheapest_within_a_tolerance_ignores_cheaper_inaccurate_points() {
        let p = [(1e-2, 1.0), (5e-4, 3.0), (1e-4, 2.0), (f64::NAN, 0.1), (2e-4, 2.0)];
        assert_eq!(cheapest_within(&p, 1e-3), Some(2));
        assert_eq!(cheapest_within(&p, 1e-5), None);
        assert_eq!(cheapest_within(&p, 1.0), Some(0));
    }

    #[test]
    fn pareto_front_keeps_the_points_nothing_beats_on_both() {
        // (cost, error); (4, 2) is beaten by (4, 1) at the same cost.
        let p = [(1.0, 10.0), (2.0, 5.0), (3.0, 7.0), (4.0, 1.0), (0.5, 20.0), (4.0, 2.0)];
        assert_eq!(pareto_front(&p), vec![4, 0, 1, 3]);
        assert!(pareto_front(&[]).is_empty());
    }
}
