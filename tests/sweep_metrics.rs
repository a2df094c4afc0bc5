//! Sweeps are deterministic (same bytes whatever the thread count), refuse bad grids
//! before running, keep diverged runs as finite rows, and their metrics separate bias
//! from motion: zero static bias for backward Euler, non-zero for PBD and XPBD; the
//! reference row has no period error and no energy loss.

use springbench::metrics::{Peak, mean_period, peaks};
use springbench::sweep::{SweepGrid, SweepRow, sweep};

fn small_grid() -> SweepGrid {
    SweepGrid {
        methods: ["backward-euler", "xpbd", "pbd", "admm-pd", "symplectic-euler", "reference"]
            .map(String::from)
            .to_vec(),
        iterations: [("backward-euler", vec![5]), ("xpbd", vec![20]), ("pbd", vec![20]), ("admm-pd", vec![20])]
            .into_iter()
            .map(|(m, v)| (m.to_string(), v))
            .collect(),
        time_steps: vec![0.01],
        stiffnesses: vec![1e3],
        horizon: 8.0,
        reference_window: 4.0,
        ..SweepGrid::default()
    }
}

/// Rows as CSV-like text without the timing columns (wall and CPU).
fn without_wall(rows: &[SweepRow]) -> Vec<String> {
    rows.iter()
        .map(|r| {
            let mut r = r.clone();
            r.wall_s = 0.0;
            r.wall_per_step_s = 0.0;
            r.wall_per_simulated_s = 0.0;
            (r.cpu_s, r.cpu_per_simulated_s) = (None, None);
            format!("{r:?}")
        })
        .collect()
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let grid = small_grid();
    let a = sweep(&grid, None, Some(1), &|_, _| {}, &springbench::Methods::builtin()).unwrap();
    let b = sweep(&grid, None, Some(2), &|_, _| {}, &springbench::Methods::builtin()).unwrap();
    let c = sweep(&grid, None, Some(2), &|_, _| {}, &springbench::Methods::builtin()).unwrap();
    assert_eq!(without_wall(&a), without_wall(&b));
    assert_eq!(without_wall(&b), without_wall(&c));
    assert_eq!(a.len(), 6);
    assert_eq!(a.iter().map(|r| r.method.as_str()).collect::<Vec<_>>(), grid.methods);
}

#[test]
fn static_bias_separates_methods() {
    let rows = sweep(&small_grid(), None, Some(2), &|_, _| {}, &springbench::Methods::builtin()).unwrap();
    let bias = |m: &str| rows.iter().find(|r| r.method == m).unwrap().static_bias_max_m.unwrap();
    assert!(bias("backward-euler") <= 1e-12, "{}", bias("backward-euler"));
    assert!(bias("xpbd") > 1e-6 && bias("pbd") > 1e-6, "xpbd {} pbd {}", bias("xpbd"), bias("pbd"));
}

#[test]
fn reference_row_has_no_period_error_and_no_energy_loss() {
    let rows = sweep(&small_grid(), None, Some(2), &|_, _| {}, &springbench::Methods::builtin()).unwrap();
    let r = rows.iter().find(|r| r.method == "reference").unwrap();
    assert!(r.period_error.unwrap().abs() <= 1e-12, "{:?}", r.period_error);
    assert!(r.energy_loss_per_oscillation.unwrap().abs() <= 1e-9, "{:?}", r.energy_loss_per_oscillation);
    let be = rows.iter().find(|r| r.method == "backward-euler").unwrap();
    assert!(
        be.energy_loss_per_oscillation.unwrap() > 0.05,
        "backward Euler is damped: {:?}",
        be.energy_loss_per_oscillation
    );
}

#[test]
fn diverged_runs_are_finite_rows() {
    let grid = SweepGrid {
        methods: vec!["symplectic-euler".into()],
        iterations: Default::default(),
        time_steps: vec![0.01],
        stiffnesses: vec![1e6],
        horizon: 5.0,
        reference_window: 0.0,
        ..SweepGrid::default()
    };
    let rows = sweep(&grid, None, Some(1), &|_, _| {}, &springbench::Methods::builtin()).unwrap();
    let r = &rows[0];
    assert_eq!(r.outcome, springbench::OutcomeKind::Diverged);
    assert!(r.diverged_at_s.unwrap() > 0.0);
    for v in [r.error_max_m, r.error_rms_m, r.error_vs_study_base_max_m] {
        assert!(v.is_some_and(f64::is_finite), "{r:?}");
    }
}

#[test]
fn bad_grids_are_refused_before_running() {
    let cases: Vec<(SweepGrid, &str)> = vec![
        (SweepGrid { methods: vec![], ..SweepGrid::default() }, "methods"),
        (SweepGrid { methods: vec!["nope".into()], ..SweepGrid::default() }, "nope"),
        (SweepGrid { time_steps: vec![0.01, -1.0], ..SweepGrid::default() }, "time_step"),
        (SweepGrid { stiffnesses: vec![f64::NAN], ..SweepGrid::default() }, "stiffness"),
        (SweepGrid { nodes: vec![2], ..SweepGrid::default() }, "nodes"),
        (SweepGrid { horizon: 0.0, ..SweepGrid::default() }, "horizon"),
        (
            SweepGrid {
                iterations: [("reference".to_string(), vec![3])].into_iter().collect(),
                ..SweepGrid::default()
            },
            "iterations.reference",
        ),
        (
            SweepGrid { iterations: [("xpbd".to_string(), vec![0])].into_iter().collect(), ..SweepGrid::default() },
            "iterations.xpbd",
        ),
    ];
    for (grid, needle) in cases {
        let e = sweep(&grid, None, Some(1), &|_, _| panic!("ran a bad grid"), &springbench::Methods::builtin())
            .unwrap_err()
            .to_string();
        assert!(e.contains(needle), "expected `{needle}` in: {e}");
    }
    assert!(SweepGrid::from_toml_str("time_steps = [0.1]\nbogus = 1").unwrap_err().to_string().contains("bogus"));
    assert!(SweepGrid::from_toml_str("time_steps = \"fast\"").is_err());
}

#[test]
fn default_grid_is_the_study() {
    let g = SweepGrid::default();
    assert_eq!(g.time_steps, vec![0.1, 0.01, 0.001]);
    assert_eq!(g.stiffnesses, vec![1e3, 1e6]);
    assert_eq!(g.iterations["xpbd"], vec![1, 20, 50]);
    assert_eq!(g.iterations["fast-mass-spring"], vec![1, 30, 70]);
    assert_eq!(g.iterations["admm-pd"], vec![1, 20, 50]);
    // 2 stiffnesses × 3 dt × (2 + 3 + 3 + 3 + 3 + 1 + 1) configurations.
    assert_eq!(g.cells(&[("rope".into(), 10)], &springbench::Methods::builtin()).len(), 96);
}

#[test]
fn peaks_are_refined_and_filtered_by_prominence() {
    // Ek of a harmonic oscillator: sin²(ωt) peaks at t = (k + ½)π/ω.
    let omega = 3.0;
    let time: Vec<f64> = (0..2000).map(|i| i as f64 * 0.003).collect();
    let mut ek: Vec<f64> = time.iter().map(|t| (omega * t).sin().powi(2)).collect();
    // A ripple far below 5 % prominence must not count.
    for (i, v) in ek.iter_mut().enumerate() {
        *v += 1e-4 * ((i as f64) * 2.0).sin();
    }
    let p: Vec<Peak> = peaks(&time, &ek, 0.05);
    assert_eq!(p.len(), 6, "{p:?}");
    let expected = std::f64::consts::PI / omega;
    assert!((mean_period(&p).unwrap() - expected).abs() < 1e-3, "{:?}", mean_period(&p));
    assert!((p[0].time - 0.5 * expected).abs() < 2e-3, "{p:?}");
}
