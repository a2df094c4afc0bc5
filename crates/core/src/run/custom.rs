//! Methods supplied at run time ("bring your own method"): an integrator factory given a
//! name, run, swept and stability-mapped next to the registry's methods.
//!
//! The registry ([`crate::methods`]) stays a static table. A caller with its own
//! integrator (the Python module's adapter for a Python class, a test, another crate)
//! wraps a factory in a [`CustomMethod`] and passes a [`MethodSet`] — the registry plus
//! those methods — to the `_with` entry points ([`crate::study::sweep::sweep_with`],
//! [`crate::study::stability::stability_map_with`], …). Nothing global changes, so two sweeps
//! with different custom methods can run side by side, and a plan without custom methods
//! gives the same rows as before.
//!
//! A custom method has no options and no iteration count; it is judged by the same
//! checked step ([`crate::StepCheck`]) and the same metrics as every built-in method.
//! Every integrator a [`CustomMethod`] builds is wrapped in the step contract check
//! ([`check_step`]): a step that returns a non-finite number, or moves a pinned node or
//! gives it a velocity, fails with [`Error::CustomMethod`] naming the node and the values
//! (the run ends as diverged with that reason); pins are checked, not enforced.

use std::any::Any;
use std::sync::Arc;

use crate::error::{Error, positive};
use crate::method::{Integrator, MethodOptions, StepReport, build_integrator, method_info};
use crate::model::scene::{Scene, State, Vector};

/// Builds an integrator of dimension `D` for a scene and a time step (s).
pub type Factory<const D: usize> = dyn Fn(&Scene<D>, f64) -> Result<Box<dyn Integrator<D>>, Error> + Send + Sync;

/// Called with the message of a contract violation ([`Violation::Pinned`]) before the
/// step fails, e.g. to raise it in the caller's language once the run returns.
pub type ViolationHook = dyn Fn(&str) + Send + Sync;

/// A method supplied at run time: a name and a factory per dimension.
#[derive(Clone)]
pub struct CustomMethod {
    /// Its name, used in rows and results like a registry name; must differ from every
    /// registry name.
    pub name: String,
    /// Whether its motion depends on the stiffness k (see [`crate::MethodInfo::uses_stiffness`]).
    pub uses_stiffness: bool,
    planar: Arc<Factory<2>>,
    spatial: Arc<Factory<3>>,
    on_violation: Option<Arc<ViolationHook>>,
}

impl std::fmt::Debug for CustomMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CustomMethod")
            .field("name", &self.name)
            .field("uses_stiffness", &self.uses_stiffness)
            .finish_non_exhaustive()
    }
}

impl CustomMethod {
    /// A custom method `name` built by `planar` for 2-D scenes and `spatial` for 3-D ones.
    pub fn new(
        name: impl Into<String>,
        uses_stiffness: bool,
        planar: Arc<Factory<2>>,
        spatial: Arc<Factory<3>>,
    ) -> Self {
        Self { name: name.into(), uses_stiffness, planar, spatial, on_violation: None }
    }

    /// The same method, calling `hook` with the message of every pin violation of its
    /// steps (a non-finite state is a divergence, not a violation).
    pub fn on_violation(mut self, hook: Arc<ViolationHook>) -> Self {
        self.on_violation = Some(hook);
        self
    }

    /// Builds it for `scene` with time step `time_step` (s), wrapped in the step
    /// contract check ([`check_step`]).
    pub fn build<const D: usize>(&self, scene: &Scene<D>, time_step: f64) -> Result<Box<dyn Integrator<D>>, Error> {
        let inner = self.build_unchecked(scene, time_step)?;
        let pinned = (0..scene.len()).filter(|&n| scene.is_pinned(n)).collect();
        Ok(Box::new(Checked { inner, pinned, dt: time_step, steps: 0, on_violation: self.on_violation.clone() }))
    }

    fn build_unchecked<const D: usize>(
        &self,
        scene: &Scene<D>,
        time_step: f64,
    ) -> Result<Box<dyn Integrator<D>>, Error> {
        positive("time_step", time_step)?;
        // The factory of dimension D: scenes exist in 2 and 3 dimensions only, and the
        // downcasts pick the matching one without unsafe code.
        let scene: &dyn Any = scene;
        let built: Box<dyn Any> = if let Some(s) = scene.downcast_ref::<Scene<2>>() {
            Box::new((self.planar)(s, time_step)?)
        } else if let Some(s) = scene.downcast_ref::<Scene<3>>() {
            Box::new((self.spatial)(s, time_step)?)
        } else {
            return Err(self.failure(format!("no factory for {D}-dimensional scenes")));
        };
        built
            .downcast::<Box<dyn Integrator<D>>>()
            .map(|b| *b)
            .map_err(|_| self.failure("its factory built an integrator of another dimension"))
    }

    fn error(&self, message: impl Into<String>) -> Error {
        Error::MethodOption { method: self.name.clone(), message: message.into() }
    }

    fn failure(&self, message: impl Into<String>) -> Error {
        Error::CustomMethod { method: self.name.clone(), message: message.into() }
    }
}

/// How a custom step broke its contract ([`check_step`]).
#[derive(Debug, Clone, PartialEq)]
pub enum Violation {
    /// A position or velocity is not finite: the run diverged, as a built-in method's would.
    NonFinite(String),
    /// A pinned node moved or has a velocity: the method is wrong, not the run.
    Pinned(String),
}

/// Checks a custom method's step from `current` into `next` at time `t` (s): every
/// coordinate finite, and every node of `pinned` at its position in `current` with zero
/// velocity. The message names the array, the node and the values.
pub fn check_step<const D: usize>(
    pinned: &[usize],
    current: &State<D>,
    next: &State<D>,
    t: f64,
) -> Result<(), Violation> {
    for (name, points) in [("positions", &next.positions), ("velocities", &next.velocities)] {
        if let Some(i) = points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(Violation::NonFinite(format!(
                "step() at t = {t} s returned {name}[{i}] = {:?}: not finite",
                points[i].as_slice()
            )));
        }
    }
    for &i in pinned {
        if next.positions[i] != current.positions[i] || next.velocities[i] != Vector::<D>::zeros() {
            return Err(Violation::Pinned(format!(
                "step() at t = {t} s moved pinned node {i}: positions[{i}] = {:?} (was {:?}), velocities[{i}] = \
                 {:?}; a pinned node must keep its position with zero velocity (springbench checks pins, it does \
                 not enforce them)",
                next.positions[i].as_slice(),
                current.positions[i].as_slice(),
                next.velocities[i].as_slice()
            )));
        }
    }
    Ok(())
}

/// A custom integrator behind the step contract check.
struct Checked<const D: usize> {
    inner: Box<dyn Integrator<D>>,
    /// The scene's pinned nodes.
    pinned: Vec<usize>,
    dt: f64,
    steps: usize,
    on_violation: Option<Arc<ViolationHook>>,
}

impl<const D: usize> Integrator<D> for Checked<D> {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn time_step(&self) -> f64 {
        self.inner.time_step()
    }

    fn uses_stiffness(&self) -> bool {
        self.inner.uses_stiffness()
    }

    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        let report = self.inner.step(current, next)?;
        self.steps += 1;
        let failure = |message: String| Error::CustomMethod { method: self.inner.name().to_string(), message };
        match check_step(&self.pinned, current, next, self.steps as f64 * self.dt) {
            Ok(()) => Ok(report),
            Err(Violation::NonFinite(message)) => Err(failure(message)),
            Err(Violation::Pinned(message)) => {
                if let Some(hook) = &self.on_violation {
                    hook(&message);
                }
                Err(failure(message))
            }
        }
    }
}

/// The methods a run, sweep or stability map may use: the registry's, plus custom ones.
/// `Default` is the registry alone.
#[derive(Debug, Clone, Default)]
pub struct MethodSet {
    custom: Vec<CustomMethod>,
}

impl MethodSet {
    /// The registry's methods only.
    pub fn registry() -> Self {
        Self::default()
    }

    /// Adds `method`, refusing a registry name or one already added.
    pub fn with(mut self, method: CustomMethod) -> Result<Self, Error> {
        let name = method.name.trim();
        if name.is_empty() {
            return Err(method.error("a custom method needs a non-empty name"));
        }
        if method_info(name).is_ok() {
            return Err(method.error("a built-in method has this name; give the custom method another"));
        }
        if self.custom(name).is_some() {
            return Err(method.error("two custom methods have this name"));
        }
        self.custom.push(method);
        Ok(self)
    }

    /// The custom methods, in the order they were added.
    pub fn custom_methods(&self) -> &[CustomMethod] {
        &self.custom
    }

    /// The custom method called `name`, if any.
    pub fn custom(&self, name: &str) -> Option<&CustomMethod> {
        self.custom.iter().find(|m| m.name == name)
    }

    /// Whether `name` is a custom method of this set.
    pub fn is_custom(&self, name: &str) -> bool {
        self.custom(name).is_some()
    }

    /// Checks that `name` is a registry or custom method; the error lists both.
    pub fn check(&self, name: &str) -> Result<(), Error> {
        if self.is_custom(name) {
            return Ok(());
        }
        method_info(name).map(|_| ()).map_err(|e| match e {
            Error::UnknownMethod { name, known } if !self.custom.is_empty() => Error::UnknownMethod {
                name,
                known: format!(
                    "{known} and the custom {}",
                    self.custom.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(", ")
                ),
            },
            e => e,
        })
    }

    /// Whether `name` has an `iterations` option (custom methods have none).
    pub fn has_iterations(&self, name: &str) -> bool {
        !self.is_custom(name) && method_info(name).is_ok_and(|m| m.has_option("iterations"))
    }

    /// What `name` (registry or custom) needs on `footprint`'s scene (a custom method:
    /// nothing beyond the generic estimate, one work unit a step, as it reports).
    pub fn resources<const D: usize>(
        &self,
        name: &str,
        footprint: &crate::method::Footprint<D>,
        time_step: f64,
        options: &MethodOptions,
    ) -> Result<crate::method::Resources, Error> {
        match self.custom(name) {
            Some(_) => Ok(crate::method::Resources { bytes: 0.0, work_per_step: 1.0 }),
            None => crate::method::resources(name, footprint, time_step, options),
        }
    }

    /// Checks a run of `name` (registry or custom) under `run_options`' limits before
    /// anything is built (see [`crate::RunOptions::check_method`]).
    pub fn check_run<const D: usize>(
        &self,
        run_options: &crate::RunOptions,
        footprint: &crate::method::Footprint<D>,
        name: &str,
        time_step: f64,
        options: &MethodOptions,
    ) -> Result<(), Error> {
        run_options.check_limits(footprint.scene, time_step)?;
        let resources = self.resources(name, footprint, time_step, options)?;
        run_options.check_resources(footprint.scene, name, time_step, resources)
    }

    /// Builds `name` (registry or custom) for `scene` with time step `time_step` (s);
    /// a custom method takes no options.
    pub fn build<const D: usize>(
        &self,
        name: &str,
        scene: &Scene<D>,
        time_step: f64,
        options: &MethodOptions,
    ) -> Result<Box<dyn Integrator<D>>, Error> {
        match self.custom(name) {
            Some(m) if !options.is_empty() => Err(m.error(format!(
                "custom methods take no options (given: {})",
                options.keys().cloned().collect::<Vec<_>>().join(", ")
            ))),
            Some(m) => m.build(scene, time_step),
            None => build_integrator(name, scene, time_step, options),
        }
    }
}
