//! Peer rows of a sweep table (other projects' solvers swept by the Python package):
//! which methods they are, their versions, and how the report marks them.

use std::path::Path;

use springbench_core::sweep::SweepRow;

use crate::Failure;

/// One peer method of a sweep table: another project's solver run by the Python
/// package's `springbench.peers` (e.g. `pypbd-xpbd`, `newton-vbd`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Peer {
    /// The method name its rows carry.
    pub method: String,
    /// Its package versions, as the `peer` column has them (`pyPBD 2.2.2`).
    pub versions: String,
    /// The precision it runs in (`precision` column: `float64`, `float32`), empty if absent.
    pub precision: String,
}

/// The peer methods of a sweep table, in first-appearance order. A table written by
/// `python -m springbench sweep` (or `springbench.sweep`) with peers has a `peer` column
/// (the peer's package versions, empty on our rows) and a `precision` column, which
/// [`SweepRow`] does not hold (the CLI's own sweep.csv has neither): the report reads them
/// here, marks each peer's rows "(peer)" and names the versions in its header.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Peers(pub Vec<Peer>);

impl Peers {
    /// The peers of the table at `path` (already read into `rows`, row for row).
    pub fn read(path: &Path, rows: &[SweepRow]) -> Result<Self, Failure> {
        let text = springbench_core::input::read_text(path, "sweep table")?;
        Self::from_csv(&text, rows).map_err(|e| Failure::input(format!("sweep table {}: {e}", path.display())))
    }

    /// The peers of a sweep table's CSV text, whose rows are `rows`. A table without a
    /// `peer` column has none. A method must be a peer on all its rows (with one version
    /// string) or on none: the error names the row, the method and both values.
    pub fn from_csv(text: &str, rows: &[SweepRow]) -> Result<Self, String> {
        let mut reader = csv::Reader::from_reader(text.as_bytes());
        let header = reader.headers().map_err(|e| e.to_string())?.clone();
        let column = |name: &str| header.iter().position(|h| h == name);
        let Some(peer_column) = column("peer") else {
            return Ok(Self::default());
        };
        let precision_column = column("precision");
        // Every method's value, by the first row that named it: (method, versions, precision, row).
        let mut seen: Vec<(String, String, String, usize)> = Vec::new();
        for (i, record) in reader.records().enumerate() {
            let record = record.map_err(|e| e.to_string())?;
            let Some(row) = rows.get(i) else {
                return Err(format!("row {} has no sweep row (the table changed while read)", i + 1));
            };
            let versions = record.get(peer_column).unwrap_or_default().trim().to_string();
            let precision = precision_column.and_then(|c| record.get(c)).unwrap_or_default().trim().to_string();
            match seen.iter().find(|(m, ..)| *m == row.method) {
                Some((m, v, _, first)) if *v != versions => {
                    return Err(format!(
                        "row {}: method `{m}` has peer = {versions:?}, but row {} has peer = {v:?} (one method, one \
                         peer version)",
                        i + 1,
                        first + 1
                    ));
                }
                Some(_) => {}
                None => seen.push((row.method.clone(), versions, precision, i)),
            }
        }
        Ok(Self(
            seen.into_iter()
                .filter(|(_, v, ..)| !v.is_empty())
                .map(|(method, versions, precision, _)| Peer { method, versions, precision })
                .collect(),
        ))
    }

    /// The rows of `rows` that are not a peer's (what the charts and the player re-run).
    pub fn ours(&self, rows: &[SweepRow]) -> Vec<SweepRow> {
        rows.iter().filter(|r| !self.is_peer(&r.method)).cloned().collect()
    }

    /// Whether `method` is one of the peers.
    pub fn is_peer(&self, method: &str) -> bool {
        self.0.iter().any(|p| p.method == method)
    }

    /// `label` (naming `method`'s run) with " (peer)" appended when `method` is a peer.
    pub(super) fn mark(&self, method: &str, label: String) -> String {
        if self.is_peer(method) { format!("{label} (peer)") } else { label }
    }

    /// The header line naming each peer's versions and precision; `None` without peers.
    pub(super) fn header(&self) -> Option<String> {
        if self.0.is_empty() {
            return None;
        }
        let list: Vec<String> = self
            .0
            .iter()
            .map(|p| {
                if p.precision.is_empty() {
                    format!("{}: {}", p.method, p.versions)
                } else {
                    format!("{}: {}, {}", p.method, p.versions, p.precision)
                }
            })
            .collect();
        Some(format!(
            "Peers (other projects' solvers run by springbench.peers in our run loop, marked \"(peer)\"): {}.",
            list.join("; ")
        ))
    }
}
