//! The ranking of `springbench advise` (core::advise::rank) on hand-made rows: the
//! cheapest row that reaches the target wins, each failing method says why.
// One sweep row as a JSON literal nests deeper than serde_json's macro allows by default.
#![recursion_limit = "256"]

use springbench::advise::{Failure, MethodFailure, rank};
use springbench::run::OutcomeKind;
use springbench::sweep::SweepRow;

fn row(method: &str, iterations: Option<usize>, outcome: OutcomeKind, error: f64, bias: f64, cost: f64) -> SweepRow {
    let json = serde_json::json!({
        "method": method, "iterations": iterations, "time_step_s": 0.01, "stiffness_n_per_m": 1e3,
        "nodes": 10, "scene": "rope", "outcome": outcome, "diverged_at_s": null, "divergence": null,
        "time_to_rest_s": null, "simulated_s": 1.0, "steps": 100, "error_max_m": error, "error_rms_m": error,
        "error_vs_study_base_max_m": null, "error_vs_study_base_rms_m": null, "static_bias_max_m": bias,
        "ek_first_peak_j": null, "ek_first_peak_time_s": null, "ek_peak_2_j": null, "ek_peak_2_time_s": null,
        "ek_peak_3_j": null, "ek_peak_3_time_s": null, "ek_peak_count": 0, "ek_period_s": null,
        "ek_period_window_s": null, "ek_period_reference_s": null, "period_error": null,
        "ek_first_peak_reference_j": null, "ek_first_peak_error": null, "energy_loss_per_oscillation": null,
        "energy_loss_per_oscillation_reference": null, "mean_iterations": 1.0, "wall_s": cost,
        "wall_per_step_s": cost / 100.0, "wall_per_simulated_s": cost, "cpu_s": cost,
        "cpu_per_simulated_s": cost, "damping_ratio_mode1": null,
        "damping_ratio_target_mode1": null, "numerical_damping_mode1": null, "period_mode1_s": null,
        "period_error_mode1": null, "damping_window_mode1": null
    });
    serde_json::from_value(json).expect("a complete row")
}

#[test]
fn cheapest_reaching_row_wins_and_failures_say_why() {
    use OutcomeKind::*;
    let rows = vec![
        row("a", Some(1), Rest, 1e-2, 1e-2, 1.0),
        row("a", Some(10), Rest, 1e-4, 1e-5, 5.0),
        row("b", Some(1), Rest, 1e-4, 1e-6, 2.0),
        row("c", None, Horizon, 1e-5, 1e-7, 0.5),
        row("d", Some(1), Diverged, 1e-5, 1e-7, 0.1),
        row("e", Some(1), Rest, 3e-3, 2e-3, 0.1),
    ];
    let advice = rank(&rows, 1e-3);
    let fin = &advice.answers[1];
    assert_eq!(fin.column, "error_max_m");
    let picks: Vec<_> = fin.ranked.iter().map(|c| (c.method.as_str(), c.iterations)).collect();
    assert_eq!(picks, vec![("b", Some(1)), ("a", Some(10))]);
    assert_eq!(fin.failures[0], MethodFailure { method: "c".into(), failure: Failure::NeverRests });
    assert_eq!(fin.failures[1], MethodFailure { method: "d".into(), failure: Failure::Diverges });
    assert_eq!(
        fin.failures[2],
        MethodFailure { method: "e".into(), failure: Failure::AboveTarget { best_m: 3e-3, iterations: Some(1) } }
    );
    // Static bias does not need rest: `c` (undamped, never at rest) is the cheapest.
    let stat = &advice.answers[0];
    assert_eq!(stat.ranked[0].method, "c");
    assert!(!advice.damping_measured);
    // Trajectory error: these rows have no reference to compare with, so no method reaches
    // the target and every one that did not diverge says its measure is undefined.
    let traj = &advice.answers[2];
    assert_eq!(traj.column, "trajectory_error_max_m");
    assert!(traj.ranked.is_empty());
    let undefined: Vec<_> =
        traj.failures.iter().filter(|f| f.failure == Failure::Undefined).map(|f| f.method.as_str()).collect();
    assert_eq!(undefined, vec!["a", "b", "c", "e"]);
}

/// The deterministic part of the estimate: the steps each stage of the study's sweep
/// plans (the times are this machine's, measured by the probe).
#[test]
fn estimate_steps_follow_the_plan() {
    use springbench::estimate::{REST_FRACTION, StageKind, probe};
    use springbench::sweep::{SweepGrid, SweepPlan};
    let grid = SweepGrid::default();
    let plan = SweepPlan::new(&grid, None, &springbench::Methods::builtin()).unwrap();
    let e = probe(&plan, &springbench::Methods::builtin(), 2).unwrap();
    let stage = |k| e.stage(k).unwrap();
    // One reference run per context at the finest step, shared by the others: 10 s / 0.001 s.
    assert_eq!(stage(StageKind::Reference).jobs, 2);
    assert_eq!(stage(StageKind::Reference).steps, 2.0 * 10_000.0);
    // The study base: backward Euler at 0.001 s to rest, REST_FRACTION of the 60 s horizon.
    assert_eq!(stage(StageKind::StudyBase).steps, 2.0 * (60_000.0 * REST_FRACTION).floor().max(1.0));
    // Every cell but the `reference` rows (sampled from the reference run) is probed.
    let cells: Vec<_> = plan.cells.iter().filter(|c| c.method != "reference").collect();
    assert_eq!(stage(StageKind::Cells).jobs, cells.len());
    let expected: f64 = cells.iter().map(|c| ((60.0 / c.time_step) * (1.0 + 1e-12)).floor() * REST_FRACTION).sum();
    assert!((stage(StageKind::Cells).steps - expected).abs() <= 1e-9 * expected);
    assert_eq!(stage(StageKind::FixedPoints).jobs, cells.len());
    // The probe is cheap beside what it estimates.
    assert!(e.probe_s < 0.05 * e.cpu_s().max(1.0), "probe {} s for {} s", e.probe_s, e.cpu_s());
}
