//! `--cost cpu|wall`: a fresh sweep's table has `cpu_s` and `cpu_per_simulated_s`, and its
//! report ranks and tabulates by CPU time unless `--cost wall`; a table written before
//! the CPU columns existed (the committed baseline) reports by wall time as it always
//! did, and `--cost cpu` on it is refused with a message naming the column.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn springbench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_springbench")).current_dir(root()).args(args).output().expect("run springbench")
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The header line of the fastest-to-accuracy table of `report.md` in `dir` for the final
/// error, and the header of the table of runs.
fn headers(dir: &Path) -> (String, String) {
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let fastest = md.lines().find(|l| l.starts_with("| k (N/m) | dt (s) | target (m) | fastest")).unwrap().to_string();
    let table = md.lines().find(|l| l.starts_with("| method | iterations |")).unwrap().to_string();
    (fastest, table)
}

#[test]
fn the_report_says_which_cost_it_ranks() {
    let dir = std::env::temp_dir().join(format!("springbench-cost-flag-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let sweep = dir.join("sweep");
    ok(&springbench(&[
        "sweep",
        "--methods",
        "pbd,xpbd",
        "--iterations",
        "pbd=1",
        "--iterations",
        "xpbd=10",
        "--dt",
        "0.01",
        "--stiffness",
        "1e3",
        "--reference-window",
        "0",
        "--no-static-bias",
        "--no-study-base",
        "--no-charts",
        "--out",
        sweep.to_str().unwrap(),
    ]));
    let csv = std::fs::read_to_string(sweep.join("sweep.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let at = |c: &str| header.iter().position(|h| *h == c).unwrap_or_else(|| panic!("{c} missing: {header:?}"));
    // Beside the wall columns, and filled on every row.
    assert_eq!(at("cpu_s"), at("wall_per_simulated_s") + 1);
    for line in csv.lines().skip(1) {
        let cells: Vec<&str> = line.split(',').collect();
        let (cpu, per_s): (f64, f64) =
            (cells[at("cpu_s")].parse().unwrap(), cells[at("cpu_per_simulated_s")].parse().unwrap());
        let simulated: f64 = cells[at("simulated_s")].parse().unwrap();
        assert!(cpu > 0.0 && (per_s - cpu / simulated).abs() <= 1e-12 * per_s.abs().max(1e-300), "{line}");
    }
    // The sweep's own report: CPU time by default.
    let (fastest, table) = headers(&sweep);
    assert!(fastest.contains("| CPU (s) |"), "{fastest}");
    assert!(table.ends_with("| cpu_per_simulated_s |"), "{table}");
    // The same table reported by wall time.
    let wall = dir.join("wall");
    let table_path = sweep.join("sweep.csv");
    ok(&springbench(&[
        "report",
        table_path.to_str().unwrap(),
        "--no-charts",
        "--cost",
        "wall",
        "--out",
        wall.to_str().unwrap(),
    ]));
    let (fastest, table) = headers(&wall);
    assert!(fastest.contains("| wall (s) |"), "{fastest}");
    assert!(table.ends_with("| wall_per_simulated_s |"), "{table}");

    // The committed baseline has no cpu_s: wall time by default, --cost cpu refused.
    let old = dir.join("old");
    ok(&springbench(&["report", "tests/baseline/sweep.csv", "--no-charts", "--out", old.to_str().unwrap()]));
    assert!(headers(&old).0.contains("| wall (s) |"));
    let refused = springbench(&[
        "report",
        "tests/baseline/sweep.csv",
        "--no-charts",
        "--cost",
        "cpu",
        "--out",
        old.to_str().unwrap(),
    ]);
    assert!(!refused.status.success());
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(stderr.contains("cpu_s") && stderr.contains("--cost wall"), "{stderr}");
    let bad = springbench(&["chart", "tests/baseline/sweep.csv", "--cost", "user", "--out", old.to_str().unwrap()]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("expected cpu or wall"));
    let _ = std::fs::remove_dir_all(&dir);
}
