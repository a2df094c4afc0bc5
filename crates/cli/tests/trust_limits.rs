//! Issue 23, item 3: every resource bounded before it is spent. Each bad input below used
//! to abort (SIGABRT on a failed allocation), run for ever, or name the wrong parameter;
//! now every one is refused within seconds, before the work or the allocation, with exit
//! code 2 and a message naming the parameter, the estimate and the limit. The test prints
//! each case's exit code and message (`cargo test ... -- --nocapture` shows the list).

use std::path::PathBuf;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn springbench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_springbench")).args(args).output().expect("run springbench")
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("springbench-trust-limits-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create temp dir");
    dir
}

/// The baseline sweep table, for `chart` and `report`.
fn baseline_csv() -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/baseline/sweep.csv").display().to_string()
}

/// Runs `args`, expects exit code 2 within `seconds`, every `needles` in stderr and no
/// panic or allocation failure; prints the case (class, command, exit code, message).
fn refused(class: &str, args: &[&str], needles: &[&str], seconds: u64) {
    let start = Instant::now();
    let out = springbench(args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let elapsed = start.elapsed();
    println!("[{class}] springbench {}\n  exit {:?}: {}", args.join(" "), out.status.code(), stderr.trim());
    assert!(elapsed < Duration::from_secs(seconds), "{args:?} took {elapsed:?}");
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(!stderr.contains("panicked") && !stderr.contains("memory allocation"), "{args:?}: {stderr}");
    for n in needles {
        assert!(stderr.contains(n), "{args:?}: `{n}` not in: {stderr}");
    }
}

#[test]
fn memory_estimates_include_fill_in_and_option_sized_buffers() {
    // A 40³ block: estimated 328 MiB before, then 4.3 GB allocated by the factorisation.
    // The symbolic analysis now gives Newton's factor exactly (4.6 GiB estimated; the
    // solve peaks at 4.5 GB resident on this machine).
    let fill = "Newton's factor with fill-in): estimated 4.6 GiB, above the limit of 1.0 GiB";
    refused("memory: fill-in", &["equilibrium", "--scene", "block:n=40", "--max-memory", "1"], &[fill], 60);
    refused(
        "memory: fill-in",
        &[
            "run",
            "--method",
            "backward-euler",
            "--scene",
            "block:n=40",
            "--dt",
            "0.01",
            "--horizon",
            "0.01",
            "--max-memory",
            "2",
        ],
        // The factor's 4.6 GiB and the Newton solver's per-spring slot table and Hessian
        // blocks (its parallel assembly's).
        &["memory of the run of backward-euler: estimated 4.7 GiB, above the limit of 2.0 GiB"],
        60,
    );
    // The run of a method without a factor still compares with the exact equilibrium.
    refused(
        "memory: fill-in",
        &["run", "--method", "xpbd", "--scene", "block:n=40", "--dt", "0.01", "--horizon", "0.01", "--max-memory", "2"],
        &[fill.replace("1.0 GiB", "2.0 GiB").as_str()],
        60,
    );
    refused(
        "memory: fill-in",
        &[
            "convergence",
            "--scene",
            "block:n=40",
            "--max-memory",
            "2",
            "--out",
            &temp_dir("conv").display().to_string(),
        ],
        &["above the limit of 2.0 GiB", "--max-memory"],
        60,
    );
    refused(
        "memory: option-sized buffer",
        &["run", "--method", "fast-mass-spring+anderson", "--option", "anderson_window=1000000000", "--dt", "0.01"],
        &["memory of the run of fast-mass-spring+anderson: estimated 7105.4 PiB, above the limit of 8.0 GiB"],
        10,
    );
    refused(
        "memory: option-sized buffer",
        &["run", "--method", "quasi-newton", "--option", "history=10000000000", "--dt", "0.01"],
        &["memory of the run of quasi-newton: estimated 2.5 TiB"],
        10,
    );
    refused(
        "memory: recording",
        &["run", "--method", "xpbd", "--dt", "1e-6", "--horizon", "60", "--record-every", "1"],
        &["memory of the run: estimated", "--max-memory"],
        10,
    );
}

#[test]
fn work_limits_count_iterations_substeps_and_internal_steps() {
    let sweep_file = temp_dir("file").join("huge.toml");
    std::fs::write(&sweep_file, "methods = [\"xpbd\"]\ntime_steps = [0.01]\n[iterations]\nxpbd = [1000000000000]\n")
        .expect("write sweep file");
    let cases: [(&[&str], &str); 8] = [
        (
            &["run", "--method", "xpbd", "--iterations", "1000000000000", "--dt", "0.01"],
            "work of xpbd (steps 6.000e3 at time step 0.01 s x 1.000e12 iterations per step",
        ),
        (
            &["run", "--method", "xpbd", "--option", "substeps=1000000000", "--dt", "0.01"],
            "x 2.000e10 iterations per step",
        ),
        (
            &["run", "--method", "reference", "--option", "scheme=rk4", "--stiffness", "1e12", "--dt", "0.1"],
            "work of reference (steps 6.000e2 at time step 0.1 s x 3.162e7 iterations per step",
        ),
        (
            // DOP853 (what `auto` picks there): steps of h·ω̂ = 1 as its estimate.
            &["run", "--method", "reference", "--stiffness", "1e12", "--dt", "0.1", "--max-work", "1e8"],
            "work of reference (steps 6.000e2 at time step 0.1 s x 6.325e5 iterations per step",
        ),
        (&["run", "--method", "backward-euler", "--dt", "0.001", "--max-work", "1000"], "above the limit of 1.000e3"),
        (
            &["sweep", "--file", sweep_file.to_str().unwrap(), "--out", "/nonexistent/never-written"],
            "x 1.000e12 iterations per step",
        ),
        (
            &["convergence", "--max-iterations", "1000000000000", "--out", "/nonexistent/never-written"],
            "work of backward-euler (steps 1.000e0 at time step 0.01 s x 1.000e12 iterations per step",
        ),
        (
            &[
                "stability",
                "--methods",
                "xpbd",
                "--iterations",
                "100",
                "--dt",
                "1e-4",
                "--stiffness",
                "1e3",
                "--max-work",
                "1e6",
            ],
            "work of xpbd (steps 2.000e5 at time step 0.0001 s x 1.000e2 iterations per step",
        ),
    ];
    for (args, needle) in cases {
        refused("work", args, &[needle, "--max-work"], 10);
    }
    refused(
        "work: re-runs",
        &["chart", &baseline_csv(), "--max-work", "1000", "--out", &temp_dir("chart").display().to_string()],
        // The first re-run over the limit is named (the convergence study is checked first).
        &["work of", "above the limit of 1.000e3"],
        30,
    );
    refused(
        "work: re-runs",
        &["report", &baseline_csv(), "--max-work", "1000", "--out", &temp_dir("report").display().to_string()],
        &["work of", "above the limit of 1.000e3"],
        30,
    );
    refused(
        "work: animation",
        &[
            "animate",
            "--methods",
            "xpbd",
            "--iterations",
            "1000000000000",
            "--out",
            &temp_dir("anim").join("a.gif").display().to_string(),
        ],
        &["work of xpbd", "--max-work"],
        10,
    );
}

#[test]
fn grids_jobs_and_steps_are_bounded_and_named() {
    refused(
        "grid size",
        &["stability", "--dt-range", "1e-4,1e-1,1e12", "--out", "/nonexistent/never-written"],
        &["values on the time_steps (--dt-range COUNT) axis: estimated 1.000e12, above the limit of 10000"],
        10,
    );
    refused(
        "grid size",
        &["stability", "--dt-range", "1e-4,1e-1,10000", "--out", "/nonexistent/never-written"],
        &["cells (method iteration counts x time_steps x stiffnesses x scenes)", "above the limit of 1e6"],
        10,
    );
    refused(
        "jobs",
        &["sweep", "--jobs", "100000", "--out", "/nonexistent/never-written"],
        &["jobs (worker threads): estimated 100000, above the limit of 256"],
        10,
    );
    refused(
        "jobs",
        &["stability", "--jobs", "257", "--out", "/nonexistent/never-written"],
        &["above the limit of 256"],
        10,
    );
    // The animation's steps come from --duration x --speed: named so (it said "horizon").
    refused(
        "steps: parameter named",
        &[
            "animate",
            "--methods",
            "xpbd",
            "--dt",
            "1e-7",
            "--duration",
            "20",
            "--out",
            &temp_dir("steps").join("a.gif").display().to_string(),
        ],
        &["steps (duration x speed 20 s / time step 0.0000001 s): estimated 2.000e8", "--max-steps"],
        10,
    );
    refused(
        "steps: parameter named",
        &["stability", "--critical-dt", "--critical-steps", "1000000000", "--out", "/nonexistent/never-written"],
        &["steps (--critical-steps, each critical-dt probe): estimated 1.000e9", "--max-steps"],
        10,
    );
    refused("bad limit", &["run", "--max-work", "0"], &["--max-work 0: must be a finite number >= 1"], 10);
    refused("bad limit", &["equilibrium", "--max-work", "nan"], &["--max-work NaN: must be a finite number >= 1"], 10);
}

#[test]
fn within_the_limits_the_same_commands_run() {
    // The limits refuse only what exceeds them: the study's sizes run as before.
    let out = springbench(&["run", "--method", "backward-euler", "--dt", "0.01", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = springbench(&[
        "run",
        "--method",
        "reference",
        "--stiffness",
        "1e6",
        "--dt",
        "0.01",
        "--horizon",
        "1",
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = springbench(&["equilibrium", "--scene", "block:n=8", "--max-memory", "0.1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}
