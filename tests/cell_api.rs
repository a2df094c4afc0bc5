//! The one cell API: a plan's contexts and cells sent through JSON (as to a Dask worker)
//! give the rows of a local sweep; `run_plan` skips done cells and stops on cancel.

use std::sync::Mutex;
use std::sync::atomic::AtomicBool;

use springbench::sweep::{
    Cell, LocalRun, SweepContext, SweepGrid, SweepPlan, SweepRow, compute_context, run_cell, run_plan, sweep,
};

fn grid() -> SweepGrid {
    let mut g = SweepGrid {
        methods: vec!["xpbd".into(), "backward-euler".into(), "reference".into()],
        time_steps: vec![0.01, 0.005],
        stiffnesses: vec![1e3, 1e4],
        horizon: 5.0,
        reference_window: 2.0,
        ..SweepGrid::default()
    };
    g.iterations.retain(|m, _| g.methods.contains(m));
    g
}

fn without_wall(r: &SweepRow) -> SweepRow {
    SweepRow {
        wall_s: 0.0,
        wall_per_step_s: 0.0,
        wall_per_simulated_s: 0.0,
        cpu_s: None,
        cpu_per_simulated_s: None,
        ..r.clone()
    }
}

#[test]
fn cells_and_contexts_through_json_give_the_local_rows() {
    let g = grid();
    let local = sweep(&g, None, Some(2), &|_, _| {}, &springbench::Methods::builtin()).expect("local sweep");
    let plan = SweepPlan::new(&g, None, &springbench::Methods::builtin()).expect("plan");
    assert_eq!(plan.cells.len(), local.len());
    let plan: SweepPlan = serde_json::from_str(&serde_json::to_string(&plan).unwrap()).unwrap();
    let contexts: Vec<String> =
        plan.contexts.iter().map(|s| serde_json::to_string(&compute_context(s).expect("context")).unwrap()).collect();
    for (i, cell) in plan.cells.iter().enumerate() {
        assert_eq!(cell.index, i);
        let ctx: SweepContext = serde_json::from_str(&contexts[cell.context]).expect("context JSON");
        let cell: Cell = serde_json::from_str(&serde_json::to_string(cell).unwrap()).unwrap();
        let row = run_cell(&ctx.prepare().expect("prepare"), &cell, &springbench::Methods::builtin()).expect("row");
        let row: SweepRow = serde_json::from_str(&serde_json::to_string(&row).unwrap()).unwrap();
        assert_eq!(without_wall(&row), without_wall(&local[i]), "cell {i}");
    }
    // A cell run against another context is refused, not silently compared with it.
    let other = plan.cells.iter().find(|c| c.context == 1).expect("a cell of context 1");
    let ctx0: SweepContext = serde_json::from_str(&contexts[0]).unwrap();
    let err = run_cell(&ctx0.prepare().unwrap(), other, &springbench::Methods::builtin())
        .map(|_| ())
        .expect_err("wrong context");
    assert!(err.to_string().contains("cell.context"), "{err}");
}

#[test]
fn run_plan_skips_done_cells_and_stops_on_cancel() {
    let g = grid();
    let plan = SweepPlan::new(&g, None, &springbench::Methods::builtin()).expect("plan");
    let n = plan.cells.len();
    let done: Vec<bool> = (0..n).map(|i| i % 2 == 0).collect();
    let seen = Mutex::new(Vec::new());
    let on_row = |c: &Cell, _: &SweepRow| seen.lock().unwrap().push(c.index);
    let local = LocalRun {
        jobs: Some(2),
        done: &done,
        cancel: None,
        abort: springbench_core::Cancel::never(),
        on_row: &on_row,
        progress: &|_, _| {},
    };
    let rows = run_plan(&plan, &local, &springbench::Methods::builtin()).expect("run");
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.is_some(), !done[i], "cell {i}");
    }
    // Short rows are streamed twice: as they finish and once re-timed (wall columns only).
    let mut seen = seen.into_inner().unwrap();
    seen.sort();
    seen.dedup();
    assert_eq!(seen, (0..n).filter(|i| i % 2 == 1).collect::<Vec<_>>());

    let cancel = AtomicBool::new(true);
    let local = LocalRun {
        jobs: Some(2),
        done: &[],
        cancel: Some(&cancel),
        abort: springbench_core::Cancel::never(),
        on_row: &|_, _| {},
        progress: &|_, _| {},
    };
    assert!(run_plan(&plan, &local, &springbench::Methods::builtin()).expect("run").iter().all(Option::is_none));
    let local = LocalRun {
        jobs: Some(2),
        done: &[true],
        cancel: None,
        abort: springbench_core::Cancel::never(),
        on_row: &|_, _| {},
        progress: &|_, _| {},
    };
    assert!(
        run_plan(&plan, &local, &springbench::Methods::builtin()).is_err(),
        "a done mask of the wrong length is refused"
    );
}
