//! CPU time of a run, counted on every thread that worked for it ([`RunResult::cpu_s`]):
//! the cost a loaded machine cannot distort. Wall time grows with whatever else the
//! machine runs; the CPU time of the threads doing a run's work does not (up to cache
//! and frequency effects), so a cost–accuracy front ranked by it is the same at load 4
//! as on an idle machine (tests/cost_front.rs).
//!
//! What is counted, exactly. A run's work happens on the thread that runs its step loop
//! and, for large scenes ([`crate::parallel`]), in the tasks of its parallel loops on
//! the threads of the rayon pool. Those threads may run other work meanwhile: a sweep
//! runs several cells at once on one pool, and a thread waiting for its loop's tasks
//! steals any job of the pool, another cell's tasks or a whole other cell included. So
//! neither one thread's clock nor the sum over the pool is the run's. Instead:
//!
//!   cpu_s = (CPU of the loop's thread over the run) − (its CPU inside the run's parallel
//!           loops) + Σ (CPU of each task of those loops, on whichever thread ran it),
//!
//! every term read from the per-thread CPU clock (`CLOCK_THREAD_CPUTIME_ID`, through
//! `libc`, nanoseconds). The first two terms leave the loop's thread's own serial work;
//! the third adds back its parallel work, including the tasks its own thread ran. Work
//! the thread stole while waiting (another cell, another loop's task) falls in the
//! subtracted term and is counted by its own run instead. Not counted: rayon's own
//! scheduling on helper threads between tasks, and threads idling or spinning for work
//! (a few µs per loop); custom methods' own threads (a Python method using a threaded
//! library) are not seen either. The probe of [`crate::run::run_probed`] is left out as
//! it is from the wall time: paused out on large scenes, its share of the wall time taken
//! off the loop thread's serial CPU time on small ones (two clock reads a step would cost
//! more than their steps). Off Unix there is no per-thread clock in `libc`: the clock
//! falls back to the monotonic wall clock, so `cpu_s` is then a wall time.
//!
//! [`RunResult::cpu_s`]: crate::RunResult::cpu_s

use std::cell::RefCell;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// The calling thread's CPU time (ns since the thread started).
#[cfg(unix)]
fn thread_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant of libc.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return 0;
    }
    (ts.tv_sec as u64).saturating_mul(1_000_000_000).saturating_add(ts.tv_nsec as u64)
}

/// Without a per-thread CPU clock: the monotonic clock (ns since the first call).
#[cfg(not(unix))]
fn thread_ns() -> u64 {
    use std::sync::OnceLock;
    use std::time::Instant;
    static EPOCH: OnceLock<Instant> = OnceLock::new();
    EPOCH.get_or_init(Instant::now).elapsed().as_nanos() as u64
}

/// The calling thread's CPU time (s): `CLOCK_THREAD_CPUTIME_ID` (the monotonic wall clock
/// off Unix, see the module doc). Differences of two readings on one thread are what
/// that thread spent on the CPU in between.
pub fn thread_cpu_s() -> f64 {
    thread_ns() as f64 * 1e-9
}

/// The two sums of one run's accounting, shared with the tasks of its parallel loops.
#[derive(Debug, Default)]
struct Account {
    /// CPU of the loop's thread inside the run's parallel loops (ns).
    sections: AtomicU64,
    /// CPU of the tasks of those loops, on any thread (ns).
    tasks: AtomicU64,
}

thread_local! {
    /// The run whose step loop this thread is running, if any: the account its parallel
    /// loops charge. A run started while another is in progress on the same thread (a
    /// stolen cell) replaces it and puts it back when it ends.
    static CURRENT: RefCell<Option<Arc<Account>>> = const { RefCell::new(None) };
}

/// Measures one run's CPU time (see the module doc): started before the step loop,
/// [`paused`](Self::pause) around what is left out (the probe), read by
/// [`stop`](Self::stop). Dropping it (an early return) puts back the thread's previous
/// account.
pub(crate) struct CpuMeter {
    account: Arc<Account>,
    previous: Option<Arc<Account>>,
    /// CPU of the loop's thread over the measured intervals so far (ns).
    own: u64,
    /// Start of the current interval, `None` while paused.
    since: Option<u64>,
}

impl CpuMeter {
    /// Starts measuring on this thread (one allocation, before the step loop).
    pub(crate) fn start() -> Self {
        let account = Arc::new(Account::default());
        let previous = CURRENT.with(|c| c.replace(Some(account.clone())));
        Self { account, previous, own: 0, since: Some(thread_ns()) }
    }

    /// Stops counting (the thread's parallel loops charge nothing) until [`Self::resume`].
    pub(crate) fn pause(&mut self) {
        if let Some(since) = self.since.take() {
            self.own += thread_ns().saturating_sub(since);
            CURRENT.with(|c| c.replace(None));
        }
    }

    /// Counts again after [`Self::pause`].
    pub(crate) fn resume(&mut self) {
        if self.since.is_none() {
            CURRENT.with(|c| c.replace(Some(self.account.clone())));
            self.since = Some(thread_ns());
        }
    }

    /// The run's CPU time so far (s); the meter stays usable.
    pub(crate) fn seconds(&self) -> f64 {
        let own = self.own + self.since.map_or(0, |s| thread_ns().saturating_sub(s));
        let sections = self.account.sections.load(Ordering::Relaxed);
        let tasks = self.account.tasks.load(Ordering::Relaxed);
        (own.saturating_sub(sections) + tasks) as f64 * 1e-9
    }

    /// The run's CPU time (s), ending the measurement.
    pub(crate) fn stop(self) -> f64 {
        self.seconds()
    }

    /// The run's CPU time (s), ending the measurement, with the fraction `share` (0 to 1)
    /// of the loop thread's own serial CPU time left out: the share of the wall time a
    /// probe took, for a run whose probe was not [paused](Self::pause) out (pausing reads
    /// the thread clock twice a step, a system call each, ~1 µs: more than a small
    /// scene's whole step). The probe runs on the loop's thread, serially, so its CPU
    /// time is its wall time times the thread's on-CPU fraction, which is the run's own.
    pub(crate) fn stop_without_share(self, share: f64) -> f64 {
        let own = self.own + self.since.map_or(0, |s| thread_ns().saturating_sub(s));
        let sections = self.account.sections.load(Ordering::Relaxed);
        let tasks = self.account.tasks.load(Ordering::Relaxed);
        let serial = own.saturating_sub(sections) as f64 * (1.0 - share.clamp(0.0, 1.0));
        (serial + tasks as f64) * 1e-9
    }
}

impl Drop for CpuMeter {
    fn drop(&mut self) {
        let previous = self.previous.take();
        CURRENT.with(|c| c.replace(previous));
    }
}

/// What a parallel loop charges its tasks to: the account of the run in progress on the
/// thread that started the loop (none outside a run).
pub(crate) struct Tasks(Option<Arc<Account>>);

impl Tasks {
    /// A clock for one rayon task (`for_each_init` / `map_init`'s init): the task's CPU
    /// time, on whichever thread runs it, is added to the run's account when the task
    /// ends (the value is dropped).
    #[inline]
    pub(crate) fn clock(&self) -> TaskClock<'_> {
        TaskClock { account: self.0.as_deref(), start: if self.0.is_some() { thread_ns() } else { 0 } }
    }
}

/// The CPU clock of one task of a parallel loop (see [`Tasks::clock`]).
pub(crate) struct TaskClock<'a> {
    account: Option<&'a Account>,
    start: u64,
}

impl Drop for TaskClock<'_> {
    #[inline]
    fn drop(&mut self) {
        if let Some(a) = self.account {
            a.tasks.fetch_add(thread_ns().saturating_sub(self.start), Ordering::Relaxed);
        }
    }
}

/// Runs one parallel loop of a run: `body` gets the [`Tasks`] whose clocks its tasks
/// carry (`.for_each_init(|| tasks.clock(), |_, item| ...)`), and this thread's CPU time
/// inside the loop (its own tasks, and whatever it stole while waiting) is set apart, so
/// that only the tasks count. Outside a run it only calls `body`.
#[inline]
pub(crate) fn parallel<R>(body: impl FnOnce(&Tasks) -> R) -> R {
    let account = CURRENT.with(|c| c.borrow().clone());
    let Some(account) = account else {
        return body(&Tasks(None));
    };
    let start = thread_ns();
    let tasks = Tasks(Some(account));
    let out = body(&tasks);
    let spent = thread_ns().saturating_sub(start);
    if let Some(a) = &tasks.0 {
        a.sections.fetch_add(spent, Ordering::Relaxed);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rayon::prelude::*;

    /// About `ms` milliseconds of CPU on this thread (a busy loop on the thread clock).
    fn burn(ms: f64) {
        let until = thread_ns() + (ms * 1e6) as u64;
        let mut x = 1u64;
        while thread_ns() < until {
            for _ in 0..1000 {
                x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
            }
        }
    }

    #[test]
    fn a_sleeping_thread_uses_no_cpu() {
        let meter = CpuMeter::start();
        std::thread::sleep(std::time::Duration::from_millis(50));
        let s = meter.stop();
        // 50 ms of wall time; the sleep itself costs microseconds.
        assert!(s < 0.01, "{s} s of CPU while sleeping");
    }

    #[test]
    fn pause_leaves_out_what_runs_in_between() {
        let mut meter = CpuMeter::start();
        burn(20.0);
        meter.pause();
        burn(60.0);
        meter.resume();
        burn(20.0);
        let s = meter.stop();
        // burn() stops as soon as the thread clock passes its time: 40 ms and a few µs.
        assert!((0.039..0.046).contains(&s), "{s} s: expected ~0.04 s, the paused 0.06 s left out");
    }

    #[test]
    fn parallel_tasks_count_on_every_thread() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        pool.install(|| {
            let meter = CpuMeter::start();
            // 8 tasks of 10 ms each, on both threads: 80 ms of CPU whatever the split.
            parallel(|t| (0..8).into_par_iter().with_max_len(1).for_each_init(|| t.clock(), |_, _| burn(10.0)));
            let s = meter.stop();
            assert!((0.079..0.09).contains(&s), "{s} s: expected ~0.08 s (8 × 10 ms tasks)");
        });
        // Outside a run nothing is charged and nothing fails.
        parallel(|t| (0..4).into_par_iter().for_each_init(|| t.clock(), |_, _| ()));
    }

    #[test]
    fn a_nested_run_is_charged_to_itself_only() {
        let outer = CpuMeter::start();
        burn(20.0);
        let inner = CpuMeter::start();
        burn(40.0);
        parallel(|t| (0..2).into_par_iter().with_max_len(1).for_each_init(|| t.clock(), |_, _| burn(5.0)));
        let inner_s = inner.stop();
        // The inner run charged its loop to itself: the outer account's loops are empty.
        let outer_s = outer.stop();
        assert!((0.049..0.056).contains(&inner_s), "inner {inner_s} s, expected ~0.05 s");
        // The outer thread's clock includes the inner run's serial 40 ms (no loop of the
        // outer run sets it apart here): ~60 ms; the inner run's 10 ms of tasks, charged
        // to the inner account, must not appear in it too.
        assert!((0.059..0.066).contains(&outer_s), "outer {outer_s} s, expected ~0.06 s");
    }
}
