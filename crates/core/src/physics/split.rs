//! A simplicial factor whose elimination tree forks into two independent parts below a
//! chain of top rows ([`Split`]; a large rope's two-ended order gives one,
//! `physics/ordering.rs`, and any large simplicial factor that forks so takes it), and its
//! triangular solve on two threads ([`solve`]) with the bits of the serial one.
//!
//! Rows `0..mid` (part A) and `mid..top` (part B) never meet: L's column j has entries
//! only in j's ancestors, and neither part is an ancestor of the other. So the forward
//! substitution of A's columns and of B's touch disjoint rows, but for the entries they
//! put into the top rows; those updates are applied after both parts, in column order,
//! which is the order the serial column-by-column solve applies them in, with the same
//! products. The backward substitution does the top rows first, then both parts, which
//! only read the top. Every operation is the serial solve's, in its order per row: the
//! same bits on any number of threads.

use std::ops::Range;

use crate::physics::simplicial::{Lower, NO_ROW};

/// Where a factor's elimination tree forks: rows `0..mid` and `mid..top` are two parts,
/// each large enough to be worth a thread, that no column of the other reaches (checked
/// entry by entry), joined only by the chain of rows `top..n`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Split {
    /// The first row of part B.
    pub(crate) mid: usize,
    /// The first top row.
    pub(crate) top: usize,
    /// The entries of the parts' columns in the top rows, (column, slot), in column order.
    pub(crate) into_top: Vec<(usize, usize)>,
}

impl Split {
    /// The fork of the factor pattern (`col_ptr`, `row_idx`: CSC, the diagonal first,
    /// rows ascending), if it has one with both parts at least a quarter of the rows and
    /// is large enough to run in parallel ([`crate::parallel::is_large`]).
    pub(crate) fn of(col_ptr: &[usize], row_idx: &[u32]) -> Option<Self> {
        let n = col_ptr.len().checked_sub(1)?;
        if !crate::parallel::is_large(n) {
            return None;
        }
        let parent = |j: usize| if col_ptr[j + 1] - col_ptr[j] > 1 { row_idx[col_ptr[j] + 1] as usize } else { NO_ROW };
        // Children counts and each subtree's smallest row (a parent's index exceeds its child's).
        let (mut children, mut first) = (vec![0u32; n], (0..n).collect::<Vec<_>>());
        for j in 0..n {
            let p = parent(j);
            if p != NO_ROW {
                children[p] += 1;
                first[p] = first[p].min(first[j]);
            }
        }
        // The top rows: a chain up to the root n − 1, below the last row with two children.
        let top = (0..n).rev().find(|&k| children[k] >= 2)?;
        if children[top] != 2 || (top + 1..n).any(|k| children[k] != 1 || parent(k - 1) != k) || parent(n - 1) != NO_ROW
        {
            return None;
        }
        // Its children: B's last row is top − 1; A's is the row just below B's subtree.
        let mid = first[top - 1];
        let a_last = mid.checked_sub(1)?;
        if parent(top - 1) != top || parent(a_last) != top || first[a_last] != 0 {
            return None;
        }
        if mid < n / 4 || top - mid < n / 4 {
            return None;
        }
        let mut into_top = Vec::new();
        for j in 0..top {
            let hi = if j < mid { mid } else { top };
            for k in col_ptr[j] + 1..col_ptr[j + 1] {
                let i = row_idx[k] as usize;
                if i >= top {
                    into_top.push((j, k));
                } else if i >= hi {
                    // Not a fork after all (an entry from A into B): the tree says otherwise.
                    return None;
                }
            }
        }
        Some(Self { mid, top, into_top })
    }

    /// The two parts' rows.
    fn parts(&self) -> [Range<usize>; 2] {
        [0..self.mid, self.mid..self.top]
    }
}

/// L·y = b on the rows `x` holds (rows `lo..lo + x.len()`, a part's, or all of them),
/// column by column as the serial solve; entries in rows past the part are left to
/// [`solve`].
fn forward(f: Lower, x: &mut [f64], lo: usize) {
    for j in lo..lo + x.len() {
        forward_column(f, x, lo, j);
    }
}

/// Column j of [`forward`].
#[inline(always)]
fn forward_column(f: Lower, x: &mut [f64], lo: usize, j: usize) {
    let Lower { col_ptr, row_idx, inv_diag, l, .. } = f;
    let hi = lo + x.len();
    let xj = x[j - lo] * inv_diag[j];
    x[j - lo] = xj;
    for k in col_ptr[j] + 1..col_ptr[j + 1] {
        let i = row_idx[k] as usize;
        if i >= hi {
            break;
        }
        x[i - lo] -= l[k] * xj;
    }
}

/// Lᵀ·z = y on the rows `x` holds (rows `lo..`), from the last up, rows past them read
/// from `top` (rows `top_lo..`, solved already).
fn backward(f: Lower, x: &mut [f64], lo: usize, top: &[f64], top_lo: usize) {
    for j in (lo..lo + x.len()).rev() {
        backward_column(f, x, lo, j, top, top_lo);
    }
}

/// Column j of [`backward`].
#[inline(always)]
fn backward_column(f: Lower, x: &mut [f64], lo: usize, j: usize, top: &[f64], top_lo: usize) {
    let Lower { col_ptr, row_idx, inv_diag, l, .. } = f;
    let hi = lo + x.len();
    let mut acc = 0.0;
    for k in (col_ptr[j] + 1..col_ptr[j + 1]).rev() {
        let i = row_idx[k] as usize;
        acc += l[k] * if i < hi { x[i - lo] } else { top[i - top_lo] };
    }
    x[j - lo] = (x[j - lo] - acc) * inv_diag[j];
}

/// Solves L·Lᵀ·x = b in place for one column `x` (the permuted order) on the factor `f`
/// with its fork `split`, both parts at once (on two threads, or in turn on one): the
/// serial solve's bits.
pub(crate) fn solve(f: Lower, split: &Split, x: &mut [f64]) {
    let n = f.inv_diag.len();
    assert!(x.len() == n && split.mid < split.top && split.top < n && f.col_ptr.len() == n + 1);
    let (parts, top) = x.split_at_mut(split.top);
    let (a, b) = parts.split_at_mut(split.mid);
    let [ra, rb] = split.parts();
    // Two threads take a part each; one thread a column of each in turn (two independent
    // chains, whose latencies overlap).
    let threads = rayon::current_num_threads() > 1;
    let (na, nb) = (ra.len(), rb.len());
    if threads {
        crate::parallel::join(|| forward(f, a, ra.start), || forward(f, b, rb.start));
    } else {
        for t in 0..na.max(nb) {
            if t < na {
                forward_column(f, a, ra.start, ra.start + t);
            }
            if t < nb {
                forward_column(f, b, rb.start, rb.start + t);
            }
        }
    }
    // The parts' updates of the top rows, in column order, as the serial solve makes them.
    for &(j, k) in &split.into_top {
        let xj = if j < split.mid { a[j] } else { b[j - split.mid] };
        top[f.row_idx[k] as usize - split.top] -= f.l[k] * xj;
    }
    forward(f, top, split.top);
    backward(f, top, split.top, &[], n);
    let top = &*top;
    if threads {
        crate::parallel::join(|| backward(f, a, ra.start, top, split.top), || backward(f, b, rb.start, top, split.top));
    } else {
        for t in 0..na.max(nb) {
            if t < na {
                backward_column(f, a, ra.start, ra.end - 1 - t, top, split.top);
            }
            if t < nb {
                backward_column(f, b, rb.start, rb.end - 1 - t, top, split.top);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parallel::PARALLEL_MIN_ITEMS;
    use crate::physics::simplicial::solve_serial;

    /// A factor of the two-ended order of a path of `n` rows with `block` coordinates a
    /// node (the pattern of block tridiagonal matrices so eliminated: a node's rows see
    /// its own later rows and the next node's), random values.
    fn two_ended_factor(nodes: usize, block: usize, seed: u64) -> (Vec<usize>, Vec<u32>, Vec<f64>, Vec<f64>) {
        let h = nodes / 2;
        // Position of path node p in the order, and the node at each position.
        let order: Vec<usize> = (0..h).chain((h + 1..nodes).rev()).chain([h]).collect();
        let mut at = vec![0; nodes];
        for (k, &p) in order.iter().enumerate() {
            at[p] = k;
        }
        // Each position's parent node in the elimination: toward the middle.
        let next = |k: usize| -> Option<usize> {
            let p = order[k];
            match p.cmp(&h) {
                std::cmp::Ordering::Less => Some(at[p + 1]),
                std::cmp::Ordering::Greater => Some(at[p - 1]),
                std::cmp::Ordering::Equal => None,
            }
        };
        let n = nodes * block;
        let (mut col_ptr, mut row_idx) = (vec![0], Vec::new());
        for j in 0..n {
            let (k, a) = (j / block, j % block);
            row_idx.extend((a..block).map(|b| (k * block + b) as u32));
            if let Some(q) = next(k) {
                row_idx.extend((0..block).map(|b| (q * block + b) as u32));
            }
            col_ptr.push(row_idx.len());
        }
        let mut s = seed;
        let mut value = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % 2001) as f64 / 1000.0 - 1.0
        };
        let l = (0..row_idx.len()).map(|_| value()).collect();
        let inv = (0..n).map(|_| 1.0 + value().abs()).collect();
        (col_ptr, row_idx, l, inv)
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn a_two_ended_factor_forks_and_its_split_solve_has_the_serial_bits() {
        for (nodes, block) in
            [(PARALLEL_MIN_ITEMS + 1, 1), (PARALLEL_MIN_ITEMS / 2 + 7, 2), (PARALLEL_MIN_ITEMS / 3 + 4, 3)]
        {
            let (col_ptr, row_idx, l, inv_diag) = two_ended_factor(nodes, block, 7 + nodes as u64);
            let n = nodes * block;
            let split = Split::of(&col_ptr, &row_idx).expect("the two-ended order forks");
            let h = nodes / 2;
            assert_eq!((split.mid, split.top), (h * block, (nodes - 1) * block), "block {block}");
            // Each part's last node puts its block into the middle node's rows.
            assert_eq!(split.into_top.len(), 2 * block * block);
            let f =
                Lower { col_ptr: &col_ptr, row_idx: &row_idx, inv_diag: &inv_diag, chain: None, split: None, l: &l };
            let b: Vec<f64> = (0..n).map(|i| ((i * 7919) % 1000) as f64 / 500.0 - 1.0).collect();
            let mut serial = b.clone();
            solve_serial(f, &mut serial);
            for threads in [1, 2, 3] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let mut x = b.clone();
                pool.install(|| solve(f, &split, &mut x));
                assert_eq!(bits(&x), bits(&serial), "block {block}, {threads} threads");
            }
        }
    }

    /// `two_ended_factor`'s pattern with the row entries of column `j` replaced by `rows`.
    fn with_column(col_ptr: &[usize], row_idx: &[u32], j: usize, rows: &[u32]) -> (Vec<usize>, Vec<u32>) {
        let (mut ptr, mut idx) = (vec![0], Vec::new());
        for c in 0..col_ptr.len() - 1 {
            if c == j {
                idx.extend_from_slice(rows);
            } else {
                idx.extend_from_slice(&row_idx[col_ptr[c]..col_ptr[c + 1]]);
            }
            ptr.push(idx.len());
        }
        (ptr, idx)
    }

    #[test]
    fn a_fork_with_an_entry_across_or_a_part_too_small_is_refused() {
        let nodes = PARALLEL_MIN_ITEMS + 1;
        let (col_ptr, row_idx, ..) = two_ended_factor(nodes, 1, 5);
        let split = Split::of(&col_ptr, &row_idx).unwrap();
        let (mid, top) = (split.mid, split.top);
        // Column 10 of part A with an entry in a row of part B as well (still a lower
        // pattern, the tree unchanged: its first entry below the diagonal is row 11).
        let (p, r) = with_column(&col_ptr, &row_idx, 10, &[10, 11, (mid + 3) as u32]);
        assert!(Split::of(&p, &r).is_none(), "an entry from part A into part B");
        // The same entry in a top row is what the parts' columns may have.
        let (p, r) = with_column(&col_ptr, &row_idx, 10, &[10, 11, top as u32]);
        assert_eq!(Split::of(&p, &r).map(|s| s.into_top.len()), Some(3));
        // Column 4 straight to the top row: rows 5..mid become a third subtree of the top
        // row, no fork of two. With part A's last row chained into part B's first as
        // well, the fork is rows 0..5 against the rest: part A too small.
        let (p, r) = with_column(&col_ptr, &row_idx, 4, &[4, top as u32]);
        assert!(Split::of(&p, &r).is_none(), "three subtrees under the top row");
        let (p, r) = with_column(&col_ptr, &row_idx, mid - 1, &[(mid - 1) as u32, mid as u32]);
        let (p, r) = with_column(&p, &r, 4, &[4, top as u32]);
        assert!(Split::of(&p, &r).is_none(), "a part of 5 rows");
    }

    #[test]
    fn no_fork_is_found_where_there_is_none() {
        // A chain (AMD's order of a path), a fork too small to share.
        let n = PARALLEL_MIN_ITEMS + 5;
        let chain_ptr: Vec<usize> = (0..=n).map(|j| 2 * j - usize::from(j == n)).collect();
        let chain_rows: Vec<u32> = (0..n).flat_map(|j| [j as u32, j as u32 + 1]).take(2 * n - 1).collect();
        assert!(Split::of(&chain_ptr, &chain_rows).is_none());
        let (col_ptr, row_idx, ..) = two_ended_factor(PARALLEL_MIN_ITEMS / 2, 1, 3);
        assert!(Split::of(&col_ptr, &row_idx).is_none(), "too small");
        let (col_ptr, row_idx, ..) = two_ended_factor(PARALLEL_MIN_ITEMS + 1, 1, 3);
        assert!(Split::of(&col_ptr, &row_idx).is_some());
    }
}
