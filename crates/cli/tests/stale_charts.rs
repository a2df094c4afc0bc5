//! A run into a folder that holds charts an earlier run wrote (listed in the folder's
//! manifest) removes those it did not write again (of the kinds it writes) and says so;
//! files springbench did not write, even named like charts, and other kinds of chart stay
//! as they were. The binary is `target/release/springbench`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn springbench(args: &[&str], out: &Path) -> Output {
    let o = Command::new(env!("CARGO_BIN_EXE_springbench")).args(args).arg("--out").arg(out).output().expect("run");
    assert!(o.status.success(), "springbench {args:?} failed:\n{}", String::from_utf8_lossy(&o.stderr));
    o
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("springbench-stale-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create temp dir");
    dir
}

/// A small, fast sweep at one stiffness.
fn sweep(k: &str) -> Vec<&str> {
    vec![
        "sweep",
        "--methods",
        "backward-euler",
        "--iterations",
        "backward-euler=1",
        "--dt",
        "0.01",
        "--stiffness",
        k,
        "--horizon",
        "2",
        "--reference-window",
        "1",
    ]
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    v.sort();
    v
}

/// Files that are not this run's charts, with their contents.
const KEEP: [(&str, &str); 5] = [
    ("notes.png", "not a chart"),
    ("my-static-bias-k1e3.png", "a user's file that merely contains a chart name"),
    ("static-bias-k1e3.csv", "not an image"),
    ("stability-xpbd.png", "a stability map: another kind of chart, from another command"),
    ("README.txt", "hello"),
];

#[test]
fn a_sweep_removes_the_charts_of_an_earlier_sweep_and_nothing_else() {
    let dir = temp_dir("sweep");
    springbench(&sweep("1e3"), &dir);
    assert!(dir.join("static-bias-k1e3.png").is_file() && dir.join("cost-accuracy-trajectory-k1e3.svg").is_file());
    for (name, text) in KEEP {
        std::fs::write(dir.join(name), text).unwrap();
    }
    // A folder named like a chart is not a chart file.
    std::fs::remove_file(dir.join("rest-shapes-k1e3.png")).unwrap();
    std::fs::create_dir(dir.join("rest-shapes-k1e3.png")).unwrap();

    let o = springbench(&sweep("1e4"), &dir);
    let stderr = String::from_utf8_lossy(&o.stderr);
    let left = names(&dir);
    let stale: Vec<&String> =
        left.iter().filter(|n| n.contains("k1e3") && (n.ends_with(".png") || n.ends_with(".svg"))).collect();
    assert_eq!(stale, ["my-static-bias-k1e3.png", "rest-shapes-k1e3.png"], "left: {left:?}");
    assert!(dir.join("rest-shapes-k1e3.png").is_dir());
    for (name, text) in KEEP {
        assert_eq!(std::fs::read_to_string(dir.join(name)).unwrap(), text, "{name} was touched");
    }
    for stem in [
        "static-error-study-base",
        "static-error-exact",
        "static-bias",
        "cost-accuracy-static",
        "cost-accuracy-final",
        "cost-accuracy-trajectory",
        "rest-shapes",
    ] {
        for ext in ["png", "svg"] {
            assert!(dir.join(format!("{stem}-k1e4.{ext}")).is_file(), "{stem}-k1e4.{ext}");
            if (stem, ext) != ("rest-shapes", "png") {
                assert!(stderr.contains(&format!("{stem}-k1e3.{ext}")), "not reported: {stem}-k1e3.{ext}\n{stderr}");
            }
        }
    }
    // The dynamics charts were written again, so they stay.
    assert!(dir.join("dynamics-ek.png").is_file() && dir.join("dynamics-energy.svg").is_file());
    // 9 per-k charts (rest-shapes-k1e3.png is a folder) and the (k, dt) convergence chart.
    assert!(stderr.contains("convergence-k1e3-dt0.01-mid-fall.png"), "{stderr}");
    // The new grid removed the earlier sweep's files (listed in the manifest) first.
    assert!(stderr.contains("files of the earlier sweep"), "{stderr}");
    assert!(!stderr.contains("notes.png") && !stderr.contains("stability-xpbd"), "{stderr}");

    // A run that writes no charts removes none; a chart named like one but not written by
    // springbench is never removed (it used to be, by its name alone).
    let csv = dir.join("sweep.csv");
    std::fs::write(dir.join("static-bias-k1e9.png"), "from an even older run").unwrap();
    let o = springbench(&["report", csv.to_str().unwrap(), "--no-charts"], &dir);
    assert!(!String::from_utf8_lossy(&o.stderr).contains("removed"));
    assert!(dir.join("static-bias-k1e9.png").is_file());
    let o = springbench(&["chart", csv.to_str().unwrap()], &dir);
    assert!(!String::from_utf8_lossy(&o.stderr).contains("removed"));
    assert!(dir.join("static-bias-k1e9.png").is_file() && dir.join("static-bias-k1e4.png").is_file());
    // Charts of another table replace springbench's own k = 1e4 charts, and nothing else.
    let other = temp_dir("sweep-other");
    springbench(&sweep("2e3"), &other);
    let o = springbench(&["chart", other.join("sweep.csv").to_str().unwrap()], &dir);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("stale files an earlier run wrote") && stderr.contains("static-bias-k1e4.png"), "{stderr}");
    assert!(!dir.join("static-bias-k1e4.png").exists() && dir.join("static-bias-k2e3.png").is_file());
    assert_eq!(std::fs::read_to_string(dir.join("static-bias-k1e9.png")).unwrap(), "from an even older run");
    let o = springbench(&["chart", other.join("sweep.csv").to_str().unwrap()], &dir);
    assert!(!String::from_utf8_lossy(&o.stderr).contains("removed"));
    let _ = std::fs::remove_dir_all(other);
}

#[test]
fn a_stability_map_removes_old_maps_but_not_the_sweep_charts_beside_them() {
    let dir = temp_dir("stability");
    // An earlier map of springbench's, and files of the user's named like maps and charts.
    let earlier =
        ["stability", "--methods", "pbd", "--dt-range", "1e-3,1e-2,2", "--stiffness", "1e3", "--horizon", "2"];
    springbench(&earlier, &dir);
    assert!(dir.join("stability-pbd.png").is_file());
    std::fs::write(dir.join("stability-xpbd.png"), "a map of mine").unwrap();
    std::fs::write(dir.join("static-bias-k1e3.png"), "a sweep chart").unwrap();
    let args = [
        "stability",
        "--methods",
        "symplectic-euler",
        "--dt-range",
        "1e-3,1e-2,2",
        "--stiffness",
        "1e3",
        "--horizon",
        "2",
    ];
    let o = springbench(&args, &dir);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("stability-pbd.png, stability-pbd.svg"), "{stderr}");
    assert!(!dir.join("stability-pbd.png").exists() && !dir.join("stability-pbd.svg").exists());
    assert_eq!(std::fs::read_to_string(dir.join("static-bias-k1e3.png")).unwrap(), "a sweep chart");
    assert_eq!(std::fs::read_to_string(dir.join("stability-xpbd.png")).unwrap(), "a map of mine");
    // The map's SVG text is outlines too.
    let svg = std::fs::read_to_string(dir.join("stability-symplectic-euler.svg")).unwrap();
    assert!(!svg.contains("<text") && !svg.contains("font-family") && svg.contains("<use xlink:href=\"#g"));
}
