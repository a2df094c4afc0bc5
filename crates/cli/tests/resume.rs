//! Streamed, resumable sweeps: a sweep interrupted by SIGINT keeps every finished row in
//! sweep-cells.jsonl and exits 130 saying how to resume; `--resume` runs only the missing
//! cells and gives the table of an uninterrupted run (all but the wall-time columns); a
//! resume with another grid is refused.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A grid of 48 cells, 8 s on one loaded thread (a sixth of a second per cell), so that SIGINT lands
/// while most are still to run.
const GRID: &[&str] = &[
    "sweep",
    "--methods",
    "xpbd,pbd,admm-pd,fast-mass-spring",
    "--iterations",
    "xpbd=5,20,50",
    "--iterations",
    "pbd=5,20,50",
    "--iterations",
    "admm-pd=5,20,50",
    "--iterations",
    "fast-mass-spring=5,20,50",
    "--dt",
    "0.005,0.002",
    "--stiffness",
    "1e3,1e5",
    "--nodes",
    "20",
    "--horizon",
    "20",
    "--reference-window",
    "2",
    "--no-charts",
    "--jobs",
    "1",
];
const CELLS: usize = 48;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("springbench-resume-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn springbench() -> Command {
    Command::new(env!("CARGO_BIN_EXE_springbench"))
}

/// sweep.csv with the timing columns (wall and CPU) blanked.
fn table(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("sweep.csv")).expect("sweep.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let wall: Vec<usize> = header
        .iter()
        .enumerate()
        .filter(|(_, h)| h.starts_with("wall") || h.starts_with("cpu"))
        .map(|(i, _)| i)
        .collect();
    assert_eq!(wall.len(), 5, "wall_s, wall_per_step_s, wall_per_simulated_s, cpu_s, cpu_per_simulated_s");
    lines
        .map(|l| {
            l.split(',').enumerate().map(|(i, c)| if wall.contains(&i) { "" } else { c }).collect::<Vec<_>>().join(",")
        })
        .collect()
}

/// The cells with a row in the side file (a re-timed row is written twice: counted once).
fn rows_in_log(dir: &Path) -> usize {
    let Ok(text) = std::fs::read_to_string(dir.join("sweep-cells.jsonl")) else { return 0 };
    let cells: std::collections::BTreeSet<u64> = text
        .lines()
        .skip(1)
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter_map(|v| v["index"].as_u64())
        .collect();
    cells.len()
}

#[test]
fn an_interrupted_sweep_resumes_to_the_uninterrupted_table() {
    let whole = dir("whole");
    let out = springbench().args(GRID).arg("--out").arg(&whole).output().expect("run springbench");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let want = table(&whole);
    assert_eq!(want.len(), CELLS);

    let cut = dir("cut");
    let mut child = springbench()
        .args(GRID)
        .arg("--out")
        .arg(&cut)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start springbench");
    let start = Instant::now();
    while rows_in_log(&cut) < 3 {
        assert!(start.elapsed() < Duration::from_secs(120), "no rows streamed within 2 minutes");
        assert!(child.try_wait().expect("poll").is_none(), "the sweep ended before it was interrupted");
        std::thread::sleep(Duration::from_millis(20));
    }
    let kill = Command::new("kill").args(["-INT", &child.id().to_string()]).status().expect("kill -INT");
    assert!(kill.success());
    let stopped = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&stopped.stderr);
    assert_eq!(stopped.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains(&format!("--resume {}", cut.display())), "{stderr}");
    assert!(!cut.join("sweep.csv").exists(), "an interrupted sweep writes no sweep.csv");
    let kept = rows_in_log(&cut);
    assert!((3..CELLS).contains(&kept), "{kept} rows kept of {CELLS}: the interruption did not cut the sweep");
    assert!(stderr.contains(&format!("{kept} of {CELLS} rows")), "{stderr}");

    let resumed = springbench().args(GRID).arg("--resume").arg(&cut).output().expect("resume");
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert!(resumed.status.success(), "{stderr}");
    assert!(stderr.contains(&format!("resuming: {kept} of {CELLS} rows")), "{stderr}");
    assert_eq!(rows_in_log(&cut), CELLS, "every cell in the side file");
    assert_eq!(table(&cut), want, "resumed table differs from the uninterrupted one");

    // The same grid again resumes nothing and rewrites the same table.
    let again = springbench().args(GRID).arg("--resume").arg(&cut).output().expect("resume again");
    assert!(again.status.success());
    assert_eq!(rows_in_log(&cut), CELLS);
    assert_eq!(table(&cut), want);

    // Another grid is refused, naming what changed, and the side file is left alone.
    let mut other: Vec<&str> = GRID.to_vec();
    let dt = other.iter().position(|a| *a == "0.005,0.002").expect("dt flag");
    other[dt] = "0.005,0.001";
    let refused = springbench().args(&other).arg("--resume").arg(&cut).output().expect("resume other grid");
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("the grid changed") && stderr.contains("dt 0.002"), "{stderr}");
    assert_eq!(rows_in_log(&cut), CELLS);
    for d in [whole, cut] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn resume_needs_a_started_sweep() {
    let empty = dir("empty");
    std::fs::create_dir_all(&empty).expect("mkdir");
    let out = springbench().args(GRID).arg("--resume").arg(&empty).output().expect("run");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--resume: side file") && stderr.contains("sweep-cells.jsonl: cannot read"), "{stderr}");
    let _ = std::fs::remove_dir_all(empty);
}
