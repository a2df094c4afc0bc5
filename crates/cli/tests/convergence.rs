//! `springbench convergence` writes its table and charts, with every accelerated method
//! reaching the backward-Euler step; `sweep --preset extended` keeps the study's rows and
//! adds the new methods; bad flags are exit code 2.

use std::path::PathBuf;
use std::process::{Command, Output};

fn springbench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_springbench")).args(args).output().unwrap()
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("springbench-convergence-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn convergence_writes_a_table_and_a_chart_per_state_and_reports_who_reaches_the_target() {
    let dir = temp("rope");
    let d = dir.to_str().unwrap();
    let o = springbench(&[
        "convergence",
        "--stiffness",
        "1e6",
        "--dt",
        "0.01",
        "--state",
        "initial,mid-fall",
        "--max-iterations",
        "200",
        "--out",
        d,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    for state in ["initial", "mid-fall"] {
        for ext in ["png", "svg"] {
            let chart = dir.join(format!("convergence-k1e6-dt0.01-{state}.{ext}"));
            assert!(std::fs::metadata(&chart).map(|m| m.len() > 1000).unwrap_or(false), "{}", chart.display());
        }
    }
    let csv = std::fs::read_to_string(dir.join("convergence.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "scene,stiffness_n_per_m,time_step_s,state,method,iterations,error_m,potential_gap,wall_s"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // 11 methods × 2 states × the ladder to 200 (1, 2, 3, 5, 7, 10, 15, 20, 30, 50, 70, 100, 150, 200).
    assert_eq!(rows.len(), 11 * 2 * 14, "{csv}");
    // Anderson-accelerated fast mass-spring gets within 1e-6 m in 200 iterations, plain does not.
    let best = |method: &str| {
        rows.iter()
            .filter(|r| r[4] == method && r[3] == "mid-fall")
            .map(|r| r[6].parse::<f64>().unwrap())
            .fold(f64::INFINITY, f64::min)
    };
    assert!(best("fast-mass-spring+anderson") < 1e-6, "{}", best("fast-mass-spring+anderson"));
    assert!(best("fast-mass-spring") > 1e-6, "{}", best("fast-mass-spring"));
    assert!(stdout.contains("fast-mass-spring+anderson"), "{stdout}");
}

#[test]
fn bad_convergence_flags_are_refused_with_exit_code_2() {
    for (args, needle) in [
        (vec!["convergence", "--state", "sideways"], "sideways"),
        (vec!["convergence", "--methods", "symplectic-euler"], "symplectic-euler"),
        (vec!["convergence", "--methods", "xpbd+anderson"], "acceleration"),
        (vec!["convergence", "--dt", "-1"], "time_step"),
        (vec!["convergence", "--max-iterations", "0"], "max_iterations"),
        (vec!["convergence", "--target", "0"], "--target"),
    ] {
        let o = springbench(&args);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
}

#[test]
fn the_extended_preset_keeps_the_study_rows_and_adds_the_new_methods() {
    let flags = ["--dt", "0.1", "--stiffness", "1e3", "--horizon", "3", "--reference-window", "1", "--no-charts"];
    let (study, extended) = (temp("study"), temp("extended"));
    for (dir, preset) in [(&study, "study"), (&extended, "extended")] {
        let mut args = vec!["sweep", "--preset", preset, "--out", dir.to_str().unwrap()];
        args.extend(flags);
        let o = springbench(&args);
        assert!(o.status.success(), "{preset}: {}", String::from_utf8_lossy(&o.stderr));
    }
    let without_wall = |dir: &PathBuf| -> Vec<String> {
        let text = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
        let header: Vec<String> = text.lines().next().unwrap().split(',').map(String::from).collect();
        text.lines()
            .map(|l| {
                l.split(',')
                    .zip(&header)
                    .filter(|(_, h)| !h.starts_with("wall") && !h.starts_with("cpu"))
                    .map(|(v, _)| v)
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect()
    };
    let (a, b) = (without_wall(&study), without_wall(&extended));
    assert_eq!(a[..], b[..a.len()], "the study's rows changed");
    let methods: Vec<&str> = b[a.len()..].iter().map(|l| l.split(',').next().unwrap()).collect();
    for m in [
        "fast-mass-spring+chebyshev",
        "fast-mass-spring+anderson",
        "admm-pd+anderson",
        "vbd",
        "vbd+chebyshev",
        "quasi-newton",
    ] {
        assert!(methods.contains(&m), "{m} missing from {methods:?}");
    }
    // The report answers "which method reaches 1 mm / 1 % of the sag in the least wall time".
    let md = std::fs::read_to_string(extended.join("report.md")).unwrap();
    let section = &md[md.find("## Fastest to a given accuracy").expect("fastest section")..];
    let table: Vec<&str> = section.lines().filter(|l| l.starts_with("| 1e3 | 0.1 |")).collect();
    // One table per accuracy measure (static bias, final error, trajectory error).
    assert_eq!(table.len(), 6, "{section}");
    for pair in table.chunks(2) {
        assert!(pair[0].contains("(1 mm)") && pair[1].contains("1 % of the sag"), "{table:?}");
    }
    for measure in ["**By static bias**", "**By final error**", "**By trajectory error**"] {
        assert!(section.contains(measure), "{measure} missing: {section}");
    }
    let o = springbench(&["sweep", "--preset", "everything"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn convergence_json_says_from_which_iteration_a_method_stays_within() {
    // Backward Euler converges monotonically (Newton): within 1e-6 m from its first rungs on;
    // `--dt 1/60` is a fraction, and its chart is named dt1-60.
    let dir = temp("json");
    let d = dir.to_str().unwrap();
    let o = springbench(&[
        "convergence",
        "--stiffness",
        "1e6",
        "--dt",
        "1/60",
        "--state",
        "initial",
        "--methods",
        "backward-euler,fast-mass-spring",
        "--max-iterations",
        "20",
        "--json",
        "--out",
        d,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let study = &json[0];
    assert_eq!(study["time_step_s"], 1.0 / 60.0);
    let be = &study["methods"][0];
    assert_eq!(be["method"], "backward-euler");
    let from = be["stays_within_from"].as_u64().unwrap();
    // Newton from the straight rope at k = 1e6, dt = 1/60 (measured: within from 5, and
    // quadratic after): a handful of iterations, then it stays.
    assert!((3..=6).contains(&from), "{be}");
    assert_eq!(be["within"], format!("stays within from {from}"));
    assert_eq!(be["diverges"], false);
    // Plain fast mass-spring at k = 1e6 is far from the step after 20 iterations.
    let fms = &study["methods"][1];
    assert_eq!((fms["within"].as_str(), fms["stays_within_from"].is_null()), (Some("not within"), true), "{fms}");
    assert!(dir.join("convergence-k1e6-dt1-60-initial.svg").exists());
}
