//! The side file of a streamed sweep, `sweep-cells.jsonl`: the sweep's plan on the first
//! line, then one finished row per line with its cell's grid index, appended and written
//! through as each cell finishes. An interrupted sweep therefore keeps every finished
//! row, and `--resume` reads them back (exactly: JSON numbers are read back bit for bit)
//! and runs only the others.
//!
//! Integrity: every row line carries the checksum of the plan (`plan`) and a checksum
//! (`check`) of the plan's checksum, its own line number and its content. `--resume`
//! refuses, naming the line, a row that does not verify (edited, moved or duplicated by
//! hand, copied from another file), a row of another plan, and an index given twice with
//! different results (only the wall-time columns may differ: a re-timed row). Refused,
//! not recomputed: a side file that does not verify means something other than this
//! sweep wrote it, and the user should know before trusting any of it (a sweep without
//! `--resume` recomputes everything). A torn last line (a process killed while writing
//! it) is dropped, as before.

use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};
use springbench_core::sweep::{Cell, SweepPlan, SweepRow};

use crate::Failure;
use crate::output::{OutputDir, checksum};

/// The side file's name in the output folder.
pub const FILE_NAME: &str = "sweep-cells.jsonl";

/// Version of the side file's format, so that a future change is refused, not misread.
/// 2: rows may appear twice (re-timed), and plans carry `reference_rows`.
/// 3: rows carry the plan's checksum and their own (`plan`, `check`).
const FORMAT: u32 = 3;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Header {
    springbench_sweep_cells: u32,
    plan: SweepPlan,
}

/// What a row line's checksum covers, besides the plan's checksum and the line number.
#[derive(Serialize)]
struct Body<'a> {
    index: usize,
    row: &'a SweepRow,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Line {
    index: usize,
    row: SweepRow,
    /// [`checksum`] of the plan's JSON.
    plan: String,
    /// [`line_check`] of this line.
    check: String,
}

/// The checksum of row line `line_no` (1-based, the header is line 1) holding `row` of
/// cell `index`, in the side file of the plan whose checksum is `plan`.
fn line_check(plan: &str, line_no: usize, index: usize, row: &SweepRow) -> String {
    let body = serde_json::to_string(&Body { index, row }).expect("JSON of plain data");
    checksum(format!("{plan} {line_no} {body}").as_bytes())
}

fn plan_checksum(plan: &SweepPlan) -> String {
    checksum(serde_json::to_string(plan).expect("JSON of plain data").as_bytes())
}

/// The row without its timing columns (wall and CPU), as JSON: what a re-timed row keeps.
fn without_wall(row: &SweepRow) -> String {
    let mut row = row.clone();
    row.wall_s = 0.0;
    row.wall_per_step_s = 0.0;
    row.wall_per_simulated_s = 0.0;
    row.cpu_s = None;
    row.cpu_per_simulated_s = None;
    serde_json::to_string(&row).expect("JSON of plain data")
}

struct Writer {
    file: std::fs::File,
    /// The line number the next row gets.
    next_line: usize,
}

/// An open side file, shared by the threads that finish cells.
pub struct CellLog {
    path: PathBuf,
    plan: String,
    writer: Mutex<Writer>,
}

fn io(path: &Path, what: &str) -> impl Fn(std::io::Error) -> Failure {
    let path = path.to_path_buf();
    let what = what.to_string();
    move |e| Failure::output(&path, format!("cannot {what} it: {e}"))
}

/// "xpbd, 20 iterations, dt 0.01 s, k 1000 N/m, rope (10 nodes)": a cell in messages.
fn describe(c: &Cell) -> String {
    let iterations = c.iterations.map_or(String::new(), |n| format!(", {n} iterations"));
    format!("{}{iterations}, dt {} s, k {} N/m, {} ({} nodes)", c.method, c.time_step, c.stiffness, c.scene, c.nodes)
}

/// Whether `row` is the row of `cell` (its grid columns).
fn matches(row: &SweepRow, cell: &Cell) -> bool {
    row.method == cell.method
        && row.iterations == cell.iterations
        && row.time_step_s == cell.time_step
        && row.stiffness_n_per_m == cell.stiffness
        && row.nodes == cell.nodes
        && row.scene == cell.scene
}

impl CellLog {
    /// Starts a new side file in `out` for `plan` (replacing an older one whole: the header
    /// goes through a temporary file) and lists it in the folder's manifest.
    pub fn create(out: &OutputDir, plan: &SweepPlan) -> Result<Self, Failure> {
        let path = out.path(FILE_NAME);
        let header = Header { springbench_sweep_cells: FORMAT, plan: plan.clone() };
        let text = serde_json::to_string(&header).expect("JSON of plain data") + "\n";
        crate::output::write_atomic(&path, text.as_bytes())?;
        out.record(FILE_NAME, None)?;
        let file = OpenOptions::new().append(true).open(&path).map_err(io(&path, "open"))?;
        Ok(Self { path, plan: plan_checksum(plan), writer: Mutex::new(Writer { file, next_line: 2 }) })
    }

    /// Opens the side file of an interrupted sweep in `out`: checks that it was started
    /// for the same `plan` (same grid, settings and scene) and that every row verifies
    /// (see the [module docs](self)), and returns the rows already there, in grid order
    /// (`None` for cells still to run). A torn last line (a process killed while writing
    /// it) is dropped from the file; any other line that does not read or verify is an
    /// error naming it.
    pub fn resume(out: &OutputDir, plan: &SweepPlan) -> Result<(Self, Vec<Option<SweepRow>>), Failure> {
        let path = out.path(FILE_NAME);
        let shown = path.display();
        let bytes = springbench_core::input::read_bytes_limited(
            &path,
            "--resume: side file",
            springbench_core::input::MAX_INPUT_BYTES,
        )
        .map_err(|e| Failure::input(format!("{e} (was the sweep started there?)")))?;
        // Only complete lines count: everything after the last newline was cut off mid-write.
        let complete = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let text = std::str::from_utf8(&bytes[..complete])
            .map_err(|e| Failure::input(format!("--resume: {shown}: not UTF-8 text at byte {}", e.valid_up_to())))?;
        let mut lines = text.lines();
        let header: Header = lines
            .next()
            .and_then(|l| serde_json::from_str(l).ok())
            .ok_or_else(|| Failure::input(format!("--resume: {shown} does not start with a sweep plan")))?;
        if header.springbench_sweep_cells != FORMAT {
            return Err(Failure::input(format!(
                "--resume: {shown} has format {}, this springbench writes {FORMAT}",
                header.springbench_sweep_cells
            )));
        }
        if header.plan != *plan {
            return Err(Failure::input(format!(
                "--resume: the grid changed since the sweep in {shown} started ({}); run with the same \
                 flags, files and scene, or without --resume to start again",
                difference(&header.plan, plan)
            )));
        }
        let plan_sum = plan_checksum(plan);
        let refuse = |line_no: usize, why: String| {
            Failure::input(format!(
                "--resume: {shown} line {line_no}: {why}; this row cannot be trusted, so nothing is resumed (run \
                 without --resume to start again)"
            ))
        };
        let mut rows: Vec<Option<SweepRow>> = vec![None; plan.cells.len()];
        let mut line_count = 1;
        for (n, line) in lines.enumerate() {
            let line_no = n + 2;
            line_count = line_no;
            let entry: Line = serde_json::from_str(line).map_err(|e| refuse(line_no, e.to_string()))?;
            if entry.plan != plan_sum {
                return Err(refuse(
                    line_no,
                    format!("the row is of another sweep plan (plan checksum {}, this plan's {plan_sum})", entry.plan),
                ));
            }
            if entry.check != line_check(&plan_sum, line_no, entry.index, &entry.row) {
                return Err(refuse(
                    line_no,
                    "its checksum does not match its content (edited, moved, duplicated or copied from another file)"
                        .to_string(),
                ));
            }
            let cell = plan
                .cells
                .get(entry.index)
                .ok_or_else(|| refuse(line_no, format!("cell index {} is not in the grid", entry.index)))?;
            if !matches(&entry.row, cell) {
                return Err(refuse(
                    line_no,
                    format!("the row of cell {} is not the grid's ({})", entry.index, describe(cell)),
                ));
            }
            // A repeated index is the same cell's row re-timed after every cell ran: only
            // its wall columns may differ. The last line is the latest: keep it.
            if let Some(earlier) = &rows[entry.index]
                && without_wall(earlier) != without_wall(&entry.row)
            {
                return Err(refuse(
                    line_no,
                    format!(
                        "cell {} appears again with different results (only the wall time may differ)",
                        entry.index
                    ),
                ));
            }
            rows[entry.index] = Some(entry.row);
        }
        let file = OpenOptions::new().write(true).open(&path).map_err(io(&path, "open"))?;
        file.set_len(complete as u64).map_err(io(&path, "truncate"))?;
        drop(file);
        let file = OpenOptions::new().append(true).open(&path).map_err(io(&path, "open"))?;
        out.record(FILE_NAME, None)?;
        let writer = Writer { file, next_line: line_count + 1 };
        Ok((Self { path, plan: plan_sum, writer: Mutex::new(writer) }, rows))
    }

    /// Appends a finished row with its checksums, written through at once (one `write` of
    /// a whole line).
    pub fn append(&self, index: usize, row: &SweepRow) -> Result<(), Failure> {
        let mut writer = self.writer.lock().unwrap_or_else(|e| e.into_inner());
        let check = line_check(&self.plan, writer.next_line, index, row);
        let line = Line { index, row: row.clone(), plan: self.plan.clone(), check };
        let text = serde_json::to_string(&line).expect("JSON of plain data") + "\n";
        writer.file.write_all(text.as_bytes()).map_err(io(&self.path, "write"))?;
        writer.next_line += 1;
        Ok(())
    }

    /// Where the side file is.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// What differs between two plans, for the resume error.
fn difference(was: &SweepPlan, now: &SweepPlan) -> String {
    if was.cells.len() != now.cells.len() {
        return format!("{} cells there, {} now", was.cells.len(), now.cells.len());
    }
    if let Some((a, b)) = was.cells.iter().zip(&now.cells).find(|(a, b)| a != b) {
        return format!("cell {} was {}, is now {}", a.index, describe(a), describe(b));
    }
    match (was.contexts.first(), now.contexts.first()) {
        (Some(a), Some(b)) if a.settings != b.settings => {
            format!("settings were {:?}, are now {:?}", a.settings, b.settings)
        }
        _ => "the scene differs".to_string(),
    }
}
