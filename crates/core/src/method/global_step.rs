//! The prefactored global step shared by fast mass-spring and ADMM ⊇ PD:
//! `(M + dt²·Σₛ wₛ AₛAₛᵀ) x = M y + dt²·Σₛ wₛ Aₛ tₛ` over the free nodes, where Aₛ is the
//! spring's incidence (+1 at i, −1 at j) and tₛ a per-spring target vector (Liu et al.'s
//! d, or ADMM's z − ū). The matrix is the same for every coordinate and does not depend
//! on x, so the n_free × n_free matrix is factored once per (scene, dt) and the D
//! coordinates are solved together. Pinned nodes are eliminated (docs/STUDY.md §3): their
//! columns, dt²·wₛ·x̄ₚ for each spring to a pinned node p, are precomputed once.
//!
//! A damped scene adds its damping to the same constant matrix (`GlobalDamping`,
//! docs/damping.md "Fast mass-spring and ADMM-PD"): the mass block becomes (1 + α·dt)·M and
//! each spring's weight wₛ + bₛ/dt, bₛ = cₛ + β·kₛ; the x-dependent rest of the dashpot and
//! Rayleigh matrix is lagged into the targets, so the fixed point is the damped
//! backward-Euler step.

use rayon::prelude::*;

use crate::error::Error;
use crate::model::scene::{Rayleigh, Scene, Vector};
use crate::parallel::{Disjoint, MIN_TASK_LEN, is_large};
use crate::physics::blocks::BlockSlots;
use crate::physics::energy::{NodeSprings, damping_block};
use crate::physics::linsys::SparseCholesky;
use crate::physics::simplicial::{ChainFactor, NO_ROW};

/// A factored global-step matrix with its pinned-node right-hand side.
pub(crate) struct GlobalStep<const D: usize> {
    system: SparseCholesky,
    /// dt²·Σ wₛ x̄ₚ per free node (the moved columns of the fixed nodes).
    pinned_rhs: Vec<Vector<D>>,
    /// dt²·wₛ per spring.
    dt2_weight: Vec<f64>,
    /// Column-major n_free × D right-hand side / solution.
    rhs: Vec<f64>,
    /// Large scenes: the springs of each node (`entries[start[n]..start[n + 1]]`,
    /// ascending, with whether the node is the spring's `i` end), so that each free node
    /// gathers its right-hand side in parallel, in the serial scatter's order and bits.
    gather: Option<NodeSprings>,
    /// Each free node's (node, row of the permuted system), so that the right-hand side
    /// is assembled where the factor's solve reads it
    /// ([`SparseCholesky::solve_permuted_in_place`]), sparing two copies a solve.
    rows: Vec<(usize, usize)>,
    /// Small scenes: each spring's (i, j) rows in the permuted system, [`PINNED`] for a
    /// pinned end.
    ends: Vec<(usize, usize)>,
    /// A chain factor's (a rope's) solve with the assembly inside it.
    rope: Option<RopeSolve<D>>,
}

/// The global step of a chain factor (a rope; [`SparseCholesky::chain_factor`]): each
/// row's right-hand side gathered inside the forward substitution, just before the
/// substitution needs it, and each solution written to its node inside the backward one.
/// A rope's substitutions are one dependency chain through the rows (a multiplication and
/// a subtraction per link); the gathering of the rows ahead is independent of it and runs
/// in its shadow instead of in passes of its own. On a chain of fewer than
/// [`SCALED_MIN_ROWS`] rows (the study's rope) the operations and their order are the
/// general path's (the gather's additions, the solve's updates), so the same bits
/// (tested); a longer chain takes the scaled substitutions ([`RopeRows::scaled`]).
struct RopeSolve<const D: usize> {
    tables: RopeRows<D>,
    /// The rows of the substitutions.
    z: Vec<Vector<D>>,
}

/// [`RopeSolve`]'s per-row tables, in the factor's row order.
struct RopeRows<const D: usize> {
    factor: ChainFactor,
    /// The column at which the forward substitution first needs each row (the row
    /// itself, or the column whose entry below the diagonal is in this row).
    first: Vec<usize>,
    /// Each row's node (u32: these tables are streamed every iteration), its mass and its
    /// pinned neighbours' columns (dt²·Σ wₛ x̄ₚ).
    node: Vec<u32>,
    mass: Vec<f64>,
    pinned: Vec<Vector<D>>,
    /// Each row's springs, ascending: `springs[start[r]..start[r + 1]]`, each with its
    /// signed weight, +dt²wₛ where the row's node is the spring's i end and −dt²wₛ where
    /// it is the j end: `b + t·(−w)` is `b − t·w` exactly, so no branch on the end.
    start: Vec<u32>,
    springs: Vec<(u32, f64)>,
    /// A long chain's Lᵢⱼ/Lⱼⱼ per column j (`off · inv_diag`, 0 for no entry), for the
    /// scaled substitutions; empty on a short chain.
    scaled: Vec<f64>,
}

/// The chains of at least this many rows take the scaled substitutions: the forward one
/// carries row i's unscaled value, `vᵢ −= (Lᵢⱼ/Lⱼⱼ)·vⱼ` with yⱼ = vⱼ/Lⱼⱼ off the chain, and
/// the backward one takes `xⱼ = yⱼ/Lⱼⱼ − (Lᵢⱼ/Lⱼⱼ)·xᵢ`: a multiplication and a subtraction
/// a link of each dependency chain, where faer's arithmetic (`vᵢ −= Lᵢⱼ·(vⱼ/Lⱼⱼ)`,
/// `xⱼ = (yⱼ − Lᵢⱼ·xᵢ)/Lⱼⱼ`) puts three and four (docs/performance.md, "Limits"). The
/// same solution up to rounding (tested against faer's to 1e-12); shorter chains — the
/// study's rope, whose numbers the regression baseline fixes, and every rope of fewer than
/// 258 nodes (256 free) — keep faer's bits.
pub(crate) const SCALED_MIN_ROWS: usize = 256;

impl<const D: usize> RopeRows<D> {
    /// Row r's right-hand side, `y·m + pinned + Σ ±dt²wₛtₛ` in ascending spring order, as
    /// the general path assembles it.
    #[inline(always)]
    fn rhs(&self, r: usize, y: &[Vector<D>], targets: &[Vector<D>]) -> Vector<D> {
        let mut b = y[self.node[r] as usize] * self.mass[r] + self.pinned[r];
        for &(k, w) in &self.springs[self.start[r] as usize..self.start[r + 1] as usize] {
            b += targets[k as usize] * w;
        }
        b
    }
}

impl<const D: usize> RopeSolve<D> {
    /// The solve of `scene` on its factored `system` with its [`layout`] `rows`, `None`
    /// unless the factor is a chain.
    /// `w` is dt²·wₛ per spring.
    fn of(
        scene: &Scene<D>,
        system: &SparseCholesky,
        rows: &[Pair],
        pinned_rhs: &[Vector<D>],
        w: &[f64],
    ) -> Option<Self> {
        let factor = system.chain_factor()?;
        let nf = factor.below.len();
        let mut first: Vec<usize> = (0..nf).collect();
        for (j, &i) in factor.below.iter().enumerate().rev() {
            if i != NO_ROW {
                first[i] = first[i].min(j);
            }
        }
        let (mut node, mut mass, mut pinned) = (vec![0; nf], vec![0.0; nf], vec![Vector::<D>::zeros(); nf]);
        let mut lists = vec![Vec::new(); nf];
        // u32 indices: a scene this large is refused long before (its memory estimate).
        let index = |n: usize| u32::try_from(n).ok();
        for (f, &(n, r)) in rows.iter().enumerate() {
            (node[r], mass[r], pinned[r]) = (index(n)?, scene.mass(n), pinned_rhs[f]);
        }
        for (k, s) in scene.springs().iter().enumerate() {
            for (end, sign) in [(s.i, 1.0), (s.j, -1.0)] {
                if let Some(f) = scene.free_index(end) {
                    lists[rows[f].1].push((index(k)?, sign * w[k]));
                }
            }
        }
        let mut start = vec![0];
        for l in &lists {
            start.push(index(*start.last().unwrap() as usize + l.len())?);
        }
        let scaled = if nf >= SCALED_MIN_ROWS {
            factor.off.iter().zip(&factor.inv_diag).map(|(l, inv)| l * inv).collect()
        } else {
            Vec::new()
        };
        let tables = RopeRows { factor, first, node, mass, pinned, start, springs: lists.concat(), scaled };
        Some(Self { tables, z: vec![Vector::<D>::zeros(); nf] })
    }

    /// [`GlobalStep::solve`] on the chain: L·Lᵀ·z = b (b gathered on the way), z into `x`.
    /// A large rope's two-ended factor (`physics/split.rs`): both parts at once (on two
    /// threads, or in turn on one), the top rows between; the same operations in the same
    /// order per row, so the same bits.
    fn solve(&mut self, y: &[Vector<D>], targets: &[Vector<D>], x: &mut [Vector<D>]) {
        if self.tables.scaled.is_empty() {
            self.solve_with::<false>(y, targets, x);
        } else {
            self.solve_with::<true>(y, targets, x);
        }
    }

    /// [`Self::solve`] with faer's substitutions or (`SCALED`) the scaled ones.
    #[inline(always)]
    fn solve_with<const SCALED: bool>(&mut self, y: &[Vector<D>], targets: &[Vector<D>], x: &mut [Vector<D>]) {
        let t = &self.tables;
        let n = t.factor.below.len();
        let z = &mut self.z[..n];
        assert!(t.factor.off.len() == n && t.factor.inv_diag.len() == n && t.first.len() == n);
        let x = &Disjoint::new(x);
        let Some(split) = t.factor.split.as_ref() else {
            t.forward::<false, SCALED>(z, 0, y, targets);
            t.backward::<false, SCALED>(z, 0, &[], n, x);
            return;
        };
        // Two threads take a part each; one thread takes both in turn.
        let threads = rayon::current_num_threads() > 1;
        let (mid, top_row) = (split.mid, split.top);
        let (parts, top) = z.split_at_mut(top_row);
        let (a, b) = parts.split_at_mut(mid);
        if threads {
            crate::parallel::join(
                || t.forward::<true, SCALED>(a, 0, y, targets),
                || t.forward::<true, SCALED>(b, mid, y, targets),
            );
        } else {
            t.forward_pair::<SCALED>(a, b, y, targets);
        }
        // The top rows the parts update: their right-hand sides, then the parts' updates
        // in column order, as the serial loop makes them.
        for (r, zr) in (top_row..n).zip(top.iter_mut()) {
            if t.first[r] < top_row {
                *zr = t.rhs(r, y, targets);
            }
        }
        let (below, off) = (&t.factor.below, &t.factor.off);
        for &(j, _) in &split.into_top {
            let zj = if j < mid { a[j] } else { b[j - mid] };
            let i = below[j] - top_row;
            top[i] -= zj * off[j];
        }
        t.forward::<true, SCALED>(top, top_row, y, targets);
        t.backward::<true, SCALED>(top, top_row, &[], n, x);
        let top = &*top;
        if threads {
            crate::parallel::join(
                || t.backward::<true, SCALED>(a, 0, top, top_row, x),
                || t.backward::<true, SCALED>(b, mid, top, top_row, x),
            );
        } else {
            t.backward_pair::<SCALED>(a, b, top, top_row, x);
        }
    }
}

/// The state a forward substitution carries from one row to the next: row j's value when
/// column j − 1 updated it (not yet stored), and whether it did.
type Carry<const D: usize> = (Vector<D>, bool);

impl<const D: usize> RopeRows<D> {
    /// L·y = b on rows `lo..lo + z.len()` (a part's, or all of them), each row's
    /// right-hand side gathered where the substitution first needs it; an entry below the
    /// diagonal in a row past them is left to the caller (`physics/split.rs`). `PART`
    /// false: all the rows, without the part's bounds checks.
    #[inline(always)]
    fn forward<const PART: bool, const SCALED: bool>(
        &self,
        z: &mut [Vector<D>],
        lo: usize,
        y: &[Vector<D>],
        targets: &[Vector<D>],
    ) {
        let lo = if PART { lo } else { 0 };
        let hi = lo + z.len();
        self.check::<SCALED>(hi);
        let mut carry = (Vector::<D>::zeros(), false);
        for j in lo..hi {
            self.forward_row::<PART, SCALED>(&mut carry, z, lo, j, y, targets);
        }
    }

    /// [`Self::forward`] on both parts of a fork at once on one thread, a row of each in
    /// turn: two independent dependency chains, whose latencies overlap.
    fn forward_pair<const SCALED: bool>(
        &self,
        a: &mut [Vector<D>],
        b: &mut [Vector<D>],
        y: &[Vector<D>],
        targets: &[Vector<D>],
    ) {
        let mid = a.len();
        self.check::<SCALED>(mid + b.len());
        let (mut ca, mut cb) = ((Vector::<D>::zeros(), false), (Vector::<D>::zeros(), false));
        let both = a.len().min(b.len());
        for t in 0..both {
            self.forward_row::<true, SCALED>(&mut ca, a, 0, t, y, targets);
            self.forward_row::<true, SCALED>(&mut cb, b, mid, mid + t, y, targets);
        }
        for t in both..a.len() {
            self.forward_row::<true, SCALED>(&mut ca, a, 0, t, y, targets);
        }
        for t in both..b.len() {
            self.forward_row::<true, SCALED>(&mut cb, b, mid, mid + t, y, targets);
        }
    }

    /// Asserts the tables' lengths, which lets the compiler drop the bounds checks of the
    /// substitutions' indexing up to row `hi`.
    #[inline(always)]
    fn check<const SCALED: bool>(&self, hi: usize) {
        let n = self.factor.below.len();
        assert!(
            hi <= n
                && self.factor.off.len() == n
                && self.factor.inv_diag.len() == n
                && self.first.len() == n
                && self.node.len() == n
                && (!SCALED || self.scaled.len() == n)
        );
    }

    /// Row j of [`Self::forward`] on the rows `z` holds (from `lo`).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn forward_row<const PART: bool, const SCALED: bool>(
        &self,
        (carry, carried): &mut Carry<D>,
        z: &mut [Vector<D>],
        lo: usize,
        j: usize,
        y: &[Vector<D>],
        targets: &[Vector<D>],
    ) {
        let (below, off, inv) = (&self.factor.below[..], &self.factor.off[..], &self.factor.inv_diag[..]);
        let hi = lo + z.len();
        let v = if *carried {
            *carry
        } else if self.first[j] == j {
            self.rhs(j, y, targets)
        } else {
            z[j - lo]
        };
        let xj = v * inv[j];
        z[j - lo] = xj;
        // NO_ROW is past every part.
        let i = below[j];
        *carried = i == j + 1 && (!PART || i < hi);
        if if PART { i < hi } else { i != NO_ROW } {
            let b = if self.first[i] == j { self.rhs(i, y, targets) } else { z[i - lo] };
            // The general solve's update x[i] −= Lᵢⱼ·xⱼ, coordinate by coordinate; scaled,
            // vᵢ −= (Lᵢⱼ/Lⱼⱼ)·vⱼ, which does not wait for xⱼ.
            let b = if SCALED { b - v * self.scaled[j] } else { b - xj * off[j] };
            if *carried {
                *carry = b;
            } else {
                z[i - lo] = b;
            }
        }
    }

    /// Lᵀ·x = y on rows `lo..lo + z.len()` from the last up, rows past them read from
    /// `top` (rows `top_lo..`, solved already), each solution written to its node in `x`.
    /// `PART` false: all the rows.
    #[inline(always)]
    fn backward<const PART: bool, const SCALED: bool>(
        &self,
        z: &mut [Vector<D>],
        lo: usize,
        top: &[Vector<D>],
        top_lo: usize,
        x: &Disjoint<Vector<D>>,
    ) {
        let lo = if PART { lo } else { 0 };
        let hi = lo + z.len();
        self.check::<SCALED>(hi);
        // `next` is row j + 1's solution.
        let mut next = Vector::<D>::zeros();
        for j in (lo..hi).rev() {
            self.backward_row::<PART, SCALED>(&mut next, z, lo, j, top, top_lo, x);
        }
    }

    /// [`Self::backward`] on both parts of a fork at once on one thread, a row of each in
    /// turn (as [`Self::forward_pair`]).
    fn backward_pair<const SCALED: bool>(
        &self,
        a: &mut [Vector<D>],
        b: &mut [Vector<D>],
        top: &[Vector<D>],
        top_lo: usize,
        x: &Disjoint<Vector<D>>,
    ) {
        let (la, lb, mid) = (a.len(), b.len(), a.len());
        self.check::<SCALED>(mid + lb);
        let (mut na, mut nb) = (Vector::<D>::zeros(), Vector::<D>::zeros());
        let both = la.min(lb);
        for t in 0..both {
            self.backward_row::<true, SCALED>(&mut na, a, 0, la - 1 - t, top, top_lo, x);
            self.backward_row::<true, SCALED>(&mut nb, b, mid, mid + lb - 1 - t, top, top_lo, x);
        }
        for t in both..la {
            self.backward_row::<true, SCALED>(&mut na, a, 0, la - 1 - t, top, top_lo, x);
        }
        for t in both..lb {
            self.backward_row::<true, SCALED>(&mut nb, b, mid, mid + lb - 1 - t, top, top_lo, x);
        }
    }

    /// Row j of [`Self::backward`]; `next` is row j + 1's solution, then row j's.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn backward_row<const PART: bool, const SCALED: bool>(
        &self,
        next: &mut Vector<D>,
        z: &mut [Vector<D>],
        lo: usize,
        j: usize,
        top: &[Vector<D>],
        top_lo: usize,
        x: &Disjoint<Vector<D>>,
    ) {
        let (below, off, inv) = (&self.factor.below[..], &self.factor.off[..], &self.factor.inv_diag[..]);
        let hi = lo + z.len();
        let i = below[j];
        let zi = if i == NO_ROW {
            Vector::<D>::zeros()
        } else if PART && i >= hi {
            top[i - top_lo]
        } else if i == j + 1 {
            *next
        } else {
            z[i - lo]
        };
        *next = if SCALED {
            // yⱼ/Lⱼⱼ − (Lᵢⱼ/Lⱼⱼ)·xᵢ: the first term does not wait for xᵢ (0 for no entry).
            z[j - lo] * inv[j] - zi * self.scaled[j]
        } else {
            // The general solve's accumulation, 0 + Lᵢⱼ·xᵢ (kept for its signs of zero).
            let mut acc = Vector::<D>::zeros();
            if i != NO_ROW {
                acc += zi * off[j];
            }
            (z[j - lo] - acc) * inv[j]
        };
        z[j - lo] = *next;
        // SAFETY: a row is one node's, and the parts at once write their own rows'.
        unsafe { x.set(self.node[j] as usize, *next) };
    }
}

/// Two indices: (node, row) in [`GlobalStep::rows`], (row of i, row of j) in [`GlobalStep::ends`].
type Pair = (usize, usize);

/// The row of a pinned spring end in [`GlobalStep::ends`]: none.
const PINNED: usize = usize::MAX;

/// [`GlobalStep::rows`] and [`GlobalStep::ends`] of `scene` on its factored `system`.
fn layout<const D: usize>(scene: &Scene<D>, system: &SparseCholesky) -> (Vec<Pair>, Vec<Pair>) {
    let rows = scene.free_nodes().iter().enumerate().map(|(f, &n)| (n, system.position(f))).collect();
    let end = |n: usize| scene.free_index(n).map_or(PINNED, |f| system.position(f));
    (rows, scene.springs().iter().map(|s| (end(s.i), end(s.j))).collect())
}

impl<const D: usize> GlobalStep<D> {
    /// Assembles and factors `M + dt²·Σ wₛ AₛAₛᵀ` for `scene`, one weight per spring.
    pub(crate) fn new(scene: &Scene<D>, dt: f64, weights: &[f64], context: &'static str) -> Result<Self, Error> {
        Self::with_mass_scale(scene, dt, weights, 1.0, context)
    }

    /// [`GlobalStep::new`] with the mass block scaled: `mass_scale·M + dt²·Σ wₛ AₛAₛᵀ`
    /// (the (1 + α·dt)·M of Rayleigh mass damping; 1 leaves every bit of `new`).
    pub(crate) fn with_mass_scale(
        scene: &Scene<D>,
        dt: f64,
        weights: &[f64],
        mass_scale: f64,
        context: &'static str,
    ) -> Result<Self, Error> {
        let (mut system, slots) = BlockSlots::build(scene, 1, D);
        let dt2 = dt * dt;
        let nf = scene.free_nodes().len();
        let mut pinned_rhs = vec![Vector::<D>::zeros(); nf];
        let values = system.values_mut();
        for (f, &n) in scene.free_nodes().iter().enumerate() {
            slots.add_diagonal(values, f, |_, _| scene.mass(n) * mass_scale);
        }
        for (k, s) in scene.springs().iter().enumerate() {
            let w = dt2 * weights[k];
            let (fi, fj) = (scene.free_index(s.i), scene.free_index(s.j));
            for f in [fi, fj].into_iter().flatten() {
                slots.add_diagonal(values, f, |_, _| w);
            }
            slots.add_off_diagonal(values, k, |_, _| -w);
            match (fi, fj) {
                (Some(f), None) => pinned_rhs[f] += scene.nodes()[s.j].position * w,
                (None, Some(f)) => pinned_rhs[f] += scene.nodes()[s.i].position * w,
                _ => {}
            }
        }
        system.factorize(context)?;
        let gather = crate::parallel::is_large(scene.len()).then(|| NodeSprings::new(scene));
        let (rows, mut ends) = layout(scene, &system);
        if gather.is_some() {
            ends = Vec::new();
        }
        let dt2_weight: Vec<f64> = weights.iter().map(|w| w * dt2).collect();
        let rope = RopeSolve::of(scene, &system, &rows, &pinned_rhs, &dt2_weight);
        Ok(Self { system, pinned_rhs, dt2_weight, rhs: vec![0.0; nf * D], gather, rows, ends, rope })
    }

    /// Solves for the free nodes of `x` given the inertial prediction `y` and one target
    /// vector per spring; pinned entries of `x` are left untouched.
    pub(crate) fn solve(&mut self, scene: &Scene<D>, y: &[Vector<D>], targets: &[Vector<D>], x: &mut [Vector<D>]) {
        let nf = scene.free_nodes().len();
        // A rope takes the fused solve on any number of threads: its substitutions are one
        // dependency chain per coordinate, which a second thread cannot shorten, and the
        // large-scene path's parallel gather and column-parallel solve on two threads were
        // slower than the fused solve on one (docs/performance.md). The same bits on any
        // number of threads (and the general path's below SCALED_MIN_ROWS rows).
        if let Some(rope) = &mut self.rope {
            rope.solve(y, targets, x);
            return;
        }
        if let Some(gather) = self.gather.take() {
            self.solve_large(scene, y, targets, x, &gather);
            self.gather = Some(gather);
            return;
        }
        // Assembled in the factor's row order; the additions are the scatter's, in
        // spring order, whatever the rows.
        let rhs = &mut self.rhs;
        for (&(n, r), pinned) in self.rows.iter().zip(&self.pinned_rhs) {
            let b = y[n] * scene.mass(n) + pinned;
            for a in 0..D {
                rhs[a * nf + r] = b[a];
            }
        }
        for ((&(ri, rj), t), w) in self.ends.iter().zip(targets).zip(&self.dt2_weight) {
            let t = t * *w;
            if ri != PINNED {
                for a in 0..D {
                    rhs[a * nf + ri] += t[a];
                }
            }
            if rj != PINNED {
                for a in 0..D {
                    rhs[a * nf + rj] -= t[a];
                }
            }
        }
        self.system.solve_permuted_in_place(rhs, D);
        for &(n, r) in &self.rows {
            for a in 0..D {
                x[n][a] = rhs[a * nf + r];
            }
        }
    }
}

impl<const D: usize> GlobalStep<D> {
    /// [`GlobalStep::solve`] for large scenes: the right-hand side gathered per free node
    /// in parallel (each node adds its springs' targets in ascending spring order, the
    /// additions of the serial scatter, so the same bits), the triangular solves serial.
    fn solve_large(
        &mut self,
        scene: &Scene<D>,
        y: &[Vector<D>],
        targets: &[Vector<D>],
        x: &mut [Vector<D>],
        springs: &NodeSprings,
    ) {
        use rayon::prelude::*;
        let nf = scene.free_nodes().len();
        let (pinned_rhs, w) = (&self.pinned_rhs, &self.dt2_weight);
        // Gathered straight into the factor's row order, as the small path assembles.
        let rows = &self.rows;
        let rhs = Disjoint::new(&mut self.rhs);
        crate::cpu::parallel(|clock| {
            rows.par_iter().enumerate().with_min_len(MIN_TASK_LEN).for_each_init(
                || clock.clock(),
                |_, (f, &(n, r))| {
                    let mut b = y[n] * scene.mass(n) + pinned_rhs[f];
                    for &(k, is_i) in springs.of(n) {
                        // Springs to a pinned node count at their free end only, as in the scatter.
                        let t = targets[k] * w[k];
                        if is_i {
                            b += t;
                        } else {
                            b -= t;
                        }
                    }
                    for a in 0..D {
                        // SAFETY: entry a·nf + r belongs to free node f alone (rows are a
                        // permutation of the free nodes).
                        unsafe { rhs.set(a * nf + r, b[a]) };
                    }
                },
            )
        });
        self.system.solve_permuted_in_place(&mut self.rhs, D);
        let (rows, rhs) = (&self.rows, &self.rhs);
        let out = Disjoint::new(x);
        crate::cpu::parallel(|t| {
            rows.par_iter().with_min_len(MIN_TASK_LEN).for_each_init(
                || t.clock(),
                |_, &(n, r)| {
                    let mut v = Vector::<D>::zeros();
                    for a in 0..D {
                        v[a] = rhs[a * nf + r];
                    }
                    // SAFETY: free nodes are distinct, so node n is written by this task only.
                    unsafe { out.set(n, v) };
                },
            )
        });
    }
}

/// A scene's damping (docs/damping.md) in the constant global matrix of the local/global
/// methods, so that their fixed point is the damped backward-Euler step
/// `M(x − y)/dt² + ∇E(x) + C(x)(x − xₙ)/dt = 0` (C held at the step's end, as
/// backward Euler holds it), with `C(x) = α·M + Σₛ AₛBₛ(x)Aₛᵀ` and
/// `Bₛ = cₛn̂n̂ᵀ + β·Hₛ(x)` ([`damping_block`]).
///
/// Derivation (times dt²): `(1 + α·dt)·M·x − M·(y + α·dt·xₙ) + dt²·∇E + dt·Σₛ Aₛ Bₛ Δₛ = 0`,
/// Δₛ = Aₛᵀ(x − xₙ). Rayleigh α enters exactly, as the mass scale 1 + α·dt and the point
/// ŷ = y + α·dt·xₙ. Bₛ depends on x, but it is bounded by bₛ·I, bₛ = cₛ + β·kₛ (its
/// eigenvalues are bₛ along the spring and β·kₛ·max(1 − l₀/l, 0) ≤ bₛ across): the
/// constant part bₛ·I goes into the matrix (weight wₛ + bₛ/dt) and the remainder
/// (bₛI − Bₛ)Δₛ, PSD, is lagged at the current iterate — a splitting like the one the
/// local/global iteration itself is, which converges because the lagged part is bounded
/// by the part in the matrix. With ŝ = Aₛᵀx the spring vector, the damping's target is
/// `eₛ = ŝ − BₛΔₛ/bₛ` (at a fixed point `bₛ(ŝ − eₛ) = BₛΔₛ`, the damping force), and the
/// global step's target is the weighted mean `(wₛtₛ + (bₛ/dt)eₛ)/(wₛ + bₛ/dt)`.
///
/// The constant β·kₛ·I part is the "Laplacian damping" of Li, Liu, Kavan 2018 (Laplacian
/// damping for projective dynamics, VRIPHYS): damping through PD's constant matrix. Used
/// alone it damps a spring's transverse motion with the full β·k instead of K(x)'s
/// β·k·(1 − l₀/l), which on the hanging rope over-damps the swinging modes many times
/// over; the lagged remainder corrects it to the scene's C(x).
pub(crate) struct GlobalDamping<const D: usize> {
    rayleigh: Rayleigh,
    dt: f64,
    /// α·dt.
    alpha_dt: f64,
    /// wₛ (elastic or ADMM weight) per spring.
    weight: Vec<f64>,
    /// bₛ/dt per spring.
    rate: Vec<f64>,
    /// wₛ + bₛ/dt per spring: the global matrix's weights.
    total: Vec<f64>,
    /// xₙ, the positions at the start of the step.
    xn: Vec<Vector<D>>,
    /// ŷ = y + α·dt·xₙ, the global step's inertial point (its right-hand side is M·ŷ).
    pub(crate) y: Vec<Vector<D>>,
    /// The combined targets of the global step.
    pub(crate) targets: Vec<Vector<D>>,
}

impl<const D: usize> GlobalDamping<D> {
    /// The damping terms of `scene` for weights `weights` (None for an undamped scene,
    /// whose global step stays exactly the undamped one).
    pub(crate) fn new(scene: &Scene<D>, dt: f64, weights: &[f64]) -> Option<Self> {
        if !scene.is_damped() {
            return None;
        }
        let rayleigh = scene.rayleigh();
        let rate: Vec<f64> =
            scene.springs().iter().map(|s| (s.damping + rayleigh.stiffness * s.stiffness) / dt).collect();
        let total = weights.iter().zip(&rate).map(|(w, r)| w + r).collect();
        let n = scene.len();
        Some(Self {
            rayleigh,
            dt,
            alpha_dt: rayleigh.mass * dt,
            weight: weights.to_vec(),
            rate,
            total,
            xn: vec![Vector::<D>::zeros(); n],
            y: vec![Vector::<D>::zeros(); n],
            targets: vec![Vector::<D>::zeros(); scene.springs().len()],
        })
    }

    /// 1 + α·dt, the global matrix's mass scale.
    pub(crate) fn mass_scale(&self) -> f64 {
        1.0 + self.alpha_dt
    }

    /// wₛ + bₛ/dt per spring, the global matrix's weights.
    pub(crate) fn weights(&self) -> &[f64] {
        &self.total
    }

    /// Starts a step from positions `xn` with inertial prediction `y`: ŷ = y + α·dt·xₙ.
    pub(crate) fn start(&mut self, y: &[Vector<D>], xn: &[Vector<D>]) {
        self.xn.copy_from_slice(xn);
        for ((out, y), xn) in self.y.iter_mut().zip(y).zip(xn) {
            *out = y + xn * self.alpha_dt;
        }
    }

    /// The global step's targets for the iterate `x` and the method's own targets `t`
    /// (Liu et al.'s d, ADMM's z − ū), into `self.targets`.
    pub(crate) fn combine(&mut self, scene: &Scene<D>, x: &[Vector<D>], t: &[Vector<D>]) {
        let (rayleigh, dt, xn) = (&self.rayleigh, self.dt, &self.xn);
        let (weight, rate, total) = (&self.weight, &self.rate, &self.total);
        let target = |k: usize| {
            let s = &scene.springs()[k];
            if rate[k] == 0.0 {
                return t[k];
            }
            let spring = x[s.i] - x[s.j];
            let delta = spring - (xn[s.i] - xn[s.j]);
            let b = damping_block(s, rayleigh, &x[s.i], &x[s.j]);
            let e = spring - b * delta / (rate[k] * dt);
            (t[k] * weight[k] + e * rate[k]) / total[k]
        };
        if is_large(self.targets.len()) {
            // Each spring writes only its own target: the serial bits on any thread count.
            let targets = &mut self.targets;
            crate::cpu::parallel(|t| {
                targets
                    .par_iter_mut()
                    .enumerate()
                    .with_min_len(MIN_TASK_LEN)
                    .for_each_init(|| t.clock(), |_, (k, o)| *o = target(k))
            });
            return;
        }
        for k in 0..self.targets.len() {
            self.targets[k] = target(k);
        }
    }
}

impl super::InitialGuess {
    /// Writes the first iterate into `x`: the inertial prediction `y`, the previous positions,
    /// or xₙ + dt·vₙ (pinned nodes at xₙ).
    pub(crate) fn first_iterate<const D: usize>(
        self,
        scene: &Scene<D>,
        y: &[Vector<D>],
        current: &crate::State<D>,
        dt: f64,
        x: &mut [Vector<D>],
    ) {
        match self {
            // The methods that start here refuse `adaptive` when built (it needs VBD's
            // previous acceleration); `y` is the nearest of the others.
            Self::Inertial | Self::Adaptive => x.copy_from_slice(y),
            Self::Previous => x.copy_from_slice(&current.positions),
            Self::Extrapolated => {
                for (n, ((x, p), v)) in x.iter_mut().zip(&current.positions).zip(&current.velocities).enumerate() {
                    *x = if scene.is_pinned(n) { *p } else { p + v * dt };
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_parallel_gather_has_the_serial_scatters_bits() {
        let scene: Scene<2> = crate::Rope::with_nodes(crate::parallel::PARALLEL_MIN_ITEMS + 7).build().unwrap();
        let weights: Vec<f64> = scene.springs().iter().map(|s| s.stiffness).collect();
        let mut parallel = GlobalStep::new(&scene, 0.01, &weights, "test").unwrap();
        let mut serial = GlobalStep::new(&scene, 0.01, &weights, "test").unwrap();
        assert!(parallel.gather.is_some());
        // The large-scene path (not a rope's fused solve) against the small-scene scatter.
        (serial.gather, serial.rope, parallel.rope) = (None, None, None);
        serial.ends = layout(&scene, &serial.system).1;
        let y: Vec<Vector<2>> = scene.nodes().iter().map(|n| n.position + Vector::<2>::new(0.0, -1e-3)).collect();
        let targets: Vec<Vector<2>> = (0..scene.springs().len())
            .map(|k| Vector::<2>::new(1e-4 * (k as f64).cos(), 1e-4 * (k as f64).sin()))
            .collect();
        let (mut a, mut b) = (scene.initial_positions(), scene.initial_positions());
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        pool.install(|| parallel.solve(&scene, &y, &targets, &mut a));
        serial.solve(&scene, &y, &targets, &mut b);
        assert!(a.iter().zip(&b).all(|(p, q)| p.iter().zip(q.iter()).all(|(u, v)| u.to_bits() == v.to_bits())));
    }

    /// A rope's fused solve ([`RopeSolve`]) with faer's substitutions gives the general
    /// path's bits, on one and two threads: the small-scene scatter's on the study's 10
    /// nodes, the large-scene gather's on a large rope (each factor has a column whose
    /// entry is not in the next row; the large rope's scaled substitutions switched off).
    #[test]
    fn the_ropes_fused_solve_has_the_general_paths_bits() {
        for nodes in [10, crate::parallel::PARALLEL_MIN_ITEMS + 7] {
            let case = FusedCase::new(nodes);
            let mut fused = case.step();
            let rope = fused.rope.as_mut().expect("a rope's factor is a chain");
            assert!(rope.tables.factor.below.iter().enumerate().any(|(j, &i)| i != NO_ROW && i != j + 1));
            // The large rope is eliminated from both ends: its factor forks (the split paths).
            assert_eq!(rope.tables.factor.split.is_some(), nodes > 10, "{nodes} nodes");
            assert_eq!(
                rope.tables.scaled.is_empty(),
                rope.tables.factor.below.len() < SCALED_MIN_ROWS,
                "{nodes} nodes"
            );
            rope.tables.scaled = Vec::new();
            let mut general = case.step();
            general.rope = None;
            let expected = case.solve(&mut general, 1);
            for threads in [1, 2] {
                assert_eq!(bits(&case.solve(&mut fused, threads)), bits(&expected), "{nodes} nodes, {threads} threads");
            }
            if general.gather.is_some() {
                // The parallel gather and column-parallel solve of a large scene, on two threads.
                assert_eq!(bits(&case.solve(&mut general, 2)), bits(&expected), "{nodes} nodes, the parallel path");
            }
            assert_ne!(bits(&expected), bits(&case.scene.initial_positions()));
        }
    }

    /// A long rope's scaled substitutions ([`SCALED_MIN_ROWS`]) solve the same system as
    /// faer's solve to round-off (1e-12 of the largest coordinate), on a chain in AMD's
    /// order and on a large rope's forked one, with the same bits on one and two threads;
    /// a rope just short of the threshold keeps faer's substitutions.
    #[test]
    fn a_long_ropes_scaled_solve_is_faers_to_round_off() {
        assert!(FusedCase::new(SCALED_MIN_ROWS + 1).step().rope.unwrap().tables.scaled.is_empty());
        for nodes in [SCALED_MIN_ROWS + 2, 1000, crate::parallel::PARALLEL_MIN_ITEMS + 7] {
            let case = FusedCase::new(nodes);
            let mut fused = case.step();
            assert!(!fused.rope.as_ref().unwrap().tables.scaled.is_empty(), "{nodes} nodes");
            let mut general = case.step();
            general.rope = None;
            let expected = case.solve(&mut general, 1);
            let got = case.solve(&mut fused, 1);
            assert_eq!(bits(&case.solve(&mut fused, 2)), bits(&got), "{nodes} nodes, 2 threads");
            let scale = expected.iter().map(|p| p.amax()).fold(0.0, f64::max);
            let error = got.iter().zip(&expected).map(|(a, b)| (a - b).amax()).fold(0.0, f64::max);
            assert!(error <= 1e-12 * scale, "{nodes} nodes: {error} against {scale}");
            assert_ne!(bits(&got), bits(&case.scene.initial_positions()));
        }
    }

    /// A rope, weights and a right-hand side for the fused-solve tests.
    struct FusedCase {
        scene: Scene<2>,
        weights: Vec<f64>,
        y: Vec<Vector<2>>,
        targets: Vec<Vector<2>>,
    }

    impl FusedCase {
        fn new(nodes: usize) -> Self {
            let scene: Scene<2> = crate::Rope::with_nodes(nodes).build().unwrap();
            let weights = scene.springs().iter().map(|s| s.stiffness * 1.5).collect();
            let y = scene.nodes().iter().map(|n| n.position + Vector::<2>::new(0.0, -1e-3)).collect();
            let targets = (0..scene.springs().len())
                .map(|k| Vector::<2>::new(0.1 + 1e-4 * (k as f64).cos(), 1e-4 * (k as f64).sin()))
                .collect();
            Self { scene, weights, y, targets }
        }

        fn step(&self) -> GlobalStep<2> {
            GlobalStep::new(&self.scene, 0.01, &self.weights, "test").unwrap()
        }

        fn solve(&self, step: &mut GlobalStep<2>, threads: usize) -> Vec<Vector<2>> {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut x = self.scene.initial_positions();
            pool.install(|| step.solve(&self.scene, &self.y, &self.targets, &mut x));
            x
        }
    }

    fn bits(v: &[Vector<2>]) -> Vec<u64> {
        v.iter().flat_map(|p| p.iter().map(|u| u.to_bits())).collect()
    }
}
