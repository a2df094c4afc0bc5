//! `springbench.animate`: core runs the panels, springbench-render draws and encodes them;
//! this writes the bytes.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

use pyo3::prelude::*;
use springbench_core::animation::{self, AnimationOptions};
use springbench_core::{AnyScene, Rope};
use springbench_render::animation::Format;

use crate::convert::Int;
use crate::custom::{Fatal, method_args, method_set};
use crate::errors::{check, guard, option_error};
use crate::interrupt::interruptible;
use crate::scene::{PyScene, with_scene};

fn count(field: &str, v: &Int) -> PyResult<usize> {
    v.to_usize().map_err(|why| option_error(format!("invalid {field} = {v}: {why}")))
}

/// Renders runs side by side like `springbench animate` (GIL released) and writes
/// them to `path` (.gif or .png: an animated GIF or APNG), returning the path as a
/// str. One panel per method × iteration count × time step, each with its label,
/// simulated time and Ek, the reference motion a grey ghost in each (`ghost`).
/// `scene` (None: the study's rope, k = 1e3 N/m); `methods` (None: the study's seven,
/// the reference among them); `iterations` {method: [counts]} (None: the study's middle
/// count of each); `time_steps` (s, None: [0.01]); `fps` (<= 100), `duration` (s of
/// playback), `speed` (simulated s per s), `width` and `height` (px of the whole grid),
/// `columns` (None: a near 3:2 grid); `format` 'gif' or 'png' (None: from the path's
/// extension). Same inputs, same bytes. Raises OptionError for an invalid argument or
/// a path that cannot be written.
/// `methods` may include methods written in Python (classes, as for `run`; one panel
/// per time step each); their failures raise MethodError as in `run`.
#[pyfunction]
// The defaults of `Int` arguments are expressions, which pyo3 would show as `...`, so the
// signature `help()` and stubtest read is spelled out.
#[pyo3(
    signature = (path, scene=None, methods=None, iterations=None, time_steps=None, fps=25.0, duration=5.0,
        speed=1.0, width=Int::new(960), height=Int::new(480), columns=None, ghost=true, format=None),
    text_signature = "(path, scene=None, methods=None, iterations=None, time_steps=None, fps=25.0, duration=5.0, speed=1.0, width=960, height=480, columns=None, ghost=True, format=None)"
)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn animate(
    py: Python<'_>,
    path: PathBuf,
    scene: Option<&Bound<'_, PyScene>>,
    methods: Option<Vec<Bound<'_, PyAny>>>,
    iterations: Option<BTreeMap<String, Vec<Int>>>,
    time_steps: Option<Vec<f64>>,
    fps: f64,
    duration: f64,
    speed: f64,
    width: Int,
    height: Int,
    columns: Option<Int>,
    ghost: bool,
    format: Option<String>,
) -> PyResult<String> {
    let format = match format {
        Some(f) => check(Format::parse(&f))?,
        None => match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
            Some("png" | "apng") => Format::Png,
            Some("gif") => Format::Gif,
            _ => {
                return Err(option_error(format!(
                    "invalid path = {}: name a .gif or .png file, or give format",
                    path.display()
                )));
            }
        },
    };
    let size = |field: &str, v: &Int| -> PyResult<u32> {
        u32::try_from(count(field, v)?).map_err(|_| option_error(format!("invalid {field} = {v}: too large")))
    };
    let options = AnimationOptions {
        width: size("width", &width)?,
        height: size("height", &height)?,
        fps,
        duration,
        speed,
        columns: columns.as_ref().map(|c| count("columns", c)).transpose()?,
        ghost,
        ..AnimationOptions::default()
    };
    check(options.validate())?;
    let mut per_method = BTreeMap::new();
    for (method, counts) in iterations.unwrap_or_default() {
        let field = format!("iterations.{method}");
        per_method.insert(method, counts.iter().map(|c| count(&field, c)).collect::<PyResult<Vec<_>>>()?);
    }
    let (methods, python) = match methods {
        Some(m) => method_args(&m)?,
        None => (springbench_core::study_methods().map(|m| m.name.to_string()).collect(), Vec::new()),
    };
    let fatal = Arc::new(Fatal::default());
    let set = method_set(&python, &fatal)?;
    let time_steps = time_steps.unwrap_or_else(|| vec![0.01]);
    let panels = check(animation::panels(&methods, &per_method, None, &time_steps, &set))?;
    let scene = match scene {
        Some(s) => s.get().inner.clone(),
        None => AnyScene::Planar(check(Rope::default().build())?),
    };
    let bytes = interruptible(py, |cancel| {
        let options = AnimationOptions { cancel: cancel.clone(), ..options.clone() };
        guard(|| {
            Ok(
                with_scene!(&scene, s => springbench_render::animation::animate(s, &panels, &options, format, &|_, _| {}, &set))?,
            )
        })
    })?;
    if let Some(e) = fatal.take() {
        return Err(e);
    }
    let bytes = bytes?;
    std::fs::write(&path, bytes)
        .map_err(|e| option_error(format!("invalid path = {}: cannot write there: {e}", path.display())))?;
    Ok(path.display().to_string())
}
