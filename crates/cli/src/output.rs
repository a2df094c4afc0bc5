//! Writing tables and JSON: deterministic bytes for the same inputs.

use std::fs;
use std::path::Path;

use serde::Serialize;
use springbench_core::RunResult;

use crate::Failure;

/// A progress bar on stderr when it is a terminal (nothing otherwise), with `template`.
pub fn progress_bar(template: &str) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(0);
        bar.set_style(indicatif::ProgressStyle::with_template(template).expect("valid template"));
        bar
    })
}

/// Creates `dir` (and parents).
pub fn create_dir(dir: &Path) -> Result<(), Failure> {
    fs::create_dir_all(dir).map_err(|e| Failure::io(&format!("cannot create {}", dir.display()), e))
}

/// Writes `value` as pretty JSON to `path`.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<(), Failure> {
    let text = serde_json::to_string_pretty(value).expect("JSON of plain data");
    fs::write(path, text + "\n").map_err(|e| Failure::io(&format!("cannot write {}", path.display()), e))
}

/// Writes serialisable rows as CSV (header from the field names).
pub fn write_csv<T: Serialize>(path: &Path, rows: impl IntoIterator<Item = T>) -> Result<(), Failure> {
    let fail = |e: &dyn std::fmt::Display| Failure::io(&format!("cannot write {}", path.display()), e);
    let mut w = csv::Writer::from_path(path).map_err(|e| fail(&e))?;
    for row in rows {
        w.serialize(row).map_err(|e| fail(&e))?;
    }
    w.flush().map_err(|e| fail(&e))
}

#[derive(Serialize)]
struct EnergyRow {
    time_s: f64,
    kinetic_j: f64,
    elastic_j: f64,
    gravity_j: f64,
    total_j: f64,
}

/// `energy.csv`: one row per step.
pub fn write_energy<const D: usize>(path: &Path, run: &RunResult<D>) -> Result<(), Failure> {
    write_csv(
        path,
        run.time.iter().zip(&run.energies).map(|(&t, e)| EnergyRow {
            time_s: t,
            kinetic_j: e.kinetic,
            elastic_j: e.elastic,
            gravity_j: e.gravity,
            total_j: e.total(),
        }),
    )
}

/// `trajectory.csv`: one row per recorded frame and node, `time_s,node,x_m,y_m[,z_m]`.
pub fn write_trajectory<const D: usize>(path: &Path, run: &RunResult<D>) -> Result<(), Failure> {
    let fail = |e: &dyn std::fmt::Display| Failure::io(&format!("cannot write {}", path.display()), e);
    let mut w = csv::Writer::from_path(path).map_err(|e| fail(&e))?;
    let mut header = vec!["time_s".to_string(), "node".to_string()];
    header.extend(["x_m", "y_m", "z_m"][..D].iter().map(|s| s.to_string()));
    w.write_record(&header).map_err(|e| fail(&e))?;
    for (t, frame) in run.frame_time.iter().zip(&run.frames) {
        for (n, p) in frame.iter().enumerate() {
            let mut record = vec![t.to_string(), n.to_string()];
            record.extend(p.iter().map(|c| c.to_string()));
            w.write_record(&record).map_err(|e| fail(&e))?;
        }
    }
    w.flush().map_err(|e| fail(&e))
}
