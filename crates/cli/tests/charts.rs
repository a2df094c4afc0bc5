//! Charts and reports: `springbench sweep` writes the table, every chart (PNG and SVG)
//! and a self-contained report; `springbench chart` and `springbench report` do the same
//! from a table; a one-row sweep still charts; diverged runs are drawn and listed, not
//! dropped. The binary is `target/release/springbench` (build it first).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn binary() -> PathBuf {
    // Cargo builds the binary for this package's integration tests and names it here.
    PathBuf::from(env!("CARGO_BIN_EXE_springbench"))
}

fn springbench(args: &[&str], out: &Path) -> Output {
    let o = Command::new(binary()).args(args).arg("--out").arg(out).output().expect("run springbench");
    assert!(o.status.success(), "springbench {args:?} failed:\n{}", String::from_utf8_lossy(&o.stderr));
    o
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("springbench-charts-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create temp dir");
    dir
}

/// The charts every sweep gets, per stiffness where the name has `{k}`.
const PER_K: [&str; 8] = [
    "static-error-study-base",
    "static-error-exact",
    "static-bias",
    "cost-accuracy-static",
    "cost-accuracy-final",
    "cost-accuracy-trajectory",
    "rest-shapes",
    "damping-mode1",
];
const ONCE: [&str; 2] = ["dynamics-ek", "dynamics-energy"];

fn chart_stems(ks: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = ONCE.iter().map(|s| s.to_string()).collect();
    for k in ks {
        v.extend(PER_K.iter().map(|s| format!("{s}-k{k}")));
    }
    v
}

/// The convergence charts in `dir`: one per (k, dt) of convergence.csv, which the charts
/// write next to themselves (checked here).
fn convergence_stems(dir: &Path) -> Vec<String> {
    let csv = std::fs::read_to_string(dir.join("convergence.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (k, dt) = (col("stiffness_n_per_m"), col("time_step_s"));
    let mut pairs: Vec<(String, String)> = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[k].to_string(), f[dt].to_string())
        })
        .collect();
    pairs.sort();
    pairs.dedup();
    let mut stems: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter_map(|n| n.strip_suffix(".png").filter(|s| s.starts_with("convergence-k")).map(String::from))
        .collect();
    stems.sort();
    assert_eq!(stems.len(), pairs.len(), "one convergence chart per (k, dt): {stems:?} for {pairs:?}");
    stems
}

/// Every chart exists as a real PNG (signature, header size, non-trivial bytes) and SVG.
fn assert_charts(dir: &Path, ks: &[&str]) {
    for stem in chart_stems(ks).into_iter().chain(convergence_stems(dir)) {
        let png = dir.join(format!("{stem}.png"));
        let bytes = std::fs::read(&png).unwrap_or_else(|e| panic!("{}: {e}", png.display()));
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png signature");
        assert_eq!(&bytes[12..16], b"IHDR");
        let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
        let height = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
        assert!(width >= 800 && height >= 400, "{stem}.png is {width}×{height}");
        assert!(bytes.len() > 20_000, "{stem}.png has only {} bytes", bytes.len());
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{stem}.svg");
        assert!(svg.len() > 5_000, "{stem}.svg has only {} bytes", svg.len());
        assert_outlined_text(&stem, &svg);
    }
}

/// The SVG's text is glyph outlines of the embedded font: no `<text>` element, no font
/// named for the viewer to look up, and every glyph it places defined in the file.
fn assert_outlined_text(stem: &str, svg: &str) {
    assert!(!svg.contains("<text") && !svg.contains("font-family") && !svg.contains("@font-face"), "{stem}.svg");
    let uses: Vec<&str> = svg.split("<use xlink:href=\"#").skip(1).map(|u| u.split('"').next().unwrap()).collect();
    assert!(uses.len() > 100, "{stem}.svg places only {} glyphs", uses.len());
    for id in uses {
        assert!(svg.contains(&format!("<path id=\"{id}\" d=\"m")), "{stem}.svg uses undefined glyph {id}");
    }
}

/// report.html embeds every chart and loads nothing from outside; report.md links the PNGs.
fn assert_report(dir: &Path, ks: &[&str]) -> (String, String) {
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let stems: Vec<String> = chart_stems(ks).into_iter().chain(convergence_stems(dir)).collect();
    assert_eq!(html.matches("src=\"data:image/png;base64,").count(), stems.len());
    assert_eq!(html.matches("src=\"").count(), stems.len(), "only embedded images");
    // Inline scripts only (the player, the table): nothing fetched.
    assert!(!html.contains("href=\"http") && !html.contains("<link") && !html.contains("<script src"));
    assert!(!html.contains("http://") && !html.contains("https://") && !html.contains("fetch("));
    for stem in &stems {
        assert!(md.contains(&format!("]({stem}.png)")), "report.md lacks {stem}.png");
    }
    for section in ["## The study's conclusions, checked", "## Charts", "## Diverged runs", "## Table"] {
        assert!(md.contains(section), "report.md lacks {section}");
    }
    for n in 1..=5 {
        assert!(md.contains(&format!("### {n}. ")), "report.md lacks conclusion {n}");
    }
    (html, md)
}

#[test]
fn the_sweep_writes_table_charts_and_report_and_chart_redraws_them() {
    let dir = temp_dir("small");
    let o = springbench(
        &[
            "sweep",
            "--methods",
            "backward-euler,xpbd,fast-mass-spring,admm-pd,reference",
            "--iterations",
            "xpbd=1,20",
            "--iterations",
            "fast-mass-spring=1,30",
            "--iterations",
            "admm-pd=1,20",
            "--dt",
            "0.02,0.01",
            "--stiffness",
            "1e3",
            "--horizon",
            "8",
            "--reference-window",
            "2",
        ],
        &dir,
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("report.html"), "{stderr}");
    assert!(dir.join("sweep.csv").is_file() && dir.join("sweep.json").is_file());
    assert_charts(&dir, &["1e3"]);
    let (html, md) = assert_report(&dir, &["1e3"]);
    assert!(["SUPPORTED —", "MIXED —", "NOT SUPPORTED —"].iter().any(|v| md.contains(v)), "no verdict in report.md");
    assert!(html.contains("class=\"v "), "verdict badges");
    // The dynamics charts and the player draw the sweep's own recorded runs.
    let ek = std::fs::read_to_string(dir.join("dynamics-ek.svg")).unwrap();
    assert!(ek.contains("Recorded by the sweep's own runs (none made again)"), "recorded dynamics");

    // `chart` from the table alone, into another folder, at another (k, dt).
    let again = temp_dir("small-chart");
    let csv = dir.join("sweep.csv");
    springbench(
        &[
            "chart",
            csv.to_str().unwrap(),
            "--dynamics-stiffness",
            "1e4",
            "--dynamics-dt",
            "0.005",
            "--dynamics-seconds",
            "1",
        ],
        &again,
    );
    assert_charts(&again, &["1e3"]);
    let ek = std::fs::read_to_string(again.join("dynamics-ek.svg")).unwrap();
    // (the text of every outlined string is kept in its group's aria-label)
    assert!(ek.contains("k = 1e4 N/m, dt = 0.005 s"), "dynamics re-run at the flags' (k, dt)");
    // A table read back holds no recordings: every shown run and the reference made again.
    assert!(ek.contains("5 of these runs made again for the charts"), "re-made runs counted");
    // `report --no-charts`: conclusions and table, no images.
    let bare = temp_dir("small-bare");
    springbench(&["report", csv.to_str().unwrap(), "--no-charts"], &bare);
    let html = std::fs::read_to_string(bare.join("report.html")).unwrap();
    assert!(!html.contains("<img") && html.contains("The study's conclusions, checked"));
    assert!(!bare.join("static-bias-k1e3.png").exists());
}

#[test]
fn a_one_row_sweep_still_charts() {
    let dir = temp_dir("one-row");
    springbench(
        &[
            "sweep",
            "--methods",
            "xpbd",
            "--iterations",
            "xpbd=20",
            "--dt",
            "0.01",
            "--stiffness",
            "1e3",
            "--horizon",
            "10",
        ],
        &dir,
    );
    let rows = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    assert_eq!(rows.lines().count(), 2, "one row");
    assert_charts(&dir, &["1e3"]);
    let (_, md) = assert_report(&dir, &["1e3"]);
    assert_eq!(md.matches("NOT TESTED —").count(), 5, "one row decides no conclusion");
}

#[test]
fn diverged_runs_are_drawn_and_listed() {
    // Symplectic Euler is unstable at k = 1e6 for every dt here; PBD and XPBD with one
    // iteration blow up at dt = 0.1.
    let dir = temp_dir("diverged");
    springbench(
        &[
            "sweep",
            "--methods",
            "symplectic-euler,xpbd,backward-euler",
            "--iterations",
            "xpbd=1",
            "--iterations",
            "backward-euler=1",
            "--dt",
            "0.1,0.01",
            "--stiffness",
            "1e6",
            "--horizon",
            "3",
            "--reference-window",
            "1",
        ],
        &dir,
    );
    let csv = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    let diverged = csv.lines().filter(|l| l.contains(",diverged,")).count();
    assert!(diverged >= 3, "expected diverged rows:\n{csv}");
    assert_charts(&dir, &["1e6"]);
    let (_, md) = assert_report(&dir, &["1e6"]);
    // Listed in the report and in every chart caption that plots them.
    let section = md.split("## Diverged runs").nth(1).unwrap().split("## Table").next().unwrap();
    assert_eq!(section.lines().filter(|l| l.starts_with("- ")).count(), diverged, "{section}");
    assert!(section.contains("symplectic-euler k=1e6 dt=0.01"), "{section}");
    for stem in ["static-error-exact-k1e6", "static-error-study-base-k1e6", "cost-accuracy-final-k1e6"] {
        let caption = md.split(&format!("]({stem}.png)")).nth(1).unwrap().split("\n### ").next().unwrap();
        assert!(
            caption.contains("Diverged") && caption.contains("symplectic-euler k=1e6 dt=0.01"),
            "{stem}: {caption}"
        );
    }
    // The chart command reports them too.
    let again = temp_dir("diverged-chart");
    let o = springbench(&["chart", dir.join("sweep.csv").to_str().unwrap(), "--dynamics-stiffness", "1e6"], &again);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("diverged runs drawn as ×") && stderr.contains("symplectic-euler k=1e6 dt=0.1"),
        "{stderr}"
    );
    // Diverged dynamics re-runs are stated on the dynamics charts.
    let ek = std::fs::read_to_string(again.join("dynamics-ek.svg")).unwrap();
    assert!(ek.contains("diverged at"), "symplectic Euler at k = 1e6 diverges in the dynamics re-run");
}

#[test]
fn chart_and_report_refuse_bad_input() {
    let dir = temp_dir("bad");
    let missing = dir.join("nope.csv");
    for args in [vec!["chart", missing.to_str().unwrap()], vec!["report", missing.to_str().unwrap()]] {
        let o = Command::new(binary()).args(&args).arg("--out").arg(&dir).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("nope.csv"));
    }
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "method,iterations\nxpbd,20\n").unwrap();
    let o = Command::new(binary()).args(["chart", bad.to_str().unwrap(), "--out"]).arg(&dir).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let empty = dir.join("empty.csv");
    std::fs::write(&empty, "").unwrap();
    let o = Command::new(binary()).args(["chart", empty.to_str().unwrap(), "--out"]).arg(&dir).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let o = Command::new(binary())
        .args(["chart", bad.to_str().unwrap(), "--dynamics-dt", "-1", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--dynamics-dt"));
}

/// The dynamics charts and the report's player re-run each method at the middle of the
/// sweep's own counts (xpbd 3 and 7 → 7, not the study's 20), at sweep's --dynamics-*
/// flags; a bad flag is refused before the sweep runs.
#[test]
fn dynamics_use_the_sweeps_iteration_counts_and_flags() {
    let dir = temp_dir("dyn-counts");
    let args = [
        "sweep",
        "--methods",
        "xpbd,reference",
        "--iterations",
        "xpbd=3,7",
        "--dt",
        "0.01",
        "--stiffness",
        "1e3",
        "--horizon",
        "3",
        "--reference-window",
        "1",
        "--dynamics-dt",
        "0.005",
        "--dynamics-seconds",
        "1",
    ];
    springbench(&args, &dir);
    let ek = std::fs::read_to_string(dir.join("dynamics-ek.svg")).unwrap();
    assert!(ek.contains("xpbd 7 it") && !ek.contains("xpbd 20 it"), "the sweep's middle count");
    assert!(ek.contains("dt = 0.005 s"), "--dynamics-dt reached the chart");
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(html.contains("id=\"player\"") && html.contains("\"label\":\"xpbd 7 it\""), "the player's run");
    assert!(html.contains("<nav id=\"toc\">") && html.contains("id=\"run-info\">springbench "), "contents, header");
    assert!(!html.contains("<figcaption>"), "charts draw their notes; no caption repeats them");
    let o = Command::new(binary()).args(["sweep", "--dynamics-dt", "0"]).arg("--out").arg(&dir).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("'0' for '--dynamics-dt") && err.contains("must be a finite time step > 0"), "{err}");
}

/// Several scenes, 3-D ones among them: a set of charts per scene (file names suffixed
/// with the scene), every chart titled with its scene, the 3-D rest shapes drawn.
#[test]
fn charts_of_several_3d_scenes_are_grouped_and_titled_by_scene() {
    let dir = temp_dir("scenes");
    springbench(
        &[
            "sweep",
            "--scenes",
            "cloth:nx=4,ny=4,cloth:nx=5,ny=5",
            "--methods",
            "xpbd,backward-euler",
            "--iterations",
            "xpbd=5",
            "--iterations",
            "backward-euler=3",
            "--dt",
            "0.01",
            "--stiffness",
            "1e3",
            "--horizon",
            "5",
            "--reference-window",
            "0",
            "--dynamics-seconds",
            "1",
        ],
        &dir,
    );
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for (scene, slug) in [("cloth:nx=4,ny=4", "cloth-nx4-ny4"), ("cloth:nx=5,ny=5", "cloth-nx5-ny5")] {
        for stem in chart_stems(&["1e3"]) {
            for ext in ["png", "svg"] {
                let path = dir.join(format!("{stem}-{slug}.{ext}"));
                let len = std::fs::metadata(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).len();
                assert!(len > 5_000, "{} has {len} bytes", path.display());
            }
        }
        for title in ["Static error vs time step", "Accuracy vs cost", "Rest shapes vs the exact equilibrium"] {
            assert!(
                md.lines().any(|l| l.starts_with("### ") && l.contains(title) && l.ends_with(&format!("— {scene}"))),
                "no `{title} … — {scene}` chart in report.md"
            );
        }
    }
    assert!(md.contains("scenes cloth:nx=4,ny=4; cloth:nx=5,ny=5"), "the summary names the scenes");
}
