//! The cancellation flag ([`Cancel`]) that long calls poll: a base module, below every
//! layer, because the equilibrium solver (physics), the reference method and the run loop
//! all hold one. [`crate::run`](mod@crate::run) re-exports it where it used to live.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use crate::error::Error;

/// A cancellation flag: cloned into a long call (a run, a sweep, the equilibrium
/// solver) and set from another thread to stop it with [`Error::Cancelled`]. Python's
/// bindings set it on Ctrl-C; the core knows nothing about signals. Two flags always
/// compare equal: whether a call may be cancelled is not part of what it computes.
///
/// It may also carry a step counter ([`Cancel::counting`]): every run holding it adds its
/// steps as it polls, so a caller (the CLI's progress line) can show that a long call — a
/// sweep context's reference trajectory — is moving. Core only counts; it never prints.
#[derive(Clone, Default)]
pub struct Cancel(Option<Arc<AtomicBool>>, Option<Arc<AtomicU64>>);

impl Cancel {
    /// A flag that may be set ([`Cancel::cancel`]).
    pub fn new() -> Self {
        Self(Some(Arc::new(AtomicBool::new(false))), None)
    }

    /// A flag that is never set (the default).
    pub fn never() -> Self {
        Self(None, None)
    }

    /// This flag, also counting into `steps` the steps of the runs that hold it (added
    /// every [`CANCEL_POLL_STEPS`](crate::run::CANCEL_POLL_STEPS) steps, when the run polls; read it with
    /// `steps.load(Relaxed)`).
    pub fn counting(self, steps: Arc<AtomicU64>) -> Self {
        Self(self.0, Some(steps))
    }

    /// Adds `steps` run steps to the counter, if any (one relaxed add).
    #[inline]
    pub fn advance(&self, steps: usize) {
        if let Some(c) = &self.1 {
            c.fetch_add(steps as u64, Ordering::Relaxed);
        }
    }

    /// Asks every call holding a clone of this flag to stop.
    pub fn cancel(&self) {
        if let Some(flag) = &self.0 {
            flag.store(true, Ordering::Relaxed);
        }
    }

    /// Whether [`Cancel::cancel`] was called (one relaxed load).
    #[inline]
    pub fn is_cancelled(&self) -> bool {
        self.0.as_ref().is_some_and(|f| f.load(Ordering::Relaxed))
    }

    /// `Err(Error::Cancelled)` once cancelled, naming `what` stopped.
    pub fn check(&self, what: &'static str) -> Result<(), Error> {
        if self.is_cancelled() { Err(Error::Cancelled { what }) } else { Ok(()) }
    }
}

impl PartialEq for Cancel {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for Cancel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Cancel({})", if self.is_cancelled() { "set" } else { "clear" })
    }
}
