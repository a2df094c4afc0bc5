//! Sparse symmetric positive definite systems over the free degrees of freedom.
//!
//! Pinned nodes are eliminated as in docs/STUDY.md §3: the unknowns are the free nodes only,
//! and the columns of the fixed nodes move to the right-hand side (callers precompute
//! that vector once per scene). [`SparseCholesky`] wraps faer's low-level sparse
//! Cholesky: symbolic analysis once per sparsity pattern, numeric refactorisation in
//! place, solves in place, all scratch allocated up front.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

use crate::error::Error;
use crate::model::scene::Scene;

/// A sparse SPD matrix with a fixed pattern (lower triangle stored, CSC) and its
/// Cholesky factor.
pub struct SparseCholesky {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
    symbolic: SymbolicCholesky<usize>,
    factor: Vec<f64>,
    scratch: MemBuffer,
    factored: bool,
}

impl std::fmt::Debug for SparseCholesky {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SparseCholesky").field("n", &self.n).field("nnz", &self.values.len()).finish()
    }
}

impl SparseCholesky {
    /// Analyses the pattern given by lower-triangle entries `(row, col)` (row ≥ col;
    /// duplicates allowed) of an `n × n` matrix, for solves with up to `max_rhs`
    /// right-hand sides. Returns the system and, for each entry, its value slot.
    pub fn new(n: usize, entries: &[(usize, usize)], max_rhs: usize) -> (Self, Vec<usize>) {
        let (col_ptr, row_idx, symbolic) = analyse(n, entries);
        let slots = entries
            .iter()
            .map(|&(r, c)| {
                let rows = &row_idx[col_ptr[c]..col_ptr[c + 1]];
                col_ptr[c] + rows.binary_search(&r).expect("entry is in the pattern")
            })
            .collect();
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(max_rhs.max(1), Par::Seq),
        ]);
        let factor = vec![0.0; symbolic.len_val()];
        let values = vec![0.0; row_idx.len()];
        let this =
            Self { n, col_ptr, row_idx, values, symbolic, factor, scratch: MemBuffer::new(req), factored: false };
        (this, slots)
    }

    /// Matrix size.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// The stored values (lower triangle, CSC order), to refill before [`Self::factorize`].
    pub fn values_mut(&mut self) -> &mut [f64] {
        self.factored = false;
        &mut self.values
    }

    /// Numeric Cholesky factorisation of the current values, in place.
    pub fn factorize(&mut self, context: &'static str) -> Result<(), Error> {
        let pattern = SymbolicSparseColMatRef::new_checked(self.n, self.n, &self.col_ptr, None, &self.row_idx);
        let matrix = SparseColMatRef::new(pattern, &self.values);
        let stack = MemStack::new(&mut self.scratch);
        self.symbolic
            .factorize_numeric_llt(
                &mut self.factor,
                matrix,
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                stack,
                Default::default(),
            )
            .map_err(|_| Error::NotPositiveDefinite { context })?;
        self.factored = true;
        Ok(())
    }

    /// Solves A·X = B in place; `rhs` holds `ncols` right-hand sides, column-major.
    pub fn solve_in_place(&mut self, rhs: &mut [f64], ncols: usize) {
        assert!(self.factored, "solve before factorize");
        assert_eq!(rhs.len(), self.n * ncols);
        let stack = MemStack::new(&mut self.scratch);
        let b = MatMut::from_column_major_slice_mut(rhs, self.n, ncols);
        LltRef::new(&self.symbolic, &self.factor).solve_in_place_with_conj(Conj::No, b, Par::Seq, stack);
    }

    /// y = A·x for the stored (symmetric) matrix; `x` and `y` have length n.
    pub fn multiply(&self, x: &[f64], y: &mut [f64]) {
        y.fill(0.0);
        for c in 0..self.n {
            for k in self.col_ptr[c]..self.col_ptr[c + 1] {
                let r = self.row_idx[k];
                let a = self.values[k];
                y[r] += a * x[c];
                if r != c {
                    y[c] += a * x[r];
                }
            }
        }
    }
}

/// The CSC lower pattern (`col_ptr`, `row_idx`) of the entries `(row, col)` (row ≥ col,
/// duplicates allowed, every diagonal added) of an `n × n` matrix and faer's symbolic
/// Cholesky analysis of it (AMD ordering, supernodal structure): no numeric work.
fn analyse(n: usize, entries: &[(usize, usize)]) -> (Vec<usize>, Vec<usize>, SymbolicCholesky<usize>) {
    let mut sorted: Vec<(usize, usize)> = entries.iter().map(|&(r, c)| (c, r)).collect();
    // Every diagonal entry must exist for a positive definite matrix.
    sorted.extend((0..n).map(|i| (i, i)));
    sorted.sort_unstable();
    sorted.dedup();
    let mut col_ptr = vec![0usize; n + 1];
    let mut row_idx = Vec::with_capacity(sorted.len());
    for &(c, r) in &sorted {
        debug_assert!(r >= c && r < n);
        col_ptr[c + 1] += 1;
        row_idx.push(r);
    }
    for c in 0..n {
        col_ptr[c + 1] += col_ptr[c];
    }
    let pattern = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
    let symbolic =
        factorize_symbolic_cholesky(pattern, Side::Lower, SymmetricOrdering::Amd, CholeskySymbolicParams::default())
            .expect("symbolic Cholesky of a valid pattern");
    (col_ptr, row_idx, symbolic)
}

/// Bytes a [`SparseCholesky`] of `scene`'s pattern with `block × block` blocks (see
/// [`BlockSlots::build`]) and `max_rhs` right-hand sides holds once built: the matrix
/// values and pattern, the factor's values (the exact count of nonzeros after fill-in,
/// from faer's symbolic analysis, which does no numeric work) and the numeric
/// factorisation's and solve's scratch. The analysis itself needs about as much as the
/// pattern, which [`crate::Limits::integrator_bytes`] covers.
pub fn factor_bytes<const D: usize>(scene: &Scene<D>, block: usize, max_rhs: usize) -> f64 {
    let nf = scene.free_nodes().len();
    let entries = block_entries(scene, block).0;
    let (col_ptr, row_idx, symbolic) = analyse(nf * block, &entries);
    let req = StackReq::any_of(&[
        symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        symbolic.solve_in_place_scratch::<f64>(max_rhs.max(1), Par::Seq),
    ]);
    let int = std::mem::size_of::<usize>();
    // The matrix: pattern and values; the symbolic structure (ordering, supernode row
    // indices) is counted as the pattern's size again plus four integers per column.
    let pattern = 2 * (col_ptr.len() + row_idx.len()) * int + row_idx.len() * 8 + 4 * nf * block * int;
    (symbolic.len_val() * 8 + req.unaligned_bytes_required() + pattern) as f64
}

/// The lower entries of `scene`'s block pattern (free-node diagonal blocks, then one
/// off-diagonal block per spring between free nodes) and, per spring, the index of its
/// block's first entry (`None` if an end is pinned).
fn block_entries<const D: usize>(scene: &Scene<D>, block: usize) -> (Vec<(usize, usize)>, Vec<Option<usize>>) {
    let nf = scene.free_nodes().len();
    let mut entries = Vec::new();
    for f in 0..nf {
        for a in 0..block {
            for b in 0..block {
                let (r, c) = (f * block + a, f * block + b);
                entries.push((r.max(c), r.min(c)));
            }
        }
    }
    let mut spring_blocks = Vec::with_capacity(scene.springs().len());
    for s in scene.springs() {
        match (scene.free_index(s.i), scene.free_index(s.j)) {
            (Some(fi), Some(fj)) => {
                let (hi, lo) = (fi.max(fj), fi.min(fj));
                let start = entries.len();
                for a in 0..block {
                    for b in 0..block {
                        entries.push((hi * block + a, lo * block + b));
                    }
                }
                spring_blocks.push(Some(start));
            }
            _ => spring_blocks.push(None),
        }
    }
    (entries, spring_blocks)
}

/// Value slots of a matrix over free nodes with `block × block` blocks: one diagonal
/// block per free node, one off-diagonal block per spring joining two free nodes.
/// Row `f·block + a` is coordinate `a` of free node `f`.
#[derive(Debug, Clone)]
pub struct BlockSlots {
    block: usize,
    /// Per free node, `block²` slots (row-major; entry (a, b) maps to the stored lower one).
    diagonal: Vec<usize>,
    /// Per spring, `block²` slots of block (max(fi, fj), min(fi, fj)), row-major; empty
    /// for springs with a pinned end.
    off_diagonal: Vec<Option<Box<[usize]>>>,
}

impl BlockSlots {
    /// Builds the pattern of `scene` with blocks of size `block` (the scene's dimension
    /// for Newton's matrix, 1 for the Laplacian of the local/global methods) and a
    /// Cholesky system for it.
    pub fn build<const D: usize>(scene: &Scene<D>, block: usize, max_rhs: usize) -> (SparseCholesky, Self) {
        let nf = scene.free_nodes().len();
        let (entries, spring_blocks) = block_entries(scene, block);
        let (system, slots) = SparseCholesky::new(nf * block, &entries, max_rhs);
        let bb = block * block;
        let this = Self {
            block,
            diagonal: slots[..nf * bb].to_vec(),
            off_diagonal: spring_blocks.iter().map(|s| s.map(|start| slots[start..start + bb].into())).collect(),
        };
        (system, this)
    }

    /// Adds `value(a, b)` to diagonal block of free node `f` (lower entries only, so a
    /// symmetric block is added once).
    #[inline]
    pub fn add_diagonal(&self, values: &mut [f64], f: usize, value: impl Fn(usize, usize) -> f64) {
        let b = self.block;
        for r in 0..b {
            for c in 0..=r {
                values[self.diagonal[f * b * b + r * b + c]] += value(r, c);
            }
        }
    }

    /// Adds `value(a, b)` to the off-diagonal block of `spring` (no-op if an end is pinned).
    /// The block stored is the one at (max(fᵢ, fⱼ), min(fᵢ, fⱼ)); `value` must be
    /// symmetric (as every spring's −H is), or the caller must transpose it when fᵢ < fⱼ.
    #[inline]
    pub fn add_off_diagonal(&self, values: &mut [f64], spring: usize, value: impl Fn(usize, usize) -> f64) {
        if let Some(slots) = &self.off_diagonal[spring] {
            let b = self.block;
            for r in 0..b {
                for c in 0..b {
                    values[slots[r * b + c]] += value(r, c);
                }
            }
        }
    }
}

/// A scene and the sizes of the sparse factorisations a method may build for it,
/// computed on first use (a symbolic analysis each) and shared by every method and time
/// step estimated on the same scene.
pub struct Footprint<'a, const D: usize> {
    /// The scene.
    pub scene: &'a Scene<D>,
    newton: std::cell::OnceCell<f64>,
    laplacian: std::cell::OnceCell<f64>,
}

impl<'a, const D: usize> Footprint<'a, D> {
    /// The footprint of `scene` (nothing computed yet).
    pub fn new(scene: &'a Scene<D>) -> Self {
        Self { scene, newton: Default::default(), laplacian: Default::default() }
    }

    /// Bytes of Newton's D × D-block system over the free nodes and its factor
    /// (backward Euler, the exact equilibrium).
    pub fn newton_factor_bytes(&self) -> f64 {
        *self.newton.get_or_init(|| factor_bytes(self.scene, D, 1))
    }

    /// Bytes of the scalar (Laplacian-pattern) system with D right-hand sides and its
    /// factor (fast mass-spring, ADMM-PD, quasi-Newton's initial Hessian).
    pub fn laplacian_factor_bytes(&self) -> f64 {
        *self.laplacian.get_or_init(|| factor_bytes(self.scene, 1, D))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_small_spd_system_and_refactors() {
        // [[4, 1, 0], [1, 3, 1], [0, 1, 2]]
        let entries = [(0, 0), (1, 0), (1, 1), (2, 1), (2, 2)];
        let (mut sys, slots) = SparseCholesky::new(3, &entries, 2);
        for (k, v) in [4.0, 1.0, 3.0, 1.0, 2.0].iter().enumerate() {
            sys.values_mut()[slots[k]] += v;
        }
        sys.factorize("test").unwrap();
        let x = [1.0, -2.0, 0.5, 3.0, 0.0, -1.0];
        let mut b = vec![0.0; 6];
        sys.multiply(&x[..3], &mut b[..3]);
        sys.multiply(&x[3..], &mut b[3..]);
        sys.solve_in_place(&mut b, 2);
        for (u, v) in b.iter().zip(x) {
            assert!((u - v).abs() < 1e-14);
        }
        // Not positive definite: a clear error, not a panic.
        sys.values_mut()[slots[0]] = -4.0;
        assert!(sys.factorize("test").is_err());
    }
}
