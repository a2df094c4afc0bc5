//! Parallel execution inside one step for large scenes, with results that do not depend
//! on the number of threads.
//!
//! Two rules make a parallel loop deterministic here:
//! - per-item maps (each spring or node writes only its own output) give the serial
//!   result whatever the split; maxima are order independent too (`f64::max` is
//!   commutative and associative, NaN included: it is skipped either way);
//! - sums are cut into `SUM_CHUNKS` chunks whose bounds depend only on the length,
//!   summed serially inside each chunk and then in chunk order, so the rounding is the
//!   same on 1 thread or 64 (rayon's own `sum` splits adaptively, so its rounding depends
//!   on the thread count and the scheduling).
//!
//! Scenes with fewer than [`PARALLEL_MIN_ITEMS`] items (springs or nodes) take the
//! serial code they always took, bit for bit: below it the fork/join overhead (a few µs)
//! exceeds the work, and the study's small scenes keep their published numbers.
//!
//! Every parallel loop of a step runs inside `crate::cpu::parallel` with a
//! `crate::cpu::Tasks` clock per task, so that a run's CPU time counts its tasks on
//! whichever thread ran them (`RunResult::cpu_s`).

use std::marker::PhantomData;
use std::ops::Range;

use rayon::prelude::*;

/// Loops over at least this many springs or nodes run in parallel; smaller ones run the
/// serial code unchanged. At ~10–50 ns per spring, 10 000 items are ~0.1–0.5 ms of work,
/// well above rayon's fork/join cost.
pub const PARALLEL_MIN_ITEMS: usize = 10_000;

/// Items per rayon task at the least (a task's work must dwarf its scheduling cost).
pub(crate) const MIN_TASK_LEN: usize = 1024;

/// Number of fixed chunks of a deterministic parallel sum: enough for load balance on a
/// few dozen threads, few enough to live on the stack (no allocation in a step).
pub(crate) const SUM_CHUNKS: usize = 64;

/// Whether a loop over `len` items should run in parallel.
#[inline]
pub(crate) fn is_large(len: usize) -> bool {
    len >= PARALLEL_MIN_ITEMS
}

/// The `c`-th of [`SUM_CHUNKS`] fixed chunks of `0..len` (bounds depend on `len` only).
#[inline]
pub(crate) fn chunk(len: usize, c: usize) -> Range<usize> {
    (c * len / SUM_CHUNKS)..((c + 1) * len / SUM_CHUNKS)
}

/// Σ over `0..len` of the partial sums `part(range)`, with fixed chunk bounds and a
/// serial sum of the chunks in order: the same bits on any number of threads.
pub(crate) fn deterministic_sum(len: usize, part: impl Fn(Range<usize>) -> f64 + Sync) -> f64 {
    let mut partials = [0.0f64; SUM_CHUNKS];
    crate::cpu::parallel(|t| {
        partials.par_iter_mut().enumerate().for_each_init(|| t.clock(), |_, (c, p)| *p = part(chunk(len, c)))
    });
    partials.iter().sum()
}

/// Max over `0..len` of `value(k)`, starting from 0 (like `fold(0.0, f64::max)`): the
/// maximum does not depend on the order, so the split does not matter.
pub(crate) fn parallel_max(len: usize, value: impl Fn(usize) -> f64 + Sync) -> f64 {
    crate::cpu::parallel(|t| {
        (0..len)
            .into_par_iter()
            .with_min_len(MIN_TASK_LEN)
            .map_init(|| t.clock(), |_, k| value(k))
            .reduce(|| 0.0, f64::max)
    })
}

/// `body(i)` for every i in `0..len`: in parallel tasks of at least [`MIN_TASK_LEN`]
/// items, each charged to the run ([`crate::cpu::parallel`]), if `parallel`, else in order
/// on this thread.
pub(crate) fn for_each_index(len: usize, parallel: bool, body: impl Fn(usize) + Sync) {
    if !parallel {
        (0..len).for_each(body);
        return;
    }
    crate::cpu::parallel(|t| {
        (0..len).into_par_iter().with_min_len(MIN_TASK_LEN).for_each_init(|| t.clock(), |_, i| body(i))
    });
}

/// `a` and `b` at once on the pool ([`rayon::join`]), each charged to the run as one of
/// its parallel tasks ([`crate::cpu::parallel`]).
pub(crate) fn join<RA: Send, RB: Send>(a: impl FnOnce() -> RA + Send, b: impl FnOnce() -> RB + Send) -> (RA, RB) {
    crate::cpu::parallel(|t| {
        rayon::join(
            || {
                let _clock = t.clock();
                a()
            },
            || {
                let _clock = t.clock();
                b()
            },
        )
    })
}

/// A slice shared by the tasks of one parallel loop, each task writing only indices no
/// other task touches (the springs of one colour share no node): the graph colouring,
/// not the borrow checker, proves the writes disjoint.
pub(crate) struct Disjoint<'a, T> {
    ptr: *mut T,
    len: usize,
    _borrow: PhantomData<&'a mut [T]>,
}

// SAFETY: the wrapper is only a way to hand `&mut [T]` to several tasks at once; its
// users (`get`/`set`) promise that no index is accessed by two tasks concurrently.
unsafe impl<T: Send> Sync for Disjoint<'_, T> {}
unsafe impl<T: Send> Send for Disjoint<'_, T> {}

impl<'a, T: Copy> Disjoint<'a, T> {
    /// Shares `slice` for the duration of the borrow.
    pub(crate) fn new(slice: &'a mut [T]) -> Self {
        Self { ptr: slice.as_mut_ptr(), len: slice.len(), _borrow: PhantomData }
    }

    /// Reads element `i`.
    ///
    /// # Safety
    /// No other task may write element `i` during the loop.
    #[inline]
    pub(crate) unsafe fn get(&self, i: usize) -> T {
        assert!(i < self.len);
        // SAFETY: in bounds (checked); no concurrent write by the caller's contract.
        unsafe { *self.ptr.add(i) }
    }

    /// Writes element `i`.
    ///
    /// # Safety
    /// No other task may read or write element `i` during the loop.
    #[inline]
    pub(crate) unsafe fn set(&self, i: usize, value: T) {
        assert!(i < self.len);
        // SAFETY: in bounds (checked); exclusive by the caller's contract.
        unsafe { *self.ptr.add(i) = value }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_cover_the_range_once() {
        for len in [0usize, 1, 63, 64, 65, 10_000, 100_003] {
            let mut next = 0;
            for c in 0..SUM_CHUNKS {
                let r = chunk(len, c);
                assert_eq!(r.start, next);
                next = r.end;
            }
            assert_eq!(next, len);
        }
    }

    #[test]
    fn sum_is_the_same_on_one_and_two_threads() {
        let values: Vec<f64> = (0..50_000).map(|k| ((k as f64) * 0.37).sin() * 1e-3 + 1.0).collect();
        let sum = || deterministic_sum(values.len(), |r| values[r].iter().sum());
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(sum);
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap().install(sum);
        assert_eq!(one.to_bits(), two.to_bits());
    }
}
