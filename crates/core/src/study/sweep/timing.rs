//! The timing of rows: a row's run timed again when short ([`TIMING_BUDGET_S`]), a local
//! plan's short rows timed in rounds ([`TIMING_ROUNDS`]). Uses the contexts and the rows
//! (not how a row is measured, `measure.rs`, which uses it).

use rayon::prelude::*;

use crate::error::Error;
use crate::method::MethodOptions;
use crate::model::scene::Scene;
use crate::run::custom::Methods;
use crate::run::run;

use super::context::{Context, Prepared, PreparedContext};
use super::grid::{Cell, CellSettings};
use super::plan::SweepPlan;
use super::row::{SweepRow, Timing};

/// The times of one fresh run of `cell` on its context, construction excluded.
pub(super) fn one_timing(ctx: &PreparedContext, cell: &Cell, methods: &Methods) -> Result<Timing, Error> {
    fn typed<const D: usize>(ctx: &Context<D>, cell: &Cell, methods: &Methods) -> Result<Timing, Error> {
        let options = methods.iteration_options(&cell.method, cell.iterations)?;
        time_once(&ctx.scene, cell, &options, &ctx.settings, methods)
    }
    match &ctx.0 {
        Prepared::Planar(c) => typed(c, cell, methods),
        Prepared::Spatial(c) => typed(c, cell, methods),
    }
}

/// The times of one run of `cell` with a fresh integrator, construction excluded.
pub(super) fn time_once<const D: usize>(
    scene: &Scene<D>,
    cell: &Cell,
    options: &MethodOptions,
    settings: &CellSettings,
    methods: &Methods,
) -> Result<Timing, Error> {
    let mut integrator = methods.build(&cell.method, scene, cell.time_step, options)?;
    let r = run(scene, integrator.as_mut(), None, &settings.run_options())?;
    Ok(Timing { wall_s: r.wall_s, cpu_s: r.cpu_s })
}

/// Rounds of `retime_short_rows`: each short row's repetitions are spread over this
/// many passes through all of them.
pub const TIMING_ROUNDS: usize = 8;

/// Times the short rows of a local plan again, after every cell has run: only short
/// rows running beside each other (on the pool's threads, one row per thread at a time,
/// so no row is timed while sharing the machine with a heavy one) and interleaved — [`TIMING_ROUNDS`] passes over all short rows, each row
/// run a share of its repetitions per pass ([`TIMING_BUDGET_S`] in all, at most
/// [`TIMING_MAX_RUNS`]) — so a slow spell of the machine falls on every row alike rather
/// than on whichever row was being timed; each row keeps its minimum (interference only
/// ever adds time), of its wall and of its CPU time each. Returns the indices of the rows
/// whose times changed.
pub(crate) fn retime_short_rows(
    plan: &SweepPlan,
    contexts: &[Option<PreparedContext>],
    rows: &mut [Option<SweepRow>],
    methods: &Methods,
    cancelled: &dyn Fn() -> bool,
) -> Result<Vec<usize>, Error> {
    // (cell, runs per round, best so far)
    let mut short: Vec<(usize, usize, Timing)> = rows
        .iter()
        .enumerate()
        .filter_map(|(c, r)| r.as_ref().map(|r| (c, r.timing())))
        .filter(|&(c, t)| {
            let cell = &plan.cells[c];
            t.wall_s < TIMING_BUDGET_S && contexts[cell.context].as_ref().is_some_and(|x| !x.has_precomputed(cell))
        })
        .map(|(c, t)| {
            let runs = ((TIMING_BUDGET_S / t.wall_s.max(1e-9)).ceil() as usize).clamp(1, TIMING_MAX_RUNS);
            (c, runs.div_ceil(TIMING_ROUNDS), t)
        })
        .collect();
    for _ in 0..TIMING_ROUNDS {
        if cancelled() {
            break;
        }
        // The rows of a round on the pool's threads, a whole row per task: the default
        // cost, CPU time, counts only the thread that ran a row, and two short rows (a
        // few kB of state each) on two cores do not slow each other measurably.
        short.par_iter_mut().try_for_each(|(c, runs, best)| -> Result<(), Error> {
            let cell = &plan.cells[*c];
            let ctx = contexts[cell.context].as_ref().expect("filtered above");
            for _ in 0..*runs {
                *best = best.min(one_timing(ctx, cell, methods)?);
            }
            Ok(())
        })?;
    }
    let mut changed = Vec::new();
    for (c, _, best) in short {
        let row = rows[c].as_mut().expect("filtered above");
        if best != row.timing() {
            row.set_timing(best);
            changed.push(c);
        }
    }
    Ok(changed)
}

/// A sweep row whose run is shorter than this is timed again (s), the minimum kept.
pub const TIMING_BUDGET_S: f64 = 0.01;
/// At most this many timings of one run.
pub const TIMING_MAX_RUNS: usize = 1000;

/// The wall and CPU time of a row's run when the cell runs alone ([`run_cell`], e.g. on a
/// distributed worker): `first`, the times of the run that made the row, if its wall time
/// is at least [`TIMING_BUDGET_S`]; otherwise the minimum (of each) over repeated runs of the same cell
/// (a fresh integrator each, built outside the timing as in [`run`]), repeated until
/// they total [`TIMING_BUDGET_S`] or number [`TIMING_MAX_RUNS`]. Runs are deterministic,
/// so every repetition does the same work, and interference only ever adds time. A local
/// plan ([`run_plan`]) times its short rows after all cells instead, beside short
/// rows only and interleaved ([`retime_short_rows`]), so that the cost-accuracy front stays the same on
/// a rerun (tests/cost_front.rs). Longer runs are timed once: their noise is a small
/// fraction of them.
pub(super) fn timed_wall<const D: usize>(
    scene: &Scene<D>,
    cell: &Cell,
    options: &MethodOptions,
    settings: &CellSettings,
    methods: &Methods,
    first: Timing,
) -> Result<Timing, Error> {
    let (mut best, mut total, mut runs) = (first, first.wall_s, 1);
    while total < TIMING_BUDGET_S && runs < TIMING_MAX_RUNS {
        let t = time_once(scene, cell, options, settings, methods)?;
        best = best.min(t);
        total += t.wall_s;
        runs += 1;
    }
    Ok(best)
}
