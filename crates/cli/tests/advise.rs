//! `springbench advise` and `--budget`: the answer follows from the rows of the sweep it
//! prints (run again here), a big job is refused under `--budget 1` with its stages named,
//! and a job within its budget runs.

use std::path::PathBuf;
use std::process::Command;

use springbench_core::advise::{Advice, rank};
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
