//! Conversions between Python objects (numpy arrays, keyword options) and core types.
//! Validation of meaning is the core's; this module only checks what the core cannot
//! see: shapes, dtypes and the sign of indices.

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayDyn, PyArrayMethods};
use pyo3::exceptions::{PyOverflowError, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString};
use springbench_core::{MethodInfo, MethodOptions, OptionValue, Vector};

use crate::errors::{option_error, scene_error};

/// A numpy array read into Rust: its shape and its elements in C order.
pub(crate) struct Dense<T> {
    pub shape: Vec<usize>,
    pub data: Vec<T>,
}

pub(crate) fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

/// `obj` as a numpy array (lists and scalars are converted), with its dtype kind.
fn as_numpy<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<(Bound<'py, PyAny>, String)> {
    let np = obj.py().import("numpy")?;
    let array = np
        .call_method1("asarray", (obj,))
        .map_err(|e| scene_error(format!("invalid scene: {name}: cannot be read as a numeric array ({e})")))?;
    let kind: String = array.getattr("dtype")?.getattr("kind")?.extract()?;
    Ok((array, kind))
}

fn dtype_text(array: &Bound<'_, PyAny>) -> String {
    array.getattr("dtype").and_then(|d| d.str().map(|s| s.to_string())).unwrap_or_else(|_| "?".into())
}

/// A real-valued array (any float or integer dtype, converted to float64).
pub(crate) fn floats(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Dense<f64>> {
    let (array, kind) = as_numpy(obj, name)?;
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        return Err(scene_error(format!(
            "invalid scene: {name} = array of dtype {}: must be a real-valued (float64) array",
            dtype_text(&array)
        )));
    }
    let array = array.call_method1("astype", ("float64",))?.cast_into::<PyArrayDyn<f64>>()?;
    let view = array.readonly();
    let view = view.as_array();
    Ok(Dense { shape: view.shape().to_vec(), data: view.iter().copied().collect() })
}

/// An integer array (empty arrays of any dtype count as integer).
pub(crate) fn integers(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Dense<i64>> {
    let (array, kind) = as_numpy(obj, name)?;
    let size: usize = array.getattr("size")?.extract()?;
    if !matches!(kind.as_str(), "i" | "u") && size > 0 {
        return Err(scene_error(format!(
            "invalid scene: {name} = array of dtype {}: must be an integer array",
            dtype_text(&array)
        )));
    }
    if kind == "u" && size > 0 {
        // astype(int64) would wrap values above i64::MAX to negative ones, and the error
        // would then name a value the caller never gave.
        let max: u64 = array.call_method0("max")?.extract()?;
        if i64::try_from(max).is_err() {
            return Err(scene_error(format!("invalid scene: {name} contains {max}: index out of range")));
        }
    }
    let array = array.call_method1("astype", ("int64",))?.cast_into::<PyArrayDyn<i64>>()?;
    let view = array.readonly();
    let view = view.as_array();
    Ok(Dense { shape: view.shape().to_vec(), data: view.iter().copied().collect() })
}

/// Checks that `a` has shape `expected` (`None` entries are free); `what` describes it.
pub(crate) fn expect_shape<T>(a: &Dense<T>, name: &str, expected: &[Option<usize>], what: &str) -> PyResult<()> {
    let ok = a.shape.len() == expected.len() && a.shape.iter().zip(expected).all(|(s, e)| e.is_none_or(|e| e == *s));
    if ok {
        Ok(())
    } else {
        Err(scene_error(format!(
            "invalid scene: {name} = array of shape {}: must have shape {what}",
            shape_text(&a.shape)
        )))
    }
}

/// A node index, rejecting negative ones in the core's words.
pub(crate) fn node_index(field: &str, index: i64, nodes: usize) -> PyResult<usize> {
    match usize::try_from(index) {
        Ok(i) => Ok(i),
        Err(_) => Err(scene_error(format!(
            "invalid scene: {field} = {index}: node index out of range (the scene has {nodes} nodes)"
        ))),
    }
}

/// A Python `int` argument of any size. Taking `i64` or `usize` directly would make pyo3
/// raise `OverflowError` for a huge (or, for `usize`, negative) value before any of our
/// checks run; with this, such a value is an out-of-range input like any other and its
/// error names the argument and the value. Non-integers still raise pyo3's `TypeError`.
#[derive(Debug, Clone)]
pub(crate) struct Int {
    /// The value, `None` if it does not fit in an `i64`.
    value: Option<i64>,
    /// The value as Python prints it, for messages.
    text: String,
}

impl Int {
    /// A value that fits, for argument defaults.
    pub(crate) fn new(value: i64) -> Self {
        Int { value: Some(value), text: value.to_string() }
    }

    /// The value as a count or index: `Err` with why not ("negative", "too large").
    pub(crate) fn to_usize(&self) -> Result<usize, &'static str> {
        match self.value {
            Some(v) if v < 0 => Err("negative"),
            Some(v) => usize::try_from(v).map_err(|_| "too large"),
            None if self.text.starts_with('-') => Err("negative"),
            None => Err("too large"),
        }
    }
}

impl std::fmt::Display for Int {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for Int {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        match obj.extract::<i64>() {
            Ok(v) => Ok(Int { value: Some(v), text: v.to_string() }),
            Err(e) if e.is_instance_of::<PyOverflowError>(obj.py()) => {
                Ok(Int { value: None, text: obj.str()?.to_string() })
            }
            Err(e) => Err(e),
        }
    }
}

/// `(n, D)` positions from a flat C-order buffer.
pub(crate) fn points<const D: usize>(flat: &[f64]) -> Vec<Vector<D>> {
    flat.chunks_exact(D).map(Vector::<D>::from_column_slice).collect()
}

/// Reads an `(nodes, D)` float array (positions or velocities of a state).
pub(crate) fn state_points<const D: usize>(
    obj: &Bound<'_, PyAny>,
    name: &str,
    nodes: usize,
) -> PyResult<Vec<Vector<D>>> {
    let a = floats(obj, name)?;
    expect_shape(&a, name, &[Some(nodes), Some(D)], &format!("({nodes}, {D})"))?;
    if let Some(c) = a.data.iter().find(|c| !c.is_finite()) {
        return Err(scene_error(format!("invalid state: {name} contains {c}: every coordinate must be finite")));
    }
    Ok(points(&a.data))
}

/// An `(n, D)` float64 numpy array of points.
pub(crate) fn points_array<'py, const D: usize>(
    py: Python<'py>,
    points: &[Vector<D>],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = points.iter().flat_map(|p| p.iter().copied()).collect();
    matrix(py, points.len(), D, flat)
}

/// An `(rows, cols)` numpy array from a flat C-order buffer.
pub(crate) fn matrix<T: numpy::Element>(
    py: Python<'_>,
    rows: usize,
    cols: usize,
    flat: Vec<T>,
) -> PyResult<Bound<'_, PyArray2<T>>> {
    let a = Array2::from_shape_vec((rows, cols), flat).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// A 1-D numpy array.
pub(crate) fn vector<T: numpy::Element>(py: Python<'_>, data: Vec<T>) -> Bound<'_, PyArray1<T>> {
    Array1::from_vec(data).into_pyarray(py)
}

/// A `(frames, nodes, dim)` float64 numpy array from a flat C-order buffer.
pub(crate) fn cube(py: Python<'_>, shape: (usize, usize, usize), flat: Vec<f64>) -> PyResult<Bound<'_, PyArray3<f64>>> {
    let a = Array3::from_shape_vec(shape, flat).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// A Python value for an option value.
pub(crate) fn option_to_py<'py>(py: Python<'py>, value: &OptionValue) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        OptionValue::Int(i) => i.into_pyobject(py)?.into_any(),
        OptionValue::Float(f) => f.into_pyobject(py)?.into_any(),
        OptionValue::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        OptionValue::Text(s) => PyString::new(py, s).into_any(),
    })
}

/// A keyword option's value: bool, int, float or str (numpy scalars included).
fn option_value(method: &str, name: &str, value: &Bound<'_, PyAny>) -> PyResult<OptionValue> {
    if let Ok(b) = value.extract::<bool>() {
        return Ok(OptionValue::Bool(b));
    }
    if value.is_instance_of::<PyFloat>() {
        return Ok(OptionValue::Float(value.extract::<f64>()?));
    }
    if value.is_instance_of::<PyInt>() || value.hasattr("__index__")? {
        return match value.extract::<i64>() {
            Ok(i) => Ok(OptionValue::Int(i)),
            Err(_) => Err(option_error(format!(
                "invalid option for method `{method}`: {name} = {}: integer out of range",
                value.str().map(|s| s.to_string()).unwrap_or_default()
            ))),
        };
    }
    if value.is_instance_of::<PyString>() {
        return Ok(OptionValue::Text(value.extract::<String>()?));
    }
    if let Ok(f) = value.extract::<f64>() {
        return Ok(OptionValue::Float(f));
    }
    let type_name = value.get_type().name().map(|s| s.to_string()).unwrap_or_else(|_| "?".into());
    Err(option_error(format!(
        "invalid option for method `{method}`: {name}: expected int, float, bool or str, got {type_name}"
    )))
}

/// The method options given as keywords plus the `iterations` argument, as the CLI's
/// `--option NAME=VALUE` and `--iterations N` make them, and the iteration count in
/// effect (the argument, the option, or the method's default), as the CLI reports it.
pub(crate) fn method_options(
    info: &MethodInfo,
    iterations: Option<Int>,
    kwargs: Option<&Bound<'_, PyDict>>,
) -> PyResult<(MethodOptions, Option<usize>)> {
    let mut options = MethodOptions::new();
    if let Some(kwargs) = kwargs {
        for (key, value) in kwargs.iter() {
            let key: String = key.extract()?;
            let value = option_value(info.name, &key, &value)?;
            options.insert(key, value);
        }
    }
    if let Some(n) = iterations {
        let n = match n.to_usize() {
            Ok(n) => n,
            Err("negative") => return Err(option_error(format!("iterations = {n}: must be at least 1"))),
            Err(why) => return Err(option_error(format!("iterations = {n}: {why}"))),
        };
        crate::errors::check(springbench_core::set_iterations(info.name, n, &mut options))?;
    }
    let in_effect = springbench_core::iterations_in_effect(info.name, &options);
    Ok((options, in_effect))
}

/// `max_steps`, `max_memory` (GiB) and `max_work` as resource limits, the defaults where
/// None.
pub(crate) fn limits(
    max_steps: Option<f64>,
    max_memory: Option<f64>,
    max_work: Option<f64>,
) -> PyResult<springbench_core::Limits> {
    let mut limits = springbench_core::Limits::default();
    if let Some(n) = max_steps {
        if !(n.is_finite() && n >= 1.0) {
            return Err(crate::errors::option_error(format!("invalid max_steps = {n}: must be a finite number >= 1")));
        }
        limits.max_steps = n;
    }
    if let Some(g) = max_memory {
        if !(g.is_finite() && g > 0.0) {
            return Err(crate::errors::option_error(format!(
                "invalid max_memory = {g}: must be a finite number of GiB > 0"
            )));
        }
        limits.max_memory = g * (1u64 << 30) as f64;
    }
    if let Some(n) = max_work {
        if !(n.is_finite() && n >= 1.0) {
            return Err(crate::errors::option_error(format!("invalid max_work = {n}: must be a finite number >= 1")));
        }
        limits.max_work = n;
    }
    Ok(limits)
}

/// A time step given as a number (s) or a string (`"1/60"`, `"60fps"`, `"0.01"`, parsed by
/// [`springbench_core::units::parse_time_step`]); `name` names the argument in errors.
pub(crate) fn time_step(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<f64> {
    if obj.is_instance_of::<PyString>() {
        let text: String = obj.extract()?;
        return springbench_core::units::parse_time_step(name, &text)
            .map_err(|e| PyErr::from(crate::errors::Failure::from(e)));
    }
    obj.extract::<f64>().map_err(|_| {
        option_error(format!("invalid {name} = {obj}: expected seconds (0.01), or a string \"1/60\" or \"60fps\""))
    })
}
