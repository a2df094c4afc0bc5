//! `--budget SECONDS` on every command that does long work (issue 19, item 5): a budget
//! below the printed estimate refuses to start — exit code 2, the estimate and the flags
//! that shorten the costly stages named, nothing written — and a generous one runs. With
//! stderr not a terminal (here: a pipe) no progress line is drawn.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn binary() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_springbench"))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("springbench-cli-budget-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn run(args: &[&str], out: &Path) -> Output {
    Command::new(binary()).args(args).arg("--out").arg(out).output().unwrap()
}

/// Refused under 1 µs: exit 2, the estimate printed first, the message naming the
/// estimate, the budget and every flag of `flags`; `out` left without `file`.
fn assert_refused(command: &str, args: &[&str], flags: &[&str], out: &Path, file: &str) {
    let mut all = vec![command];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--budget", "0.000001"]);
    let o = run(&all, out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{command}: {err}");
    assert!(err.contains(&format!("springbench: {command}: estimate (probe")), "{command}: no estimate printed: {err}");
    assert!(err.contains(&format!("{command}: estimated ")), "{command}: {err}");
    assert!(err.contains("exceeds --budget") && err.contains("not started"), "{command}: {err}");
    for flag in flags {
        assert!(err.contains(flag), "{command}: the refusal does not name {flag}: {err}");
    }
    assert!(!out.join(file).exists(), "{command}: wrote {file} although refused");
}

/// Runs within 10 minutes: exit 0, `file` written, the estimate printed, no progress line
/// (stderr is a pipe).
fn assert_runs(command: &str, args: &[&str], out: &Path, file: &str) -> String {
    let mut all = vec![command];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--budget", "600"]);
    let o = run(&all, out);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{command}: {err}");
    assert!(out.join(file).exists(), "{command}: no {file}: {err}");
    assert!(err.contains(&format!("springbench: {command}: estimate (probe")), "{command}: {err}");
    assert!(err.contains("  total         ~"), "{command}: {err}");
    assert!(!err.contains("elapsed"), "{command}: a progress line in a pipe: {err}");
    err
}

#[test]
fn run_refuses_over_budget_and_runs_within_it() {
    let dir = temp("run");
    let args = ["run", "--method", "backward-euler", "--iterations", "5", "--dt", "0.01", "--horizon", "2"];
    assert_refused(
        args[0],
        &args[1..],
        &["--horizon", "--dt", "--no-equilibrium"],
        &dir.join("refused"),
        "summary.json",
    );
    let err = assert_runs(args[0], &args[1..], &dir.join("ok"), "summary.json");
    for stage in ["equilibrium", "cells"] {
        assert!(err.contains(&format!("  {stage} ")), "{err}");
    }
    // The reference's own error window is a stage of its own, with its flag.
    let reference = ["--method", "reference", "--dt", "0.01", "--horizon", "0.5", "--reference-error-window", "0.5"];
    assert_refused("run", &reference, &["--reference-error-window"], &dir.join("reference"), "summary.json");
}

#[test]
fn convergence_refuses_over_budget_and_runs_within_it() {
    let dir = temp("convergence");
    let args = ["--methods", "backward-euler,xpbd", "--max-iterations", "20", "--dt", "0.01"];
    assert_refused("convergence", &args, &["--max-iterations", "--methods"], &dir.join("refused"), "convergence.csv");
    let err = assert_runs("convergence", &args, &dir.join("ok"), "convergence.csv");
    assert!(err.contains("  convergence "), "{err}");
}

#[test]
fn stability_refuses_over_budget_and_runs_within_it() {
    let dir = temp("stability");
    let args =
        ["--methods", "symplectic-euler", "--dt", "0.001,0.01", "--stiffness", "1e3", "--horizon", "2", "--no-charts"];
    assert_refused("stability", &args, &["--methods", "--horizon"], &dir.join("refused"), "stability.csv");
    let mut critical = args.to_vec();
    critical.extend_from_slice(&["--critical-dt", "--critical-steps", "200"]);
    assert_refused("stability", &critical, &["--critical-steps"], &dir.join("refused-critical"), "stability.csv");
    let err = assert_runs("stability", &critical, &dir.join("ok"), "critical_dt.csv");
    for stage in ["cells", "critical dt"] {
        assert!(err.contains(&format!("  {stage} ")), "{err}");
    }
}

#[test]
fn animate_refuses_over_budget_and_runs_within_it() {
    let dir = temp("animate");
    let args = ["--methods", "symplectic-euler,xpbd", "--duration", "0.2", "--size", "160x96"];
    assert_refused("animate", &args, &["--no-ghost", "--fps", "--duration"], &dir.join("refused"), "dynamics.gif");
    let err = assert_runs("animate", &args, &dir.join("ok"), "dynamics.gif");
    for stage in ["panels", "reference", "frames"] {
        assert!(err.contains(&format!("  {stage} ")), "{err}");
    }
}

#[test]
fn chart_and_report_refuse_over_budget_and_run_within_it() {
    let dir = temp("chart");
    let table = dir.join("sweep");
    let o = Command::new(binary())
        .args(["sweep", "--methods", "symplectic-euler,backward-euler", "--iterations", "backward-euler=5"])
        .args(["--dt", "0.01", "--stiffness", "1e3", "--horizon", "2", "--reference-window", "1"])
        .args(["--no-study-base", "--no-static-bias", "--no-charts", "--out"])
        .arg(&table)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = table.join("sweep.csv");
    let csv = csv.to_str().unwrap();
    let args = [csv, "--dynamics-seconds", "1"];
    let flags = ["--no-reference", "--dynamics-seconds"];
    assert_refused("chart", &args, &flags, &dir.join("chart-refused"), "dynamics-ek.png");
    let err = assert_runs("chart", &args, &dir.join("chart-ok"), "dynamics-ek.png");
    for stage in ["charts", "convergence"] {
        assert!(err.contains(&format!("  {stage} ")), "{err}");
    }
    assert_refused("report", &args, &["--no-charts", "--dynamics-seconds"], &dir.join("report-refused"), "report.html");
    assert_runs("report", &args, &dir.join("report-ok"), "report.html");
}
