//! Typed errors: every variant carries the data a user needs to fix the input.

use thiserror::Error;

/// A scene that fails validation: which field, which value, and why.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{field} = {value}: {reason}")]
pub struct SceneError {
    /// Path of the offending field, e.g. `springs[3].stiffness`.
    pub field: String,
    /// The offending value, as text.
    pub value: String,
    /// What is wrong with it.
    pub reason: String,
}

impl SceneError {
    pub(crate) fn new(field: impl Into<String>, value: impl ToString, reason: impl Into<String>) -> Self {
        Self { field: field.into(), value: value.to_string(), reason: reason.into() }
    }
}

/// Everything that can go wrong in springbench's core.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// The scene is not physically meaningful (see [`SceneError`]).
    #[error("invalid scene: {0}")]
    Scene(#[from] SceneError),
    /// A scene file could not be parsed (syntax, missing or unknown field, wrong type).
    #[error("invalid scene file: {0}")]
    SceneFormat(String),
    /// A run or sweep parameter is out of its domain.
    #[error("invalid {name} = {value}: {reason}")]
    Parameter {
        /// Parameter name, e.g. `time_step`.
        name: String,
        /// The offending value, as text.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// No method of that name is registered.
    #[error("unknown method `{name}` (known: {known})")]
    UnknownMethod {
        /// The name asked for.
        name: String,
        /// The registered names, comma separated.
        known: String,
    },
    /// A method option is unknown, has the wrong type or is out of range.
    #[error("invalid option for method `{method}`: {message}")]
    MethodOption {
        /// The method's registry name.
        method: String,
        /// What is wrong.
        message: String,
    },
    /// A matrix that should be symmetric positive definite is not (numerically).
    #[error("{context}: matrix is not positive definite")]
    NotPositiveDefinite {
        /// Where the factorisation failed.
        context: &'static str,
    },
    /// A run, sweep or scene would exceed a resource limit (steps, memory).
    #[error("{what}: estimated {estimate}, above the limit of {limit}")]
    Limit {
        /// What was estimated, naming the parameters it comes from.
        what: String,
        /// The estimate, with its unit.
        estimate: String,
        /// The limit, with how to raise it.
        limit: String,
    },
    /// The caller cancelled the call (see [`crate::Cancel`]; e.g. Ctrl-C in Python).
    #[error("cancelled: {what} stopped on request")]
    Cancelled {
        /// What stopped (a run, a sweep, the equilibrium solver).
        what: &'static str,
    },
    /// A custom method ([`crate::custom`]) broke its contract or failed: its factory or
    /// step raised, returned arrays of the wrong shape or non-finite numbers, or moved a
    /// pinned node. A step's failure ends the run as diverged, with this as its reason.
    #[error("custom method `{method}`: {message}")]
    CustomMethod {
        /// The custom method's name.
        method: String,
        /// What went wrong.
        message: String,
    },
    /// The reference's step-halving check still failed with the internal step
    /// [`crate::method::reference::MAX_HALVINGS`] halvings below the ω_max estimate's: the
    /// motion is not smooth on that scale (e.g. a spring through zero length), and more
    /// halving would only spend time. A step's failure ends the run as diverged.
    #[error(
        "reference: halving the internal step still moves the step by {difference_m:.3e} m at {substeps} internal \
         steps per step (h = {internal_step_s:.3e} s, {halvings} halvings below the omega_max estimate's): the motion \
         is not resolvable (e.g. a spring through zero length)"
    )]
    ReferenceUnresolved {
        /// Internal RK4 steps per step at the last check.
        substeps: usize,
        /// Their internal step (s).
        internal_step_s: f64,
        /// Halvings made.
        halvings: u32,
        /// The position change the last halving made (m).
        difference_m: f64,
    },
    /// The reference's DOP853 scheme shrank its step below 1e-8 of its first step without
    /// meeting the tolerance: the motion is not smooth (or not finite) on any scale it
    /// can resolve. A step's failure ends the run as diverged.
    #[error(
        "reference (dop853): the error estimate still exceeds rtol = {rtol:e}, atol = {atol:e} with the step shrunk to \
         {step_s:.3e} s (first step {first_step_s:.3e} s) at t = {time_s} s after the last restart: the motion is not \
         resolvable (e.g. a spring through zero length, or a non-finite state)"
    )]
    ReferenceStepTooSmall {
        /// Time of the last accepted step's end, since the integration (re)started (s).
        time_s: f64,
        /// The step size reached (s).
        step_s: f64,
        /// The first step's size (s).
        first_step_s: f64,
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance (m and m/s).
        atol: f64,
    },
    /// A method was given a scene with a kind of damping it does not model (see
    /// [`crate::method::DampingSupport`]): refused rather than run as if undamped.
    #[error("method {method} does not model {kind} ({field} = {value})")]
    DampingUnsupported {
        /// The method's registry name.
        method: String,
        /// The kind of damping, e.g. `Rayleigh stiffness damping`.
        kind: &'static str,
        /// The scene field that sets it: `damping`, `rayleigh_mass` or `rayleigh_stiffness`.
        field: &'static str,
        /// Its value (for dashpots, the largest spring's).
        value: f64,
    },
    /// An input file could not be read, or was refused before parsing: not a regular
    /// file (a folder, FIFO, device), too large ([`crate::model::input::MAX_INPUT_BYTES`]), not
    /// UTF-8 text ([`crate::input`]).
    #[error("{what} {path}: {reason}")]
    Input {
        /// What the file is, e.g. `scene file`.
        what: String,
        /// The path as given.
        path: String,
        /// Why it was refused, with the numbers (size and limit).
        reason: String,
    },
    /// The equilibrium solver did not reach its tolerance.
    #[error("equilibrium not found after {iterations} iterations (relative gradient {relative_gradient:.3e})")]
    NoEquilibrium {
        /// Iterations made.
        iterations: usize,
        /// Final relative gradient norm.
        relative_gradient: f64,
    },
}

impl Error {
    pub(crate) fn parameter(name: &str, value: impl ToString, reason: impl Into<String>) -> Self {
        Error::Parameter { name: name.to_string(), value: value.to_string(), reason: reason.into() }
    }
}

/// Checks `value > 0` and finite, naming the parameter otherwise.
pub(crate) fn positive(name: &str, value: f64) -> Result<f64, Error> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::parameter(name, value, "must be a finite number > 0"))
    }
}
