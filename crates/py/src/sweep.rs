//! `springbench.sweep` and `springbench.stability_map`: the core's sweep, rows as dicts
//! with the CSV's column names, run here (rayon) or, given a `dask.distributed` client,
//! as tasks on its workers (`springbench._dask`), which call `_sweep_context` and
//! `_sweep_cell` on JSON of the core's plan, contexts and cells.

use std::collections::{BTreeMap, HashSet};
use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::{Map, Value};
use springbench_core::Methods;
use springbench_core::spec::SceneSpec;
use springbench_core::stability::{StabilityGrid, StabilityRow, classify_rows, stability_map_cancellable};
use springbench_core::sweep::{
    Cell, GridOverrides, LocalRun, SweepContext, SweepGrid, SweepPlan, SweepRow, compute_context, run_cell, run_plan,
    sweep_cancellable,
};

use crate::convert::Int;
use crate::custom::{Fatal, PythonMethod, method_args, method_set};
use crate::errors::{Failure, check, guard, option_error};
use crate::interrupt::interruptible;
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
pub(crate) fn counts(field: &str, values: &[Int]) -> PyResult<Vec<usize>> {
    values
        .iter()
        .map(|v| {
            v.to_usize().map_err(|_| option_error(format!("invalid {field} = {v}: must be an integer >= 0 below 2^64")))
        })
        .collect()
}

/// Rows as a list of dicts (NaN for an empty numeric cell, None for an empty text cell).
fn rows_to_py<'py, T: serde::Serialize>(py: Python<'py>, rows: &[T]) -> PyResult<Bound<'py, PyList>> {
    rows_to_py_marked(py, rows, None)
}

/// [`rows_to_py`], each row with a last key `custom` (its method is one of `methods`'
/// custom ones) when `methods` is given: sweeps with Python methods mark their rows, the
/// others keep exactly sweep.csv's columns.
fn rows_to_py_marked<'py, T: serde::Serialize>(
    py: Python<'py>,
    rows: &[T],
    methods: Option<&Methods>,
) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    let mut numeric = None;
    for row in rows {
        let Value::Object(row) = serde_json::to_value(row).map_err(|e| PyErr::from(Failure::Panic(e.to_string())))?
        else {
            return Err(Failure::Panic("a sweep row did not serialise to a JSON object".into()).into());
        };
        // Every row has the same columns, so the first one decides their types.
        let numeric = numeric.get_or_insert_with(|| numeric_columns(&row));
        let d = row_dict(py, &row, numeric)?;
        if let Some(methods) = methods {
            d.set_item("custom", methods.is_custom(row.get("method").and_then(Value::as_str).unwrap_or_default()))?;
        }
        list.append(d)?;
    }
    Ok(list)
}

fn json_error(what: &str, e: serde_json::Error) -> PyErr {
    option_error(format!("invalid {what} JSON: {e}"))
}

/// Runs `plan` here (GIL released) with Python methods among `methods`: the rayon pool
/// runs the cells; each Python step takes the GIL, so Python cells run one at a time
/// while the registry's run in parallel. The first failure of a Python method stops
/// the cells not yet started and is raised; rows are in grid order.
fn run_with_python(
    py: Python<'_>,
    plan: &SweepPlan,
    jobs: Option<usize>,
    methods: &Methods,
    fatal: &Fatal,
) -> PyResult<Vec<SweepRow>> {
    let rows = interruptible(py, |abort| {
        guard(|| {
            let local = LocalRun {
                jobs,
                done: &[],
                cancel: Some(&fatal.cancel),
                abort: abort.clone(),
                on_row: &|_, _| {},
                progress: &|_, _| {},
            };
            Ok(run_plan(plan, &local, methods)?)
        })
    })?;
    if let Some(e) = fatal.take() {
        return Err(e);
    }
    rows?
        .into_iter()
        .map(|r| r.ok_or_else(|| Failure::Panic("a sweep cell was skipped without a failure".into()).into()))
        .collect()
}

/// The Python methods of a call cannot go to Dask workers (they would need the classes).
fn no_dask(python: &[PythonMethod]) -> PyResult<()> {
    match python.first() {
        Some(m) => Err(option_error(format!(
            "method `{}` is written in Python: sweeps with Python methods run locally, not on Dask (omit client=)",
            m.name
        ))),
        None => Ok(()),
    }
}

/// Runs `plan` on a `dask.distributed` client (`springbench._dask.run_plan`): contexts
/// first, then the cells that depend on them; the rows in grid order.
fn run_on_dask(py: Python<'_>, plan: &SweepPlan, client: &Bound<'_, PyAny>) -> PyResult<Vec<SweepRow>> {
    let contexts: Vec<String> =
        plan.contexts.iter().map(|c| serde_json::to_string(c).expect("JSON of plain data")).collect();
    // Costliest first: Dask runs earlier submissions first, as the local pool does.
    let order = plan.cost_order();
    let cells: Vec<(usize, usize, String)> = order
        .iter()
        .map(|&i| {
            let c = &plan.cells[i];
            (c.index, c.context, serde_json::to_string(c).expect("JSON of plain data"))
        })
        .collect();
    let module = py.import("springbench._dask")?;
    let rows: Vec<String> = module.getattr("run_plan")?.call1((client, contexts, cells))?.extract()?;
    if rows.len() != plan.cells.len() {
        return Err(Failure::Panic(format!("Dask returned {} rows for {} cells", rows.len(), plan.cells.len())).into());
    }
    rows.iter()
        .zip(&plan.cells)
        .map(|(text, cell)| {
            let row: SweepRow = serde_json::from_str(text).map_err(|e| json_error("row", e))?;
            // A row is put back by its cell's index; check it is that cell's.
            if row.method != cell.method || row.time_step_s != cell.time_step || row.stiffness_n_per_m != cell.stiffness
            {
                return Err(
                    Failure::Panic(format!("Dask returned a row of another cell at index {}", cell.index)).into()
                );
            }
            Ok(row)
        })
        .collect()
}

/// Runs a sweep like `springbench sweep` (arguments left None take the preset's, the study's by
/// default; GIL released) and returns one dict per row with sweep.csv's column names,
/// so `pandas.DataFrame(springbench.sweep())` is the table (accuracy three ways:
/// `static_bias_max_m`, `error_max_m`, and `trajectory_error_max_m` /
/// `trajectory_error_rms_m` / `trajectory_error_window_s` against the reference
/// trajectory, docs/accuracy.md). An empty cell of a numeric
/// column is NaN (its pandas column stays float64), of a text column (`divergence`)
/// None. `max_steps`, `max_memory` (GiB) and `max_work` (iterations summed over a run's
/// steps) raise the resource limits (None: 1e8 steps per run, 8 GiB, 1e10), every run
/// checked before any starts; `jobs` is at most 256. Ctrl-C stops every running cell and
/// raises KeyboardInterrupt. Raises OptionError for an invalid grid or one over the limits. With
/// `client` (a `dask.distributed.Client`), the cells run as Dask tasks on its workers (each
/// context once, the cells that need it after it; a killed worker's cells are rerun) and
/// the rows are the same as a local run's; `jobs` is then ignored. `scenes` (a list of
/// builder specs or scene files, e.g. `["cloth", "cloth:nx=20,ny=20"]`, each parsed once) is the scenes axis in place of
/// the ropes of `nodes`, each rebuilt at every stiffness; the `scene` column names it.
/// `methods` may include methods written in Python (classes, as for `run`): their rows
/// then end with a `custom` key, True on theirs and False on the others (a sweep of
/// registry methods only has exactly sweep.csv's columns). Their steps take the GIL, so
/// they run one at a time while the registry's run in parallel; rows keep grid order.
/// `preset` ("study", the default, "extended" or "damping") is the grid the other
/// arguments apply to, as `sweep --preset`; `blow_up_factor` is the divergence bound F
/// and `study_base=False` skips the study's base solution, as their flags. The grid's
/// arguments are a sweep file's keys (`GRID_FIELDS`), so
/// `sweep(**tomllib.load(open("my-sweep.toml", "rb")))` runs that file.
/// Raises MethodError as `run` does; Python methods cannot go to a Dask `client`.
/// `reference_agreement` (m) ends the reference window where the reference and a looser
/// twin of it differ by more than that (where it stops being trustworthy; None: the
/// whole window), as `sweep --reference-agreement`. The cost of each run is in `wall_s`
/// / `wall_per_step_s` / `wall_per_simulated_s` (wall time) and `cpu_s` /
/// `cpu_per_simulated_s` (the CPU time of the threads that ran it, which the machine's
/// load does not inflate; docs/sweep.md); both differ between reruns.
#[pyfunction]
#[pyo3(signature = (methods=None, iterations=None, time_steps=None, stiffnesses=None, nodes=None, horizon=None,
    rest_threshold=None, settle=None, reference_window=None, static_bias=None, scene=None, jobs=None, max_steps=None,
    max_memory=None, client=None, scenes=None, max_work=None, reference_agreement=None, blow_up_factor=None,
    study_base=None, preset=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn sweep<'py>(
    py: Python<'py>,
    methods: Option<Vec<Bound<'py, PyAny>>>,
    iterations: Option<BTreeMap<String, Vec<Int>>>,
    time_steps: Option<Vec<Bound<'py, PyAny>>>,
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
    client: Option<&Bound<'py, PyAny>>,
    scenes: Option<Vec<String>>,
    max_work: Option<f64>,
    reference_agreement: Option<f64>,
    blow_up_factor: Option<f64>,
    study_base: Option<bool>,
    preset: Option<&str>,
) -> PyResult<Bound<'py, PyList>> {
    if scene.is_some() && scenes.is_some() {
        return Err(option_error("give either scene (one Scene) or scenes (a list of specs), not both"));
    }
    let limits = crate::convert::limits(max_steps, max_memory, max_work)?;
    let time_steps = match time_steps {
        Some(v) => Some(v.iter().map(|dt| crate::convert::time_step(dt, "time_steps")).collect::<PyResult<Vec<_>>>()?),
        None => None,
    };
    let (methods, python) = match methods {
        Some(m) => {
            let (names, python) = method_args(&m)?;
            (Some(names), python)
        }
        None => (None, Vec::new()),
    };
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
    // Each spec parsed once, here (a mesh's OBJ and a scene file read now).
    let scenes = match scenes {
        Some(v) => Some(v.iter().map(|s| check(SceneSpec::parse(s))).collect::<PyResult<Vec<_>>>()?),
        None => None,
    };
    let grid = GridOverrides {
        methods,
        iterations,
        time_steps,
        stiffnesses,
        nodes,
        scenes,
        horizon,
        rest_threshold,
        settle,
        reference_window,
        reference_agreement,
        static_bias,
        blow_up_factor,
        study_base,
    }
    .apply(check(SweepGrid::preset(preset.unwrap_or("study")))?);
    let grid = SweepGrid { limits, ..grid };
    let scene = scene.map(|s| s.get().inner.clone());
    let dask = client.filter(|c| !c.is_none());
    if !python.is_empty() {
        no_dask(if dask.is_some() { &python } else { &[] })?;
        let fatal = Arc::new(Fatal::default());
        let set = method_set(&python, &fatal)?;
        let plan = py.detach(|| guard(|| Ok(SweepPlan::new(&grid, scene.as_ref(), &set)?)))?;
        let rows = run_with_python(py, &plan, jobs, &set, &fatal)?;
        return rows_to_py_marked(py, &rows, Some(&set));
    }
    let rows = match dask {
        Some(client) => {
            let plan = py.detach(|| guard(|| Ok(SweepPlan::new(&grid, scene.as_ref(), &Methods::builtin())?)))?;
            run_on_dask(py, &plan, client)?
        }
        None => interruptible(py, |abort| {
            guard(|| {
                let registry = Methods::builtin();
                Ok(sweep_cancellable(&grid, scene.as_ref(), jobs, &|_, _| {}, &registry, abort)?)
            })
        })??,
    };
    rows_to_py(py, &rows)
}

/// Maps where each method is stable and accurate, like `springbench stability` (arguments
/// left None take its defaults: every method but `reference`, iterations 1, 5, 20, 100,
/// dt and k 7 log-spaced values over 1e-4…1e-1 s and 1e2…1e8 N/m, a 10-node rope,
/// horizon 20 s, tolerance 0.05; GIL released) and returns one dict per cell with
/// stability.csv's column names, `class` one of ok, inaccurate, no-rest, diverged. With
/// `client` (a `dask.distributed.Client`) the cells run as Dask tasks, with the same rows
/// as a local run; `jobs` is then ignored. `max_steps`, `max_memory` (GiB) and `max_work`
/// are the resource limits, as for `sweep`; Ctrl-C raises KeyboardInterrupt. Raises
/// OptionError for an invalid grid or one over the limits.
/// `methods` may include methods written in Python, as for `sweep` (their rows are
/// marked `custom`). `scene` is a builder spec (e.g. "cloth:nx=4,ny=4"), rebuilt at every
/// stiffness with its shear and bend ratios kept, or a `Scene`, every spring set to each
/// stiffness (its `scene` column is "custom"), in place of the rope of `nodes`.
#[pyfunction]
#[pyo3(signature = (methods=None, iterations=None, time_steps=None, stiffnesses=None, nodes=None, horizon=None,
    tolerance=None, jobs=None, client=None, scene=None, max_steps=None, max_memory=None, max_work=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn stability_map<'py>(
    py: Python<'py>,
    methods: Option<Vec<Bound<'py, PyAny>>>,
    iterations: Option<Vec<Int>>,
    time_steps: Option<Vec<Bound<'py, PyAny>>>,
    stiffnesses: Option<Vec<f64>>,
    nodes: Option<Int>,
    horizon: Option<f64>,
    tolerance: Option<f64>,
    jobs: Option<Int>,
    client: Option<&Bound<'py, PyAny>>,
    scene: Option<&Bound<'py, PyAny>>,
    max_steps: Option<f64>,
    max_memory: Option<f64>,
    max_work: Option<f64>,
) -> PyResult<Bound<'py, PyList>> {
    let mut grid =
        StabilityGrid { limits: crate::convert::limits(max_steps, max_memory, max_work)?, ..Default::default() };
    match scene.filter(|s| !s.is_none()) {
        None => {}
        Some(s) => {
            if let Ok(given) = s.cast::<PyScene>() {
                grid.given = Some(given.get().inner.clone());
            } else if let Ok(spec) = s.extract::<String>() {
                grid.scene = Some(check(SceneSpec::parse(&spec))?);
            } else {
                return Err(option_error(format!(
                    "scene: expected a Scene or a builder spec (str, e.g. \"cloth:nx=4,ny=4\"), got {}",
                    s.get_type().name()?
                )));
            }
            if nodes.is_some() {
                return Err(option_error("give either scene or nodes (the size of the default rope), not both"));
            }
        }
    }
    let mut python = Vec::new();
    if let Some(m) = methods {
        let (names, p) = method_args(&m)?;
        grid.methods = names;
        python = p;
    }
    if let Some(i) = iterations {
        grid.iterations = counts("iterations", &i)?;
    }
    if let Some(t) = time_steps {
        grid.time_steps =
            t.iter().map(|dt| crate::convert::time_step(dt, "time_steps")).collect::<PyResult<Vec<_>>>()?;
    }
    if let Some(k) = stiffnesses {
        grid.stiffnesses = k;
    }
    if let Some(n) = nodes {
        grid.nodes = counts("nodes", &[n])?[0];
    }
    if let Some(h) = horizon {
        grid.horizon = h;
    }
    if let Some(t) = tolerance {
        grid.tolerance = t;
    }
    let jobs = match jobs {
        Some(j) => Some(counts("jobs", &[j])?[0]),
        None => None,
    };
    let dask = client.filter(|c| !c.is_none());
    if !python.is_empty() {
        no_dask(if dask.is_some() { &python } else { &[] })?;
        let fatal = Arc::new(Fatal::default());
        let set = method_set(&python, &fatal)?;
        let plan = py.detach(|| {
            guard(|| {
                grid.validate(&set)?;
                Ok(SweepPlan::new(&grid.sweep_grid(&set), grid.given.as_ref(), &set)?)
            })
        })?;
        let rows = run_with_python(py, &plan, jobs, &set, &fatal)?;
        let rows = py.detach(|| guard(|| Ok(classify_rows(&grid, rows, &set)?)))?;
        return rows_to_py_marked(py, &rows, Some(&set));
    }
    let rows: Vec<StabilityRow> = match dask {
        Some(client) => {
            let plan = py.detach(|| {
                guard(|| {
                    grid.validate(&Methods::builtin())?;
                    Ok(SweepPlan::new(&grid.sweep_grid(&Methods::builtin()), grid.given.as_ref(), &Methods::builtin())?)
                })
            })?;
            let rows = run_on_dask(py, &plan, client)?;
            py.detach(|| guard(|| Ok(classify_rows(&grid, rows, &Methods::builtin())?)))?
        }
        _ => interruptible(py, |abort| {
            guard(|| {
                let registry = Methods::builtin();
                Ok(stability_map_cancellable(&grid, jobs, &|_, _| {}, &registry, abort)?)
            })
        })??,
    };
    rows_to_py(py, &rows)
}

/// Computes one sweep context from its spec (JSON of the core's ContextSpec) and returns
/// it as JSON: the task a Dask worker runs once per (stiffness, scene). GIL released.
#[pyfunction]
pub(crate) fn _sweep_context(py: Python<'_>, spec: &str) -> PyResult<String> {
    let spec = serde_json::from_str(spec).map_err(|e| json_error("context spec", e))?;
    let ctx = py.detach(|| guard(|| Ok(compute_context(&spec)?)))?;
    Ok(serde_json::to_string(&ctx).expect("JSON of plain data"))
}

/// Runs one sweep cell (JSON of the core's Cell) against its computed context (JSON from
/// `_sweep_context`) and returns its row as JSON: the task a Dask worker runs per cell.
/// GIL released.
#[pyfunction]
pub(crate) fn _sweep_cell(py: Python<'_>, context: &str, cell: &str) -> PyResult<String> {
    let context: SweepContext = serde_json::from_str(context).map_err(|e| json_error("context", e))?;
    let cell: Cell = serde_json::from_str(cell).map_err(|e| json_error("cell", e))?;
    let row = py.detach(|| guard(|| Ok(run_cell(&context.prepare()?, &cell, &Methods::builtin())?)))?;
    Ok(serde_json::to_string(&row).expect("JSON of plain data"))
}

/// `springbench.advise`: climbs the ladder of the question ([`springbench_core::advise::grid`]
/// and [`springbench_core::advise::climb`], what `springbench advise` runs) on this machine
/// (GIL released, Ctrl-C raises) and returns the question, the grid of the rungs run (the
/// sweep that reproduces the rows), each method's climb and the ranked answer as JSON
/// (docs/advise.md); `springbench.advise` parses it.
#[pyfunction]
#[pyo3(signature = (scene, dt, stiffness, accuracy=None, reference_window=None, jobs=None))]
pub(crate) fn _advise(
    py: Python<'_>,
    scene: String,
    dt: f64,
    stiffness: f64,
    accuracy: Option<f64>,
    reference_window: Option<f64>,
    jobs: Option<Int>,
) -> PyResult<String> {
    use springbench_core::advise::{DEFAULT_ACCURACY, Question, climb, grid, rank};
    let accuracy = accuracy.unwrap_or(DEFAULT_ACCURACY);
    if !(accuracy.is_finite() && accuracy > 0.0) {
        return Err(option_error(format!("accuracy = {accuracy}: must be finite and > 0 (m)")));
    }
    let jobs = match jobs {
        Some(j) => Some(counts("jobs", &[j])?[0]),
        None => None,
    };
    let q = Question { scene: check(SceneSpec::parse(&scene))?, dt, stiffness, accuracy };
    let mut grid = grid(&q, reference_window);
    let plan = guard(|| Ok(SweepPlan::new(&grid, None, &Methods::builtin())?))?;
    guard(|| Ok(springbench_core::Limits::check_jobs(jobs)?))?;
    let climbed = interruptible(py, |abort| guard(|| Ok(climb(&plan, accuracy, jobs, abort, &|_| {})?)))??;
    // The grid of the rungs run: the sweep that gives these rows.
    grid.iterations = climbed.counts();
    let advice = rank(&climbed.rows, accuracy);
    let doc = serde_json::json!({ "question": q, "grid": grid, "ladder": climbed.climbs, "advice": advice });
    Ok(serde_json::to_string(&doc).expect("JSON of plain data"))
}
