//! `springbench.run`, `springbench.equilibrium` and `springbench.RunResult`.

use numpy::{PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use springbench_core::metrics::RunSummary;
use springbench_core::modal::{Solver, modal_analysis};
use std::sync::Arc;

use springbench_core::equilibrium::{equilibrium, equilibrium_cancellable};
use springbench_core::{EquilibriumOptions, Error, MethodOptions, Methods, RunOptions, Scene, method_info};

use crate::convert::{Int, cube, matrix, method_options, vector};
use crate::custom::{Fatal, MethodArg, method_set};
use crate::errors::{check, guard, option_error};
use crate::interrupt::{interruptible, interruptible_owned};
use crate::scene::{PyScene, with_scene};

/// What a run leaves, without the dimension in its type.
struct Recorded {
    summary: RunSummary,
    dim: usize,
    time: Vec<f64>,
    kinetic: Vec<f64>,
    elastic: Vec<f64>,
    gravity: Vec<f64>,
    frame_time: Vec<f64>,
    /// `(frames, nodes, dim)` in C order.
    frames: Vec<f64>,
    nodes: usize,
}

/// Exactly what `springbench run` does: build `method` (one of `methods`), run, exact
/// equilibrium, summary.
fn simulate<const D: usize>(
    scene: &Scene<D>,
    method: &str,
    dt: f64,
    options: &MethodOptions,
    run_options: &RunOptions,
    methods: &Methods,
) -> Result<Recorded, Error> {
    let (result, summary) =
        springbench_core::simulate(scene, method, dt, options, run_options, true, &mut |_, _| {}, methods)?;
    Ok(record(result, summary))
}

fn record<const D: usize>(result: springbench_core::RunResult<D>, summary: RunSummary) -> Recorded {
    let nodes = result.final_state.positions.len();
    Recorded {
        summary,
        dim: D,
        time: result.time,
        kinetic: result.energies.iter().map(|e| e.kinetic).collect(),
        elastic: result.energies.iter().map(|e| e.elastic).collect(),
        gravity: result.energies.iter().map(|e| e.gravity).collect(),
        frame_time: result.frame_time,
        frames: result.frames.iter().flatten().flat_map(|p| p.iter().copied()).collect(),
        nodes,
    }
}

/// Runs `method` on `scene` exactly like `springbench run` (GIL released) and
/// compares the final shape with the exact equilibrium. `dt` time step (s);
/// `iterations` (None: the method's default); `horizon` simulated time limit (s);
/// `rest_threshold` (J; None: the scene's own, 1e-3 J on the study's rope, see
/// docs/rest-rule.md) and `settle` (s) the rest rule; `dt` may also be a string, `"1/60"`
/// or `"60fps"`; `record_every` steps between
/// position frames (None: every 10 ms); `stop_at_rest` ends the run at rest; `options`
/// the method's options as keywords; `max_steps`, `max_memory` (GiB) and `max_work`
/// (iterations summed over steps, substeps and the reference's internal steps counted)
/// raise the resource limits (None: 1e8 steps, 8 GiB, 1e10), all checked before the run
/// starts. Ctrl-C raises KeyboardInterrupt within a few steps. Raises OptionError for an unknown method or
/// option, a parameter out of its domain or a run over the limits, SolverError for a
/// numerical failure; a run that diverges is a result (outcome 'diverged'), not an error.
/// `method` is a registry name or a method written in Python: a class (or callable)
/// taking the scene whose instance has `step(positions, velocities, dt)` returning the
/// next `(positions, velocities)`, (nodes, dim) float64 arrays (the arrays it is given
/// are reused between steps; copy them to keep them); it is named by its `name`
/// attribute (else its `__name__`), counts elastic energy in the divergence bound
/// unless its `uses_stiffness` attribute is False, takes no iterations or options, and
/// holds the GIL for each step. Raises MethodError if that code raises (the exception
/// is its `__cause__`; a KeyboardInterrupt it raises stays a KeyboardInterrupt), returns
/// arrays of the wrong shape or of a dtype other than float64, or moves a pinned node;
/// a NaN it returns is a divergence.
#[pyfunction]
#[pyo3(signature = (scene, method, dt, iterations=None, horizon=60.0, rest_threshold=None, settle=1.0, record_every=None, stop_at_rest=true, max_steps=None, max_memory=None, max_work=None, **options))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn run(
    py: Python<'_>,
    scene: &Bound<'_, PyScene>,
    method: &Bound<'_, PyAny>,
    dt: &Bound<'_, PyAny>,
    iterations: Option<Int>,
    horizon: f64,
    rest_threshold: Option<f64>,
    settle: f64,
    record_every: Option<Int>,
    stop_at_rest: bool,
    max_steps: Option<f64>,
    max_memory: Option<f64>,
    max_work: Option<f64>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyRunResult> {
    let limits = crate::convert::limits(max_steps, max_memory, max_work)?;
    let dt = crate::convert::time_step(dt, "time_step")?;
    let method = MethodArg::extract(method)?;
    let options = match &method {
        MethodArg::Name(name) => method_options(check(method_info(name))?, iterations, options)?.0,
        MethodArg::Python(m) => {
            if iterations.is_some() || options.is_some_and(|o| !o.is_empty()) {
                return Err(option_error(format!(
                    "invalid option for method `{}`: methods written in Python take no iterations or options \
                     (give them to the class instead)",
                    m.name
                )));
            }
            MethodOptions::new()
        }
    };
    let record_every = match &record_every {
        None => None,
        Some(n) => match n.to_usize() {
            Ok(0) | Err("negative") => {
                return Err(option_error(format!("invalid record_every = {n}: must be at least 1")));
            }
            Ok(every) => Some(every),
            Err(why) => return Err(option_error(format!("invalid record_every = {n}: {why}"))),
        },
    };
    let run_options =
        RunOptions { horizon, rest_threshold, settle, record_every, stop_at_rest, limits, ..RunOptions::default() };
    let scene = &scene.get().inner;
    let recorded = match &method {
        MethodArg::Name(name) => interruptible(py, |cancel| {
            let run_options = RunOptions { cancel: cancel.clone(), ..run_options.clone() };
            guard(|| Ok(with_scene!(scene, s => simulate(s, name, dt, &options, &run_options, &Methods::builtin()))?))
        })??,
        MethodArg::Python(m) => {
            let fatal = Arc::new(Fatal::default());
            let methods = method_set(std::slice::from_ref(m), &fatal)?;
            let recorded = interruptible(py, |cancel| {
                let run_options = RunOptions { cancel: cancel.clone(), ..run_options.clone() };
                guard(|| Ok(with_scene!(scene, s => simulate(s, &m.name, dt, &options, &run_options, &methods))?))
            });
            // Ctrl-C wins over whatever the stopped method reported.
            let recorded = recorded?;
            // A Python exception or a broken contract is raised, not reported as a divergence.
            if let Some(e) = fatal.take() {
                return Err(e);
            }
            recorded?
        }
    };
    Ok(PyRunResult { r: recorded })
}

/// The exact static equilibrium of `scene` (no integrator), (nodes, dim) float64 (m).
/// GIL released; Ctrl-C raises KeyboardInterrupt at once (the solver stops after the
/// factorisation in progress). `max_memory` (GiB, None: 8) bounds
/// Newton's system with its factor's fill-in, checked before it is built. Raises
/// SolverError if none is found, OptionError above the limit.
#[pyfunction(name = "equilibrium")]
#[pyo3(signature = (scene, max_memory=None))]
pub(crate) fn py_equilibrium<'py>(
    py: Python<'py>,
    scene: &Bound<'py, PyScene>,
    max_memory: Option<f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let scene = scene.get().inner.clone();
    let options = EquilibriumOptions { limits: crate::convert::limits(None, max_memory, None)?, ..Default::default() };
    let (n, d, flat) = interruptible_owned(py, move |cancel| {
        guard(|| {
            Ok(with_scene!(&scene, s => {
                let e = equilibrium_cancellable(s, &options, cancel)?;
                (e.positions.len(), s.gravity().len(), e.positions.iter().flat_map(|p| p.iter().copied()).collect::<Vec<f64>>())
            }))
        })
    })??;
    matrix(py, n, d, flat)
}

/// What `modes` returns: (omega, shapes).
type Modes<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray3<f64>>);

/// The `count` lowest vibration modes of `scene` about its exact equilibrium (linear modal
/// analysis, K phi = omega^2 M phi over the free coordinates): a tuple of the angular
/// frequencies omega (rad/s, ascending, (count,)) and the mass-normalised shapes
/// ((count, nodes, dim), zero at pins). `solver` is "auto" (dense up to 400 free
/// coordinates, else shift-invert Lanczos), "dense" or "lanczos". GIL released. Raises
/// SolverError if no equilibrium is found; ValueError for a bad argument, a scene without
/// pins or one whose stiffness matrix is not positive definite at the equilibrium.
#[pyfunction(name = "modes", signature = (scene, count = 6, solver = "auto"))]
pub(crate) fn py_modes<'py>(
    py: Python<'py>,
    scene: &Bound<'py, PyScene>,
    count: usize,
    solver: &str,
) -> PyResult<Modes<'py>> {
    let solver = match solver {
        "auto" => Solver::Auto,
        "dense" => Solver::Dense,
        "lanczos" => Solver::Lanczos,
        other => {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "solver = {other:?}: expected \"auto\", \"dense\" or \"lanczos\""
            )));
        }
    };
    let scene = &scene.get().inner;
    let (omegas, shape, flat) = py.detach(|| {
        guard(|| {
            Ok(with_scene!(scene, s => {
                let e = equilibrium(s)?;
                let m = modal_analysis(s, &e.positions, count, solver)?;
                let omegas: Vec<f64> = m.modes.iter().map(|m| m.omega).collect();
                let flat: Vec<f64> = m.modes.iter().flat_map(|m| m.shape.iter().flat_map(|p| p.iter().copied())).collect();
                (omegas, (m.modes.len(), s.len(), s.gravity().len()), flat)
            }))
        })
    })?;
    Ok((vector(py, omegas), cube(py, shape, flat)?))
}

/// The result of `run`: the summary of `springbench run --json` as attributes (a
/// number that is not defined is NaN here, null in the JSON), and the recorded time
/// series as numpy arrays.
#[pyclass(frozen, name = "RunResult", module = "springbench")]
pub struct PyRunResult {
    r: Recorded,
}

/// A number the core leaves undefined (`None`) as NaN, so that attributes are always
/// floats, as the same columns of `sweep()` rows are; `summary()` keeps `None`, the JSON's null.
fn missing_as_nan(value: Option<f64>) -> f64 {
    value.unwrap_or(f64::NAN)
}

fn positions_list<'py>(py: Python<'py>, s: &RunSummary) -> PyResult<Bound<'py, PyList>> {
    PyList::new(py, s.positions_m.iter().map(|p| PyList::new(py, p)).collect::<PyResult<Vec<_>>>()?)
}

#[pymethods]
impl PyRunResult {
    /// Registry name of the method.
    #[getter]
    fn method(&self) -> &str {
        &self.r.summary.method
    }
    /// Time step (s).
    #[getter]
    fn time_step_s(&self) -> f64 {
        self.r.summary.time_step_s
    }
    /// The configured iteration count, None if the method has none.
    #[getter]
    fn iterations(&self) -> Option<usize> {
        self.r.summary.iterations
    }
    /// Steps taken.
    #[getter]
    fn steps(&self) -> usize {
        self.r.summary.steps
    }
    /// Simulated time (s).
    #[getter]
    fn simulated_s(&self) -> f64 {
        self.r.summary.simulated_s
    }
    /// 'rest', 'horizon' or 'diverged'.
    #[getter]
    fn outcome(&self) -> &'static str {
        self.r.summary.outcome.label()
    }
    /// When the run diverged (s), NaN if it did not.
    #[getter]
    fn diverged_at_s(&self) -> f64 {
        missing_as_nan(self.r.summary.diverged_at_s)
    }
    /// Why the run diverged, None if it did not.
    #[getter]
    fn divergence(&self) -> Option<String> {
        self.r.summary.divergence.as_ref().map(|d| d.to_string())
    }
    /// Start of the final below-threshold window (s), NaN if the run did not come to
    /// rest.
    #[getter]
    fn time_to_rest_s(&self) -> f64 {
        missing_as_nan(self.r.summary.time_to_rest_s)
    }
    /// The rest threshold the run used (J): the `rest_threshold` given, or the scene's own.
    #[getter]
    fn rest_threshold_j(&self) -> f64 {
        self.r.summary.rest_threshold_j
    }
    /// Final kinetic energy (J); the series is `kinetic_j`.
    #[getter]
    fn kinetic_energy_j(&self) -> f64 {
        self.r.summary.kinetic_energy_j
    }
    /// Final node positions, (nodes, dim) float64 (m).
    #[getter]
    fn positions_m<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let flat = self.r.summary.positions_m.iter().flatten().copied().collect();
        matrix(py, self.r.nodes, self.r.dim, flat)
    }
    /// Max distance of the final shape from the exact equilibrium (m), NaN if that is
    /// not defined.
    #[getter]
    fn error_max_m(&self) -> f64 {
        missing_as_nan(self.r.summary.error_max_m)
    }
    /// RMS distance of the final shape from the exact equilibrium (m), NaN if that is
    /// not defined.
    #[getter]
    fn error_rms_m(&self) -> f64 {
        missing_as_nan(self.r.summary.error_rms_m)
    }
    /// Why the exact equilibrium (and so the error attributes) is missing, None if it is
    /// not (a scene with nothing pinned has none).
    #[getter]
    fn equilibrium_error(&self) -> Option<String> {
        self.r.summary.equilibrium_error.clone()
    }
    /// Mean iterations per step.
    #[getter]
    fn mean_iterations(&self) -> f64 {
        self.r.summary.mean_iterations
    }
    /// Largest per-step residual (a method-specific measure), NaN if the method
    /// reports none.
    #[getter]
    fn max_residual(&self) -> f64 {
        missing_as_nan(self.r.summary.max_residual)
    }
    /// Largest spring stretch |l - l0| during the run (m).
    #[getter]
    fn max_violation_m(&self) -> f64 {
        self.r.summary.max_violation_m
    }
    /// Wall time of the step loop (s).
    #[getter]
    fn wall_s(&self) -> f64 {
        self.r.summary.wall_s
    }
    /// Wall time per step (s).
    #[getter]
    fn wall_per_step_s(&self) -> f64 {
        self.r.summary.wall_per_step_s
    }

    /// Time of every energy sample (s), (samples,): 0 and every step.
    #[getter]
    fn time_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, self.r.time.clone())
    }
    /// Kinetic energy at each sample (J), (samples,).
    #[getter]
    fn kinetic_j<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, self.r.kinetic.clone())
    }
    /// Elastic energy at each sample (J), (samples,).
    #[getter]
    fn elastic_j<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, self.r.elastic.clone())
    }
    /// Gravity potential at each sample (J), (samples,).
    #[getter]
    fn gravity_j<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, self.r.gravity.clone())
    }
    /// Time of every position frame (s), (frames,).
    #[getter]
    fn frame_time_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, self.r.frame_time.clone())
    }
    /// Node positions at each frame, (frames, nodes, dim) float64 (m).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        cube(py, (self.r.frame_time.len(), self.r.nodes, self.r.dim), self.r.frames.clone())
    }

    /// The summary as a dict with the keys and values of `springbench run --json`:
    /// positions_m as nested lists and a number that is not defined as None (JSON null),
    /// so `json.dumps` writes the CLI's JSON.
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.r.summary;
        let d = PyDict::new(py);
        d.set_item("method", &s.method)?;
        d.set_item("time_step_s", s.time_step_s)?;
        d.set_item("iterations", s.iterations)?;
        d.set_item("steps", s.steps)?;
        d.set_item("simulated_s", s.simulated_s)?;
        d.set_item("outcome", s.outcome.label())?;
        d.set_item("diverged_at_s", s.diverged_at_s)?;
        d.set_item("divergence", s.divergence.as_ref().map(|d| d.to_string()))?;
        d.set_item("time_to_rest_s", s.time_to_rest_s)?;
        d.set_item("rest_threshold_j", s.rest_threshold_j)?;
        d.set_item("kinetic_energy_j", s.kinetic_energy_j)?;
        d.set_item("positions_m", positions_list(py, s)?)?;
        d.set_item("error_max_m", s.error_max_m)?;
        d.set_item("error_rms_m", s.error_rms_m)?;
        d.set_item("equilibrium_error", s.equilibrium_error.as_deref())?;
        d.set_item("mean_iterations", s.mean_iterations)?;
        d.set_item("max_residual", s.max_residual)?;
        d.set_item("max_violation_m", s.max_violation_m)?;
        d.set_item("wall_s", s.wall_s)?;
        d.set_item("wall_per_step_s", s.wall_per_step_s)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let s = &self.r.summary;
        format!(
            "RunResult(method='{}', time_step_s={}, iterations={}, outcome='{}', steps={}, simulated_s={})",
            s.method,
            s.time_step_s,
            s.iterations.map_or("None".to_string(), |i| i.to_string()),
            s.outcome,
            s.steps,
            s.simulated_s
        )
    }
}
