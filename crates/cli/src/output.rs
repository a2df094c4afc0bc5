//! Writing tables and JSON: deterministic bytes for the same inputs; removing the charts
//! an earlier run left in an output folder.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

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

/// Every chart file this process wrote, by folder: what [`remove_stale_charts`] keeps.
/// One process is one command, so this is "written by this run"; recording at the single
/// place charts are saved means no command can forget a chart.
static WRITTEN: Mutex<BTreeMap<PathBuf, BTreeSet<String>>> = Mutex::new(BTreeMap::new());

/// The folder as one key whatever way it was named (`out`, `./out`, an absolute path).
fn folder_key(dir: &Path) -> PathBuf {
    fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf())
}

/// Records that this run wrote the chart file `path` (called where charts are saved).
pub fn note_written_chart(path: &Path) {
    let (Some(dir), Some(name)) = (path.parent(), path.file_name().and_then(|n| n.to_str())) else { return };
    let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
    let mut written = WRITTEN.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    written.entry(folder_key(dir)).or_default().insert(name.to_string());
}

/// Removes the PNG and SVG charts in `dir` that an earlier run left: files named like a
/// chart of a kind this run wrote into `dir` (sweep charts, or stability maps) that this
/// run did not write, e.g. `static-bias-k1e9.png` from a sweep over other stiffnesses.
/// Says on stderr which were removed. Touches nothing else: other names, other kinds
/// (a sweep keeps the stability maps next to it), folders, links; and nothing at all if
/// this run wrote no chart there (`--no-charts`). Call it once a command has written
/// everything.
pub fn remove_stale_charts(dir: &Path) -> Result<Vec<String>, Failure> {
    let written = {
        let all = WRITTEN.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        all.get(&folder_key(dir)).cloned().unwrap_or_default()
    };
    let kinds: BTreeSet<&str> = written.iter().filter_map(|n| crate::charts::chart_kind(n)).collect();
    if kinds.is_empty() {
        return Ok(Vec::new());
    }
    let entries = fs::read_dir(dir).map_err(|e| Failure::io(&format!("cannot list {}", dir.display()), e))?;
    let mut stale = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| Failure::io(&format!("cannot list {}", dir.display()), e))?;
        let Ok(name) = entry.file_name().into_string() else { continue };
        // `file_type` does not follow links: a link named like a chart is not ours.
        let is_file = entry.file_type().is_ok_and(|t| t.is_file());
        if is_file && !written.contains(&name) && crate::charts::chart_kind(&name).is_some_and(|k| kinds.contains(k)) {
            stale.push(name);
        }
    }
    stale.sort();
    for name in &stale {
        let path = dir.join(name);
        fs::remove_file(&path).map_err(|e| Failure::io(&format!("cannot remove stale chart {}", path.display()), e))?;
    }
    if !stale.is_empty() {
        eprintln!(
            "springbench: removed {} stale chart file{} of an earlier run from {}: {}",
            stale.len(),
            if stale.len() == 1 { "" } else { "s" },
            dir.display(),
            stale.join(", ")
        );
    }
    Ok(stale)
}

/// A file format of trajectory frames for other tools (`run --frames`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FrameFormat {
    /// VTK XML unstructured grids, one `.vtu` per frame, and a `.pvd` time series
    /// (ParaView; Blender and Houdini through their VTK importers).
    Vtu,
    /// Wavefront OBJ, one per frame: vertices and line elements (Blender, Houdini).
    Obj,
    /// ASCII PLY, one per frame: vertices and edges (Blender, Houdini, MeshLab).
    Ply,
}

/// Writes the recorded frames of `run` in `format` under `dir/<format>/`, springs as line
/// cells, 3 coordinates per point (z = 0 in the plane), frame files numbered with the
/// same width so tools sort them. Returns the files' folder.
///
/// Written by hand rather than through a crate: these are three plain text formats of a
/// few lines each, and the VTK crates pull in an XML stack for what is `format!` here.
pub fn write_frames<const D: usize>(
    dir: &Path,
    scene: &springbench_core::Scene<D>,
    run: &RunResult<D>,
    format: FrameFormat,
) -> Result<PathBuf, Failure> {
    use std::fmt::Write as _;
    let name = match format {
        FrameFormat::Vtu => "vtu",
        FrameFormat::Obj => "obj",
        FrameFormat::Ply => "ply",
    };
    let folder = dir.join(name);
    create_dir(&folder)?;
    let digits = run.frames.len().to_string().len().max(4);
    let point =
        |p: &springbench_core::Vector<D>| -> [f64; 3] { std::array::from_fn(|c| if c < D { p[c] } else { 0.0 }) };
    let springs = scene.springs();
    let pinned: Vec<u8> = (0..scene.len()).map(|n| scene.is_pinned(n) as u8).collect();
    let write = |path: &Path, text: &str| {
        fs::write(path, text).map_err(|e| Failure::io(&format!("cannot write {}", path.display()), e))
    };
    let mut pvd = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (f, (t, frame)) in run.frame_time.iter().zip(&run.frames).enumerate() {
        let file = format!("trajectory_{f:0digits$}.{name}");
        let mut s = String::new();
        match format {
            FrameFormat::Vtu => {
                let _ = writeln!(s, "<?xml version=\"1.0\"?>");
                let _ = writeln!(s, "<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">");
                let _ = writeln!(s, "  <UnstructuredGrid>");
                let _ = writeln!(
                    s,
                    "    <FieldData><DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{t}</DataArray></FieldData>"
                );
                let _ =
                    writeln!(s, "    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">", frame.len(), springs.len());
                let _ = writeln!(
                    s,
                    "      <PointData Scalars=\"pinned\"><DataArray type=\"UInt8\" Name=\"pinned\" format=\"ascii\">"
                );
                let _ = writeln!(s, "        {}", pinned.iter().map(|p| p.to_string()).collect::<Vec<_>>().join(" "));
                let _ = writeln!(s, "      </DataArray></PointData>");
                let _ =
                    writeln!(s, "      <Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">");
                for p in frame {
                    let [x, y, z] = point(p);
                    let _ = writeln!(s, "        {x} {y} {z}");
                }
                let _ = writeln!(s, "      </DataArray></Points>");
                let _ = writeln!(s, "      <Cells>");
                let _ = writeln!(s, "        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">");
                for sp in springs {
                    let _ = writeln!(s, "          {} {}", sp.i, sp.j);
                }
                let _ = writeln!(s, "        </DataArray>");
                let offsets: Vec<String> = (1..=springs.len()).map(|k| (2 * k).to_string()).collect();
                let _ = writeln!(
                    s,
                    "        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">{}</DataArray>",
                    offsets.join(" ")
                );
                // 3 is VTK_LINE.
                let types = vec!["3"; springs.len()].join(" ");
                let _ = writeln!(
                    s,
                    "        <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">{types}</DataArray>"
                );
                let _ = writeln!(s, "      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>");
                let _ = writeln!(pvd, "    <DataSet timestep=\"{t}\" part=\"0\" file=\"{name}/{file}\"/>");
            }
            FrameFormat::Obj => {
                let _ = writeln!(s, "# springbench {} t = {t} s", run.method);
                for p in frame {
                    let [x, y, z] = point(p);
                    let _ = writeln!(s, "v {x} {y} {z}");
                }
                for sp in springs {
                    let _ = writeln!(s, "l {} {}", sp.i + 1, sp.j + 1);
                }
            }
            FrameFormat::Ply => {
                let _ = writeln!(s, "ply\nformat ascii 1.0\ncomment springbench {} t = {t} s", run.method);
                let _ = writeln!(
                    s,
                    "element vertex {}\nproperty double x\nproperty double y\nproperty double z",
                    frame.len()
                );
                let _ = writeln!(
                    s,
                    "element edge {}\nproperty int vertex1\nproperty int vertex2\nend_header",
                    springs.len()
                );
                for p in frame {
                    let [x, y, z] = point(p);
                    let _ = writeln!(s, "{x} {y} {z}");
                }
                for sp in springs {
                    let _ = writeln!(s, "{} {}", sp.i, sp.j);
                }
            }
        }
        write(&folder.join(&file), &s)?;
    }
    if format == FrameFormat::Vtu {
        pvd += "  </Collection>\n</VTKFile>\n";
        write(&dir.join("trajectory.pvd"), &pvd)?;
    }
    Ok(folder)
}
