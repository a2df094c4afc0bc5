//! The block pattern of a scene's sparse systems over its free nodes — one D × D (or
//! 1 × 1) diagonal block per free node, one off-diagonal block per spring between free
//! nodes — the value slots through which the methods assemble into a
//! [`SparseCholesky`] of it ([`BlockSlots`]), and the sizes such systems and their
//! factors take ([`factor_bytes`], [`Footprint`]), which the resource estimates read.

use faer::Par;
use faer::dyn_stack::StackReq;
use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
use nalgebra::SMatrix;

use crate::model::scene::Scene;
use crate::parallel::{Disjoint, for_each_index};
use crate::physics::gather::NodeSprings;
use crate::physics::linsys::{SparseCholesky, analyse};
use crate::physics::ordering::two_ended_order;

/// Bytes a [`SparseCholesky`] of `scene`'s pattern with `block × block` blocks (see
/// [`BlockSlots::build`]) and `max_rhs` right-hand sides holds once built: the matrix
/// values and pattern, the factor's values (the exact count of nonzeros after fill-in,
/// from faer's symbolic analysis, which does no numeric work) and the numeric
/// factorisation's and solve's scratch. The analysis itself needs about as much as the
/// pattern, which [`crate::Limits::integrator_bytes`] covers.
pub fn factor_bytes<const D: usize>(scene: &Scene<D>, block: usize, max_rhs: usize) -> f64 {
    let nf = scene.free_nodes().len();
    let entries = block_entries(scene, block).0;
    let order = two_ended_order(scene, block);
    let (col_ptr, row_idx, symbolic) = analyse(nf * block, &entries, order.as_deref());
    let req = StackReq::any_of(&[
        symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        symbolic.solve_in_place_scratch::<f64>(max_rhs.max(1), Par::Seq),
    ]);
    let int = std::mem::size_of::<usize>();
    // The matrix: pattern and values; the symbolic structure (ordering, supernode row
    // indices) is counted as the pattern's size again plus four integers per column.
    let pattern = 2 * (col_ptr.len() + row_idx.len()) * int + row_idx.len() * 8 + 4 * nf * block * int;
    // A simplicial factor's own solve (linsys's `Simplicial`): L's pattern copied (n + 1 column
    // pointers, one u32 row index per factor entry), 1/Lⱼⱼ, the permutation both ways, the
    // permuted right-hand sides; its own factorisation (`simplicial::UpLooking`): three u32 per
    // entry below the diagonal, one per matrix entry, n + 1 row pointers, the dense row.
    let n = nf * block;
    let own_solve = match symbolic.raw() {
        SymbolicCholeskyRaw::Simplicial(_) => {
            let below = symbolic.len_val().saturating_sub(n);
            (1 + 3 * n) * int
                + symbolic.len_val() * 4
                + (n + n * max_rhs.max(1)) * 8
                + (3 * below + row_idx.len()) * 4
                + (n + 1) * int
                + n * 8
        }
        SymbolicCholeskyRaw::Supernodal(_) => 0,
    };
    (symbolic.len_val() * 8 + req.unaligned_bytes_required() + pattern + own_solve) as f64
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
    /// Per spring, every slot [`Self::add_spring`] adds to, in its order: the lower
    /// triangle of end i's diagonal block, then end j's ([`NO_SLOT`] for a pinned end),
    /// then the off-diagonal block ([`NO_SLOT`] if an end is pinned); `2·t + block²`
    /// slots a spring, t = block·(block + 1)/2. Built only for a matrix assembled every
    /// step ([`Self::with_spring_table`]: Newton's); empty otherwise.
    spring_slots: Vec<u32>,
}

/// No slot: the block of a pinned end.
const NO_SLOT: u32 = u32::MAX;

impl BlockSlots {
    /// Builds the pattern of `scene` with blocks of size `block` (the scene's dimension
    /// for Newton's matrix, 1 for the Laplacian of the local/global methods) and a
    /// Cholesky system for it, eliminated in AMD's order or, on a large rope, from both
    /// ends (`physics/ordering.rs`).
    pub fn build<const D: usize>(scene: &Scene<D>, block: usize, max_rhs: usize) -> (SparseCholesky, Self) {
        let nf = scene.free_nodes().len();
        let (entries, spring_blocks) = block_entries(scene, block);
        let order = two_ended_order(scene, block);
        let (system, slots) = SparseCholesky::with_order(nf * block, &entries, max_rhs, order.as_deref());
        let bb = block * block;
        let this = Self {
            block,
            diagonal: slots[..nf * bb].to_vec(),
            off_diagonal: spring_blocks.iter().map(|s| s.map(|start| slots[start..start + bb].into())).collect(),
            spring_slots: Vec::new(),
        };
        (system, this)
    }

    /// These slots with the per-spring table [`Self::add_spring`] reads (`2·t + block²`
    /// u32 a spring, t = block·(block + 1)/2; [`Footprint::newton_solver_bytes`] counts
    /// it), for a matrix assembled every step. Without it (or if a slot does not fit in
    /// u32), `add_spring` makes the same additions through the block calls.
    pub fn with_spring_table<const D: usize>(mut self, scene: &Scene<D>) -> Self {
        let (b, bb) = (self.block, self.block * self.block);
        let slot = |k: usize| u32::try_from(k).ok().filter(|&k| k != NO_SLOT);
        let mut table = Vec::with_capacity(scene.springs().len() * (b * (b + 1) + bb));
        for (k, s) in scene.springs().iter().enumerate() {
            for end in [s.i, s.j] {
                let f = scene.free_index(end);
                for r in 0..b {
                    for c in 0..=r {
                        table.push(f.map_or(Some(NO_SLOT), |f| slot(self.diagonal[f * bb + r * b + c])));
                    }
                }
            }
            match &self.off_diagonal[k] {
                Some(slots) => table.extend(slots.iter().map(|&k| slot(k))),
                None => table.extend(std::iter::repeat_n(Some(NO_SLOT), bb)),
            }
        }
        if let Some(table) = table.into_iter().collect::<Option<Vec<u32>>>() {
            self.spring_slots = table;
        }
        self
    }

    /// Adds spring `spring` of `scene`'s Hessian block `h` (D = the block size) to the matrix: `h`
    /// to both ends' diagonal blocks and −`h` to their off-diagonal block — the additions
    /// of [`Self::add_diagonal`] on end i, then on end j (free ends only), then
    /// [`Self::add_off_diagonal`], in their order (so the same bits), through one table.
    #[inline]
    pub fn add_spring<const D: usize>(
        &self,
        values: &mut [f64],
        scene: &Scene<D>,
        spring: usize,
        h: &SMatrix<f64, D, D>,
    ) {
        assert_eq!(self.block, D, "block size");
        if self.spring_slots.is_empty() {
            return self.add_spring_by_blocks(values, scene, spring, h);
        }
        let t = D * (D + 1) / 2;
        let stride = 2 * t + D * D;
        let slots = &self.spring_slots[spring * stride..(spring + 1) * stride];
        for end in 0..2 {
            let ends = &slots[end * t..(end + 1) * t];
            if ends[0] == NO_SLOT {
                continue;
            }
            let mut k = 0;
            for r in 0..D {
                for c in 0..=r {
                    values[ends[k] as usize] += h[(r, c)];
                    k += 1;
                }
            }
        }
        let off = &slots[2 * t..];
        if off[0] != NO_SLOT {
            for r in 0..D {
                for c in 0..D {
                    values[off[r * D + c] as usize] += -h[(r, c)];
                }
            }
        }
    }

    /// [`Self::add_spring`] without its table: the three block calls.
    fn add_spring_by_blocks<const D: usize>(
        &self,
        values: &mut [f64],
        scene: &Scene<D>,
        spring: usize,
        h: &SMatrix<f64, D, D>,
    ) {
        let s = &scene.springs()[spring];
        for f in [s.i, s.j].into_iter().filter_map(|end| scene.free_index(end)) {
            self.add_diagonal(values, f, |r, c| h[(r, c)]);
        }
        self.add_off_diagonal(values, spring, |r, c| -h[(r, c)]);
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

impl BlockSlots {
    /// Writes the whole matrix into `values` — each free node's `mass(node)·I` diagonal
    /// block plus, for each spring k, `blocks[k]` on its free ends' diagonal blocks and
    /// −`blocks[k]` on its off-diagonal block — in parallel, each entry computed where it
    /// is stored: a diagonal entry starts from 0, adds its node's mass (0 off the
    /// diagonal), then its node's springs' entries in ascending spring order (`springs`);
    /// an off-diagonal block is its spring's alone (scenes have no two springs between the
    /// same nodes). Those are the additions, in their order per entry, of the serial
    /// assembly (values zeroed, [`Self::add_diagonal`] of the masses, [`Self::add_spring`]
    /// in spring order), so the same bits (tested); every stored entry is written.
    pub(crate) fn assemble_gathered<const D: usize>(
        &self,
        values: &mut [f64],
        scene: &Scene<D>,
        springs: &NodeSprings,
        blocks: &[SMatrix<f64, D, D>],
    ) {
        assert!(self.block == D && blocks.len() == scene.springs().len());
        let bb = D * D;
        let values = Disjoint::new(values);
        let free = scene.free_nodes();
        for_each_index(free.len(), true, |f| {
            let n = free[f];
            let mass = scene.mass(n);
            for r in 0..D {
                for c in 0..=r {
                    let mut v = 0.0;
                    v += if r == c { mass } else { 0.0 };
                    for &(k, _) in springs.of(n) {
                        v += blocks[k][(r, c)];
                    }
                    // SAFETY: node f's diagonal block is its own.
                    unsafe { values.set(self.diagonal[f * bb + r * D + c], v) };
                }
            }
        });
        for_each_index(blocks.len(), true, |k| {
            let (Some(slots), h) = (&self.off_diagonal[k], &blocks[k]) else { return };
            for r in 0..D {
                for c in 0..D {
                    // SAFETY: a spring's off-diagonal block is its own (no two springs
                    // join the same nodes).
                    unsafe { values.set(slots[r * D + c], 0.0 + -h[(r, c)]) };
                }
            }
        });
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

    /// Bytes of Newton's D × D-block system over the free nodes and its factor (the
    /// exact equilibrium's; backward Euler's with [`Self::newton_solver_bytes`]).
    pub fn newton_factor_bytes(&self) -> f64 {
        *self.newton.get_or_init(|| factor_bytes(self.scene, D, 1))
    }

    /// [`Self::newton_factor_bytes`] and what the Newton solver of the implicit methods
    /// adds to it: its per-spring slot table ([`BlockSlots::with_spring_table`]) and, on
    /// large scenes, its per-spring Hessian blocks (the parallel assembly's).
    pub fn newton_solver_bytes(&self) -> f64 {
        let springs = self.scene.springs().len();
        let blocks = if crate::parallel::is_large(springs) { springs * D * D * 8 } else { 0 };
        let table = springs * (D * (D + 1) + D * D) * 4;
        self.newton_factor_bytes() + (table + blocks) as f64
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

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// [`BlockSlots::add_spring`] makes the additions of `add_diagonal` on each free end and
    /// then `add_off_diagonal`, bit for bit, with its table and without: on a pinned cloth
    /// (springs with one and with no pinned end) with blocks that are not symmetric (so
    /// that a transposed or swapped slot shows) and values that do not commute.
    #[test]
    fn add_spring_is_the_three_block_additions() {
        let cloth = crate::Cloth { nx: 5, ny: 4, ..Default::default() }.build().unwrap();
        let (mut a, untabled) = BlockSlots::build(&cloth, 3, 1);
        let slots = untabled.clone().with_spring_table(&cloth);
        assert!(!slots.spring_slots.is_empty() && untabled.spring_slots.is_empty());
        let (mut b, _) = BlockSlots::build(&cloth, 3, 1);
        let (mut c, _) = BlockSlots::build(&cloth, 3, 1);
        let pinned =
            cloth.springs().iter().filter(|s| cloth.free_index(s.i).is_none() || cloth.free_index(s.j).is_none());
        assert!(pinned.count() > 0, "springs with a pinned end");
        let block = |k: usize| SMatrix::<f64, 3, 3>::from_fn(|r, c| 1.0 / (3.0 + (7 * k + 3 * r + c) as f64));
        for pass in 0..2 {
            for k in 0..cloth.springs().len() {
                let h = block(k + pass);
                slots.add_spring(a.values_mut(), &cloth, k, &h);
                untabled.add_spring(c.values_mut(), &cloth, k, &h);
                let s = &cloth.springs()[k];
                for end in [s.i, s.j] {
                    if let Some(f) = cloth.free_index(end) {
                        slots.add_diagonal(b.values_mut(), f, |r, c| h[(r, c)]);
                    }
                }
                slots.add_off_diagonal(b.values_mut(), k, |r, c| -h[(r, c)]);
            }
        }
        let (a, b, c) = (bits(a.values_mut()), bits(b.values_mut()), bits(c.values_mut()));
        assert!(a.iter().any(|&v| v != 0), "something was added");
        assert_eq!(a, b, "with the table");
        assert_eq!(c, b, "without");
    }

    /// [`BlockSlots::assemble_gathered`] writes the serial assembly's bits (zeroed values,
    /// the masses, [`BlockSlots::add_spring`] in spring order) into every stored entry,
    /// whatever was there, on one and two threads: a pinned cloth (springs with a pinned
    /// end), blocks that are not symmetric, values that do not commute.
    #[test]
    fn the_gathered_assembly_is_the_serial_one() {
        let cloth = crate::Cloth { nx: 6, ny: 5, ..Default::default() }.build().unwrap();
        let (mut serial, slots) = BlockSlots::build(&cloth, 3, 1);
        let slots = slots.with_spring_table(&cloth);
        let blocks: Vec<SMatrix<f64, 3, 3>> = (0..cloth.springs().len())
            .map(|k| SMatrix::from_fn(|r, c| 1.0 / (3.0 + (7 * k + 3 * r + c) as f64) - 0.1))
            .collect();
        let values = serial.values_mut();
        values.fill(0.0);
        for (f, &n) in cloth.free_nodes().iter().enumerate() {
            let m = cloth.mass(n);
            slots.add_diagonal(values, f, |a, b| if a == b { m } else { 0.0 });
        }
        for (k, h) in blocks.iter().enumerate() {
            slots.add_spring(values, &cloth, k, h);
        }
        let expected = bits(values);
        let springs = NodeSprings::new(&cloth);
        for threads in [1, 2] {
            let (mut gathered, _) = BlockSlots::build(&cloth, 3, 1);
            gathered.values_mut().fill(f64::NAN);
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| slots.assemble_gathered(gathered.values_mut(), &cloth, &springs, &blocks));
            assert_eq!(bits(gathered.values_mut()), expected, "{threads} threads");
        }
    }
}
