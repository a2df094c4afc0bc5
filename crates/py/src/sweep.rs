//! `springbench.sweep`: the core's sweep, rows as dicts with the CSV's column names.

use std::collections::{BTreeMap, HashSet};

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::{Map, Value};
use springbench_core::sweep::{GridOverrides, SweepGrid, SweepRow, sweep as core_sweep};

use crate::convert::Int;
use crate::errors::{Failure, guard, option_error};
use crate::scene::PyScene;

/// JSON-like value → Python object (None, bool, int, float, str, list, dict).
fn to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        serde_json::Value::Null => py.None().into_bound(py),
        serde_json::Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        serde_json::Value::Number(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, Some(f)) => f.into_pyobject(py)?.into_any(),
            _ => py.None().into_bound(py),
        },
        serde_json::Value::String(s) => s.into_pyobject(py)?.into_any(),
        serde_json::Value::Array(a) => {
            let list = PyList::empty(py);
            for x in a {
                list.append(to_py(py, x)?)?;
            }
            list.into_any()
        }
        serde_json::Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// The numeric columns of a sweep row. An empty cell says nothing about its column's
/// type, so the core's row type decides: a column is numeric when `SweepRow` accepts a
/// number in it (a text column such as `divergence` does not). Probing the type rather
/// than listing the text columns here keeps this right when the core adds columns.
fn numeric_columns(row: &Map<String, Value>) -> HashSet<String> {
    row.iter()
        .filter(|(key, value)| match value {
            Value::Number(_) => true,
            Value::Null => {
                let mut probe = row.clone();
                probe.insert((*key).clone(), Value::from(0));
                serde_json::from_value::<SweepRow>(Value::Object(probe)).is_ok()
            }
            _ => false,
        })
        .map(|(key, _)| key.clone())
        .collect()
}

/// One row as a dict: an empty numeric cell becomes NaN, so that a pandas column of
/// numbers stays float64 (`None` would make it `object`), an empty text cell `None`.
fn row_dict<'py>(py: Python<'py>, row: &Map<String, Value>, numeric: &HashSet<String>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (key, value) in row {
        if value.is_null() && numeric.contains(key) {
            d.set_item(key, f64::NAN)?;
        } else {
            d.set_item(key, to_py(py, value)?)?;
        }
    }
    Ok(d)
}

/// Counts given as Python ints (`nodes`, `iterations`, `jobs`). They are read as [`Int`]
/// and checked here because pyo3 would raise `OverflowError` for a negative or huge one;
/// the core checks their meaning (at least 3 nodes, ...).
fn counts(field: &str, values: &[Int]) -> PyResult<Vec<usize>> {
    values
        .iter()
        .map(|v| {
            v.to_usize().map_err(|_| option_error(format!("invalid {field} = {v}: must be an integer >= 0 below 2^64")))
        })
        .collect()
}

/// Runs a sweep like `springbench sweep` (arguments left None take the study's
/// values; GIL released) and returns one dict per row with sweep.csv's column names,
/// so `pandas.DataFrame(springbench.sweep())` is the table. An empty cell of a numeric
/// column is NaN (its pandas column stays float64), of a text column (`divergence`)
/// None. `max_steps` and `max_memory` (GiB) raise the resource limits (None: 1e8 steps
/// per run, 8 GiB). Raises OptionError for an invalid grid or one over the limits.
#[pyfunction]
#[pyo3(signature = (methods=None, iterations=None, time_steps=None, stiffnesses=None, nodes=None, horizon=None,
    rest_threshold=None, settle=None, reference_window=None, static_bias=None, scene=None, jobs=None, max_steps=None,
    max_memory=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn sweep<'py>(
    py: Python<'py>,
    methods: Option<Vec<String>>,
    iterations: Option<BTreeMap<String, Vec<Int>>>,
    time_steps: Option<Vec<f64>>,
    stiffnesses: Option<Vec<f64>>,
    nodes: Option<Vec<Int>>,
    horizon: Option<f64>,
    rest_threshold: Option<f64>,
    settle: Option<f64>,
    reference_window: Option<f64>,
    static_bias: Option<bool>,
    scene: Option<&Bound<'py, PyScene>>,
    jobs: Option<Int>,
    max_steps: Option<f64>,
    max_memory: Option<f64>,
) -> PyResult<Bound<'py, PyList>> {
    let limits = crate::convert::limits(max_steps, max_memory)?;
    // The same rule as sweep files and the CLI's flags: core's GridOverrides on the preset.
    let iterations = match iterations {
        None => None,
        Some(i) => Some(
            i.into_iter()
                .map(|(method, n)| Ok((method.clone(), counts(&format!("iterations.{method}"), &n)?)))
                .collect::<PyResult<std::collections::BTreeMap<_, _>>>()?,
        ),
    };
    let nodes = match nodes {
        Some(v) => Some(counts("nodes", &v)?),
        None => None,
    };
    let jobs = match jobs {
        Some(j) => Some(counts("jobs", &[j])?[0]),
        None => None,
    };
    let grid = GridOverrides {
        methods,
        iterations,
        time_steps,
        stiffnesses,
        nodes,
        horizon,
        rest_threshold,
        settle,
        reference_window,
        static_bias,
        ..GridOverrides::default()
    }
    .apply(SweepGrid::default());
    let grid = SweepGrid { limits, ..grid };
    let scene = scene.map(|s| s.get().inner.clone());
    let rows = py.detach(|| guard(|| Ok(core_sweep(&grid, scene.as_ref(), jobs, &|_, _| {})?)))?;
    let list = PyList::empty(py);
    let mut numeric = None;
    for row in &rows {
        let Value::Object(row) = serde_json::to_value(row).map_err(|e| PyErr::from(Failure::Panic(e.to_string())))?
        else {
            return Err(Failure::Panic("a sweep row did not serialise to a JSON object".into()).into());
        };
        // Every row has the same columns, so the first one decides their types.
        let numeric = numeric.get_or_insert_with(|| numeric_columns(&row));
        list.append(row_dict(py, &row, numeric)?)?;
    }
    Ok(list)
}
