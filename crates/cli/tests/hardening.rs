//! Bad input that used to abort, hang or give a misleading result is refused within
//! seconds with exit code 2 and a message naming the parameter, the estimate and the
//! limit; the fixed results (gravity sign, one grid rule, stale rest rule) hold.

use std::path::PathBuf;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn springbench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_springbench")).args(args).output().expect("run springbench")
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("springbench-hardening-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create temp dir");
    dir
}

/// Runs `args`, expects exit code 2 within 10 s and every `needles` in stderr, no panic.
fn refused(args: &[&str], needles: &[&str]) -> String {
    let start = Instant::now();
    let out = springbench(args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(start.elapsed() < Duration::from_secs(10), "{args:?} took {:?}", start.elapsed());
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(!stderr.contains("panicked") && !stderr.contains("memory allocation"), "{args:?}: {stderr}");
    for n in needles {
        assert!(stderr.contains(n), "{args:?}: `{n}` not in: {stderr}");
    }
    stderr
}

#[test]
fn resource_limits_refuse_before_allocating_or_stepping() {
    // Used to abort with `memory allocation of 64000000000 bytes failed` (exit 134).
    refused(
        &["run", "--nodes", "2000000000", "--horizon", "0.001"],
        &["rope of 2000000000 nodes", "limit", "--max-memory"],
    );
    // Used to run for ever.
    refused(&["run", "--dt", "1e-12"], &["steps", "6.000e13", "--max-steps"]);
    refused(&["run", "--horizon", "1e12"], &["steps", "1.000e14", "limit"]);
    refused(&["sweep", "--nodes", "2000000000", "--no-charts"], &["memory of the largest rope", "limit"]);
    refused(&["sweep", "--dt", "1e-12", "--no-charts"], &["steps", "time step 0.000000000001 s"]);
    refused(&["stability", "--dt", "1e-12", "--no-charts"], &["steps", "limit"]);
    refused(&["run", "--max-memory", "0"], &["--max-memory 0"]);
    refused(&["run", "--max-steps", "-5"], &["--max-steps -5"]);
    refused(&["equilibrium", "--nodes", "3000000000"], &["rope of 3000000000 nodes"]);
    // The override lets a user through: 2e4 steps under a 1e4 limit is refused, over it runs.
    refused(&["run", "--dt", "0.001", "--horizon", "20", "--max-steps", "1e4"], &["2.000e4", "1.000e4"]);
    let out =
        springbench(&["run", "--method", "symplectic-euler", "--dt", "0.001", "--horizon", "2", "--max-steps", "1e5"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn gravity_sign_is_never_flipped_silently() {
    // Used to be accepted and hang the rope upward.
    refused(&["run", "--gravity", "-9.81"], &["rope.gravity = -9.81", ">= 0", "vector"]);
    refused(&["run", "--gravity", "1,2,3,4"], &["--gravity 1,2,3,4"]);
    refused(&["run", "--gravity", "down"], &["`down` is not a number"]);
    refused(&["run", "--gravity", "0,-9.81,1"], &["rope.gravity_vector", "planar"]);
    // The vector form points gravity anywhere, explicitly: upward here.
    let out = springbench(&["equilibrium", "--gravity", "0,9.81", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let highest = v["positions_m"].as_array().unwrap().iter().map(|p| p[1].as_f64().unwrap()).fold(f64::MIN, f64::max);
    assert!(highest > 0.1, "rope hangs upward under upward gravity: {highest}");
}

#[test]
fn a_sweep_file_and_the_same_flags_give_the_same_grid() {
    // Used to differ: the file replaced every iteration list (backward Euler at its default
    // 5 only), the flags merged them (backward Euler at the study's 1 and 5).
    let dir = temp_dir("grid");
    let file = dir.join("sweep.toml");
    std::fs::write(
        &file,
        "methods = [\"backward-euler\", \"xpbd\"]\ntime_steps = [0.01]\nstiffnesses = [1e3]\nhorizon = 2.0\n\
         reference_window = 0.0\nstatic_bias = false\n[iterations]\nxpbd = [1, 20]\n",
    )
    .unwrap();
    let (a, b) = (dir.join("file"), dir.join("flags"));
    let from_file =
        springbench(&["sweep", "--no-charts", "--file", file.to_str().unwrap(), "--out", a.to_str().unwrap()]);
    assert!(from_file.status.success(), "{}", String::from_utf8_lossy(&from_file.stderr));
    let from_flags = springbench(&[
        "sweep",
        "--no-charts",
        "--methods",
        "backward-euler,xpbd",
        "--iterations",
        "xpbd=1,20",
        "--dt",
        "0.01",
        "--stiffness",
        "1e3",
        "--horizon",
        "2",
        "--reference-window",
        "0",
        "--no-static-bias",
        "--out",
        b.to_str().unwrap(),
    ]);
    assert!(from_flags.status.success(), "{}", String::from_utf8_lossy(&from_flags.stderr));
    let cells = |dir: &PathBuf| -> Vec<String> {
        let text = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
        text.lines().skip(1).map(|l| l.split(',').take(5).collect::<Vec<_>>().join(",")).collect()
    };
    assert_eq!(cells(&a), cells(&b));
    assert_eq!(cells(&a).iter().filter(|c| c.starts_with("backward-euler")).count(), 2, "{:?}", cells(&a));
}
