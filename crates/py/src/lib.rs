//! Python bindings of springbench (`springbench._core`, built by maturin).
//!
//! All computation is the core's; this crate only converts between Python objects and
//! core types, maps core errors onto the exception hierarchy of `errors.rs`, and releases
//! the GIL around long calls. The public Python API is re-exported by the pure-Python
//! package in `python/springbench/`.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

mod animate;
mod convert;
mod custom;
mod errors;
mod interrupt;
mod run;
mod scene;
mod simulation;
mod suite;
mod sweep;

/// The registered methods: [{name, summary, reference, options: [{name, default,
/// unit, doc}]}], with each option's default as a Python value (parsed like user input).
#[pyfunction]
fn methods(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    let list = PyList::empty(py);
    for m in springbench_core::methods() {
        let options = PyList::empty(py);
        for o in m.options {
            let d = PyDict::new(py);
            d.set_item("name", o.name)?;
            d.set_item("default", convert::option_to_py(py, &springbench_core::OptionValue::parse(o.default))?)?;
            d.set_item("unit", o.unit)?;
            d.set_item("doc", o.doc)?;
            options.append(d)?;
        }
        let d = PyDict::new(py);
        d.set_item("name", m.name)?;
        d.set_item("summary", m.summary)?;
        d.set_item("reference", m.reference)?;
        d.set_item("options", options)?;
        list.append(d)?;
    }
    Ok(list)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add_class::<scene::PyScene>()?;
    m.add_class::<simulation::PySimulation>()?;
    m.add_class::<run::PyRunResult>()?;
    m.add_function(wrap_pyfunction!(methods, m)?)?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(run::py_equilibrium, m)?)?;
    m.add_function(wrap_pyfunction!(run::py_modes, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::stability_map, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::_sweep_context, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::_sweep_cell, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::_advise, m)?)?;
    m.add_function(wrap_pyfunction!(animate::animate, m)?)?;
    m.add_function(wrap_pyfunction!(suite::_suite, m)?)?;
    m.add_function(wrap_pyfunction!(suite::_suite_methods, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The grid's fields, from core's one list: `sweep`'s grid arguments, a sweep file's keys.
    m.add("GRID_FIELDS", pyo3::types::PyTuple::new(m.py(), springbench_core::sweep::GridOverrides::FIELDS)?)?;
    Ok(())
}
