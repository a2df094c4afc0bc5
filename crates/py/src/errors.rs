//! The exception hierarchy and the mapping of core errors onto it.
//!
//! ```text
//! SpringbenchError(Exception)
//! ├── SceneError(SpringbenchError, ValueError)    invalid scene, scene file or array
//! ├── OptionError(SpringbenchError, ValueError)   unknown method/option, bad parameter
//! ├── SolverError(SpringbenchError, RuntimeError) factorisation failure, divergence, ...
//! └── MethodError(SpringbenchError, RuntimeError) a Python method raised or broke its contract
//! ```
//!
//! The classes are made once per process with Python's `type(...)` (a Rust-defined
//! exception can have only one base) and attached to the module at import.

use pyo3::exceptions::{PyException, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};
use springbench_core::Error;

/// Which of the package's exception classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    /// `SpringbenchError`, for anything without a more precise class.
    Base,
    /// `SceneError`.
    Scene,
    /// `OptionError`.
    Option,
    /// `SolverError`.
    Solver,
    /// `MethodError`.
    Method,
}

struct Classes {
    base: Py<PyType>,
    scene: Py<PyType>,
    option: Py<PyType>,
    solver: Py<PyType>,
    method: Py<PyType>,
}

static CLASSES: PyOnceLock<Classes> = PyOnceLock::new();

fn classes<'py>(py: Python<'py>) -> PyResult<&'py Classes> {
    CLASSES.get_or_try_init(py, || {
        let make = |name: &str, bases: Bound<'_, PyTuple>, doc: &str| -> PyResult<Py<PyType>> {
            let namespace = PyDict::new(py);
            namespace.set_item("__module__", "springbench")?;
            namespace.set_item("__doc__", doc)?;
            let class = py.get_type::<PyType>().call1((name, bases, namespace))?;
            Ok(class.cast_into::<PyType>()?.unbind())
        };
        let base = make(
            "SpringbenchError",
            PyTuple::new(py, [py.get_type::<PyException>()])?,
            "Base class of every error raised by springbench.",
        )?;
        let base_class = base.bind(py).clone();
        let with = |other: Bound<'py, PyType>| PyTuple::new(py, [base_class.clone(), other]);
        let scene = make(
            "SceneError",
            with(py.get_type::<PyValueError>())?,
            "An invalid scene, scene file, state or array (wrong shape, dtype, NaN, ...).\n\n\
             Errors found by the core's scene validation carry ``field``, ``value`` and\n\
             ``reason`` attributes; they are ``None`` otherwise.",
        )?;
        let option = make(
            "OptionError",
            with(py.get_type::<PyValueError>())?,
            "An unknown method or method option, or a parameter out of its domain (dt <= 0, ...).",
        )?;
        let solver = make(
            "SolverError",
            with(py.get_type::<PyRuntimeError>())?,
            "A numerical failure: a matrix that is not positive definite, no equilibrium\n\
             found, a simulation whose state became non-finite.",
        )?;
        let method = make(
            "MethodError",
            with(py.get_type::<PyRuntimeError>())?,
            "A method written in Python failed: its class or step() raised (the exception is\n\
             this one's ``__cause__``), or step() broke its contract (returned arrays of the\n\
             wrong shape or dtype, moved a pinned node). The message names the method.",
        )?;
        Ok(Classes { base, scene, option, solver, method })
    })
}

/// Adds the exception classes to the module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let c = classes(m.py())?;
    m.add("SpringbenchError", c.base.clone_ref(m.py()))?;
    m.add("SceneError", c.scene.clone_ref(m.py()))?;
    m.add("OptionError", c.option.clone_ref(m.py()))?;
    m.add("SolverError", c.solver.clone_ref(m.py()))?;
    m.add("MethodError", c.method.clone_ref(m.py()))?;
    Ok(())
}

/// An exception of class `kind` with message `message`; `details` sets the
/// `field`/`value`/`reason` attributes of a `SceneError`.
fn exception(py: Python<'_>, kind: Kind, message: String, details: Option<(&str, &str, &str)>) -> PyErr {
    let class = match classes(py) {
        Ok(c) => match kind {
            Kind::Base => c.base.bind(py).clone(),
            Kind::Scene => c.scene.bind(py).clone(),
            Kind::Option => c.option.bind(py).clone(),
            Kind::Solver => c.solver.bind(py).clone(),
            Kind::Method => c.method.bind(py).clone(),
        },
        Err(e) => return e,
    };
    let build = || -> PyResult<PyErr> {
        let value = class.call1((message.clone(),))?;
        if kind == Kind::Scene {
            let (field, val, reason) = match details {
                Some((f, v, r)) => (Some(f), Some(v), Some(r)),
                None => (None, None, None),
            };
            value.setattr("field", field)?;
            value.setattr("value", val)?;
            value.setattr("reason", reason)?;
        }
        Ok(PyErr::from_value(value))
    };
    build().unwrap_or_else(|e| e)
}

/// A `kind` exception with `message`.
pub(crate) fn raise(kind: Kind, message: impl Into<String>) -> PyErr {
    let message = message.into();
    Python::attach(|py| exception(py, kind, message, None))
}

/// `SceneError(message)`.
pub(crate) fn scene_error(message: impl Into<String>) -> PyErr {
    raise(Kind::Scene, message)
}

/// `OptionError(message)`.
pub(crate) fn option_error(message: impl Into<String>) -> PyErr {
    raise(Kind::Option, message)
}

/// The class a core error maps to.
pub(crate) fn kind_of(e: &Error) -> Kind {
    #[allow(unreachable_patterns)] // variants added to the core later fall back to the base class
    match e {
        Error::Scene(_) | Error::SceneFormat(_) => Kind::Scene,
        Error::Parameter { .. } | Error::UnknownMethod { .. } | Error::MethodOption { .. } | Error::Limit { .. } => {
            Kind::Option
        }
        Error::DampingUnsupported { .. } => Kind::Option,
        Error::NotPositiveDefinite { .. }
        | Error::NoEquilibrium { .. }
        | Error::ReferenceUnresolved { .. }
        | Error::ReferenceStepTooSmall { .. } => Kind::Solver,
        Error::CustomMethod { .. } => Kind::Method,
        _ => Kind::Base,
    }
}

/// Something that went wrong without the GIL held (hence `Send`), turned into a Python
/// exception once it is held again.
#[derive(Debug)]
pub(crate) enum Failure {
    /// A core error, raised with the core's message.
    Core(Error),
    /// A core error with a context prefix, e.g. the scene file's path.
    CoreIn(String, Error),
    /// The simulated state became non-finite.
    Diverged(String),
    /// A panic inside the core (a bug): raised as `SpringbenchError`, never unwound into Python.
    Panic(String),
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        Failure::Core(e)
    }
}

impl From<Failure> for PyErr {
    fn from(f: Failure) -> PyErr {
        Python::attach(|py| match f {
            Failure::Core(e) => core_exception(py, None, &e),
            Failure::CoreIn(context, e) => core_exception(py, Some(&context), &e),
            Failure::Diverged(message) => exception(py, Kind::Solver, message, None),
            Failure::Panic(message) => exception(
                py,
                Kind::Base,
                format!("internal error in springbench core (please report): {message}"),
                None,
            ),
        })
    }
}

fn core_exception(py: Python<'_>, context: Option<&str>, e: &Error) -> PyErr {
    if let Error::Cancelled { .. } = e {
        return pyo3::exceptions::PyKeyboardInterrupt::new_err(e.to_string());
    }
    let message = match context {
        Some(c) => format!("{c}: {e}"),
        None => e.to_string(),
    };
    let details = match e {
        Error::Scene(s) => Some((s.field.as_str(), s.value.as_str(), s.reason.as_str())),
        _ => None,
    };
    exception(py, kind_of(e), message, details)
}

/// Converts a core result into a `PyResult`.
pub(crate) fn check<T>(r: Result<T, Error>) -> PyResult<T> {
    r.map_err(|e| Failure::Core(e).into())
}

/// Runs `f` (core code), turning a panic into [`Failure::Panic`] instead of unwinding.
pub(crate) fn guard<T>(f: impl FnOnce() -> Result<T, Failure>) -> Result<T, Failure> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let message = if let Some(s) = payload.downcast_ref::<&str>() {
                (*s).to_string()
            } else if let Some(s) = payload.downcast_ref::<String>() {
                s.clone()
            } else {
                "panic".to_string()
            };
            Err(Failure::Panic(message))
        }
    }
}
