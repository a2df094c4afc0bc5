//! Running a plan: one cell ([`run_cell`]), a whole plan on a rayon pool ([`run_plan`],
//! [`LocalRun`]) and the one-call [`sweep`].

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};

use crate::error::Error;
use crate::model::scene::AnyScene;
use crate::run::Limits;
use crate::run::custom::Methods;

use super::compute::compute_context;
use super::context::PreparedContext;
use super::grid::{Cell, SweepGrid};
use super::measure::run_cell_timed;
use super::plan::SweepPlan;
use super::row::SweepRow;
use super::timing::retime_short_rows;

/// Runs one cell against its (prepared) context: the cell's row, its method one of
/// `methods`.
pub fn run_cell(ctx: &PreparedContext, cell: &Cell, methods: &Methods) -> Result<SweepRow, Error> {
    run_cell_timed(ctx, cell, methods, true)
}

/// How [`run_plan`] runs a plan on this machine.
pub struct LocalRun<'a> {
    /// Worker threads (all cores if `None`).
    pub jobs: Option<usize>,
    /// Cells already done (e.g. a resumed sweep's), by grid index: not run again; an
    /// empty slice means none.
    pub done: &'a [bool],
    /// Once set (e.g. by Ctrl-C), no new context or cell starts; running ones finish.
    pub cancel: Option<&'a AtomicBool>,
    /// Once set, running contexts and cells stop too (within a few steps) and the plan
    /// returns [`Error::Cancelled`] (Python's Ctrl-C); [`crate::Cancel::never`] for none.
    pub abort: crate::Cancel,
    /// Called with each row as its cell finishes, in completion order; a short row
    /// ([`TIMING_BUDGET_S`](super::TIMING_BUDGET_S)) again once every cell has run, re-timed (only its wall
    /// columns differ), so that the last call for a cell carries its final row.
    pub on_row: &'a (dyn Fn(&Cell, &SweepRow) + Sync),
    /// Called with (done, total) after each context and cell.
    pub progress: &'a (dyn Fn(usize, usize) + Sync),
}

/// A cell's index and how its run ended (`None`: not run).
pub(super) type CellOutcome = (usize, Result<Option<SweepRow>, Error>);

/// Runs a plan's cells (but those done) in a rayon pool: each needed context, and a
/// context's cells (costliest first) as soon as it is ready, so that cheap contexts' cells
/// run while a costly context is computed; then the short rows are timed again
/// (`retime_short_rows`). Returns the rows in grid order, `None` for a cell skipped
/// (done, or not started before `cancel`). A context's error wins (the first in context
/// order), then the first cell error in grid order. The plan's methods are taken from
/// `methods` (built for each cell on the pool's threads).
pub fn run_plan(plan: &SweepPlan, local: &LocalRun, methods: &Methods) -> Result<Vec<Option<SweepRow>>, Error> {
    Limits::check_jobs(local.jobs)?;
    if !local.done.is_empty() && local.done.len() != plan.cells.len() {
        return Err(Error::parameter("done", local.done.len(), format!("expected {} cells", plan.cells.len())));
    }
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(j) = local.jobs {
        builder = builder.num_threads(j);
    }
    let pool = builder.build().map_err(|e| Error::parameter("jobs", local.jobs.unwrap_or(0), e.to_string()))?;
    let is_done = |c: usize| local.done.get(c).copied().unwrap_or(false);
    let failed = AtomicBool::new(false);
    let cancelled = || {
        failed.load(Ordering::SeqCst)
            || local.cancel.is_some_and(|c| c.load(Ordering::SeqCst))
            || local.abort.is_cancelled()
    };
    let todo: Vec<usize> = plan.cost_order().into_iter().filter(|&c| !is_done(c)).collect();
    let mut needed = vec![false; plan.contexts.len()];
    for &c in &todo {
        needed[plan.cells[c].context] = true;
    }
    let total = todo.len() + needed.iter().filter(|&&n| n).count();
    let count = AtomicUsize::new(0);
    let tick = || (local.progress)(count.fetch_add(1, Ordering::Relaxed) + 1, total);
    // Cells of each context, costliest first; contexts, likely costliest first (the
    // reference trajectory's cost grows with √k and the scene's size).
    let mut cells_of: Vec<Vec<usize>> = vec![Vec::new(); plan.contexts.len()];
    for &c in &todo {
        cells_of[plan.cells[c].context].push(c);
    }
    let mut context_order: Vec<usize> = (0..plan.contexts.len()).filter(|&i| needed[i]).collect();
    context_order.sort_by(|&a, &b| {
        let (a, b) = (&plan.contexts[a], &plan.contexts[b]);
        (b.stiffness * b.nodes as f64).total_cmp(&(a.stiffness * a.nodes as f64))
    });
    pool.install(|| {
        let contexts: Vec<OnceLock<PreparedContext>> = plan.contexts.iter().map(|_| OnceLock::new()).collect();
        let context_errors: Mutex<Vec<(usize, Error)>> = Mutex::new(Vec::new());
        let finished: Mutex<Vec<CellOutcome>> = Mutex::new(Vec::new());
        // One job per context and per cell, a context's cells spawned once it is ready:
        // the cells of a cheap context run while a costly one (a stiff reference) is
        // still being computed. Run times differ by orders of magnitude, so every cell is
        // its own job; FIFO keeps the costliest first.
        rayon::scope_fifo(|s| {
            for &i in &context_order {
                let (contexts, context_errors, finished, cells_of) = (&contexts, &context_errors, &finished, &cells_of);
                let (cancelled, tick, failed) = (&cancelled, &tick, &failed);
                s.spawn_fifo(move |s| {
                    if cancelled() {
                        return;
                    }
                    let mut spec = plan.contexts[i].clone();
                    spec.settings.cancel = local.abort.clone();
                    match compute_context(&spec).and_then(|c| c.prepare()) {
                        Ok(c) => {
                            let _ = contexts[i].set(c);
                            tick();
                        }
                        Err(e) => {
                            // No new context or cell starts: the sweep fails with this error.
                            failed.store(true, Ordering::SeqCst);
                            context_errors.lock().expect("no panics while held").push((i, e));
                            return;
                        }
                    }
                    for &c in &cells_of[i] {
                        s.spawn_fifo(move |_| {
                            if cancelled() {
                                return;
                            }
                            let cell = &plan.cells[c];
                            let ctx = contexts[i].get().expect("set before its cells are spawned");
                            let r = run_cell_timed(ctx, cell, methods, false);
                            if let Ok(row) = &r {
                                (local.on_row)(cell, row);
                            }
                            tick();
                            finished.lock().expect("no panics while held").push((c, r.map(Some)));
                        });
                    }
                });
            }
        });
        let mut context_errors = context_errors.into_inner().expect("no panics while held");
        context_errors.sort_by_key(|(i, _)| *i);
        if let Some((_, e)) = context_errors.into_iter().next() {
            return Err(e);
        }
        let contexts: Vec<Option<PreparedContext>> = contexts.into_iter().map(OnceLock::into_inner).collect();
        let mut rows = finished.into_inner().expect("no panics while held");
        rows.sort_by_key(|(c, _)| *c);
        let mut out: Vec<Option<SweepRow>> = vec![None; plan.cells.len()];
        for (c, r) in rows {
            out[c] = r?;
        }
        local.abort.check("sweep")?;
        // The re-timed rows are streamed again: a resumed sweep keeps a cell's last line.
        for c in retime_short_rows(plan, &contexts, &mut out, methods, &cancelled)? {
            (local.on_row)(&plan.cells[c], out[c].as_ref().expect("re-timed rows exist"));
        }
        Ok(out)
    })
}

/// Runs the sweep on ropes (the grid's `nodes` axis) or on a given scene, with `jobs`
/// threads (all cores if `None`), calling `progress(done, total)` after each context
/// and row: [`SweepPlan::new`] then [`run_plan`], the grid's methods taken from `methods`.
pub fn sweep(
    grid: &SweepGrid,
    scene: Option<&AnyScene>,
    jobs: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
    methods: &Methods,
) -> Result<Vec<SweepRow>, Error> {
    sweep_cancellable(grid, scene, jobs, progress, methods, &crate::Cancel::never())
}

/// [`sweep`], stopping every running context and cell once `abort` is set (it then
/// returns [`Error::Cancelled`]).
pub fn sweep_cancellable(
    grid: &SweepGrid,
    scene: Option<&AnyScene>,
    jobs: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
    methods: &Methods,
    abort: &crate::Cancel,
) -> Result<Vec<SweepRow>, Error> {
    let plan = SweepPlan::new(grid, scene, methods)?;
    let local = LocalRun { jobs, done: &[], cancel: None, abort: abort.clone(), on_row: &|_, _| {}, progress };
    let rows = run_plan(&plan, &local, methods)?;
    Ok(rows.into_iter().map(|r| r.expect("every cell runs without cancel")).collect())
}
