//! Methods supplied at run time ("bring your own method"): an integrator factory given a
//! name, run, swept and stability-mapped next to the registry's methods.
//!
//! The registry ([`crate::methods`]) stays a static table. A caller with its own
//! integrator (the Python module's adapter for a Python class, a test, another crate)
//! wraps a factory in a [`CustomMethod`] and passes a [`Methods`] — the registry plus
//! those methods — to the entry points ([`crate::study::sweep::sweep`],
//! [`crate::study::stability::stability_map`], …). Nothing global changes, so two sweeps
//! with different custom methods can run side by side, and a plan without custom methods
//! gives the same rows as before.
//!
//! A method defined outside core with a full catalogue entry — its own `&'static`
//! [`MethodInfo`] (colour, family, options, iteration counts, …) and factories — is a
//! [`Method`], added with [`Methods::register`]: it is drawn in its declared colour,
//! grouped in its family and takes its declared options, like a built-in method. A
//! [`CustomMethod`] made with [`CustomMethod::new`] (Python's methods) has only a name:
//! no options, no iteration count, a colour chosen by order of appearance
//! ([`crate::method::catalogue::CUSTOM_COLORS`]) and no family. Both are judged by the same
//! checked step ([`crate::StepCheck`]) and the same metrics as every built-in method.
//! Every integrator a [`CustomMethod`] or [`Method`] builds is wrapped in the step contract check
//! ([`check_step`]): a step that returns a non-finite number, or moves a pinned node or
//! gives it a velocity, fails with [`Error::CustomMethod`] naming the node and the values
//! (the run ends as diverged with that reason); pins are checked, not enforced.

use std::any::Any;
use std::sync::Arc;

use crate::error::{Error, positive};
use crate::method::{
    Family, Footprint, Integrator, MethodInfo, MethodOptions, OptionValue, Resources, StepReport, build_integrator,
    method_info,
};
use crate::model::scene::{Scene, State, Vector};

/// Builds an integrator of dimension `D` for a scene and a time step (s).
pub type Factory<const D: usize> = dyn Fn(&Scene<D>, f64) -> Result<Box<dyn Integrator<D>>, Error> + Send + Sync;

/// Builds a [`Method`]'s integrator of dimension `D` for a scene, a time step (s) and its
/// options (only names its [`MethodInfo::options`] declare reach it).
pub type Build<const D: usize> = fn(&Scene<D>, f64, &MethodOptions) -> Result<Box<dyn Integrator<D>>, Error>;

/// What a [`Method`]'s run needs on a scene of dimension `D` at a time step (s) with its
/// options, before anything is built (see [`Resources`]).
pub type Estimate<const D: usize> = fn(&Footprint<D>, f64, &MethodOptions) -> Result<Resources, Error>;

/// A method defined outside core with a full catalogue entry, added to a [`Methods`] by
/// [`Methods::register`]: the same [`MethodInfo`] the built-in methods declare, and its
/// factories. Its integrators are wrapped in the step contract check ([`check_step`]),
/// since core cannot trust them.
#[derive(Debug, Clone, Copy)]
pub struct Method {
    /// Its catalogue entry: name, summary, reference, options, colour, family, study and
    /// extended iteration counts, damping, role. Accelerated labels (`NAME+ACCELERATION`)
    /// exist for built-in methods only: its `accelerations` are not read.
    pub info: &'static MethodInfo,
    /// Builds it for 2-D scenes.
    pub build_2d: Build<2>,
    /// Builds it for 3-D scenes.
    pub build_3d: Build<3>,
    /// Its resource estimates for 2-D and 3-D scenes; `None`: nothing beyond the generic
    /// per-node estimate, one work unit a step.
    pub resources: Option<(Estimate<2>, Estimate<3>)>,
}

/// A factory taking options, of either kind of added method.
type Builder<const D: usize> =
    dyn Fn(&Scene<D>, f64, &MethodOptions) -> Result<Box<dyn Integrator<D>>, Error> + Send + Sync;

/// Called with the message of a contract violation ([`Violation::Pinned`]) before the
/// step fails, e.g. to raise it in the caller's language once the run returns.
pub type ViolationHook = dyn Fn(&str) + Send + Sync;

/// A method supplied at run time: a name and a factory per dimension, and for a
/// [`Method`] its catalogue entry.
#[derive(Clone)]
pub struct CustomMethod {
    /// Its name, used in rows and results like a registry name; must differ from every
    /// registry name.
    pub name: String,
    /// Whether its motion depends on the stiffness k (see [`crate::MethodInfo::uses_stiffness`]).
    pub uses_stiffness: bool,
    /// Its catalogue entry, for a [`Method`]; `None` for a method with a name only.
    info: Option<&'static MethodInfo>,
    planar: Arc<Builder<2>>,
    spatial: Arc<Builder<3>>,
    resources: Option<(Estimate<2>, Estimate<3>)>,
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
        // It takes no options: `Methods::build` refuses any before the factory is called.
        Self {
            name: name.into(),
            uses_stiffness,
            info: None,
            planar: Arc::new(move |s: &Scene<2>, dt: f64, _: &MethodOptions| planar(s, dt)),
            spatial: Arc::new(move |s: &Scene<3>, dt: f64, _: &MethodOptions| spatial(s, dt)),
            resources: None,
            on_violation: None,
        }
    }

    /// The run-time form of `method`: its name and entry, its factories.
    fn of(method: Method) -> Self {
        Self {
            name: method.info.name.to_string(),
            uses_stiffness: method.info.uses_stiffness,
            info: Some(method.info),
            planar: Arc::new(method.build_2d),
            spatial: Arc::new(method.build_3d),
            resources: method.resources,
            on_violation: None,
        }
    }

    /// Its catalogue entry, if it was added as a [`Method`].
    pub fn info(&self) -> Option<&'static MethodInfo> {
        self.info
    }

    /// The same method, calling `hook` with the message of every pin violation of its
    /// steps (a non-finite state is a divergence, not a violation).
    pub fn on_violation(mut self, hook: Arc<ViolationHook>) -> Self {
        self.on_violation = Some(hook);
        self
    }

    /// Builds it for `scene` with time step `time_step` (s), wrapped in the step
    /// contract check ([`check_step`]); a method with a name only takes no options.
    pub fn build<const D: usize>(&self, scene: &Scene<D>, time_step: f64) -> Result<Box<dyn Integrator<D>>, Error> {
        self.build_with_options(scene, time_step, &MethodOptions::new())
    }

    /// [`CustomMethod::build`] with `options`: refused unless its entry declares them
    /// (a method with a name only declares none); a [`Method`] also refuses a damped
    /// scene whose damping its entry does not model, as the built-in methods do.
    fn build_with_options<const D: usize>(
        &self,
        scene: &Scene<D>,
        time_step: f64,
        options: &MethodOptions,
    ) -> Result<Box<dyn Integrator<D>>, Error> {
        self.check_options(options)?;
        if let Some(info) = self.info {
            info.damping.check(info.name, scene)?;
        }
        let inner = self.build_unchecked(scene, time_step, options)?;
        let pinned = (0..scene.len()).filter(|&n| scene.is_pinned(n)).collect();
        let uses_stiffness = self.info.map(|i| i.uses_stiffness);
        let on_violation = self.on_violation.clone();
        Ok(Box::new(Checked { inner, pinned, dt: time_step, steps: 0, uses_stiffness, on_violation }))
    }

    /// Refuses an option its entry does not declare (by name or alias), listing those it does.
    fn check_options(&self, options: &MethodOptions) -> Result<(), Error> {
        let Some(info) = self.info else {
            return match options.is_empty() {
                true => Ok(()),
                false => Err(self.error(format!(
                    "custom methods take no options (given: {})",
                    options.keys().cloned().collect::<Vec<_>>().join(", ")
                ))),
            };
        };
        crate::method::options::check_names(&self.name, info.options, options)
    }

    fn build_unchecked<const D: usize>(
        &self,
        scene: &Scene<D>,
        time_step: f64,
        options: &MethodOptions,
    ) -> Result<Box<dyn Integrator<D>>, Error> {
        positive("time_step", time_step)?;
        // The factory of dimension D: scenes exist in 2 and 3 dimensions only, and the
        // downcasts pick the matching one without unsafe code.
        let scene: &dyn Any = scene;
        let built: Box<dyn Any> = if let Some(s) = scene.downcast_ref::<Scene<2>>() {
            Box::new((self.planar)(s, time_step, options)?)
        } else if let Some(s) = scene.downcast_ref::<Scene<3>>() {
            Box::new((self.spatial)(s, time_step, options)?)
        } else {
            return Err(self.failure(format!("no factory for {D}-dimensional scenes")));
        };
        built
            .downcast::<Box<dyn Integrator<D>>>()
            .map(|b| *b)
            .map_err(|_| self.failure("its factory built an integrator of another dimension"))
    }

    /// What it needs on `footprint`'s scene: its entry's estimate, else nothing beyond
    /// the generic estimate, one work unit a step (as a custom method reports).
    fn resources<const D: usize>(
        &self,
        footprint: &Footprint<D>,
        time_step: f64,
        options: &MethodOptions,
    ) -> Result<Resources, Error> {
        let generic = Resources { bytes: 0.0, work_per_step: 1.0 };
        if self.info.is_none() {
            // A method with a name only: its options are refused when it is built.
            return Ok(generic);
        }
        positive("time_step", time_step)?;
        self.check_options(options)?;
        let Some((planar, spatial)) = self.resources else { return Ok(generic) };
        // The estimate of dimension D, picked by downcast as in `build_unchecked` (of the
        // scene: a footprint borrows it, so it is not `Any`; a fresh footprint computes
        // the factor sizes again only if the estimate asks for them).
        let scene: &dyn Any = footprint.scene;
        if let Some(s) = scene.downcast_ref::<Scene<2>>() {
            planar(&Footprint::new(s), time_step, options)
        } else if let Some(s) = scene.downcast_ref::<Scene<3>>() {
            spatial(&Footprint::new(s), time_step, options)
        } else {
            Ok(generic)
        }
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
    /// Its entry's [`MethodInfo::uses_stiffness`] (a [`Method`]); `None`: the integrator's own.
    uses_stiffness: Option<bool>,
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
        self.uses_stiffness.unwrap_or_else(|| self.inner.uses_stiffness())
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

/// The methods a run, sweep, stability map or animation may use: the registry's built-in
/// methods, plus those added to this value ([`Methods::register`] for a [`Method`] with its
/// catalogue entry, [`Methods::with`] for a [`CustomMethod`]). Every entry point that
/// builds or asks about a method takes one, and asks it — not the static registry — for a
/// method's entry, colour, family, options and iteration counts; `Default` is
/// [`Methods::builtin`].
#[derive(Debug, Clone, Default)]
pub struct Methods {
    custom: Vec<CustomMethod>,
}

impl Methods {
    /// The registry's built-in methods only (the same as `Methods::default()`).
    pub fn builtin() -> Self {
        Self::default()
    }

    /// Adds `method`, a method defined outside core with its own catalogue entry,
    /// refusing a registry name or one already added.
    pub fn register(self, method: Method) -> Result<Self, Error> {
        self.with(CustomMethod::of(method))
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

    /// The added methods, in the order they were added.
    pub fn custom_methods(&self) -> &[CustomMethod] {
        &self.custom
    }

    /// The added method called `name`, if any.
    pub fn custom(&self, name: &str) -> Option<&CustomMethod> {
        self.custom.iter().find(|m| m.name == name)
    }

    /// Whether `name` is an added method (not a built-in one) of this set.
    pub fn is_custom(&self, name: &str) -> bool {
        self.custom(name).is_some()
    }

    /// The catalogue entry of `name`: a built-in method's (or the base method of a label
    /// `NAME+ACCELERATION`), or an added [`Method`]'s; `None` for an unknown name or a
    /// custom method with a name only.
    pub fn info(&self, name: &str) -> Option<&'static MethodInfo> {
        match self.custom(name) {
            Some(m) => m.info,
            None => method_info(name).ok(),
        }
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

    /// Whether `name` has an `iterations` option (a custom method with a name only has none).
    pub fn has_iterations(&self, name: &str) -> bool {
        self.info(name).is_some_and(|m| m.has_option("iterations"))
    }

    /// The options that set `name`'s iteration count to `iterations` (none for `None`),
    /// refusing a count for a method without an `iterations` option.
    pub fn iteration_options(&self, name: &str, iterations: Option<usize>) -> Result<MethodOptions, Error> {
        let mut options = MethodOptions::new();
        if let Some(n) = iterations {
            self.set_iterations(name, n, &mut options)?;
        }
        Ok(options)
    }

    /// Sets `options["iterations"] = n` for `name`, refusing a method without iterations
    /// (as [`crate::set_iterations`] does for the built-in methods).
    pub fn set_iterations(&self, name: &str, n: usize, options: &mut MethodOptions) -> Result<(), Error> {
        match self.custom(name) {
            None => crate::method::set_iterations(name, n, options),
            Some(_) if self.has_iterations(name) => {
                options.insert("iterations".into(), OptionValue::Int(i64::try_from(n).unwrap_or(i64::MAX)));
                Ok(())
            }
            Some(m) => Err(m.error("the method has no iterations option")),
        }
    }

    /// The iteration count `options` give `name` (the option, or its entry's default);
    /// `None` for methods without iterations (see [`crate::iterations_in_effect`]).
    pub fn iterations_in_effect(&self, name: &str, options: &MethodOptions) -> Option<usize> {
        let default = self.info(name)?.default_iterations()?;
        match options.get("iterations") {
            Some(OptionValue::Int(i)) => usize::try_from(*i).ok(),
            _ => Some(default),
        }
    }

    /// The family of `name` (see [`MethodInfo::family`]); `None` for an unknown name or a
    /// custom method with a name only.
    pub fn family(&self, name: &str) -> Option<Family> {
        self.info(name).map(|m| m.family)
    }

    /// The names of the study's methods in one of `families` (entries with
    /// [`MethodInfo::study`] set), built-in ones in registry order then added ones in the
    /// order they were added: the groups the conclusions compare (see
    /// [`crate::method::catalogue::study_family`]).
    pub fn study_family(&self, families: &[Family]) -> Vec<&str> {
        let mut names = crate::method::catalogue::study_family(families);
        names.extend(
            self.custom
                .iter()
                .filter(|m| m.info.is_some_and(|i| i.study.is_some() && families.contains(&i.family)))
                .map(|m| m.name.as_str()),
        );
        names
    }

    /// The colour of `label` among the labels `shown` together (a chart's methods, an
    /// animation's tracks): its entry's (a built-in label's as
    /// [`crate::method::catalogue::color`] gives it, an added [`Method`]'s declared
    /// colour), else the [`crate::method::catalogue::CUSTOM_COLORS`] in the order the
    /// labels without an entry first appear in `shown`.
    pub fn color<S: AsRef<str>>(&self, label: &str, shown: &[S]) -> [u8; 3] {
        use crate::method::catalogue::{CUSTOM_COLORS, MethodLabel};
        if let Ok(l) = MethodLabel::parse(label) {
            return l.color();
        }
        if let Some(info) = self.custom(label).and_then(|m| m.info) {
            return info.color;
        }
        let known = |s: &str| MethodLabel::parse(s).is_ok() || self.custom(s).is_some_and(|m| m.info.is_some());
        let mut unknown: Vec<&str> = Vec::new();
        for s in shown.iter().map(|s| s.as_ref()) {
            if !known(s) && !unknown.contains(&s) {
                unknown.push(s);
            }
        }
        let i = unknown.iter().position(|s| *s == label).unwrap_or(0);
        CUSTOM_COLORS[i % CUSTOM_COLORS.len()]
    }

    /// What `name` (registry or added) needs on `footprint`'s scene: a built-in's
    /// estimate, an added [`Method`]'s own (else, like a custom method's, nothing beyond
    /// the generic estimate, one work unit a step, as it reports).
    pub fn resources<const D: usize>(
        &self,
        name: &str,
        footprint: &Footprint<D>,
        time_step: f64,
        options: &MethodOptions,
    ) -> Result<Resources, Error> {
        match self.custom(name) {
            Some(m) => m.resources(footprint, time_step, options),
            None => crate::method::resources(name, footprint, time_step, options),
        }
    }

    /// Checks a run of `name` (registry or custom) under `run_options`' limits before
    /// anything is built (see [`crate::RunOptions::check_method`]).
    pub fn check_run<const D: usize>(
        &self,
        run_options: &crate::RunOptions,
        footprint: &Footprint<D>,
        name: &str,
        time_step: f64,
        options: &MethodOptions,
    ) -> Result<(), Error> {
        run_options.check_limits(footprint.scene, time_step)?;
        let resources = self.resources(name, footprint, time_step, options)?;
        run_options.check_resources(footprint.scene, name, time_step, resources)
    }

    /// Builds `name` (registry or added) for `scene` with time step `time_step` (s) and
    /// `options`: an added method's integrator behind the step contract check
    /// ([`check_step`]), its options those its entry declares (a custom method with a
    /// name only takes none).
    pub fn build<const D: usize>(
        &self,
        name: &str,
        scene: &Scene<D>,
        time_step: f64,
        options: &MethodOptions,
    ) -> Result<Box<dyn Integrator<D>>, Error> {
        match self.custom(name) {
            Some(m) => m.build_with_options(scene, time_step, options),
            None => build_integrator(name, scene, time_step, options),
        }
    }
}
