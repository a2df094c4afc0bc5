//! `springbench report` on a sweep table with peer rows (written by `python -m springbench
//! sweep` with peers: extra `custom`, `peer` and `precision` columns): the peers' rows are
//! marked "(peer)" wherever a run is named, their package versions are in the header, and
//! a table whose method is a peer on some rows only is refused, naming the row.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn springbench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_springbench")).current_dir(root()).args(args).output().expect("run springbench")
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("springbench-report-peers-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// The CLI's sweep.csv with the Python sweep's three columns added (ours: not custom, no
/// peer, float64) and a copy of every `xpbd` row as the peer `pypbd-xpbd` (pyPBD 2.2.2);
/// `unmarked` leaves that copy's first row without its peer version. Returns the table
/// and the number of peer rows.
fn with_peer_rows(sweep: &str, unmarked: bool) -> (String, usize) {
    let mut lines = sweep.lines();
    let mut out = format!("{},custom,peer,precision\n", lines.next().expect("a header"));
    let mut peer = Vec::new();
    for line in lines {
        out += &format!("{line},false,,float64\n");
        if let Some(rest) = line.strip_prefix("xpbd,") {
            let version = if unmarked && peer.is_empty() { "" } else { "pyPBD 2.2.2" };
            peer.push(format!("pypbd-xpbd,{rest},true,{version},float64\n"));
        }
    }
    let n = peer.len();
    (out + &peer.concat(), n)
}

#[test]
fn peer_rows_are_marked_and_their_versions_are_in_the_header() {
    let dir = temp("marked");
    let d = dir.to_str().unwrap();
    let sweep = springbench(&[
        "sweep",
        "--methods",
        "xpbd,pbd",
        "--iterations",
        "xpbd=1,20",
        "--dt",
        "0.01,0.001",
        "--stiffness",
        "1e3",
        "--horizon",
        "2",
        "--no-charts",
        "--out",
        d,
    ]);
    assert!(sweep.status.success(), "{}", String::from_utf8_lossy(&sweep.stderr));
    let (table, peers) = with_peer_rows(&std::fs::read_to_string(dir.join("sweep.csv")).unwrap(), false);
    assert_eq!(peers, 4, "xpbd at 2 counts x 2 time steps");
    let csv = dir.join("peers.csv");
    std::fs::write(&csv, table).unwrap();
    let out = dir.join("report");
    // With charts: a peer cannot be re-run by the CLI, which must not stop the report.
    let r = springbench(&["report", csv.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let header = "Peers (other projects' solvers run by springbench.peers in our run loop, marked \"(peer)\"): \
                  pypbd-xpbd: pyPBD 2.2.2, float64.";
    assert!(md.contains(header), "{md}");
    assert_eq!(md.matches("\n| pypbd-xpbd (peer) | ").count(), peers, "{md}");
    assert_eq!(md.matches("\n| xpbd | ").count(), peers, "ours stay unmarked: {md}");
    assert!(!md.contains("| xpbd (peer)") && !md.contains("| pbd (peer)"), "{md}");
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let line =
        html.lines().find(|l| l.starts_with("<p class=\"small\" id=\"peers\">")).expect("the peers' header line");
    assert!(line.contains("pypbd-xpbd: pyPBD 2.2.2, float64."), "{line}");
    let marked = html.matches("<tr class=\"peer\">").count() + html.matches("<tr class=\"diverged peer\">").count();
    assert_eq!(marked, peers, "peer rows of the HTML table");
    assert!(html.contains("<td>pypbd-xpbd (peer)</td>"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_table_without_peer_columns_has_no_peers() {
    let dir = temp("none");
    let r = springbench(&["report", "tests/baseline/sweep.csv", "--no-charts", "--out", dir.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(!md.contains("(peer)") && !md.contains("Peers ("));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_method_that_is_a_peer_on_some_rows_only_is_refused() {
    let dir = temp("mixed");
    let baseline = std::fs::read_to_string(root().join("tests/baseline/sweep.csv")).unwrap();
    let (table, _) = with_peer_rows(&baseline, true);
    let first_peer_row = table.lines().position(|l| l.starts_with("pypbd-xpbd,")).unwrap();
    let csv = dir.join("mixed.csv");
    std::fs::write(&csv, table).unwrap();
    let r = springbench(&["report", csv.to_str().unwrap(), "--no-charts", "--out", dir.join("r").to_str().unwrap()]);
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    // Data rows count from 1 after the header: the second pypbd-xpbd row contradicts the first.
    let want = format!(
        "row {}: method `pypbd-xpbd` has peer = \"pyPBD 2.2.2\", but row {} has peer = \"\"",
        first_peer_row + 1,
        first_peer_row
    );
    assert!(err.contains(&want), "{err}\nwant {want}");
    assert!(!dir.join("r").join("report.md").exists(), "no report from a refused table");
    let _ = std::fs::remove_dir_all(&dir);
}
