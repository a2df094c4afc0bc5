//! The study's default sweep is the regression baseline: every non-wall column of
//! `springbench sweep` (no flags) is byte-identical to `tests/baseline/sweep.csv`, which
//! changed once on purpose (the shared reference; see the second test). Columns added
//! since (the modal damping columns, `cpu_s` and `cpu_per_simulated_s`) are allowed; the
//! baseline's are checked. The timing columns (wall and CPU time) differ between reruns
//! and are blanked wherever they are.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Rows of a sweep table with the wall-time columns blanked, one string per row, keeping
/// only the columns named in `columns` (in that order): a table may gain columns (the
/// modal damping columns of issue 21 came after this baseline), the baseline's stay
/// checked byte for byte.
fn without_wall(text: &str, columns: &[&str]) -> Vec<String> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let keep: Vec<usize> = columns
        .iter()
        .map(|c| header.iter().position(|h| h == c).unwrap_or_else(|| panic!("column {c} missing from {header:?}")))
        .collect();
    let wall: Vec<usize> = header.iter().enumerate().filter(|(_, h)| is_timing(h)).map(|(i, _)| i).collect();
    // The baseline has the three wall columns; a fresh table also the two CPU columns.
    assert!([3, 5].contains(&wall.len()), "timing columns of {header:?}");
    std::iter::once(columns.join(","))
        .chain(lines.map(|line| {
            // Text cells hold no commas (method names, outcomes, divergence reasons, the
            // default sweep's scene `rope`).
            let cells: Vec<&str> = line.split(',').collect();
            keep.iter().map(|&i| if wall.contains(&i) { "" } else { cells[i] }).collect::<Vec<_>>().join(",")
        }))
        .collect()
}

/// A column that differs between reruns: a wall or CPU time.
fn is_timing(column: &str) -> bool {
    column.starts_with("wall") || column == "cpu_s" || column == "cpu_per_simulated_s"
}

#[test]
fn default_sweep_matches_the_committed_baseline() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let baseline = std::fs::read_to_string(root.join("tests/baseline/sweep.csv")).expect("committed baseline");
    let dir: PathBuf = std::env::temp_dir().join(format!("springbench-baseline-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_springbench"))
        .args(["sweep", "--no-charts", "--out"])
        .arg(&dir)
        .output()
        .expect("run springbench");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let fresh = std::fs::read_to_string(dir.join("sweep.csv")).expect("sweep.csv written");
    let columns: Vec<&str> = baseline.lines().next().expect("a header").split(',').collect();
    let (want, got) = (without_wall(&baseline, &columns), without_wall(&fresh, &columns));
    // The modal damping columns are there for every row (issue 21).
    let fresh_header = fresh.lines().next().unwrap_or_default();
    for c in [
        "damping_ratio_mode1",
        "damping_ratio_target_mode1",
        "numerical_damping_mode1",
        "period_mode1_s",
        "period_error_mode1",
        "damping_window_mode1",
        "cpu_s",
        "cpu_per_simulated_s",
    ] {
        assert!(fresh_header.split(',').any(|h| h == c), "{c} missing from {fresh_header}");
    }
    let changed: Vec<String> = want
        .iter()
        .zip(&got)
        .enumerate()
        .filter(|(_, (a, b))| a != b)
        .map(|(i, (a, b))| format!("row {i}:\n  baseline {a}\n  now      {b}"))
        .collect();
    assert!(
        changed.is_empty() && want.len() == got.len(),
        "{} of {} rows differ from tests/baseline/sweep.csv (rows {} vs {}):\n{}",
        changed.len(),
        want.len(),
        want.len(),
        got.len(),
        changed.join("\n")
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The columns computed from the reference trajectory, and how much each may move when
/// the reference is recomputed (the accuracy the README states, checked against
/// independent finer runs in tests/reference_accuracy.rs): (column, relative tolerance
/// of the reference quantity, absolute floor). `period_error` and `ek_first_peak_error`
/// are ratios to the reference, so they move by (1 + |value|) times its relative change.
const REFERENCE_COLUMNS: [(&str, f64, f64); 5] = [
    ("ek_period_reference_s", 1e-6, 0.0),
    ("period_error", 1e-6, 0.0),
    ("ek_first_peak_reference_j", 1e-9, 0.0),
    ("ek_first_peak_error", 1e-9, 0.0),
    ("energy_loss_per_oscillation_reference", 0.0, 1e-10),
];

/// Rows of a table as (header, cells).
fn cells(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut lines = text.lines();
    let header = lines.next().expect("a header").split(',').map(str::to_string).collect();
    (header, lines.map(|l| l.split(',').map(str::to_string).collect()).collect())
}

/// The baseline before the reference was shared between time steps (one RK4 run per
/// (k, dt), its internal step dividing that dt only, and `reference` rows run over the
/// whole 60 s horizon) against today's: every non-wall cell of every other row is
/// byte-identical, and the reference-derived columns move by less than their stated
/// accuracy. The `reference` rows themselves now cover the reference window (10 s)
/// instead of 60 s: the undamped rope is chaotic (two RK4 runs whose internal steps
/// differ part by 1e-4 m at t = 10 s at k = 1e6), so their 60 s values were not
/// reproducible — the old table had three different "exact" final shapes for one
/// trajectory — and they are left out of this comparison.
#[test]
fn sharing_the_reference_moved_only_reference_columns_within_their_accuracy() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/baseline");
    let read = |name: &str| std::fs::read_to_string(root.join(name)).expect("committed baseline");
    let (header, before) = cells(&read("sweep-per-dt-reference.csv"));
    let (header_now, now) = cells(&read("sweep.csv"));
    // Columns added since (issue 21's mode-1 damping columns) come after the old ones.
    assert_eq!(header[..], header_now[..header.len()]);
    assert_eq!(before.len(), now.len());
    let method = header.iter().position(|h| h == "method").unwrap();
    let diverged_at = header.iter().position(|h| h == "diverged_at_s").unwrap();
    let (mut identical, mut within, mut reference_rows, mut redetected) = (0, 0, 0, 0);
    for (a, b) in before.iter().zip(&now) {
        assert_eq!(a[method], b[method]);
        if a[method] == "reference" {
            reference_rows += 1;
            continue;
        }
        // Issue 23's energy rule moved these rows on purpose (detected at the onset); the
        // comparison with the older table is about the shared reference only.
        if a[diverged_at] != b[diverged_at] {
            redetected += 1;
            continue;
        }
        for (i, name) in header.iter().enumerate() {
            if is_timing(name) {
                continue;
            }
            if let Some(&(_, relative, floor)) = REFERENCE_COLUMNS.iter().find(|(c, _, _)| c == name) {
                let (x, y): (f64, f64) = match (a[i].parse(), b[i].parse()) {
                    (Ok(x), Ok(y)) => (x, y),
                    _ => {
                        assert_eq!(a[i], b[i], "{name}: {} vs {}", a[i], b[i]);
                        continue;
                    }
                };
                let bound = relative * (1.0 + x.abs()).max(x.abs()) + floor;
                assert!((x - y).abs() <= bound, "{} {name}: {x} -> {y}, more than {bound:e}", a[method]);
                within += 1;
            } else {
                assert_eq!(a[i], b[i], "{} {name}: {} vs {}", a[method], a[i], b[i]);
                identical += 1;
            }
        }
    }
    eprintln!(
        "{identical} cells identical, {within} reference cells within accuracy, {reference_rows} reference rows, \
         {redetected} rows whose divergence the energy rule moved"
    );
    assert_eq!(reference_rows, 6);
    assert_eq!(redetected, 16, "the rows of the divergence rule's baseline change (README.md of tests/baseline)");
}
