//! Sparse symmetric positive definite systems over the free degrees of freedom.
//!
//! Pinned nodes are eliminated as in docs/STUDY.md §3: the unknowns are the free nodes only,
//! and the columns of the fixed nodes move to the right-hand side (callers precompute
//! that vector once per scene). [`SparseCholesky`] wraps faer's low-level sparse
//! Cholesky: symbolic analysis once per sparsity pattern, numeric refactorisation in
//! place, solves in place, all scratch allocated up front. A simplicial factor is
//! refactored and solved by core itself with faer's bits (`physics/simplicial.rs`); a
//! supernodal one by faer.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

use rayon::prelude::*;

use crate::error::Error;
use crate::physics::simplicial::{
    ChainFactor, Lower, NO_ROW, UpLooking, Upper, columns_per_task, solve_all, solve_serial,
};
use crate::physics::split::Split;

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
    /// The solve of a simplicial factor, done here ([`Simplicial`]); `None` for a
    /// supernodal one, which faer solves.
    simplicial: Option<Simplicial>,
    /// Whether the stored matrix is `P·A·Pᵀ` in its upper triangle ([`permuted_upper`];
    /// P is the simplicial solve's permutation), not A's lower triangle.
    permuted: bool,
    /// The numeric factorisation of a permuted simplicial factor, done here with faer's
    /// bits ([`UpLooking`]); `None` where faer factors.
    up_looking: Option<UpLooking>,
}

/// faer's simplicial LLᵀ solve (`LltRef::solve_in_place_with_conj` on a simplicial
/// factor: permute, L·y = P·b column by column, Lᵀ·z = y, unpermute), the same
/// operations in the same order — each column's updates `x[i] -= l·xⱼ` after
/// `xⱼ = xⱼ·(1/d)`, the transpose's dot products accumulated from the last row up — so
/// the same bits, without faer's generic dispatch and matrix views, which on a small
/// scene's system (the rope's 8 unknowns) cost more than the arithmetic
/// (docs/performance.md). `1/d` is computed once per factorisation: the same value
/// faer computes at every use. Tests: bit-equal to faer's on random patterns.
struct Simplicial {
    /// L's pattern (CSC, the diagonal first in each column), row indices as u32.
    col_ptr: Vec<usize>,
    row_idx: Vec<u32>,
    /// 1/Lⱼⱼ of the current factor.
    inv_diag: Vec<f64>,
    /// A factor whose every column has at most one entry below the diagonal (a rope's):
    /// that entry's row per column, [`NO_ROW`] for none; `None` for any other factor.
    chain: Option<Vec<usize>>,
    /// The factor's fork (`physics/split.rs`), if it has one (a large rope's two-ended
    /// factor does): its factorisation and the in-place permuted solve
    /// ([`SparseCholesky::solve_permuted_in_place`]) take both parts at once on two
    /// threads; the solve that permutes ([`SparseCholesky::solve_in_place`]) stays serial.
    split: Option<Split>,
    /// The fill-reducing permutation (forward, inverse), if any.
    perm: Option<(Vec<usize>, Vec<usize>)>,
    /// The permuted right-hand sides (n × max_rhs).
    work: Vec<f64>,
}

impl Simplicial {
    /// The solve of `symbolic`'s factor if it is simplicial, permuting by `perm` (forward,
    /// inverse) if given, else by the factor's own ordering.
    fn of(symbolic: &SymbolicCholesky<usize>, perm: Option<(Vec<usize>, Vec<usize>)>, max_rhs: usize) -> Option<Self> {
        let SymbolicCholeskyRaw::Simplicial(s) = symbolic.raw() else { return None };
        let perm = perm.or_else(|| symbolic.perm().map(|p| (p.arrays().0.to_vec(), p.arrays().1.to_vec())));
        let n = s.nrows();
        let work = if perm.is_some() { vec![0.0; n * max_rhs.max(1)] } else { Vec::new() };
        // A factor too large for u32 row indices is left to faer.
        let row_idx: Vec<u32> = s.row_idx().iter().map(|&i| u32::try_from(i).ok()).collect::<Option<_>>()?;
        let col_ptr = s.col_ptr().to_vec();
        let chain = (0..n).all(|j| col_ptr[j + 1] - col_ptr[j] <= 2).then(|| {
            (0..n)
                .map(|j| if col_ptr[j + 1] - col_ptr[j] == 2 { row_idx[col_ptr[j] + 1] as usize } else { NO_ROW })
                .collect()
        });
        let split = Split::of(&col_ptr, &row_idx);
        Some(Self { col_ptr, row_idx, inv_diag: vec![0.0; n], chain, split, perm, work })
    }

    /// The factor `l` with this pattern.
    fn lower<'a>(&'a self, l: &'a [f64]) -> Lower<'a> {
        Lower {
            col_ptr: &self.col_ptr,
            row_idx: &self.row_idx,
            inv_diag: &self.inv_diag,
            chain: self.chain.as_deref(),
            split: self.split.as_ref(),
            l,
        }
    }

    /// Takes the reciprocals of the new factor `l`'s diagonal.
    fn factored(&mut self, l: &[f64]) {
        for (d, &start) in self.inv_diag.iter_mut().zip(&self.col_ptr) {
            *d = l[start].recip();
        }
    }

    /// Solves L·Lᵀ·x = b in place for each of the `ncols` columns of `rhs` (length n each).
    fn solve(&mut self, l: &[f64], rhs: &mut [f64], ncols: usize) {
        let n = self.inv_diag.len();
        if n == 0 {
            return;
        }
        let Some((fwd, inv)) = &self.perm else {
            return self.solve_permuted(l, rhs);
        };
        let lower = Lower {
            col_ptr: &self.col_ptr,
            row_idx: &self.row_idx,
            inv_diag: &self.inv_diag,
            chain: self.chain.as_deref(),
            split: self.split.as_ref(),
            l,
        };
        // Some columns permuted, solved and permuted back: by each task on large scenes,
        // else all at once.
        let columns = |x: &mut [f64], b: &mut [f64]| {
            for (x, b) in x.chunks_exact_mut(n).zip(b.chunks_exact(n)) {
                for (xi, &f) in x.iter_mut().zip(fwd) {
                    *xi = b[f];
                }
            }
            solve_serial(lower, x);
            for (b, x) in b.chunks_exact_mut(n).zip(x.chunks_exact(n)) {
                for (bi, &v) in b.iter_mut().zip(inv) {
                    *bi = x[v];
                }
            }
        };
        let work = &mut self.work[..n * ncols];
        match columns_per_task(n, ncols) {
            Some(per_task) => crate::cpu::parallel(|t| {
                work.par_chunks_mut(n * per_task)
                    .zip(rhs.par_chunks_mut(n * per_task))
                    .for_each_init(|| t.clock(), |_, (x, b)| columns(x, b))
            }),
            None => columns(work, rhs),
        }
    }

    /// Solves the permuted system for each column of `x` (length n each), in place.
    fn solve_permuted(&self, l: &[f64], x: &mut [f64]) {
        solve_all(self.lower(l), x);
    }
}

impl SparseCholesky {
    /// Analyses the pattern given by lower-triangle entries `(row, col)` (row ≥ col;
    /// duplicates allowed) of an `n × n` matrix, for solves with up to `max_rhs`
    /// right-hand sides. Returns the system and, for each entry, its value slot.
    pub fn new(n: usize, entries: &[(usize, usize)], max_rhs: usize) -> (Self, Vec<usize>) {
        Self::with_storage(n, entries, max_rhs, None, true)
    }

    /// [`Self::new`] with the elimination order `order` (the forward permutation,
    /// `order[new] = old`) instead of AMD's, if given: a large rope's two-ended order
    /// (`physics/ordering.rs`), whose factor two threads share.
    pub(crate) fn with_order(
        n: usize,
        entries: &[(usize, usize)],
        max_rhs: usize,
        order: Option<&[usize]>,
    ) -> (Self, Vec<usize>) {
        Self::with_storage(n, entries, max_rhs, order, true)
    }

    /// [`Self::with_order`], the matrix stored permuted where possible ([`permuted_upper`])
    /// or always as A's lower triangle, which faer permutes itself (the tests' reference).
    fn with_storage(
        n: usize,
        entries: &[(usize, usize)],
        max_rhs: usize,
        order: Option<&[usize]>,
        permute: bool,
    ) -> (Self, Vec<usize>) {
        let (col_ptr, row_idx, amd) = analyse(n, entries, order);
        let lower_slots = entries.iter().map(|&(r, c)| {
            let rows = &row_idx[col_ptr[c]..col_ptr[c + 1]];
            col_ptr[c] + rows.binary_search(&r).expect("entry is in the pattern")
        });
        // Stored permuted only where the solve done here can take it (u32 row indices).
        let stored = if permute && u32::try_from(n).is_ok() { permuted_upper(&col_ptr, &row_idx, &amd) } else { None };
        let (col_ptr, row_idx, symbolic, permutation, slots) = match stored {
            Some((new_col_ptr, new_row_idx, symbolic, perm, place)) => {
                let slots = lower_slots.map(|k| place[k]).collect();
                (new_col_ptr, new_row_idx, symbolic, Some(perm), slots)
            }
            None => {
                let slots = lower_slots.collect();
                (col_ptr, row_idx, amd, None, slots)
            }
        };
        let factor = vec![0.0; symbolic.len_val()];
        let values = vec![0.0; row_idx.len()];
        // Stored permuted, the solve permutes around the factor as faer would have.
        let permuted = permutation.is_some();
        let simplicial = Simplicial::of(&symbolic, permutation, max_rhs);
        // Permuted storage is solved only by `Simplicial` (faer would take it unpermuted).
        assert!(!permuted || simplicial.is_some(), "permuted storage without its solve");
        let up_looking = simplicial.as_ref().filter(|_| permuted).and_then(|s| {
            UpLooking::new(Upper { col_ptr: &col_ptr, row_idx: &row_idx, values: &values }, &s.col_ptr, &s.row_idx)
        });
        // faer's scratch only where faer factors or solves.
        let req = if up_looking.is_some() {
            StackReq::EMPTY
        } else {
            StackReq::any_of(&[
                symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
                symbolic.solve_in_place_scratch::<f64>(max_rhs.max(1), Par::Seq),
            ])
        };
        let this = Self {
            n,
            col_ptr,
            row_idx,
            values,
            symbolic,
            factor,
            scratch: MemBuffer::new(req),
            factored: false,
            simplicial,
            permuted,
            up_looking,
        };
        (this, slots)
    }

    /// Matrix size.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// The stored values, to refill before [`Self::factorize`] through the slots
    /// [`Self::new`] returned (the storage is A's lower triangle or, for a permuted
    /// simplicial factor, P·A·Pᵀ's upper one; CSC order either way).
    pub fn values_mut(&mut self) -> &mut [f64] {
        self.factored = false;
        &mut self.values
    }

    /// Numeric Cholesky factorisation of the current values, in place.
    pub fn factorize(&mut self, context: &'static str) -> Result<(), Error> {
        if let (Some(up), Some(s)) = (&mut self.up_looking, &mut self.simplicial) {
            let a = Upper { col_ptr: &self.col_ptr, row_idx: &self.row_idx, values: &self.values };
            up.factorize(a, &s.col_ptr, &s.row_idx, &mut self.factor, &mut s.inv_diag, s.split.as_ref())
                .map_err(|_| Error::NotPositiveDefinite { context })?;
            self.factored = true;
            return Ok(());
        }
        // The permuted storage keeps faer's row order within a column, unsorted.
        let pattern = SymbolicSparseColMatRef::new_unsorted_checked(self.n, self.n, &self.col_ptr, None, &self.row_idx);
        let matrix = SparseColMatRef::new(pattern, &self.values);
        let stack = MemStack::new(&mut self.scratch);
        let side = if self.permuted { Side::Upper } else { Side::Lower };
        self.symbolic
            .factorize_numeric_llt(
                &mut self.factor,
                matrix,
                side,
                LltRegularization::default(),
                Par::Seq,
                stack,
                Default::default(),
            )
            .map_err(|_| Error::NotPositiveDefinite { context })?;
        if let Some(s) = &mut self.simplicial {
            s.factored(&self.factor);
        }
        self.factored = true;
        Ok(())
    }

    /// Solves A·X = B in place; `rhs` holds `ncols` right-hand sides, column-major.
    pub fn solve_in_place(&mut self, rhs: &mut [f64], ncols: usize) {
        assert!(self.factored, "solve before factorize");
        assert_eq!(rhs.len(), self.n * ncols);
        if let Some(simplicial) = &mut self.simplicial {
            assert!(
                simplicial.perm.is_none() || simplicial.work.len() >= rhs.len(),
                "more right-hand sides than max_rhs"
            );
            simplicial.solve(&self.factor, rhs, ncols);
            return;
        }
        self.faer_solve(rhs, ncols);
    }

    /// Where unknown `i` sits in the factor's permuted order, `positions()[i]`, for
    /// [`Self::solve_permuted_in_place`]; `None` when the solve takes the unknowns in
    /// their own order (no permutation, or a supernodal factor, which faer permutes).
    pub fn positions(&self) -> Option<&[usize]> {
        self.simplicial.as_ref()?.perm.as_ref().map(|(_, inv)| inv.as_slice())
    }

    /// Unknown `i`'s row in the factor's permuted order ([`Self::positions`]; `i` itself
    /// without a permutation).
    pub fn position(&self, i: usize) -> usize {
        self.positions().map_or(i, |p| p[i])
    }

    /// [`Self::solve_in_place`] on right-hand sides assembled in the factor's permuted
    /// order — `x[positions()[i]]` holds unknown i's entry, and holds its solution on
    /// return — so that a caller that assembles every step spares two copies; the same
    /// bits as [`Self::solve_in_place`]. Without [`Self::positions`] it is that solve.
    pub fn solve_permuted_in_place(&mut self, x: &mut [f64], ncols: usize) {
        assert!(self.factored, "solve before factorize");
        assert_eq!(x.len(), self.n * ncols);
        match &self.simplicial {
            Some(s) if s.perm.is_some() => s.solve_permuted(&self.factor, x),
            _ => self.solve_in_place(x, ncols),
        }
    }

    /// The factor's numbers if it is a chain (simplicial, stored permuted, at most one
    /// entry below the diagonal in each column: a rope's Laplacian), for a solve that
    /// assembles its right-hand side as it goes (the local/global methods' global step).
    pub(crate) fn chain_factor(&self) -> Option<ChainFactor> {
        assert!(self.factored, "chain_factor before factorize");
        let s = self.simplicial.as_ref().filter(|s| s.perm.is_some() && self.permuted)?;
        let below = s.chain.clone()?;
        let off =
            below.iter().zip(&s.col_ptr).map(|(&i, &d)| if i == NO_ROW { 0.0 } else { self.factor[d + 1] }).collect();
        Some(ChainFactor { below, off, inv_diag: s.inv_diag.clone(), split: s.split.clone() })
    }

    /// faer's own solve (supernodal factors; and the tests' check of [`Simplicial`] on
    /// a system stored unpermuted, [`Self::with_storage`]).
    fn faer_solve(&mut self, rhs: &mut [f64], ncols: usize) {
        let stack = MemStack::new(&mut self.scratch);
        let b = MatMut::from_column_major_slice_mut(rhs, self.n, ncols);
        LltRef::new(&self.symbolic, &self.factor).solve_in_place_with_conj(Conj::No, b, Par::Seq, stack);
    }

    /// y = A·x for the stored (symmetric) matrix; `x` and `y` have length n.
    pub fn multiply(&self, x: &[f64], y: &mut [f64]) {
        y.fill(0.0);
        // A stored entry (r, c) of P·A·Pᵀ is A's (fwd[r], fwd[c]).
        let fwd = self.simplicial.as_ref().and_then(|s| s.perm.as_ref()).filter(|_| self.permuted).map(|(f, _)| f);
        let unknown = |i: usize| fwd.map_or(i, |fwd| fwd[i]);
        for stored in 0..self.n {
            let c = unknown(stored);
            for k in self.col_ptr[stored]..self.col_ptr[stored + 1] {
                let r = unknown(self.row_idx[k]);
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
/// Cholesky analysis of it (AMD ordering, or the forward permutation `order` if given;
/// supernodal structure): no numeric work.
pub(crate) fn analyse(
    n: usize,
    entries: &[(usize, usize)],
    order: Option<&[usize]>,
) -> (Vec<usize>, Vec<usize>, SymbolicCholesky<usize>) {
    let (col_ptr, row_idx) = csc_pattern(n, entries.iter().map(|&(r, c)| (c, r)));
    let pattern = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
    let inverse = order.map(|fwd| {
        let mut inv = vec![0; n];
        for (new, &old) in fwd.iter().enumerate() {
            inv[old] = new;
        }
        inv
    });
    let ordering = match (order, &inverse) {
        (Some(fwd), Some(inv)) => SymmetricOrdering::Custom(PermRef::new_checked(fwd, inv, n)),
        _ => SymmetricOrdering::Amd,
    };
    let symbolic = factorize_symbolic_cholesky(pattern, Side::Lower, ordering, CholeskySymbolicParams::default())
        .expect("symbolic Cholesky of a valid pattern");
    (col_ptr, row_idx, symbolic)
}

/// The CSC pattern (`col_ptr`, `row_idx`, rows ascending) of the entries `(col, row)`
/// (duplicates allowed) of an `n × n` matrix, every diagonal entry added: a positive
/// definite matrix has them all.
fn csc_pattern(n: usize, entries: impl Iterator<Item = (usize, usize)>) -> (Vec<usize>, Vec<usize>) {
    let mut sorted: Vec<(usize, usize)> = entries.collect();
    sorted.extend((0..n).map(|i| (i, i)));
    sorted.sort_unstable();
    sorted.dedup();
    let mut col_ptr = vec![0usize; n + 1];
    let mut row_idx = Vec::with_capacity(sorted.len());
    for &(c, r) in &sorted {
        debug_assert!(r < n);
        col_ptr[c + 1] += 1;
        row_idx.push(r);
    }
    for c in 0..n {
        col_ptr[c + 1] += col_ptr[c];
    }
    (col_ptr, row_idx)
}

/// A simplicial factor's matrix stored already permuted, as its numeric factorisation
/// reads it: `P·A·Pᵀ` (AMD's P, from `amd`) in the upper triangle, in exactly the layout
/// faer's own permutation (`permute_self_adjoint_to_unsorted`) produces at every
/// factorisation, analysed again with the identity ordering — so that the numeric
/// factorisation neither permutes nor transposes the whole matrix each time (a third of a
/// backward-Euler step on the study's rope, docs/performance.md) and computes the same
/// bits (the entries' order within a column steers its sparse triangular solves; a test
/// checks the factor against faer's permuting one). The layout is learnt by permuting
/// the slot numbers once. Returns the pattern (column pointers, row indices in faer's
/// order), the identity-ordered analysis, AMD's (forward, inverse) permutation and each
/// stored slot of A's lower triangle's new place; `None` when `amd` is supernodal or
/// unpermuted (kept as it is) or the second analysis differs.
#[allow(clippy::type_complexity)]
fn permuted_upper(
    col_ptr: &[usize],
    row_idx: &[usize],
    amd: &SymbolicCholesky<usize>,
) -> Option<(Vec<usize>, Vec<usize>, SymbolicCholesky<usize>, (Vec<usize>, Vec<usize>), Vec<usize>)> {
    let SymbolicCholeskyRaw::Simplicial(_) = amd.raw() else { return None };
    let perm = amd.perm()?;
    let (n, nnz) = (col_ptr.len() - 1, row_idx.len());
    // Slot numbers as values: exact in f64 far beyond any pattern that fits in memory.
    let numbers: Vec<f64> = (0..nnz).map(|k| k as f64).collect();
    let lower = SparseColMatRef::new(SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx), &numbers);
    let (mut moved, mut new_col_ptr, mut new_row_idx) = (vec![0.0; nnz], vec![0usize; n + 1], vec![0usize; nnz]);
    let mut scratch = MemBuffer::new(faer::sparse::utils::permute_self_adjoint_scratch::<usize>(n));
    faer::sparse::utils::permute_self_adjoint_to_unsorted(
        &mut moved,
        &mut new_col_ptr,
        &mut new_row_idx,
        lower,
        perm,
        Side::Lower,
        Side::Upper,
        MemStack::new(&mut scratch),
    );
    let mut place = vec![usize::MAX; nnz];
    for (p, &k) in moved.iter().enumerate() {
        place[k as usize] = p;
    }
    if place.contains(&usize::MAX) {
        return None;
    }
    // The analysis reads the structure only; faer's symbolic routines take sorted rows.
    let mut sorted_rows = new_row_idx.clone();
    for c in 0..n {
        sorted_rows[new_col_ptr[c]..new_col_ptr[c + 1]].sort_unstable();
    }
    let pattern = SymbolicSparseColMatRef::new_checked(n, n, &new_col_ptr, None, &sorted_rows);
    let symbolic = factorize_symbolic_cholesky(
        pattern,
        Side::Upper,
        SymmetricOrdering::Identity,
        CholeskySymbolicParams::default(),
    )
    .ok()?;
    let same = matches!(symbolic.raw(), SymbolicCholeskyRaw::Simplicial(_))
        && symbolic.perm().is_none()
        && symbolic.len_val() == amd.len_val();
    let (fwd, inv) = perm.arrays();
    same.then(|| (new_col_ptr, new_row_idx, symbolic, (fwd.to_vec(), inv.to_vec()), place))
}

/// Solves `h·x = f` for a small symmetric positive definite `h` (D × D) by Cholesky:
/// nalgebra's `h.cholesky()` then `solve(&f)` — the same operations in the same order
/// (column j: `aᵣⱼ ← (−aⱼₖ)·aᵣₖ + aᵣⱼ` for k < j, `ljj = √ajj`, `lᵣⱼ = aᵣⱼ/ljj`; then
/// `L·y = f` forward and `Lᵀ·x = y` backward, the back substitution's dot products
/// accumulated upwards from 0), so the same bits — written out for a fixed D so that it
/// inlines: nalgebra's generic factorisation is a call with dynamic views, about a third
/// of VBD's per-vertex update (docs/performance.md, *Limits*). `None` where nalgebra's
/// would be: a pivot zero, negative or NaN (only the lower triangle of `h` is read).
#[inline]
pub fn spd_solve<const D: usize>(
    h: &nalgebra::SMatrix<f64, D, D>,
    f: &nalgebra::SVector<f64, D>,
) -> Option<nalgebra::SVector<f64, D>> {
    let mut a = *h;
    for j in 0..D {
        for k in 0..j {
            let factor = -a[(j, k)];
            for r in j..D {
                // nalgebra's axpy, factor·aᵣₖ + aᵣⱼ (IEEE addition commutes: the same bits).
                a[(r, j)] += factor * a[(r, k)];
            }
        }
        let diag = a[(j, j)];
        // nalgebra's `try_sqrt` after its zero test: None for 0, negative and NaN.
        if diag <= 0.0 || diag.is_nan() {
            return None;
        }
        let denom = diag.sqrt();
        a[(j, j)] = denom;
        for r in j + 1..D {
            a[(r, j)] /= denom;
        }
    }
    let mut b = *f;
    for i in 0..D {
        let coeff = b[i] / a[(i, i)];
        b[i] = coeff;
        for r in i + 1..D {
            b[r] += -coeff * a[(r, i)];
        }
    }
    for i in (0..D).rev() {
        let mut dot = 0.0;
        for r in i + 1..D {
            dot += a[(r, i)] * b[r];
        }
        b[i] = (b[i] - dot) / a[(i, i)];
    }
    Some(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic values in [−1, 1) (no RNG dependency).
    fn values(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    fn spd_solve_matches_nalgebra<const D: usize>() {
        let mut next = values(0x9e37_79b9_7f4a_7c15 + D as u64);
        let (mut solved, mut refused) = (0, 0);
        for case in 0..20_000 {
            let a = nalgebra::SMatrix::<f64, D, D>::from_fn(|_, _| next());
            // SPD from AᵀA plus a shift spanning 1e-12 … 1e2 (ill-conditioned to easy), and
            // every 7th case symmetric indefinite, which both must refuse alike.
            let shift = 10f64.powi((case % 15) - 12);
            let mut h = a.transpose() * a + nalgebra::SMatrix::<f64, D, D>::identity() * shift;
            if case % 7 == 0 {
                h = a + a.transpose();
            }
            let f = nalgebra::SVector::<f64, D>::from_fn(|_, _| next() * 1e3);
            let ours = spd_solve(&h, &f);
            let theirs = h.cholesky().map(|c| c.solve(&f));
            match (ours, theirs) {
                (Some(x), Some(y)) => {
                    for k in 0..D {
                        assert_eq!(x[k].to_bits(), y[k].to_bits(), "case {case}: {x} vs {y}");
                    }
                    solved += 1;
                }
                (None, None) => refused += 1,
                other => panic!("case {case}: {other:?}"),
            }
        }
        assert!(solved > 10_000 && refused > 100, "{solved} solved, {refused} refused");
    }

    #[test]
    fn spd_solve_has_nalgebras_bits_and_refusals() {
        spd_solve_matches_nalgebra::<2>();
        spd_solve_matches_nalgebra::<3>();
    }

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

    /// Two systems of the same entries and values: stored as [`SparseCholesky::new`] stores
    /// it, and as A's lower triangle that faer permutes itself (the reference).
    fn pair(n: usize, entries: &[(usize, usize)], values: &[f64], max_rhs: usize) -> (SparseCholesky, SparseCholesky) {
        pair_in_order(n, entries, values, max_rhs, None)
    }

    /// [`pair`] eliminated in `order` (AMD's if `None`).
    fn pair_in_order(
        n: usize,
        entries: &[(usize, usize)],
        values: &[f64],
        max_rhs: usize,
        order: Option<&[usize]>,
    ) -> (SparseCholesky, SparseCholesky) {
        let (mut ours, ours_slots) = SparseCholesky::with_order(n, entries, max_rhs, order);
        let (mut reference, reference_slots) = SparseCholesky::with_storage(n, entries, max_rhs, order, false);
        for (k, v) in values.iter().enumerate() {
            ours.values_mut()[ours_slots[k]] += v;
            reference.values_mut()[reference_slots[k]] += v;
        }
        ours.factorize("test").unwrap();
        reference.factorize("test").unwrap();
        (ours, reference)
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// The factor of the permuted storage and the simplicial solve done here give faer's
    /// bits (faer's factorisation and solve of A's lower triangle, which it permutes
    /// itself), on random SPD matrices of random patterns, 1 to 4 right-hand sides; the
    /// product A·x too.
    #[test]
    fn simplicial_solve_is_bit_equal_to_faers() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let (mut simplicial, mut permuted, mut chains) = (0, 0, 0);
        for case in 0..60 {
            let n = 2 + (next() % 60) as usize;
            // A path (the rope's pattern) in the first cases, random extra entries after.
            let mut entries: Vec<(usize, usize)> = (1..n).map(|i| (i, i - 1)).collect();
            for _ in 0..(case % 4) * n / 2 {
                let (a, b) = ((next() % n as u64) as usize, (next() % n as u64) as usize);
                if a != b {
                    entries.push((a.max(b), a.min(b)));
                }
            }
            let mut values: Vec<f64> = entries.iter().map(|_| -((next() % 1000) as f64 + 1.0) / 997.0).collect();
            let mut degree = vec![0.0; n];
            for (&(r, c), v) in entries.iter().zip(&values) {
                degree[r] += v.abs();
                degree[c] += v.abs();
            }
            // Diagonally dominant: positive definite.
            for (i, d) in degree.iter().enumerate() {
                entries.push((i, i));
                values.push(d + 1.0 + (next() % 100) as f64 / 50.0);
            }
            let (mut ours, mut reference) = pair(n, &entries, &values, 4);
            let Some(s) = &ours.simplicial else { continue };
            simplicial += 1;
            permuted += usize::from(s.perm.is_some());
            chains += usize::from(s.chain.is_some());
            assert_eq!(ours.permuted, s.perm.is_some(), "case {case}: permuted storage iff permuted");
            assert_eq!(ours.up_looking.is_some(), ours.permuted, "case {case}: factored here iff permuted");
            assert_eq!(bits(&ours.factor), bits(&reference.factor), "case {case}: the factor, n = {n}");
            if ours.permuted {
                // Refactoring after a pivot refused midway gives the same factor (the dense row
                // is zero again).
                let before = ours.factor.clone();
                let c = n / 2;
                let k = (ours.col_ptr[c]..ours.col_ptr[c + 1]).find(|&k| ours.row_idx[k] == c).unwrap();
                let saved = ours.values[k];
                ours.values_mut()[k] = -1.0;
                assert!(ours.factorize("test").is_err(), "case {case}: a negative pivot is refused");
                ours.values_mut()[k] = saved;
                ours.factorize("test").unwrap();
                assert_eq!(bits(&ours.factor), bits(&before), "case {case}: refactored after a refusal");
            }
            let ncols = 1 + case % 4;
            let b: Vec<f64> = (0..n * ncols).map(|_| (next() % 20001) as f64 / 1e4 - 1.0).collect();
            let (mut mine, mut faers) = (b.clone(), b.clone());
            ours.solve_in_place(&mut mine, ncols);
            reference.faer_solve(&mut faers, ncols);
            assert_eq!(bits(&mine), bits(&faers), "case {case}: n = {n}, {ncols} columns");
            // Assembled in the permuted order, solved there, read back.
            let mut assembled = b.clone();
            if let Some(pos) = ours.positions().map(<[usize]>::to_vec) {
                let mut x = vec![0.0; n * ncols];
                for c in 0..ncols {
                    for i in 0..n {
                        x[c * n + pos[i]] = b[c * n + i];
                    }
                }
                ours.solve_permuted_in_place(&mut x, ncols);
                for c in 0..ncols {
                    for i in 0..n {
                        assembled[c * n + i] = x[c * n + pos[i]];
                    }
                }
            } else {
                ours.solve_permuted_in_place(&mut assembled, ncols);
            }
            assert_eq!(bits(&assembled), bits(&faers), "case {case}, assembled permuted: n = {n}, {ncols} columns");
            let (mut y, mut z) = (vec![0.0; n], vec![0.0; n]);
            ours.multiply(&b[..n], &mut y);
            reference.multiply(&b[..n], &mut z);
            for (u, v) in y.iter().zip(&z) {
                assert!((u - v).abs() <= 1e-12 * (1.0 + v.abs()), "case {case}: A·x {u} against {v}");
            }
        }
        assert!(simplicial >= 40 && permuted >= 10, "{simplicial} simplicial factors, {permuted} permuted");
        // The paths' factors take the chain solve, the others the general one.
        assert!((10..simplicial - 10).contains(&chains), "{chains} chains of {simplicial}");
    }

    /// A large rope's block system eliminated from both ends (`physics/ordering.rs`) forks
    /// (`physics/split.rs`), and its factorisation and solve on two and three threads,
    /// both parts at once, have the bits of faer's in the same order; the solution is
    /// AMD's order's to round-off.
    #[test]
    fn a_large_ropes_two_ended_factor_has_faers_bits_on_two_threads() {
        use crate::model::scene::{Rope, Scene};
        let rope: Scene<2> = Rope::with_nodes(crate::parallel::PARALLEL_MIN_ITEMS + 4).build().unwrap();
        let m = rope.free_nodes().len();
        for block in [1, 2, 3] {
            let order = crate::physics::ordering::two_ended_order(&rope, block).unwrap();
            let (mut entries, mut values) = (Vec::new(), Vec::new());
            for f in 0..m {
                for a in 0..block {
                    for b in 0..=a {
                        entries.push((f * block + a, f * block + b));
                        // Diagonally dominant: positive definite.
                        values.push(if a == b { 8.0 + (f % 7) as f64 / 7.0 } else { 0.3 });
                    }
                    if f + 1 < m {
                        for b in 0..block {
                            entries.push(((f + 1) * block + a, f * block + b));
                            values.push(-1.0 - ((f + a + b) % 5) as f64 / 10.0);
                        }
                    }
                }
            }
            let n = m * block;
            let b: Vec<f64> = (0..n).map(|i| ((i * 7919) % 1000) as f64 / 500.0 - 1.0).collect();
            let (_, mut faers) = pair_in_order(n, &entries, &values, 1, Some(&order));
            let mut expected = b.clone();
            faers.faer_solve(&mut expected, 1);
            for threads in [1, 2, 3] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let (ours, reference) = pool.install(|| pair_in_order(n, &entries, &values, 1, Some(&order)));
                let mut ours = ours;
                let s = ours.simplicial.as_ref().unwrap();
                assert!(ours.up_looking.is_some() && s.split.is_some(), "block {block}: forked");
                let (mid, top) = (s.split.as_ref().unwrap().mid, s.split.as_ref().unwrap().top);
                assert_eq!(bits(&ours.factor), bits(&reference.factor), "block {block}, {threads} threads: the factor");
                let pos = ours.positions().unwrap().to_vec();
                let mut x = vec![0.0; n];
                for i in 0..n {
                    x[pos[i]] = b[i];
                }
                pool.install(|| ours.solve_permuted_in_place(&mut x, 1));
                let solved: Vec<f64> = (0..n).map(|i| x[pos[i]]).collect();
                assert_eq!(bits(&solved), bits(&expected), "block {block}, {threads} threads: the solve");
                // Pivots refused in both parts: the first in row order is reported, as the
                // serial loop stops there, and the factor after the fix is the same.
                let pivot = |sys: &SparseCholesky, row: usize| {
                    (sys.col_ptr[row]..sys.col_ptr[row + 1]).find(|&k| sys.row_idx[k] == row).unwrap()
                };
                let (ka, kb) = (pivot(&ours, 7), pivot(&ours, mid + 3));
                let (va, vb) = (ours.values[ka], ours.values[kb]);
                let before = ours.factor.clone();
                for (k_a, k_b, first) in [(true, true, 7), (false, true, mid + 3)] {
                    let sys = &mut ours;
                    if k_a {
                        sys.values_mut()[ka] = -1.0;
                    }
                    if k_b {
                        sys.values_mut()[kb] = -1.0;
                    }
                    let (up, simplicial) = (sys.up_looking.as_mut().unwrap(), sys.simplicial.as_mut().unwrap());
                    let a = Upper { col_ptr: &sys.col_ptr, row_idx: &sys.row_idx, values: &sys.values };
                    let refused = pool.install(|| {
                        up.factorize(
                            a,
                            &simplicial.col_ptr,
                            &simplicial.row_idx,
                            &mut sys.factor,
                            &mut simplicial.inv_diag,
                            simplicial.split.as_ref(),
                        )
                    });
                    assert_eq!(refused, Err(first), "block {block}, {threads} threads: the first refusal");
                    sys.values_mut()[ka] = va;
                    sys.values_mut()[kb] = vb;
                }
                assert!(top > mid + 3);
                pool.install(|| ours.factorize("test")).unwrap();
                assert_eq!(bits(&ours.factor), bits(&before), "block {block}, {threads} threads: refactored");
            }
            let (_, mut amd) = pair(n, &entries, &values, 1);
            let mut other = b.clone();
            amd.faer_solve(&mut other, 1);
            let gap = other.iter().zip(&expected).map(|(u, v)| (u - v).abs()).fold(0.0, f64::max);
            assert!(gap > 0.0 && gap < 1e-12, "block {block}: AMD's order's solution {gap} apart");
        }
    }

    /// On a large system the columns are split over the threads' tasks: faer's bits
    /// still, on one, two and three threads, for two and three columns, permuted in place
    /// or assembled permuted.
    #[test]
    fn parallel_columns_are_bit_equal_to_faers() {
        parallel_columns_of(true);
        parallel_columns_of(false);
    }

    /// [`parallel_columns_are_bit_equal_to_faers`] on a path (a chain factor) or a path
    /// with a few long-range entries (so that AMD permutes it further).
    fn parallel_columns_of(path: bool) {
        let n = crate::parallel::PARALLEL_MIN_ITEMS + 5;
        // Diagonally dominant.
        let mut entries: Vec<(usize, usize)> = (1..n).map(|i| (i, i - 1)).collect();
        if !path {
            entries.extend((0..n / 2).step_by(997).map(|i| (n - 1 - i, i)));
        }
        let mut values: Vec<f64> = (0..entries.len()).map(|k| -1.0 - (k % 7) as f64 / 7.0).collect();
        entries.extend((0..n).map(|i| (i, i)));
        values.extend((0..n).map(|i| 6.0 + (i % 5) as f64));
        let (mut sys, mut reference) = pair(n, &entries, &values, 3);
        assert!(sys.simplicial.as_ref().is_some_and(|s| s.perm.is_some()), "a permuted simplicial factor");
        assert_eq!(sys.simplicial.as_ref().is_some_and(|s| s.chain.is_some()), path, "a chain iff a path");
        for (threads, ncols) in [(1, 2), (2, 2), (2, 3), (3, 3)] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let b: Vec<f64> = (0..n * ncols).map(|i| ((i * 7919) % 1000) as f64 / 500.0 - 1.0).collect();
            let (mut ours, mut faers) = (b.clone(), b.clone());
            pool.install(|| sys.solve_in_place(&mut ours, ncols));
            reference.faer_solve(&mut faers, ncols);
            assert_eq!(bits(&ours), bits(&faers), "{ncols} columns, {threads} threads");
            let pos = sys.positions().unwrap().to_vec();
            let mut x = vec![0.0; n * ncols];
            for c in 0..ncols {
                for i in 0..n {
                    x[c * n + pos[i]] = b[c * n + i];
                }
            }
            pool.install(|| sys.solve_permuted_in_place(&mut x, ncols));
            let back: Vec<f64> = (0..n * ncols).map(|k| x[(k / n) * n + pos[k % n]]).collect();
            assert_eq!(bits(&back), bits(&faers), "{ncols} columns, {threads} threads, assembled permuted");
        }
    }
}
