//! `springbench sweep` writes the same CSV bytes (apart from wall-time columns) on
//! reruns and for any --jobs, and refuses bad grids and sweep files with exit code 2.

use std::path::{Path, PathBuf};
use std::process::Command;

fn binary() -> PathBuf {
    // Cargo builds the binary for this package's integration tests and names it here.
    PathBuf::from(env!("CARGO_BIN_EXE_springbench"))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("springbench-cli-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const SMALL: &[&str] = &[
    "sweep",
    "--methods",
    "backward-euler,xpbd,fast-mass-spring,symplectic-euler",
    "--iterations",
    "xpbd=1,20",
    "--dt",
    "0.01,0.005",
    "--stiffness",
    "1e3",
    "--horizon",
    "6",
    "--reference-window",
    "2",
];

/// The CSV with the timing columns (wall and CPU time) blanked.
fn csv_without_wall(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let wall: Vec<usize> = header
        .iter()
        .enumerate()
        .filter(|(_, h)| h.starts_with("wall") || h.starts_with("cpu_"))
        .map(|(i, _)| i)
        .collect();
    assert_eq!(wall.len(), 5, "{header:?}");
    let mut out = header.join(",") + "\n";
    for line in lines {
        let cells: Vec<&str> =
            line.split(',').enumerate().map(|(i, c)| if wall.contains(&i) { "" } else { c }).collect();
        out += &(cells.join(",") + "\n");
    }
    out
}

fn sweep(dir: &Path, jobs: &str) {
    let out = Command::new(binary()).args(SMALL).args(["--jobs", jobs, "--out"]).arg(dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn reruns_and_thread_counts_give_identical_tables() {
    let (a, b, c) = (temp("a"), temp("b"), temp("c"));
    sweep(&a, "1");
    sweep(&b, "2");
    sweep(&c, "2");
    let t = csv_without_wall(&a);
    assert_eq!(t, csv_without_wall(&b));
    assert_eq!(t, csv_without_wall(&c));
    // The study's iteration counts still apply to the methods not given --iterations:
    // backward Euler 1,5; xpbd 1,20; fast mass-spring 1,30,70; symplectic Euler none.
    assert_eq!(t.lines().count(), 1 + 2 * (2 + 2 + 3 + 1));
    for column in [
        "method",
        "iterations",
        "time_step_s",
        "stiffness_n_per_m",
        "outcome",
        "error_max_m",
        "static_bias_max_m",
        "ek_period_reference_s",
    ] {
        assert!(t.lines().next().unwrap().split(',').any(|h| h == column), "missing column {column}");
    }
    assert!(!t.contains("NaN") && !t.contains("inf"), "non-finite values in the table");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(json["rows"].as_array().unwrap().len(), 16);
    assert_eq!(json["grid"]["time_steps"], serde_json::json!([0.01, 0.005]));
}

#[test]
fn bad_grids_exit_with_code_2() {
    let dir = temp("bad");
    let bad_file = dir.join("bad.toml");
    std::fs::write(&bad_file, "time_steps = [0.1]\nmethod = [\"xpbd\"]\n").unwrap();
    let syntax = dir.join("syntax.toml");
    std::fs::write(&syntax, "time_steps = [0.1\n").unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["--dt".into(), "0,0.1".into()], "time_step"),
        (vec!["--methods".into(), "xpbd,nope".into()], "nope"),
        (vec!["--iterations".into(), "xpbd=1,x".into()], "whole number"),
        (vec!["--iterations".into(), "reference=3".into()], "no iterations"),
        (vec!["--stiffness".into(), "-1".into()], "stiffness"),
        (vec!["--dt=-0.5".into()], "time_step"),
        (vec!["--nodes".into(), "2".into()], "nodes"),
        (vec!["--jobs".into(), "0".into()], "jobs"),
        (vec!["--file".into(), bad_file.display().to_string()], "method"),
        (vec!["--file".into(), syntax.display().to_string()], "syntax.toml"),
        (vec!["--file".into(), dir.join("missing.toml").display().to_string()], "missing.toml"),
        // Window 0 is no reference work: the study's methods list `reference`, refused.
        (vec!["--reference-window".into(), "0".into()], "reference_window = 0: 0 means no reference run"),
    ];
    for (args, needle) in cases {
        let out = Command::new(binary()).arg("sweep").args(&args).arg("--out").arg(&dir).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: expected `{needle}` in {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(!dir.join("sweep.csv").exists(), "{args:?} wrote a table");
    }
}

/// `--scenes`: several specs in one grid (a spec's own commas continue it), a `scene`
/// column naming each, contexts per (stiffness, scene), and `--nodes` ropes named as specs.
#[test]
fn scenes_axis_lists_specs_and_names_them_in_a_scene_column() {
    let dir = temp("scenes");
    let out = Command::new(binary())
        .args(["sweep", "--scenes", "cloth:nx=3,ny=3,rope:nodes=5", "--scenes", "block:n=3,size=0.3"])
        .args(["--methods", "xpbd", "--iterations", "xpbd=5", "--dt", "0.01", "--stiffness", "1e3,2e3"])
        .args(["--horizon", "3", "--reference-window", "0", "--no-charts", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mut reader = csv::Reader::from_path(dir.join("sweep.csv")).unwrap();
    let header = reader.headers().unwrap().clone();
    let (scene, nodes, k) = (
        header.iter().position(|h| h == "scene").expect("a scene column"),
        header.iter().position(|h| h == "nodes").unwrap(),
        header.iter().position(|h| h == "stiffness_n_per_m").unwrap(),
    );
    let rows: Vec<(String, String, String)> = reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            (r[k].to_string(), r[scene].to_string(), r[nodes].to_string())
        })
        .collect();
    let want: Vec<(String, String, String)> = ["1000.0", "2000.0"]
        .iter()
        .flat_map(|k| {
            [("cloth:nx=3,ny=3", "9"), ("rope:nodes=5", "5"), ("block:n=3,size=0.3", "27")]
                .map(|(s, n)| (k.to_string(), s.to_string(), n.to_string()))
        })
        .collect();
    assert_eq!(rows, want);
    // --nodes: ropes, named `rope` (10 nodes, the spec `rope`) and `rope:nodes=N`.
    let out = Command::new(binary())
        .args(["sweep", "--nodes", "10,5", "--methods", "xpbd", "--iterations", "xpbd=5", "--dt", "0.01"])
        .args(["--stiffness", "1e3", "--horizon", "3", "--reference-window", "0", "--no-charts", "--out"])
        .arg(dir.join("nodes"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mut reader = csv::Reader::from_path(dir.join("nodes/sweep.csv")).unwrap();
    let names: Vec<String> = reader.records().map(|r| r.unwrap()[scene].to_string()).collect();
    assert_eq!(names, ["rope", "rope:nodes=5"]);
    // A parameter with no spec before it, and --nodes with --scenes, are refused.
    for bad in [&["--scenes", "nx=3,cloth"][..], &["--scenes", "cloth", "--nodes", "5"], &["--scenes", "clth"]] {
        let out = Command::new(binary()).arg("sweep").args(bad).arg("--out").arg(dir.join("bad")).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{bad:?}: {}", String::from_utf8_lossy(&out.stderr));
    }
}

/// Runs inside sweeps and stability maps keep no position frames: the run options the
/// grid gives every cell (and the reference and study-base runs of a context, which start
/// from them) and the critical-dt probes all have `record_frames` off, and such a run
/// holds only its first and last frame while its energies (every step) are all there.
#[test]
fn sweep_and_stability_runs_record_no_frames() {
    use springbench_core::stability::{StabilityGrid, critical_probe_options};
    use springbench_core::sweep::SweepGrid;
    let options = [
        SweepGrid::default().run_options(),
        SweepGrid::default().settings().run_options(),
        StabilityGrid::default().sweep_grid(&springbench_core::Methods::builtin()).run_options(),
        StabilityGrid { scene: Some("cloth".parse().unwrap()), ..StabilityGrid::default() }
            .sweep_grid(&springbench_core::Methods::builtin())
            .run_options(),
        critical_probe_options(0.01, 2000),
    ];
    for o in &options {
        assert!(!o.record_frames, "{o:?}");
    }
    let scene: springbench_core::Scene<3> = springbench_core::Rope::default().build().unwrap();
    let mut it = springbench_core::build_integrator("xpbd", &scene, 0.01, &Default::default()).unwrap();
    let r = springbench_core::run(&scene, it.as_mut(), None, &options[0]).unwrap();
    assert!(r.frames.len() <= 2, "{} frames", r.frames.len());
    assert_eq!(r.energies.len(), r.time.len());
    assert!(r.steps > 100 && r.time.len() > r.steps);
}

/// `--reference-window 0` is no reference work at all (issue 19): no reference rows (a grid
/// listing them is refused, above), and the dynamics charts re-run no reference — their
/// notes say there is no reference curve.
#[test]
fn reference_window_zero_runs_no_reference_for_the_charts() {
    let dir = temp("window0");
    let out = Command::new(binary())
        .args([
            "sweep",
            "--methods",
            "symplectic-euler,xpbd",
            "--iterations",
            "xpbd=5",
            "--dt",
            "0.001",
            "--stiffness",
            "1e3",
            "--horizon",
            "1",
            "--reference-window",
            "0",
            "--no-static-bias",
            "--dynamics-seconds",
            "0.5",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let svg = std::fs::read_to_string(dir.join("dynamics-ek.svg")).unwrap();
    // (outlined strings keep their text in aria-label)
    assert!(svg.contains("Kinetic energy over time"), "the chart is written");
    assert!(!svg.contains("vs the reference"), "its title names no reference");
    assert!(!svg.contains("reference (RK4)") && !svg.contains("reference (DOP853)"), "no reference legend entry");
    let table = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    assert!(!table.lines().skip(1).any(|l| l.starts_with("reference,")), "no reference rows");
}
