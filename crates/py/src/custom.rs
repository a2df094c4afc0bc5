//! Methods written in Python ("bring your own method"): a class (or any callable) taking
//! the scene and returning an object with `step(positions, velocities, dt) ->
//! (positions, velocities)`, run by the core's run loop, sweeps and stability maps through
//! an adapter implementing the core's `Integrator`.
//!
//! The adapter takes the GIL for each step (the run loop itself runs without it), copies
//! the state into two numpy arrays it reuses from step to step, calls `step`, and reads
//! the returned arrays back. It checks what comes back, naming the method and the array:
//! a shape other than (nodes, dim), or a dtype other than float64, is a contract violation.
//! Core's step contract check ([`springbench_core::custom::check_step`]), which wraps every
//! custom method, does the rest: a pinned node that moved or has a velocity is a contract
//! violation (pins are checked, not enforced: nothing repairs a method that moves them),
//! reported here through the method's violation hook; a NaN or infinity is a divergence,
//! as for a built-in method. A contract violation or an exception raised by the Python
//! code is fatal: it is kept (the first one) and raised as `MethodError` once the run or
//! sweep returns, the original exception as its `__cause__`; a sweep starts no further
//! cells after it.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use numpy::{PyArray2, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use springbench_core::custom::{Factory, ViolationHook};
use springbench_core::energy::max_stretch;
use springbench_core::{AnyScene, CustomMethod, Error, Integrator, Methods, Scene, State, StepReport, Vector};

use crate::convert::shape_text;
use crate::errors::{Kind, option_error, raise};
use crate::scene::PyScene;

/// A method written in Python: its name, its factory and whether it uses k.
#[derive(Clone)]
pub(crate) struct PythonMethod {
    /// The name its rows and results carry.
    pub(crate) name: String,
    /// Whether its motion depends on k (the divergence bound then counts elastic energy).
    uses_stiffness: bool,
    /// The class or callable, called with the scene.
    factory: Arc<Py<PyAny>>,
}

/// A `method` argument: a registry name or a Python method.
pub(crate) enum MethodArg {
    /// A registry name.
    Name(String),
    /// A Python class or callable.
    Python(PythonMethod),
}

impl MethodArg {
    /// Reads a `method` argument: a str is a registry name; a callable is a Python method
    /// named by its `name` attribute (a str), else its `__name__`, with `uses_stiffness`
    /// from its attribute of that name (default True).
    pub(crate) fn extract(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        if let Ok(name) = obj.extract::<String>() {
            return Ok(MethodArg::Name(name));
        }
        if !obj.is_callable() {
            let type_name = obj.get_type().name().map(|s| s.to_string()).unwrap_or_else(|_| "?".into());
            return Err(option_error(format!(
                "invalid method: expected a registry name (str) or a class taking the scene, got {type_name}"
            )));
        }
        let name = match obj.getattr("name").ok().and_then(|n| n.extract::<String>().ok()) {
            Some(name) => name,
            None => obj.getattr("__name__")?.extract::<String>()?,
        };
        let uses_stiffness = match obj.getattr("uses_stiffness") {
            Ok(flag) => flag
                .extract::<bool>()
                .map_err(|_| option_error(format!("invalid method `{name}`: uses_stiffness must be True or False")))?,
            Err(_) => true,
        };
        Ok(MethodArg::Python(PythonMethod { name, uses_stiffness, factory: Arc::new(obj.clone().unbind()) }))
    }

    /// The name the grid and the rows use.
    pub(crate) fn name(&self) -> &str {
        match self {
            MethodArg::Name(n) => n,
            MethodArg::Python(m) => &m.name,
        }
    }
}

/// Reads a list of `method` arguments: their names, and the Python methods among them.
pub(crate) fn method_args(methods: &[Bound<'_, PyAny>]) -> PyResult<(Vec<String>, Vec<PythonMethod>)> {
    let mut names = Vec::new();
    let mut python = Vec::new();
    for m in methods {
        let arg = MethodArg::extract(m)?;
        names.push(arg.name().to_string());
        if let MethodArg::Python(p) = arg {
            python.push(p);
        }
    }
    Ok((names, python))
}

/// The first fatal failure of the Python methods of one call (run, sweep, map).
#[derive(Default)]
pub(crate) struct Fatal {
    /// The exception to raise. Deadlock rule: held only to move an error in or out, never
    /// across a call into Python.
    error: Mutex<Option<PyErr>>,
    /// Set with `error`: a sweep starts no further cells, a Python method no further step.
    pub(crate) cancel: AtomicBool,
}

impl Fatal {
    fn set(&self, e: PyErr) {
        let mut slot = self.error.lock().unwrap_or_else(|p| p.into_inner());
        if slot.is_none() {
            *slot = Some(e);
        }
        self.cancel.store(true, Ordering::SeqCst);
    }

    /// The failure to raise, if any.
    pub(crate) fn take(&self) -> Option<PyErr> {
        self.error.lock().unwrap_or_else(|p| p.into_inner()).take()
    }
}

/// The registry plus `python`'s methods, their failures reported to `fatal`. Raises
/// OptionError for a name that is a registry name or given twice.
pub(crate) fn method_set(python: &[PythonMethod], fatal: &Arc<Fatal>) -> PyResult<Methods> {
    let mut set = Methods::builtin();
    for m in python {
        if set.is_custom(&m.name) {
            continue; // the same class listed twice: one method
        }
        let custom = CustomMethod::new(
            m.name.clone(),
            m.uses_stiffness,
            factory::<2>(m, fatal, AnyScene::Planar),
            factory::<3>(m, fatal, AnyScene::Spatial),
        )
        .on_violation(violation_hook(m, fatal));
        set = crate::errors::check(set.with(custom))?;
    }
    Ok(set)
}

/// Core's contract check found a moved pin: fatal, raised as MethodError after the call.
fn violation_hook(m: &PythonMethod, fatal: &Arc<Fatal>) -> Arc<ViolationHook> {
    let (m, fatal) = (m.clone(), fatal.clone());
    Arc::new(move |message: &str| {
        StepFailure::Fatal(message.to_string(), None).report(&m, &fatal);
    })
}

fn factory<const D: usize>(m: &PythonMethod, fatal: &Arc<Fatal>, wrap: fn(Scene<D>) -> AnyScene) -> Arc<Factory<D>> {
    let (m, fatal) = (m.clone(), fatal.clone());
    Arc::new(move |scene: &Scene<D>, dt: f64| -> Result<Box<dyn Integrator<D>>, Error> {
        if fatal.cancel.load(Ordering::SeqCst) {
            return Err(m.error("not built: an earlier call of a Python method failed"));
        }
        let built = Python::attach(|py| PythonIntegrator::new(py, &m, &fatal, scene, wrap(scene.clone()), dt));
        match built {
            Ok(i) => Ok(Box::new(i) as Box<dyn Integrator<D>>),
            Err(failure) => Err(failure.report(&m, &fatal)),
        }
    })
}

impl PythonMethod {
    fn error(&self, message: impl Into<String>) -> Error {
        Error::CustomMethod { method: self.name.clone(), message: message.into() }
    }
}

/// Why a Python call did not give a state.
enum StepFailure {
    /// A contract violation or an exception (its cause, if any): raised after the call.
    Fatal(String, Option<PyErr>),
}

impl StepFailure {
    /// The core error for the run loop; a fatal failure is also kept for raising.
    fn report(self, m: &PythonMethod, fatal: &Fatal) -> Error {
        match self {
            // Ctrl-C (or a KeyboardInterrupt the method raised) stays what it is: the
            // user asked to stop, the method did not fail.
            StepFailure::Fatal(message, Some(cause)) if is_interrupt(&cause) => {
                fatal.set(cause);
                m.error(message)
            }
            StepFailure::Fatal(message, cause) => {
                let text = format!("custom method `{}`: {message}", m.name);
                let e = raise(Kind::Method, text);
                Python::attach(|py| e.set_cause(py, cause));
                fatal.set(e);
                m.error(message)
            }
        }
    }
}

/// Whether `e` is a KeyboardInterrupt (raised by Python's SIGINT handler or by the code).
fn is_interrupt(e: &PyErr) -> bool {
    Python::attach(|py| e.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(py))
}

fn raised(py: Python<'_>, what: &str, e: PyErr) -> StepFailure {
    let type_name = e.get_type(py).name().map(|s| s.to_string()).unwrap_or_else(|_| "exception".into());
    StepFailure::Fatal(format!("{what} raised {type_name}: {}", e.value(py)), Some(e))
}

/// The adapter: a Python method's instance for one scene and time step.
struct PythonIntegrator<const D: usize> {
    method: PythonMethod,
    fatal: Arc<Fatal>,
    /// The instance's bound `step`, looked up once.
    step: Py<PyAny>,
    scene: Scene<D>,
    dt: f64,
    steps: usize,
    /// The arrays passed to `step`, reused from step to step.
    positions: Py<PyArray2<f64>>,
    velocities: Py<PyArray2<f64>>,
}

impl<const D: usize> PythonIntegrator<D> {
    fn new(
        py: Python<'_>,
        m: &PythonMethod,
        fatal: &Arc<Fatal>,
        scene: &Scene<D>,
        any: AnyScene,
        dt: f64,
    ) -> Result<Self, StepFailure> {
        let scene_obj = Py::new(py, PyScene { inner: any }).map_err(|e| raised(py, "making its scene", e))?;
        let instance = m.factory.bind(py).call1((scene_obj,)).map_err(|e| raised(py, "its constructor", e))?;
        let step = match instance.getattr("step") {
            Ok(s) if s.is_callable() => s,
            _ => {
                return Err(StepFailure::Fatal(
                    "its instance has no step(positions, velocities, dt) method".into(),
                    None,
                ));
            }
        };
        let n = scene.len();
        Ok(Self {
            method: m.clone(),
            fatal: fatal.clone(),
            step: step.unbind(),
            scene: scene.clone(),
            dt,
            steps: 0,
            positions: PyArray2::<f64>::zeros(py, [n, D], false).unbind(),
            velocities: PyArray2::<f64>::zeros(py, [n, D], false).unbind(),
        })
    }

    /// One step under the GIL: state into the arrays, `step`, arrays back into `next`.
    fn step_py(&self, py: Python<'_>, current: &State<D>, next: &mut State<D>) -> Result<(), StepFailure> {
        let (x, v) = (self.positions.bind(py), self.velocities.bind(py));
        for (array, points) in [(x, &current.positions), (v, &current.velocities)] {
            let mut w = array.readwrite();
            // Fresh C-contiguous arrays of ours; a step that reshaped them in place is caught here.
            let Ok(out) = w.as_slice_mut() else {
                return Err(StepFailure::Fatal("its step resized the arrays it was given".into(), None));
            };
            if out.len() != points.len() * D {
                return Err(StepFailure::Fatal("its step resized the arrays it was given".into(), None));
            }
            for (chunk, p) in out.chunks_exact_mut(D).zip(points.iter()) {
                chunk.copy_from_slice(p.as_slice());
            }
        }
        let t = (self.steps + 1) as f64 * self.dt;
        let returned =
            self.step.bind(py).call1((x, v, self.dt)).map_err(|e| raised(py, &format!("step() at t = {t} s"), e))?;
        let pair = returned.cast::<PyTuple>().ok().filter(|t| t.len() == 2).ok_or_else(|| {
            let type_name = returned.get_type().name().map(|s| s.to_string()).unwrap_or_else(|_| "?".into());
            StepFailure::Fatal(format!("step() must return a tuple (positions, velocities), got {type_name}"), None)
        })?;
        let n = self.scene.len();
        read_points::<D>(
            py,
            &pair.get_item(0).map_err(|e| raised(py, "step()", e))?,
            "positions",
            n,
            &mut next.positions,
        )?;
        read_points::<D>(
            py,
            &pair.get_item(1).map_err(|e| raised(py, "step()", e))?,
            "velocities",
            n,
            &mut next.velocities,
        )?;
        // Finite numbers and unmoved pins: core's contract check, which wraps this adapter.
        Ok(())
    }
}

/// Reads a returned (nodes, D) real array into `out`, naming `name` if it is not one.
fn read_points<const D: usize>(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    name: &str,
    nodes: usize,
    out: &mut [Vector<D>],
) -> Result<(), StepFailure> {
    let wrong = |what: String| StepFailure::Fatal(format!("step() returned {name} {what}"), None);
    let array = match obj.cast::<PyArrayDyn<f64>>() {
        Ok(a) => a.clone(),
        Err(_) => {
            let np = py.import("numpy").map_err(|e| raised(py, "importing numpy", e))?;
            let a = np.call_method1("asarray", (obj,)).map_err(|_| wrong("that is not an array".into()))?;
            // The contract is float64: a float32 or integer array would be silently
            // rounded or truncated state, so it is refused, not converted.
            let dtype = a.getattr("dtype").and_then(|d| d.str().map(|s| s.to_string())).unwrap_or_default();
            a.cast_into::<PyArrayDyn<f64>>().map_err(|_| {
                wrong(format!("of dtype {dtype}: must be a float64 array (convert with .astype(float))"))
            })?
        }
    };
    if array.shape() != [nodes, D] {
        return Err(wrong(format!(
            "of shape {}: must have shape ({nodes}, {D}), (nodes, dim)",
            shape_text(array.shape())
        )));
    }
    let view = array.readonly();
    let view = view.as_array();
    for (i, p) in out.iter_mut().enumerate() {
        for d in 0..D {
            p[d] = view[[i, d]];
        }
    }
    Ok(())
}

impl<const D: usize> Integrator<D> for PythonIntegrator<D> {
    fn name(&self) -> &str {
        &self.method.name
    }

    fn time_step(&self) -> f64 {
        self.dt
    }

    fn uses_stiffness(&self) -> bool {
        self.method.uses_stiffness
    }

    /// One call of the Python `step`: iterations 1, residual NaN (none).
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        if self.fatal.cancel.load(Ordering::SeqCst) {
            return Err(self.method.error("stopped: an earlier call of a Python method failed"));
        }
        match Python::attach(|py| self.step_py(py, current, next)) {
            Ok(()) => {
                self.steps += 1;
                Ok(StepReport {
                    iterations: 1,
                    residual: f64::NAN,
                    max_violation_m: max_stretch(&self.scene, &next.positions),
                })
            }
            Err(failure) => Err(failure.report(&self.method, &self.fatal)),
        }
    }
}
