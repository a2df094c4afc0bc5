//! The triangular solves of a simplicial Cholesky factor, done in core with faer's bits
//! (`linsys::SparseCholesky` keeps the factor; its tests compare every solve here with
//! faer's own, bit for bit): the general column-by-column solve ([`solve_columns`]) and
//! that of a chain factor ([`solve_chain`]), at most one entry below the diagonal in each
//! column, which is what AMD and faer make of a rope's constant Laplacian system (the
//! rows in reverse node order, every column's entry but one in the next row; the fast
//! mass-spring and ADMM-PD global steps). A rope's solve is nothing but one dependency
//! chain through the rows, so its speed is that chain's latency: there the running row
//! stays in registers from one column to the next. Also the numeric factorisation of any
//! simplicial factor stored permuted ([`UpLooking`]): faer's up-looking LLᵀ with each
//! row's reach found once.

use std::ops::Range;

use rayon::prelude::*;

use crate::physics::split::Split;

/// A simplicial factor L (its values `l`) with its pattern, as the solves read it.
#[derive(Clone, Copy)]
pub(crate) struct Lower<'a> {
    /// L's pattern (CSC, the diagonal first in each column).
    pub(crate) col_ptr: &'a [usize],
    /// The row indices as u32: a large factor's solves stream them.
    pub(crate) row_idx: &'a [u32],
    /// 1/Lⱼⱼ.
    pub(crate) inv_diag: &'a [f64],
    /// For a chain factor, the row of each column's entry below the diagonal ([`NO_ROW`]
    /// for none); `None` for any other factor.
    pub(crate) chain: Option<&'a [usize]>,
    /// The factor's fork (`physics/split.rs`; a large rope's two-ended factor has one),
    /// whose two parts [`solve_all`] solves on two threads.
    pub(crate) split: Option<&'a Split>,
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
    /// The factor's fork, if it has one (`physics/split.rs`).
    pub(crate) split: Option<Split>,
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
            let (i, lij) = (row_idx[k] as usize, l[k]);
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
            let (i, lij) = (row_idx[k] as usize, l[k]);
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

/// [`solve_columns`] on every column of `x` (length n each): a forked factor's parts at
/// once (on two threads, or in turn on one), or the columns split over the threads on
/// large scenes ([`columns_per_task`]); else [`solve_serial`].
pub(crate) fn solve_all(f: Lower, x: &mut [f64]) {
    let n = f.inv_diag.len();
    // A forked factor's column, both parts at once (`physics/split.rs`; on two threads,
    // or in turn on one): the same bits as the serial solve.
    if let Some(split) = f.split.filter(|_| n > 0) {
        for column in x.chunks_exact_mut(n) {
            crate::physics::split::solve(f, split, column);
        }
        return;
    }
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

/// faer's up-looking numeric LLᵀ of a simplicial factor (`factorize_simplicial_numeric_llt`
/// on an upper-stored matrix in the factor's own order, no regularisation), with each
/// row's elimination reach found once instead of at every factorisation: the pattern is
/// fixed, so the reach faer's `ereach` walks for row k — the columns j < k with Lₖⱼ ≠ 0,
/// in its order — is the same every time, and so is the slot of Lₖⱼ in column j. A Newton
/// solve refactors every iteration, and the walk was a fifth of a rope's step. The
/// arithmetic is faer's, in its order, so the factor has faer's bits (tested).
pub(crate) struct UpLooking {
    /// Row k's reach is `reach[reach_ptr[k]..reach_ptr[k + 1]]`: column j, the slot after
    /// Lⱼⱼ and the slot of Lₖⱼ (u32, as the row indices below: a large scene's
    /// factorisation streams these tables, and half the bytes is less time).
    reach_ptr: Vec<usize>,
    reach: Vec<[u32; 3]>,
    /// The matrix's row indices, as u32.
    a_row: Vec<u32>,
    /// The dense row being eliminated (all zero between rows).
    x: Vec<f64>,
}

/// The matrix to factor: P·A·Pᵀ's upper triangle in CSC order, rows unsorted in a column.
#[derive(Clone, Copy)]
pub(crate) struct Upper<'a> {
    pub(crate) col_ptr: &'a [usize],
    pub(crate) row_idx: &'a [usize],
    pub(crate) values: &'a [f64],
}

impl UpLooking {
    /// The reaches of the matrix pattern `a` (values unused) in the factor pattern
    /// (`l_col_ptr`, `l_row_idx`: CSC, the diagonal first, rows sorted); `None` if the
    /// factor pattern is not the one the matrix's elimination gives.
    pub(crate) fn new(a: Upper, l_col_ptr: &[usize], l_row_idx: &[u32]) -> Option<Self> {
        let n = l_col_ptr.len().checked_sub(1)?;
        if a.col_ptr.len() != n + 1 {
            return None;
        }
        // The elimination tree: a column's parent is its first row below the diagonal.
        let parent: Vec<usize> = (0..n)
            .map(|j| if l_col_ptr[j + 1] - l_col_ptr[j] > 1 { l_row_idx[l_col_ptr[j] + 1] as usize } else { NO_ROW })
            .collect();
        let (mut visited, mut stack) = (vec![NO_ROW; n], vec![0usize; n]);
        let mut next_slot: Vec<usize> = l_col_ptr[..n].iter().map(|&p| p + 1).collect();
        let mut reach_ptr = Vec::with_capacity(n + 1);
        let mut reach = Vec::with_capacity(l_row_idx.len().saturating_sub(n));
        reach_ptr.push(0);
        for k in 0..n {
            // faer's `ereach`: each entry's path up the tree until a visited node, the
            // paths stacked from the top in the order the entries come.
            let mut top = n;
            visited[k] = k;
            for &start in &a.row_idx[a.col_ptr[k]..a.col_ptr[k + 1]] {
                if start >= k {
                    continue;
                }
                let (mut i, mut len) = (start, 0);
                while visited[i] != k {
                    stack[len] = i;
                    len += 1;
                    visited[i] = k;
                    i = *parent.get(i)?;
                    if i == NO_ROW {
                        return None;
                    }
                }
                stack.copy_within(..len, top - len);
                top -= len;
            }
            for &j in &stack[top..n] {
                let slot = next_slot[j];
                if slot >= l_col_ptr[j + 1] || l_row_idx[slot] as usize != k {
                    return None;
                }
                next_slot[j] += 1;
                reach.push([u32::try_from(j).ok()?, u32::try_from(l_col_ptr[j] + 1).ok()?, u32::try_from(slot).ok()?]);
            }
            reach_ptr.push(reach.len());
        }
        let complete = (0..n).all(|j| next_slot[j] == l_col_ptr[j + 1]);
        let a_row = a.row_idx.iter().map(|&i| u32::try_from(i).ok()).collect::<Option<_>>()?;
        complete.then(|| Self { reach_ptr, reach, a_row, x: vec![0.0; n] })
    }

    /// Factors `a` into `l` (its pattern `l_col_ptr`, `l_row_idx`, as given to
    /// [`Self::new`]) and writes 1/Lⱼⱼ to `inv_diag`; `Err(k)` at the first pivot that is
    /// not positive (row k), as faer refuses it. With the factor's fork `split` and two or
    /// more threads, the two parts' rows at once (a part's rows reach only its own rows,
    /// and touch only its own columns), then the top rows: each row's operations are the
    /// same, so the same bits.
    pub(crate) fn factorize(
        &mut self,
        a: Upper,
        l_col_ptr: &[usize],
        l_row_idx: &[u32],
        l: &mut [f64],
        inv_diag: &mut [f64],
        split: Option<&Split>,
    ) -> Result<(), usize> {
        let n = self.x.len();
        assert!(
            a.col_ptr.len() == n + 1
                && l_col_ptr.len() == n + 1
                && inv_diag.len() == n
                && l.len() == l_row_idx.len()
                && a.values.len() == a.row_idx.len()
        );
        assert!(self.a_row.len() == a.row_idx.len());
        let tables =
            Tables { reach_ptr: &self.reach_ptr, reach: &self.reach, a_row: &self.a_row, l_col_ptr, l_row_idx };
        let Some(split) = split else {
            return tables.rows::<false>(a, 0..n, &mut self.x, l, inv_diag, 0, 0);
        };
        let (mid, top) = (split.mid, split.top);
        let (x_parts, _) = self.x.split_at_mut(top);
        let (xa, xb) = x_parts.split_at_mut(mid);
        let (l_parts, _) = l.split_at_mut(l_col_ptr[top]);
        let (la, lb) = l_parts.split_at_mut(l_col_ptr[mid]);
        let (inv_parts, _) = inv_diag.split_at_mut(top);
        let (ia, ib) = inv_parts.split_at_mut(mid);
        if rayon::current_num_threads() > 1 {
            let (ra, rb) = crate::parallel::join(
                || tables.rows::<true>(a, 0..mid, xa, la, ia, 0, 0),
                || tables.rows::<true>(a, mid..top, xb, lb, ib, mid, l_col_ptr[mid]),
            );
            // The first refusal in row order, as the serial loop stops at.
            ra?;
            rb?;
        } else {
            // One thread: a row of each part in turn, two independent chains of rows.
            let mut refused_b = Ok(());
            for t in 0..mid.max(top - mid) {
                if t < mid {
                    // Part A's refusal comes first in row order.
                    tables.row::<true>(a, t, xa, la, ia, 0, 0)?;
                }
                if t < top - mid && refused_b.is_ok() {
                    refused_b = tables.row::<true>(a, mid + t, xb, lb, ib, mid, l_col_ptr[mid]);
                }
            }
            refused_b?;
        }
        tables.rows::<false>(a, top..n, &mut self.x, l, inv_diag, 0, 0)
    }
}

/// [`UpLooking`]'s tables with the factor pattern, for [`Tables::rows`].
#[derive(Clone, Copy)]
struct Tables<'a> {
    reach_ptr: &'a [usize],
    reach: &'a [[u32; 3]],
    a_row: &'a [u32],
    l_col_ptr: &'a [usize],
    l_row_idx: &'a [u32],
}

impl Tables<'_> {
    /// Rows `rows` of the factorisation, on slices that start at row `lo` (`x`,
    /// `inv_diag`) and at slot `l_lo` (`l`) if `OFFSET` (a part's own), else on the whole
    /// of them (without the offsets' arithmetic, which a small scene's factorisation
    /// would pay per entry).
    #[allow(clippy::too_many_arguments)]
    fn rows<const OFFSET: bool>(
        &self,
        a: Upper,
        rows: Range<usize>,
        x: &mut [f64],
        l: &mut [f64],
        inv_diag: &mut [f64],
        lo: usize,
        l_lo: usize,
    ) -> Result<(), usize> {
        let Self { l_col_ptr, l_row_idx, .. } = *self;
        if !OFFSET {
            // Lets the compiler drop bounds checks, as the whole factorisation's did.
            assert!(l.len() == l_row_idx.len() && inv_diag.len() == x.len() && l_col_ptr.len() == x.len() + 1);
        }
        for k in rows {
            self.row::<OFFSET>(a, k, x, l, inv_diag, lo, l_lo)?;
        }
        Ok(())
    }

    /// Row k of [`Self::rows`].
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn row<const OFFSET: bool>(
        &self,
        a: Upper,
        k: usize,
        x: &mut [f64],
        l: &mut [f64],
        inv_diag: &mut [f64],
        lo: usize,
        l_lo: usize,
    ) -> Result<(), usize> {
        let Self { reach_ptr, reach, a_row, l_col_ptr, l_row_idx } = *self;
        let (lo, l_lo) = if OFFSET { (lo, l_lo) } else { (0, 0) };
        let entries = a.col_ptr[k]..a.col_ptr[k + 1];
        for (&i, &v) in a_row[entries.clone()].iter().zip(&a.values[entries]) {
            x[i as usize - lo] += v;
        }
        let mut d = x[k - lo];
        x[k - lo] = 0.0;
        for &[j, start, slot] in &reach[reach_ptr[k]..reach_ptr[k + 1]] {
            let (j, start, slot) = (j as usize, start as usize, slot as usize);
            let xj = x[j - lo];
            x[j - lo] = 0.0;
            // faer's xⱼ·(1/Lⱼⱼ), 1/Lⱼⱼ the value it recomputes here each time.
            let lkj = xj * inv_diag[j - lo];
            for (&i, &lij) in l_row_idx[start..slot].iter().zip(&l[start - l_lo..slot - l_lo]) {
                x[i as usize - lo] -= lij * lkj;
            }
            d -= lkj * lkj;
            l[slot - l_lo] = lkj;
        }
        // faer's test, which refuses NaN too.
        if d.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            // The row is zero again already: every entry it touched is k or in k's
            // reach, each reset when taken.
            debug_assert!(x.iter().all(|&v| v == 0.0));
            return Err(k);
        }
        let diagonal = d.sqrt();
        l[l_col_ptr[k] - l_lo] = diagonal;
        inv_diag[k - lo] = diagonal.recip();
        Ok(())
    }
}
