//! `springbench._core._suite`: the canonical suite (core's `suite` module) on the
//! registry's methods and, where given, methods written in Python (the peers' adapters);
//! the package's `springbench.suite` (python/springbench/_suite.py) writes the files.

use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use springbench_core::suite::{
    Budget, Machine, SuiteMethod, SuiteSettings, leaderboard_html, run_suite, suite_methods, suite_scenes,
};

use crate::convert::Int;
use crate::custom::{Fatal, MethodArg, PythonMethod, method_set};
use crate::errors::{guard, option_error};
use crate::interrupt::interruptible;

/// One `methods` item as a suite method, the Python methods it needs added to `python`.
/// A str is a registry name or label (the suite's budgets if the suite lists it, else its
/// default iteration count); a class is one Python method with one budget (its `peer`
/// attribute, a str, marks it as a peer's); a dict {"label": str, "peer": str or None,
/// "budgets": [(iterations or None, method), …]} gives each budget its own method (a
/// registry name, set to that many iterations, or a Python class built as it is).
fn suite_method(item: &Bound<'_, PyAny>, quick: bool, python: &mut Vec<PythonMethod>) -> PyResult<SuiteMethod> {
    if let Ok(d) = item.cast::<PyDict>() {
        let label: String = d
            .get_item("label")?
            .ok_or_else(|| option_error("invalid methods item: a dict needs a \"label\" (str)"))?
            .extract()?;
        let peer: Option<String> = d.get_item("peer")?.map(|p| p.extract()).transpose()?.flatten();
        let list = d
            .get_item("budgets")?
            .ok_or_else(|| option_error(format!("invalid methods item `{label}`: a dict needs \"budgets\"")))?;
        let mut budgets = Vec::new();
        for pair in list.try_iter()? {
            let (iterations, method): (Option<Int>, Bound<'_, PyAny>) = pair?.extract().map_err(|_| {
                option_error(format!("invalid budgets of `{label}`: each must be (iterations or None, method)"))
            })?;
            let iterations = iterations
                .map(|n| crate::sweep::counts(&format!("budgets of {label}: iterations"), &[n]).map(|v| v[0]))
                .transpose()?;
            let name = match MethodArg::extract(&method)? {
                MethodArg::Name(n) => n,
                MethodArg::Python(mut m) => {
                    // One custom method a budget: its name carries the count.
                    if let Some(n) = iterations {
                        m.name = format!("{}@{n}", m.name);
                    }
                    let name = m.name.clone();
                    python.push(m);
                    name
                }
            };
            budgets.push(Budget { iterations, method: name });
        }
        return Ok(SuiteMethod { label, budgets, peer });
    }
    match MethodArg::extract(item)? {
        MethodArg::Name(name) => Ok(suite_methods(quick).into_iter().find(|m| m.label == name).unwrap_or_else(|| {
            let default = springbench_core::method_info(&name).ok().and_then(|m| m.default_iterations());
            SuiteMethod::registry(&name, &default.into_iter().collect::<Vec<_>>())
        })),
        MethodArg::Python(m) => {
            let peer = item.getattr("peer").ok().and_then(|p| p.extract::<String>().ok());
            let label = m.name.clone();
            python.push(m);
            Ok(SuiteMethod { label: label.clone(), budgets: vec![Budget { iterations: None, method: label }], peer })
        }
    }
}

/// The labels of the suite's own methods (`quick`: the quick suite's), in table order.
#[pyfunction]
#[pyo3(signature = (quick=false))]
pub(crate) fn _suite_methods(quick: bool) -> Vec<String> {
    suite_methods(quick).into_iter().map(|m| m.label).collect()
}

/// Runs the canonical suite like `springbench suite` (GIL released; Ctrl-C raises
/// KeyboardInterrupt) and returns (suite.json's text, leaderboard.html's text).
/// `machine_json` is the machine header as JSON (fields of core's `Machine`); `methods`
/// None is the suite's own list, else items as `suite_method` reads them.
#[pyfunction]
#[pyo3(signature = (machine_json, quick=false, methods=None, jobs=None))]
pub(crate) fn _suite(
    py: Python<'_>,
    machine_json: &str,
    quick: bool,
    methods: Option<Vec<Bound<'_, PyAny>>>,
    jobs: Option<Int>,
) -> PyResult<(String, String)> {
    let machine: Machine =
        serde_json::from_str(machine_json).map_err(|e| option_error(format!("invalid machine_json: {e}")))?;
    let jobs = jobs.map(|j| crate::sweep::counts("jobs", &[j]).map(|v| v[0])).transpose()?;
    let mut python = Vec::new();
    let list = match methods {
        None => suite_methods(quick),
        Some(items) => items.iter().map(|m| suite_method(m, quick, &mut python)).collect::<PyResult<Vec<_>>>()?,
    };
    let fatal = Arc::new(Fatal::default());
    let set = method_set(&python, &fatal)?;
    let scenes = suite_scenes(quick);
    let result = interruptible(py, |abort| {
        guard(|| {
            let settings = SuiteSettings {
                cancel: abort.clone(),
                ..if quick { SuiteSettings::quick() } else { SuiteSettings::full() }
            };
            Ok(run_suite(&scenes, &list, &set, &settings, machine, jobs, &|_, _| {})?)
        })
    })?;
    if let Some(e) = fatal.take() {
        return Err(e);
    }
    let result = result?;
    let json = serde_json::to_string_pretty(&result).expect("JSON of plain data") + "\n";
    Ok((json, leaderboard_html(&result)))
}
