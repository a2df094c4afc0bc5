//! The triangular solves of a simplicial Cholesky factor, done in core with faer's bits
//! (`linsys::SparseCholesky` keeps the factor; its tests compare every solve here with
//! faer's own, bit for bit): the general column-by-column solve ([`solve_columns`]) and
//! that of a chain factor ([`solve_chain`]), at most one entry below the diagonal in each
//! column, which is what AMD and faer make of a rope's constant Laplacian system (the
//! rows in reverse node order, every column's entry but one in the next row; the fast
//! mass-spring and ADMM-PD global steps). A rope's solve is nothing but one dependency
//! chain through the rows, so its speed is that chain's latency: there the running row
//! stays in registers from one column to the next.

use rayon::prelude::*;

/// A simplicial factor L (its values `l`) with its pattern, as the solves read it.
#[derive(Clone, Copy)]
pub(crate) struct Lower<'a> {
    /// L's pattern (CSC, the diagonal first in each column).
    pub(crate) col_ptr: &'a [usize],
    pub(crate) row_idx: &'a [usize],
    /// 1/Lⱼⱼ.
    pub(crate) inv_diag: &'a [f64],
    /// For a chain factor, the row of each column's entry below the diagonal ([`NO_ROW`]
    /// for none); `None` for any other factor.
    pub(crate) chain: Option<&'a [usize]>,
    /// L's values, in the pattern's order.
    pub(crate) l: &'a [f64],
}

/// A chain factor's numbers, column by column: the row of the entry below the diagonal
/// ([`NO_ROW`] for none), that entry (0 for none) and 1/Lⱼⱼ.
pub(crate) struct ChainFactor {
    /// The row of each column's entry below the diagonal.
    pub(crate) below: Vec<usize>,
    /// That entry, Lᵢⱼ.
    pub(crate) off: Vec<f64>,
    /// 1/Lⱼⱼ.
    pub(crate) inv_diag: Vec<f64>,
}

/// No entry below the diagonal in a chain factor's column.
pub(crate) const NO_ROW: usize = usize::MAX;

/// The general solve ([`solve_columns`]) of `C` columns on a chain factor
/// (`below`): the same operations in the same order, so the same bits, with the entry of
/// row j + 1 — a rope's every column but one — kept in registers from one column to the
/// next instead of stored and loaded again, which put a store-to-load round trip into
/// each link of the dependency chain.
#[inline]
pub(crate) fn solve_chain<const C: usize>(f: Lower, below: &[usize], x: &mut [f64]) {
    let Lower { col_ptr, inv_diag, l, .. } = f;
    let n = inv_diag.len();
    assert!(x.len() == C * n && below.len() == n && col_ptr.len() == n + 1 && col_ptr[n] <= l.len());
    // L·y = x. `carry` is row j's value when column j − 1 updated it (not yet stored).
    let (mut carry, mut carried) = ([0.0; C], false);
    for j in 0..n {
        let mut xj = [0.0; C];
        for c in 0..C {
            let v = if carried { carry[c] } else { x[c * n + j] };
            xj[c] = v * inv_diag[j];
            x[c * n + j] = xj[c];
        }
        let i = below[j];
        carried = i == j + 1;
        if i != NO_ROW {
            let lij = l[col_ptr[j] + 1];
            for c in 0..C {
                let v = x[c * n + i] - lij * xj[c];
                if carried {
                    carry[c] = v;
                } else {
                    x[c * n + i] = v;
                }
            }
        }
    }
    // Lᵀ·z = y from the last row up; `next` is row j + 1's solution.
    let mut next = [0.0; C];
    for j in (0..n).rev() {
        let i = below[j];
        // The general solve's accumulation, 0 + lᵢⱼ·zᵢ (kept for its signs of zero).
        let mut acc = [0.0; C];
        if i != NO_ROW {
            let lij = l[col_ptr[j] + 1];
            for c in 0..C {
                let zi = if i == j + 1 { next[c] } else { x[c * n + i] };
                acc[c] += lij * zi;
            }
        }
        for c in 0..C {
            next[c] = (x[c * n + j] - acc[c]) * inv_diag[j];
            x[c * n + j] = next[c];
        }
    }
}

/// `C` columns of the simplicial solve (`linsys`'s `Simplicial`) at once, in the permuted order (column c is
/// `x[c·n..(c + 1)·n]`): L·y = x, then Lᵀ·z = y. Each column's operations are those of
/// its own solve; interleaving the columns overlaps their dependency chains (a rope's
/// solve is one long chain per column), as faer's own solve interleaves up to four.
#[inline]
fn solve_columns<const C: usize>(f: Lower, x: &mut [f64]) {
    let Lower { col_ptr, row_idx, inv_diag, l, .. } = f;
    let n = inv_diag.len();
    assert!(x.len() == C * n && col_ptr.len() == n + 1 && l.len() == row_idx.len() && col_ptr[n] <= l.len());
    // Entries k of column j: col_ptr[j] (the diagonal) .. col_ptr[j + 1].
    let mut k = 0;
    for j in 0..n {
        let mut xj = [0.0; C];
        for c in 0..C {
            xj[c] = x[c * n + j] * inv_diag[j];
            x[c * n + j] = xj[c];
        }
        k += 1;
        while k < col_ptr[j + 1] {
            let (i, lij) = (row_idx[k], l[k]);
            for c in 0..C {
                x[c * n + i] -= lij * xj[c];
            }
            k += 1;
        }
    }
    for j in (0..n).rev() {
        let (diagonal, mut k) = (col_ptr[j], col_ptr[j + 1]);
        let mut acc = [0.0; C];
        while k > diagonal + 1 {
            k -= 1;
            let (i, lij) = (row_idx[k], l[k]);
            for c in 0..C {
                acc[c] += lij * x[c * n + i];
            }
        }
        for c in 0..C {
            x[c * n + j] = (x[c * n + j] - acc[c]) * inv_diag[j];
        }
    }
}

/// How many of a solve's `ncols` columns of length `n` each parallel task takes, `None`
/// for no parallel tasks: on large scenes with two or more threads, the columns split
/// evenly over the threads (a column's solve, a chain through the whole factor, dwarfs a
/// task's cost); a task interleaves its columns ([`solve_serial`]), as one thread
/// interleaves them all. The columns are independent, so the bits do not depend on the
/// split.
pub(crate) fn columns_per_task(n: usize, ncols: usize) -> Option<usize> {
    let threads = rayon::current_num_threads().min(ncols);
    (threads > 1 && crate::parallel::is_large(n)).then(|| ncols.div_ceil(threads))
}

/// [`solve_columns`] on every column of `x` (length n each): split over the threads on
/// large scenes ([`columns_per_task`]), else [`solve_serial`].
pub(crate) fn solve_all(f: Lower, x: &mut [f64]) {
    let n = f.inv_diag.len();
    if let Some(per_task) = columns_per_task(n, x.len() / n.max(1)) {
        crate::cpu::parallel(|t| x.par_chunks_mut(n * per_task).for_each_init(|| t.clock(), |_, x| solve_serial(f, x)));
        return;
    }
    solve_serial(f, x);
}

/// [`solve_columns`] (or [`solve_chain`]) on every column of `x` (length n each), three,
/// two or one at a time.
pub(crate) fn solve_serial(f: Lower, x: &mut [f64]) {
    let n = f.inv_diag.len();
    let mut rest = x;
    while !rest.is_empty() {
        let columns = rest.len() / n;
        let take = if columns >= 3 { 3 } else { columns };
        let (now, later) = rest.split_at_mut(take * n);
        match (take, f.chain) {
            (3, Some(below)) => solve_chain::<3>(f, below, now),
            (2, Some(below)) => solve_chain::<2>(f, below, now),
            (_, Some(below)) => solve_chain::<1>(f, below, now),
            (3, None) => solve_columns::<3>(f, now),
            (2, None) => solve_columns::<2>(f, now),
            _ => solve_columns::<1>(f, now),
        }
        rest = later;
    }
}
