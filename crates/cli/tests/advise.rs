//! `springbench advise` and `--budget`: the answer follows from the rows of the sweep it
//! prints (run again here), a big job is refused under `--budget 1` with its stages named,
//! and a job within its budget runs.

// One sweep row as a JSON literal nests deeper than serde_json's macro allows by default.
#![recursion_limit = "256"]

use std::path::PathBuf;
use std::process::Command;

use springbench_core::advise::{Advice, Failure, rank};
use springbench_core::run::OutcomeKind;
use springbench_core::sweep::SweepRow;

fn binary() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_springbench"))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("springbench-cli-advise-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// (method, iterations) of each measure's qualifying rows, and each failure.
#[allow(clippy::type_complexity)]
fn verdicts(a: &Advice) -> Vec<(Vec<(String, Option<usize>)>, Vec<String>)> {
    a.answers
        .iter()
        .map(|x| {
            let mut ok: Vec<_> = x.ranked.iter().map(|c| (c.method.clone(), c.iterations)).collect();
            ok.sort();
            (ok, x.failures.iter().map(|f| format!("{f:?}")).collect())
        })
        .collect()
}

#[test]
fn advise_answer_follows_from_the_sweep_it_prints() {
    let dir = temp("rope");
    let out = Command::new(binary())
        .args(["advise", "--scene", "rope", "--dt", "1/100", "--stiffness", "1e3", "--accuracy", "1e-3"])
        .args(["--reference-window", "1", "--no-charts", "--json", "--out"])
        .arg(dir.join("advise"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("estimate") && stderr.contains("cells"), "{stderr}");
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let advice: Advice = serde_json::from_value(doc["advice"].clone()).unwrap();
    assert_eq!(doc["question"]["dt"].as_f64(), Some(1.0 / 100.0));
    // The printed sweep, run again into another folder, with its rows as JSON.
    let mut args: Vec<String> =
        doc["sweep_arguments"].as_array().unwrap().iter().map(|v| v.as_str().unwrap().to_string()).collect();
    let at = args.iter().position(|a| a == "--out").unwrap();
    args[at + 1] = dir.join("sweep").display().to_string();
    let again = Command::new(binary()).args(&args).arg("--json").output().unwrap();
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    let rows: Vec<SweepRow> = serde_json::from_slice(&again.stdout).unwrap();
    let ranked = rank(&rows, 1e-3);
    // Which methods reach the target, at which count, and which fail (and why) are
    // deterministic; the order among those that reach it is by measured wall time, so the
    // sweep's pick may differ from advise's only between methods of near-equal cost.
    assert_eq!(verdicts(&ranked), verdicts(&advice));
    for (a, b) in advice.answers.iter().zip(&ranked.answers) {
        if let (Some(pick), Some(theirs)) = (a.ranked.first(), b.ranked.first()) {
            let same = b.ranked.iter().find(|c| c.method == pick.method && c.iterations == pick.iterations).unwrap();
            assert!(same.wall_per_simulated_s <= 3.0 * theirs.wall_per_simulated_s, "{a:?}\n{b:?}");
        }
    }
    // The static-bias answer on the rope: something reaches 1e-3 m, and symplectic Euler
    // (unstable at dt = 0.01 s, k = 1e3 with ten 0.1 kg nodes) fails by diverging.
    assert!(!advice.answers[0].ranked.is_empty());
    assert!(advice.answers[0].failures.iter().any(|f| f.method == "symplectic-euler"));
}

#[test]
fn budget_refuses_a_big_job_naming_its_stages_and_runs_one_within_it() {
    let dir = temp("budget");
    // The study's sweep: tens of seconds of work.
    let out = Command::new(binary()).args(["sweep", "--budget", "1", "--out"]).arg(dir.join("big")).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    for stage in ["reference", "cells", "fixed points", "study base", "--budget 1", "--reference-window"] {
        assert!(stderr.contains(stage), "{stage} missing from: {stderr}");
    }
    assert!(!dir.join("big").join("sweep.csv").exists());
    // A small one fits a generous budget and runs.
    let out = Command::new(binary())
        .args(["sweep", "--methods", "backward-euler", "--iterations", "backward-euler=1", "--dt", "0.01"])
        .args(["--stiffness", "1e3", "--reference-window", "1", "--no-study-base", "--no-charts", "--budget", "600"])
        .arg("--out")
        .arg(dir.join("small"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(dir.join("small").join("sweep.csv").exists());
    // A budget that is no time at all is bad input.
    let out = Command::new(binary()).args(["sweep", "--budget", "-1"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// A complete row of `method` at `iterations` from its JSON (the columns not given empty).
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

/// A row of one rung with all three measures: static bias, final error (counted at rest),
/// trajectory error.
fn rung(n: usize, outcome: OutcomeKind, bias: f64, error: f64, trajectory: f64) -> SweepRow {
    let mut r = row("m", Some(n), outcome, error, bias, n as f64);
    r.trajectory_error_max_m = Some(trajectory);
    r.trajectory_error_rms_m = Some(trajectory);
    r.trajectory_error_window_s = Some(1.0);
    r
}

/// The adaptive ladder's rule on hand-made rungs: it stops exactly when every measure has
/// reached the target (exact), or every measure not reached changed by at most SETTLED of
/// its gap to the target over the last rung (heuristic); a diverged or moving last rung
/// keeps it climbing.
#[test]
fn the_ladder_stops_where_more_iterations_cannot_change_the_answer() {
    use OutcomeKind::*;
    use springbench_core::advise::{SETTLED, Stop, climbs_on};
    let t = 1e-3;
    let on = |rows: &[SweepRow], last| climbs_on(&rows.iter().collect::<Vec<_>>(), t, last);
    // Every measure reached at some rung (not necessarily the same one): stop, exactly.
    let reached = [rung(1, Rest, 5e-4, 2e-3, 1e-2), rung(2, Rest, 6e-4, 9e-4, 8e-4)];
    assert_eq!(on(&reached, false), Some(Stop::Reached));
    // One rung only, trajectory not reached: nothing to compare yet, climb on.
    assert_eq!(on(&reached[..1], false), None);
    // The trajectory error stays at 5e-2 (gap 4.9e-2): a change within SETTLED of the gap
    // has settled, a larger one has not.
    let gap = 5e-2 - t;
    let settled = [rung(1, Rest, 5e-4, 5e-4, 5e-2 + 0.9 * SETTLED * gap), rung(2, Rest, 5e-4, 5e-4, 5e-2)];
    assert_eq!(on(&settled, false), Some(Stop::Settled));
    let moving = [rung(1, Rest, 5e-4, 5e-4, 5e-2 + 1.1 * SETTLED * gap), rung(2, Rest, 5e-4, 5e-4, 5e-2)];
    assert_eq!(on(&moving, false), None);
    // ... up or down: a measure that got worse by more than that has not settled either.
    let worse = [rung(1, Rest, 5e-4, 5e-4, 5e-2 - 1.1 * SETTLED * gap), rung(2, Rest, 5e-4, 5e-4, 5e-2)];
    assert_eq!(on(&worse, false), None);
    // The top of the ladder ends it whatever the measures do.
    assert_eq!(on(&moving, true), Some(Stop::Top));
    // A diverged last rung: no value to compare (a higher count may stabilise it).
    let diverged = [rung(1, Rest, 5e-4, 5e-4, 5e-2), rung(2, Diverged, 5e-4, 5e-4, 5e-2)];
    assert_eq!(on(&diverged, false), None);
    // Final error not at rest at the last rung: it has not settled (it may come to rest).
    let moving_on = [rung(1, Rest, 5e-4, 5e-3, 5e-2), rung(2, Horizon, 5e-4, 5e-3, 5e-2)];
    assert_eq!(on(&moving_on, false), None);
    // Final error reached at rung 1 stays reached even if rung 2 is not at rest.
    let kept = [rung(1, Rest, 5e-4, 5e-4, 5e-2), rung(2, Horizon, 5e-4, 5e-3, 5e-2)];
    assert_eq!(on(&kept, false), Some(Stop::Settled));
}

/// On the rope, the adaptive climb gives the full ladder's answer: the same methods
/// reach each measure at the same counts, the same methods fail for the same reasons
/// (a failing method's best value is that of the rungs it ran, so only its kind is
/// compared), and every climb is a prefix of the ladder that stops where its rule says.
#[test]
fn the_climb_gives_the_full_ladders_answer_on_the_rope() {
    use springbench_core::advise::{LADDER, Question, Stop, climb, climbs_on, grid};
    use springbench_core::sweep::{LocalRun, SweepPlan, run_plan};
    let q = Question { scene: "rope".parse().unwrap(), dt: 0.01, stiffness: 1e3, accuracy: 1e-3 };
    let mut g = grid(&q, Some(1.0));
    // A few methods keep the test short: implicit (reaches), position-based (stays above),
    // explicit (diverges at this step).
    g.methods = vec!["backward-euler".into(), "pbd".into(), "vbd".into(), "symplectic-euler".into()];
    g.iterations.retain(|m, _| g.methods.contains(m));
    g.static_bias = true;
    let plan = SweepPlan::new(&g, None, &springbench_core::Methods::builtin()).unwrap();
    let full: Vec<SweepRow> = run_plan(
        &plan,
        &LocalRun {
            jobs: Some(2),
            done: &[],
            cancel: None,
            abort: springbench_core::Cancel::never(),
            on_row: &|_, _| {},
            progress: &|_, _| {},
        },
        &springbench_core::Methods::builtin(),
    )
    .unwrap()
    .into_iter()
    .flatten()
    .collect();
    let climbed = climb(&plan, q.accuracy, Some(2), &springbench_core::Cancel::never(), &|_| {}).unwrap();
    assert!(climbed.rows.len() < full.len(), "the climb ran every rung: {:?}", climbed.climbs);
    for c in &climbed.climbs {
        if c.counts.is_empty() {
            continue;
        }
        assert_eq!(c.counts, LADDER[..c.counts.len()].to_vec(), "{c:?}");
        let rows: Vec<&SweepRow> = climbed.rows.iter().filter(|r| r.method == c.method).collect();
        for k in 1..rows.len() {
            assert_eq!(climbs_on(&rows[..k], q.accuracy, false), None, "{c:?} should have stopped at rung {k}");
        }
        assert_eq!(climbs_on(&rows, q.accuracy, c.counts.len() == LADDER.len()), Some(c.stop), "{c:?}");
        // Each climbed row is the full sweep's row of that cell (wall times aside).
        for r in rows {
            let twin = full.iter().find(|f| f.method == r.method && f.iterations == r.iterations).unwrap();
            assert_eq!(
                (r.static_bias_max_m, r.error_max_m, r.trajectory_error_max_m, r.outcome),
                (twin.static_bias_max_m, twin.error_max_m, twin.trajectory_error_max_m, twin.outcome)
            );
        }
    }
    assert!(climbed.climbs.iter().any(|c| c.stop != Stop::Top), "{:?}", climbed.climbs);
    let kind = |f: &Failure| std::mem::discriminant(f);
    let (a, b) = (rank(&climbed.rows, q.accuracy), rank(&full, q.accuracy));
    for (x, y) in a.answers.iter().zip(&b.answers) {
        let picks = |r: &springbench_core::advise::Answer| {
            let mut v: Vec<_> = r.ranked.iter().map(|c| (c.method.clone(), c.iterations)).collect();
            v.sort();
            v
        };
        assert_eq!(picks(x), picks(y), "{}", x.column);
        let fails = |r: &springbench_core::advise::Answer| {
            r.failures.iter().map(|f| (f.method.clone(), kind(&f.failure))).collect::<Vec<_>>()
        };
        assert_eq!(fails(x), fails(y), "{}", x.column);
    }
}
