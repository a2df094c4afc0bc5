//! The runs of an animation: several methods side by side, one panel each, with the
//! `reference` motion as a ghost, recorded as [`Track`]s (positions at the recorded frames,
//! kinetic energy at every step) ready to draw.
//!
//! Pure computation like the rest of core: the `springbench-render` crate draws the tracks
//! and encodes them (GIF, APNG); the CLI and Python write the bytes. Runs are made in
//! parallel but assembled in order, so the same inputs give the same tracks.

use std::collections::BTreeMap;

use rayon::prelude::*;

use crate::error::Error;
use crate::method::MethodOptions;
use crate::model::scene::{Scene, Vector};
use crate::run::custom::Methods;
use crate::run::{Outcome, RunOptions, run};

/// One panel: a method with its options at one time step.
#[derive(Debug, Clone, PartialEq)]
pub struct PanelSpec {
    /// Registry name of the method.
    pub method: String,
    /// Its options (`iterations` among them).
    pub options: MethodOptions,
    /// Time step (s).
    pub time_step: f64,
}

impl PanelSpec {
    /// The iteration count in effect (the option, else the method's default), the method
    /// looked up in `methods` (a registered one included).
    pub fn iterations(&self, methods: &Methods) -> Option<usize> {
        methods.iterations_in_effect(&self.method, &self.options)
    }
}

/// Panels for every method × its iteration counts × every time step, in that order. A
/// method's counts are `iterations[method]`, else `all_iterations` (for methods that take
/// iterations), else the study's middle count. The methods are those of `set`; one without
/// iterations (a custom one among them) gets one panel per time step, without options.
pub fn panels(
    methods: &[String],
    iterations: &BTreeMap<String, Vec<usize>>,
    all_iterations: Option<&[usize]>,
    time_steps: &[f64],
    set: &Methods,
) -> Result<Vec<PanelSpec>, Error> {
    if methods.is_empty() {
        return Err(parameter("methods", "[]", "give at least one method"));
    }
    if time_steps.is_empty() {
        return Err(parameter("time_steps", "[]", "give at least one time step"));
    }
    for &dt in time_steps {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(parameter("time_step", dt, "must be a finite number > 0"));
        }
    }
    for name in iterations.keys() {
        if !methods.contains(name) {
            return Err(parameter("iterations", name, "names a method that is not animated"));
        }
    }
    let mut out = Vec::new();
    for name in methods {
        set.check(name)?;
        let Some(info) = set.info(name) else {
            // A custom method with a name only: no options, no iteration count.
            if iterations.contains_key(name) {
                return Err(parameter("iterations", name, "this method takes no iteration count"));
            }
            for &dt in time_steps {
                out.push(PanelSpec { method: name.clone(), options: MethodOptions::new(), time_step: dt });
            }
            continue;
        };
        let takes_iterations = info.default_iterations().is_some();
        let counts: Vec<Option<usize>> = match (iterations.get(name), all_iterations) {
            (Some(c), _) if takes_iterations => c.iter().copied().map(Some).collect(),
            (Some(_), _) => return Err(parameter("iterations", name, "this method takes no iteration count")),
            (None, Some(c)) if takes_iterations => c.iter().copied().map(Some).collect(),
            _ => vec![info.study_middle_iterations()],
        };
        if counts.is_empty() {
            return Err(parameter("iterations", name, "give at least one count"));
        }
        for n in counts {
            let mut options = MethodOptions::new();
            if let Some(n) = n.filter(|_| takes_iterations) {
                set.set_iterations(info.name, n, &mut options)?;
            }
            for &dt in time_steps {
                out.push(PanelSpec { method: info.name.to_string(), options: options.clone(), time_step: dt });
            }
        }
    }
    Ok(out)
}

/// The study's dynamics (docs/STUDY.md): every method of the study at its middle iteration
/// count, the reference among them, at `time_step`.
pub fn study_panels(time_step: f64) -> Result<Vec<PanelSpec>, Error> {
    let methods: Vec<String> = crate::method::study_methods().map(|m| m.name.to_string()).collect();
    panels(&methods, &BTreeMap::new(), None, &[time_step], &Methods::builtin())
}

/// How long and how large an animation is, and how its runs are made (the file format is
/// the renderer's choice).
#[derive(Debug, Clone, PartialEq)]
pub struct AnimationOptions {
    /// Width of the whole image (px).
    pub width: u32,
    /// Height of the whole image (px).
    pub height: u32,
    /// Frames per second of playback.
    pub fps: f64,
    /// Playback duration (s).
    pub duration: f64,
    /// Simulated seconds per second of playback (1 = real time).
    pub speed: f64,
    /// Panels per row (default: a near 3:2 grid).
    pub columns: Option<usize>,
    /// Draw the reference motion as a ghost in each panel.
    pub ghost: bool,
    /// Resource limits of the runs (steps, memory, work).
    pub limits: crate::model::limits::Limits,
    /// Stops the panels' runs once set (Python's Ctrl-C); default never.
    pub cancel: crate::Cancel,
}

impl Default for AnimationOptions {
    fn default() -> Self {
        Self {
            width: 960,
            height: 480,
            fps: 25.0,
            duration: 5.0,
            speed: 1.0,
            columns: None,
            ghost: true,
            limits: crate::model::limits::Limits::default(),
            cancel: crate::Cancel::never(),
        }
    }
}

fn parameter(name: &str, value: impl std::fmt::Display, reason: &str) -> Error {
    Error::Parameter { name: name.to_string(), value: value.to_string(), reason: reason.to_string() }
}

impl AnimationOptions {
    /// Checks every field (the error names it and its value).
    pub fn validate(&self) -> Result<(), Error> {
        // GIF delays are whole centiseconds: 100 fps is the fastest a GIF can say.
        if !(self.fps.is_finite() && self.fps > 0.0 && self.fps <= 100.0) {
            return Err(parameter("fps", self.fps, "must be a number > 0 and <= 100"));
        }
        if !(self.duration.is_finite() && self.duration > 0.0) {
            return Err(parameter("duration", self.duration, "must be a finite number of seconds > 0"));
        }
        if !(self.speed.is_finite() && self.speed > 0.0) {
            return Err(parameter("speed", self.speed, "must be a finite number > 0"));
        }
        for (name, v) in [("width", self.width), ("height", self.height)] {
            if !(64..=8192).contains(&v) {
                return Err(parameter(name, v, "must be between 64 and 8192 pixels"));
            }
        }
        if self.columns == Some(0) {
            return Err(parameter("columns", 0, "must be at least 1"));
        }
        if self.frame_count() > 20_000 {
            return Err(parameter("duration", self.duration, "more than 20000 frames at this fps"));
        }
        Ok(())
    }

    /// The number of frames: duration × fps, at least 1.
    pub fn frame_count(&self) -> usize {
        ((self.duration * self.fps).round() as usize).max(1)
    }

    /// Simulated seconds to run: the playback duration times the speed.
    pub fn simulated_seconds(&self) -> f64 {
        self.duration * self.speed
    }

    /// (columns, rows) for `n` panels.
    pub fn grid(&self, n: usize) -> (usize, usize) {
        let columns = match self.columns {
            Some(c) => c.min(n).max(1),
            None => {
                let rows = ((n as f64 / 1.5).sqrt().round() as usize).max(1);
                n.div_ceil(rows)
            }
        };
        (columns, n.div_ceil(columns))
    }
}

/// One recorded run, ready to draw.
#[derive(Debug, Clone)]
pub struct Track<const D: usize> {
    /// The panel's title, e.g. `xpbd 20 it, dt 0.01 s`.
    pub label: String,
    /// Method name (its colour).
    pub method: String,
    /// Times of the recorded frames (s).
    pub frame_time: Vec<f64>,
    /// Positions at those times.
    pub frames: Vec<Vec<Vector<D>>>,
    /// Times of the energy samples (every step, s).
    pub energy_time: Vec<f64>,
    /// Kinetic energy at those times (J).
    pub kinetic: Vec<f64>,
    /// When the run diverged (s), if it did.
    pub diverged_at: Option<f64>,
}

impl<const D: usize> Track<D> {
    /// Positions at time `t`, linearly interpolated between recorded frames (the last
    /// finite frame once the run has ended).
    pub fn positions_at(&self, t: f64) -> Vec<Vector<D>> {
        let i = self.frame_time.partition_point(|&x| x <= t);
        if i == 0 {
            return self.frames[0].clone();
        }
        if i >= self.frames.len() {
            return self.frames[self.frames.len() - 1].clone();
        }
        let (t0, t1) = (self.frame_time[i - 1], self.frame_time[i]);
        let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        self.frames[i - 1].iter().zip(&self.frames[i]).map(|(a, b)| a + (b - a) * w).collect()
    }

    /// Kinetic energy of the last step at or before `t` (J).
    pub fn kinetic_at(&self, t: f64) -> f64 {
        let i = self.energy_time.partition_point(|&x| x <= t).max(1);
        self.kinetic[(i - 1).min(self.kinetic.len() - 1)]
    }

    /// The simulated time shown at playback time `t`: `t`, or the end of the run.
    pub fn shown_time(&self, t: f64) -> f64 {
        t.min(*self.energy_time.last().unwrap_or(&0.0))
    }
}

/// A panel's title: method, iterations (as `set` knows them), and the time step when the
/// panels differ in it.
fn label(spec: &PanelSpec, with_dt: bool, set: &Methods) -> String {
    let mut s = spec.method.clone();
    if let Some(n) = set.iterations_in_effect(&spec.method, &spec.options) {
        s += &format!(" {n} it");
    }
    if with_dt {
        s += &format!(", dt {} s", spec.time_step);
    }
    s
}

/// Runs one panel, its method one of `set`, for `seconds` of simulated time (not stopping
/// at rest).
pub fn track<const D: usize>(
    scene: &Scene<D>,
    spec: &PanelSpec,
    seconds: f64,
    with_dt: bool,
    limits: crate::model::limits::Limits,
    set: &Methods,
) -> Result<Track<D>, Error> {
    track_cancellable(scene, spec, seconds, with_dt, limits, set, &crate::Cancel::never())
}

/// [`track`], stopped with [`Error::Cancelled`] once `cancel` is set.
fn track_cancellable<const D: usize>(
    scene: &Scene<D>,
    spec: &PanelSpec,
    seconds: f64,
    with_dt: bool,
    limits: crate::model::limits::Limits,
    set: &Methods,
    cancel: &crate::Cancel,
) -> Result<Track<D>, Error> {
    let options = RunOptions {
        horizon: seconds,
        stop_at_rest: false,
        record_frames: true,
        limits,
        cancel: cancel.clone(),
        ..RunOptions::default()
    };
    // An animation's time limit is its duration × speed, not a horizon: named as such.
    limits.check_steps_of(
        options.max_steps(spec.time_step),
        &format!("duration x speed {seconds} s / time step {} s", spec.time_step),
    )?;
    let footprint = crate::method::Footprint::new(scene);
    set.check_run(&options, &footprint, &spec.method, spec.time_step, &spec.options)?;
    let frames = seconds / spec.time_step.max(0.01);
    options.limits.check_memory("animation frames", frames * (scene.len() * D * 8) as f64)?;
    let mut integrator = set.build(&spec.method, scene, spec.time_step, &spec.options)?;
    let r = run(scene, integrator.as_mut(), None, &options)?;
    Ok(Track {
        label: label(spec, with_dt, set),
        method: spec.method.clone(),
        frame_time: r.frame_time,
        frames: r.frames,
        energy_time: r.time,
        kinetic: r.energies.iter().map(|e| e.kinetic).collect(),
        diverged_at: match r.outcome {
            Outcome::Diverged { time, .. } => Some(time),
            _ => None,
        },
    })
}

/// Runs every panel for `options`' simulated seconds (in parallel, results in order) and,
/// if `options.ghost`, the reference at the smallest time step of the panels (10 ms at most);
/// the panels' methods are those of `set`.
#[allow(clippy::type_complexity)]
pub fn tracks<const D: usize>(
    scene: &Scene<D>,
    panels: &[PanelSpec],
    options: &AnimationOptions,
    set: &Methods,
) -> Result<(Vec<Track<D>>, Option<Track<D>>), Error> {
    options.validate()?;
    if panels.is_empty() {
        return Err(parameter("panels", "[]", "give at least one method"));
    }
    let (seconds, ghost, limits) = (options.simulated_seconds(), options.ghost, options.limits);
    let with_dt = panels.iter().any(|p| p.time_step != panels[0].time_step);
    let runs: Vec<Result<Track<D>, Error>> = panels
        .par_iter()
        .map(|p| track_cancellable(scene, p, seconds, with_dt, limits, set, &options.cancel))
        .collect();
    let runs = runs.into_iter().collect::<Result<Vec<_>, _>>()?;
    let reference = if ghost {
        let dt = panels.iter().map(|p| p.time_step).fold(f64::INFINITY, f64::min).min(0.01);
        let spec = PanelSpec { method: "reference".into(), options: MethodOptions::new(), time_step: dt };
        Some(track_cancellable(scene, &spec, seconds, false, limits, &Methods::builtin(), &options.cancel)?)
    } else {
        None
    };
    Ok((runs, reference))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> AnimationOptions {
        AnimationOptions { width: 240, height: 120, fps: 10.0, duration: 0.5, ..AnimationOptions::default() }
    }

    #[test]
    fn bad_options_name_the_field() {
        for (o, field) in [
            (AnimationOptions { fps: 0.0, ..small() }, "fps"),
            (AnimationOptions { duration: -1.0, ..small() }, "duration"),
            (AnimationOptions { width: 0, ..small() }, "width"),
            (AnimationOptions { speed: f64::NAN, ..small() }, "speed"),
        ] {
            let e = o.validate().unwrap_err().to_string();
            assert!(e.contains(field), "{e}");
        }
        assert!(panels(&["nope".into()], &BTreeMap::new(), None, &[0.01], &Methods::builtin()).is_err());
    }

    #[test]
    fn interpolates_between_frames() {
        let v = |x: f64| Vector::<2>::new(x, 0.0);
        let t = Track {
            label: String::new(),
            method: "xpbd".into(),
            frame_time: vec![0.0, 1.0],
            frames: vec![vec![v(0.0)], vec![v(2.0)]],
            energy_time: vec![0.0, 1.0],
            kinetic: vec![0.0, 3.0],
            diverged_at: None,
        };
        assert_eq!(t.positions_at(0.25)[0][0], 0.5);
        assert_eq!(t.positions_at(5.0)[0][0], 2.0);
        assert_eq!(t.kinetic_at(0.5), 0.0);
        assert_eq!(t.kinetic_at(1.0), 3.0);
    }
}
