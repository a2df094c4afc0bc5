//! Energies of a scene: springs (value, gradient, Hessian block with the PSD projection
//! Newton needs), gravity potential and kinetic energy; and the damping force
//! f_d = −C(x)·v of the scene's dashpots and Rayleigh damping, with its matrix C(x) for
//! Newton (docs/damping.md).
//!
//! The sums and maxima over springs or nodes that methods evaluate every step run in
//! parallel on scenes of at least [`crate::parallel::PARALLEL_MIN_ITEMS`] items, with fixed
//! chunks summed in order so that the result is the same on any number of threads;
//! smaller scenes run the serial loops unchanged.

use nalgebra::SMatrix;

use rayon::prelude::*;

use crate::model::scene::{Rayleigh, Scene, Spring, Vector};
use crate::parallel::{SUM_CHUNKS, chunk, deterministic_sum, is_large, parallel_max};
use crate::physics::blocks::BlockSlots;

// The node-to-spring tables and the parallel gather live in `gather`; re-exported here,
// beside the spring terms they sum, so the methods' paths stay `energy::…`.
pub(crate) use super::gather::{NodeSprings, SpringGather, SpringNeighbours};

/// Energy, gradient and Hessian block of one spring at given endpoint positions.
#[derive(Debug, Clone, Copy)]
pub struct SpringTerms<const D: usize> {
    /// ½·k·(l − l₀)² (J).
    pub energy: f64,
    /// ∂E/∂xᵢ (N); the gradient with respect to xⱼ is its negative.
    pub gradient: Vector<D>,
    /// Current length l (m).
    pub length: f64,
}

/// Energy and gradient of `spring` with endpoints `xi`, `xj`.
#[inline]
pub fn spring_terms<const D: usize>(spring: &Spring, xi: &Vector<D>, xj: &Vector<D>) -> SpringTerms<D> {
    let d = xi - xj;
    let l = d.norm();
    let c = l - spring.rest_length;
    // A spring of zero length has no direction; its force is taken as zero (measure-zero case).
    let gradient = if l > 0.0 { d * (spring.stiffness * c / l) } else { Vector::<D>::zeros() };
    SpringTerms { energy: 0.5 * spring.stiffness * c * c, gradient, length: l }
}

/// Hessian block H of a spring, ∂²E/∂xᵢ² (the full 2-node Hessian is [[H, −H], [−H, H]]):
/// `H = k·(n nᵀ + (1 − l₀/l)·(I − n nᵀ))`. With `project`, the transverse factor
/// (1 − l₀/l) is clamped at 0 — exactly the PSD projection of the block — so that a
/// compressed spring never makes Newton's matrix indefinite.
#[inline]
pub fn spring_hessian<const D: usize>(
    spring: &Spring,
    xi: &Vector<D>,
    xj: &Vector<D>,
    project: bool,
) -> SMatrix<f64, D, D> {
    let d = xi - xj;
    let l = d.norm();
    if l == 0.0 {
        return SMatrix::<f64, D, D>::zeros();
    }
    let n = d / l;
    let nnt = n * n.transpose();
    let mut transverse = 1.0 - spring.rest_length / l;
    if project {
        transverse = transverse.max(0.0);
    }
    (nnt + (SMatrix::<f64, D, D>::identity() - nnt) * transverse) * spring.stiffness
}

/// The gradient ∂E/∂xᵢ of [`spring_terms`] and the block of [`spring_hessian`] together,
/// from one length and one reciprocal 1/l (the two functions divide by l four or five
/// times): VBD's vertex update needs both for every spring of every vertex, and its
/// chain per spring is then one square root and one division. Agrees with the two
/// functions to a few ulps (the products by 1/l round differently from the quotients).
#[inline]
pub fn spring_gradient_hessian<const D: usize>(
    stiffness: f64,
    rest_length: f64,
    xi: &Vector<D>,
    xj: &Vector<D>,
    project: bool,
) -> (Vector<D>, SMatrix<f64, D, D>) {
    let d = xi - xj;
    let l = d.norm();
    if l == 0.0 {
        return (Vector::<D>::zeros(), SMatrix::<f64, D, D>::zeros());
    }
    let inv_l = 1.0 / l;
    let k = stiffness;
    let gradient = d * (k * (l - rest_length) * inv_l);
    let n = d * inv_l;
    let mut transverse = 1.0 - rest_length * inv_l;
    if project {
        transverse = transverse.max(0.0);
    }
    // k·(n nᵀ + t·(I − n nᵀ)) = k·((1 − t)·n nᵀ + t·I).
    let mut h = n * n.transpose() * (k * (1.0 - transverse));
    for a in 0..D {
        h[(a, a)] += k * transverse;
    }
    (gradient, h)
}

/// Total elastic energy of all springs (J).
pub fn elastic_energy<const D: usize>(scene: &Scene<D>, x: &[Vector<D>]) -> f64 {
    let springs = scene.springs();
    if is_large(springs.len()) {
        return deterministic_sum(springs.len(), |r| {
            springs[r].iter().map(|s| spring_terms(s, &x[s.i], &x[s.j]).energy).sum()
        });
    }
    springs.iter().map(|s| spring_terms(s, &x[s.i], &x[s.j]).energy).sum()
}

/// The incremental potential of a backward-Euler step,
/// `Φ(x) = Σᵢ free ½mᵢ|xᵢ − yᵢ|²/dt² + E(x)` (J), whose minimiser is the step's positions
/// (Liu et al. 2013 eq. 7; Chen et al. 2024 eq. 2); `y` is the inertial prediction
/// `xₙ + dt·vₙ + dt²·g`, so gravity is in the first term.
pub fn incremental_potential<const D: usize>(scene: &Scene<D>, y: &[Vector<D>], dt: f64, x: &[Vector<D>]) -> f64 {
    let free = scene.free_nodes();
    let term = |&n: &usize| 0.5 * scene.mass(n) * (x[n] - y[n]).norm_squared();
    let inertia: f64 = if is_large(free.len()) {
        deterministic_sum(free.len(), |r| free[r].iter().map(term).sum())
    } else {
        free.iter().map(term).sum()
    };
    inertia / (dt * dt) + elastic_energy(scene, x)
}

/// Gravity potential −Σ mᵢ g·xᵢ over all nodes (J), zero at the origin.
pub fn gravity_energy<const D: usize>(scene: &Scene<D>, x: &[Vector<D>]) -> f64 {
    let g = scene.gravity();
    let nodes = scene.nodes();
    if is_large(nodes.len()) {
        return deterministic_sum(nodes.len(), |r| {
            nodes[r.clone()].iter().zip(&x[r]).map(|(n, xi)| -n.mass * g.dot(xi)).sum()
        });
    }
    nodes.iter().zip(x).map(|(n, xi)| -n.mass * g.dot(xi)).sum()
}

/// Kinetic energy ½ Σ mᵢ |vᵢ|² (J).
pub fn kinetic_energy<const D: usize>(scene: &Scene<D>, v: &[Vector<D>]) -> f64 {
    let nodes = scene.nodes();
    if is_large(nodes.len()) {
        return deterministic_sum(nodes.len(), |r| {
            nodes[r.clone()].iter().zip(&v[r]).map(|(n, vi)| 0.5 * n.mass * vi.norm_squared()).sum()
        });
    }
    nodes.iter().zip(v).map(|(n, vi)| 0.5 * n.mass * vi.norm_squared()).sum()
}

/// Writes ∇E_elastic(x) into `out` (N), one vector per node (pinned nodes included).
pub fn elastic_gradient<const D: usize>(scene: &Scene<D>, x: &[Vector<D>], out: &mut [Vector<D>]) {
    out.fill(Vector::<D>::zeros());
    for s in scene.springs() {
        let t = spring_terms(s, &x[s.i], &x[s.j]);
        out[s.i] += t.gradient;
        out[s.j] -= t.gradient;
    }
}

/// What a force pass over the springs measures of its positions on the way, so that the
/// run loop need not pass over the springs again (see
/// [`crate::method::Integrator::measure_input`]): each field has exactly the bits of the
/// function that measures it alone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringSums {
    /// Elastic energy (J), the bits of [`elastic_energy`].
    pub elastic_j: f64,
    /// Largest stretch |l − l₀| (m), the bits of [`max_stretch`].
    pub max_stretch_m: f64,
}

/// [`elastic_gradient`] that also returns the [`SpringSums`] of `x`: the lengths it computes
/// anyway give the energy and the stretch. The energy is summed as [`elastic_energy`] sums
/// it: in spring order from −0.0 (as `Iterator::sum` does), on a large scene per fixed
/// chunk of `parallel::deterministic_sum` and then the chunks in order — so one serial pass
/// has the bits of the parallel measuring gather too (`gather::SpringGather`, which calls
/// this on one thread).
pub fn elastic_gradient_measuring<const D: usize>(
    scene: &Scene<D>,
    x: &[Vector<D>],
    out: &mut [Vector<D>],
) -> SpringSums {
    out.fill(Vector::<D>::zeros());
    let springs = scene.springs();
    let chunks = if is_large(springs.len()) { SUM_CHUNKS } else { 1 };
    let mut partials = [0.0f64; SUM_CHUNKS];
    let mut max_stretch_m = 0.0;
    for (c, partial) in partials[..chunks].iter_mut().enumerate() {
        let range = if chunks == 1 { 0..springs.len() } else { chunk(springs.len(), c) };
        let mut energy = -0.0;
        for s in &springs[range] {
            let t = spring_terms(s, &x[s.i], &x[s.j]);
            out[s.i] += t.gradient;
            out[s.j] -= t.gradient;
            energy += t.energy;
            max_stretch_m = larger((t.length - s.rest_length).abs(), max_stretch_m);
        }
        *partial = energy;
    }
    let elastic_j = if chunks == 1 { partials[0] } else { partials.iter().sum() };
    SpringSums { elastic_j, max_stretch_m }
}

/// The damping matrix block B of one spring (N·s/m): the spring's share of C(x) is
/// [[B, −B], [−B, B]] over its two ends, with `B = c·n̂n̂ᵀ + β·H(x)`, c the spring's
/// dashpot, β the scene's Rayleigh stiffness coefficient and H the spring's Hessian block
/// with the PSD projection ([`spring_hessian`] with `project`). Zero-length springs have no
/// direction: their dashpot part is zero (as their force is).
#[inline]
pub fn damping_block<const D: usize>(
    spring: &Spring,
    rayleigh: &Rayleigh,
    xi: &Vector<D>,
    xj: &Vector<D>,
) -> SMatrix<f64, D, D> {
    let mut b = SMatrix::<f64, D, D>::zeros();
    if spring.damping != 0.0 {
        let d = xi - xj;
        let l = d.norm();
        if l > 0.0 {
            let n = d / l;
            b += n * n.transpose() * spring.damping;
        }
    }
    if rayleigh.stiffness != 0.0 {
        b += spring_hessian(spring, xi, xj, true) * rayleigh.stiffness;
    }
    b
}

/// Adds the damping force −C(x)·v (dashpots and Rayleigh) to `f` (N), one vector per node;
/// pinned nodes' entries are left unchanged (their motion is prescribed).
/// `C(x) = α·M + Σₛ [[Bₛ, −Bₛ], [−Bₛ, Bₛ]]` with Bₛ from [`damping_block`]: on node i of a
/// spring the force is −Bₛ·(vᵢ − vⱼ), so the dashpot term is −c·((vᵢ − vⱼ)·n̂)·n̂ and the
/// Rayleigh term is −α·mᵢ·vᵢ − β·(K(x)·v)ᵢ. Does nothing on an undamped scene.
pub fn add_damping_force<const D: usize>(scene: &Scene<D>, x: &[Vector<D>], v: &[Vector<D>], f: &mut [Vector<D>]) {
    let rayleigh = scene.rayleigh();
    if rayleigh.mass != 0.0 {
        for &n in scene.free_nodes() {
            f[n] -= v[n] * (rayleigh.mass * scene.mass(n));
        }
    }
    if rayleigh.stiffness == 0.0 && !scene.has_dashpots() {
        return;
    }
    for s in scene.springs() {
        if s.damping == 0.0 && rayleigh.stiffness == 0.0 {
            continue;
        }
        let force = -(damping_block(s, &rayleigh, &x[s.i], &x[s.j]) * (v[s.i] - v[s.j]));
        if !scene.is_pinned(s.i) {
            f[s.i] += force;
        }
        if !scene.is_pinned(s.j) {
            f[s.j] -= force;
        }
    }
}

/// The dissipated power vᵀC(x)v (W), ≥ 0: the rate at which the damping force removes
/// mechanical energy (over free nodes; pinned nodes are at rest).
pub fn damping_power<const D: usize>(scene: &Scene<D>, x: &[Vector<D>], v: &[Vector<D>]) -> f64 {
    let rayleigh = scene.rayleigh();
    let mut p: f64 = scene.free_nodes().iter().map(|&n| rayleigh.mass * scene.mass(n) * v[n].norm_squared()).sum();
    if rayleigh.stiffness != 0.0 || scene.has_dashpots() {
        for s in scene.springs() {
            let mut vi = v[s.i];
            let mut vj = v[s.j];
            if scene.is_pinned(s.i) {
                vi = Vector::<D>::zeros();
            }
            if scene.is_pinned(s.j) {
                vj = Vector::<D>::zeros();
            }
            let dv = vi - vj;
            p += dv.dot(&(damping_block(s, &rayleigh, &x[s.i], &x[s.j]) * dv));
        }
    }
    p
}

/// Adds `scale`·C(x) to a matrix over the free coordinates with the pattern of
/// [`BlockSlots`] (block size D, the pattern backward Euler's Newton matrix uses):
/// `scale·α·mᵢ·I` on each free node's diagonal block, and per spring `scale·B` on the
/// diagonal blocks of its free ends and `−scale·B` on its off-diagonal block (B from
/// [`damping_block`]; rows and columns of pinned nodes are eliminated, as everywhere).
/// An implicit method whose residual holds `dt²·f_d` with `v = (x − xₙ)/dt` adds it with
/// `scale = dt` to linearise the damping force (C held at the iterate; the ∂C/∂x·v term is
/// the caller's choice to drop, see docs/damping.md). Does nothing on an undamped scene.
pub fn add_damping_matrix<const D: usize>(
    scene: &Scene<D>,
    x: &[Vector<D>],
    scale: f64,
    slots: &BlockSlots,
    values: &mut [f64],
) {
    let rayleigh = scene.rayleigh();
    if rayleigh.mass != 0.0 {
        for (f, &n) in scene.free_nodes().iter().enumerate() {
            let a = scale * rayleigh.mass * scene.mass(n);
            slots.add_diagonal(values, f, |r, c| if r == c { a } else { 0.0 });
        }
    }
    if rayleigh.stiffness == 0.0 && !scene.has_dashpots() {
        return;
    }
    for (k, s) in scene.springs().iter().enumerate() {
        if s.damping == 0.0 && rayleigh.stiffness == 0.0 {
            continue;
        }
        let b = damping_block(s, &rayleigh, &x[s.i], &x[s.j]) * scale;
        for end in [s.i, s.j] {
            if let Some(f) = scene.free_index(end) {
                slots.add_diagonal(values, f, |r, c| b[(r, c)]);
            }
        }
        slots.add_off_diagonal(values, k, |r, c| -b[(r, c)]);
    }
}

/// Largest spring strain violation max |l − l₀| (m): how far the springs are from
/// their rest lengths, the "constraint violation" of every step report.
pub fn max_stretch<const D: usize>(scene: &Scene<D>, x: &[Vector<D>]) -> f64 {
    let springs = scene.springs();
    let stretch = |s: &Spring| ((x[s.i] - x[s.j]).norm() - s.rest_length).abs();
    if is_large(springs.len()) {
        return parallel_max(springs.len(), |k| stretch(&springs[k]));
    }
    springs.iter().map(stretch).fold(0.0, |m, s| larger(s, m))
}

/// [`elastic_energy`] and [`max_stretch`] of `x` in one pass over the springs, each with
/// the bits of the function alone (the energy's terms in spring order from −0.0, on a
/// large scene in the fixed chunks of `parallel::deterministic_sum`, then the chunks in
/// order; the maximum whatever the order). A step's report measures its output's stretch
/// anyway (a square root a spring), and the run loop's check then reads the energy from
/// it ([`crate::method::Integrator::output_elastic`]) instead of passing over the springs
/// again.
pub fn spring_sums<const D: usize>(scene: &Scene<D>, x: &[Vector<D>]) -> SpringSums {
    let springs = scene.springs();
    let part = |r: std::ops::Range<usize>| {
        let (mut energy, mut stretch) = (-0.0, 0.0);
        for s in &springs[r] {
            // spring_terms' c and energy, and max_stretch's |c|.
            let c = (x[s.i] - x[s.j]).norm() - s.rest_length;
            energy += 0.5 * s.stiffness * c * c;
            stretch = larger(c.abs(), stretch);
        }
        (energy, stretch)
    };
    if !is_large(springs.len()) {
        let (elastic_j, max_stretch_m) = part(0..springs.len());
        return SpringSums { elastic_j, max_stretch_m };
    }
    let mut partials = [(0.0f64, 0.0f64); SUM_CHUNKS];
    crate::cpu::parallel(|t| {
        partials.par_iter_mut().enumerate().for_each_init(|| t.clock(), |_, (c, p)| *p = part(chunk(springs.len(), c)))
    });
    SpringSums {
        elastic_j: partials.iter().map(|p| p.0).sum(),
        max_stretch_m: partials.iter().fold(0.0, |m, p| larger(p.1, m)),
    }
}

/// `f64::max(m, s)` for a stretch `s` (≥ 0, never −0, or NaN) and a maximum `m` so far (≥ 0,
/// not NaN): the same value (a NaN `s` is skipped by both), as one comparison instead of
/// `max`'s NaN handling, which costs several instructions a spring in a step's spring loop.
#[inline(always)]
fn larger(s: f64, m: f64) -> f64 {
    if s > m { s } else { m }
}

/// What the run loop's check reads of a state's nodes, in one pass over them instead of
/// four ([`node_sums`]), or summed by a method's own node update on the way
/// ([`crate::method::Integrator::measure_output`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeSums<const D: usize> {
    /// Whether every coordinate of every position and velocity is finite.
    pub finite: bool,
    /// Kinetic energy (J), the bits of [`kinetic_energy`].
    pub kinetic: f64,
    /// Gravity potential (J), the bits of [`gravity_energy`].
    pub gravity: f64,
    /// Lower corner of the positions' bounding box (m).
    pub lo: Vector<D>,
    /// Upper corner of the positions' bounding box (m).
    pub hi: Vector<D>,
}

impl<const D: usize> NodeSums<D> {
    /// The sums of no node: the start of every chunk (sums from −0.0, as `Iterator::sum`).
    pub(crate) fn empty() -> Self {
        Self {
            finite: true,
            kinetic: -0.0,
            gravity: -0.0,
            lo: Vector::<D>::repeat(f64::INFINITY),
            hi: Vector::<D>::repeat(f64::NEG_INFINITY),
        }
    }

    /// Adds one node of mass `mass` at `x` with velocity `v` under gravity `g`: the terms
    /// of [`kinetic_energy`] and [`gravity_energy`] (so, added in node order, their bits)
    /// and the box. `finite` is not touched: [`NodeSums::settle_finite`] decides it once.
    #[inline(always)]
    pub(crate) fn add(&mut self, mass: f64, g: &Vector<D>, x: &Vector<D>, v: &Vector<D>) {
        for d in 0..D {
            // Plain comparisons: the same extremes as min/max for finite values (a
            // non-finite state is refused before its box is read).
            if x[d] < self.lo[d] {
                self.lo[d] = x[d];
            }
            if x[d] > self.hi[d] {
                self.hi[d] = x[d];
            }
        }
        self.kinetic += 0.5 * mass * v.norm_squared();
        self.gravity += -mass * g.dot(x);
    }

    /// The partial sums of consecutive chunks, added in chunk order (as
    /// `deterministic_sum` adds its partials).
    fn then(self, p: &Self) -> Self {
        Self {
            finite: self.finite && p.finite,
            kinetic: self.kinetic + p.kinetic,
            gravity: self.gravity + p.gravity,
            lo: self.lo.inf(&p.lo),
            hi: self.hi.sup(&p.hi),
        }
    }

    /// Sets `finite` for the state `x`, `v` these are the sums of, without a test per
    /// coordinate in the pass: a non-finite coordinate makes its node's kinetic or gravity
    /// term non-finite (the scene's masses are finite and ≥ 0 and its gravity is finite;
    /// NaN, or ±inf times a finite number, is never finite, nor is a sum with a non-finite
    /// term), so finite energies prove the state finite. Only when one is not (a blow-up,
    /// or finite values whose energy overflows) are the coordinates scanned.
    fn settle_finite(mut self, x: &[Vector<D>], v: &[Vector<D>]) -> Self {
        self.finite = (self.kinetic.is_finite() && self.gravity.is_finite())
            || x.iter().chain(v).all(|p| p.iter().all(|c| c.is_finite()));
        self
    }

    /// The diagonal of the bounding box (m), the bits of [`crate::run::extent`].
    pub fn extent(&self) -> f64 {
        (self.hi - self.lo).norm()
    }
}

/// Finiteness, kinetic energy, gravity potential and bounding box of positions `x` and
/// velocities `v` in one pass, each sum with exactly the bits of the function that computes
/// it alone (the same terms in the same order from −0.0, in the same fixed chunks on large
/// scenes).
pub fn node_sums<const D: usize>(scene: &Scene<D>, x: &[Vector<D>], v: &[Vector<D>]) -> NodeSums<D> {
    let g = scene.gravity();
    let nodes = scene.nodes();
    let part = |r: std::ops::Range<usize>| {
        let mut s = NodeSums::<D>::empty();
        for ((n, xi), vi) in nodes[r.clone()].iter().zip(&x[r.clone()]).zip(&v[r]) {
            s.add(n.mass, &g, xi, vi);
        }
        s
    };
    let sums = if !is_large(nodes.len()) {
        part(0..nodes.len())
    } else {
        let mut partials = [NodeSums::<D>::empty(); SUM_CHUNKS];
        crate::cpu::parallel(|t| {
            partials
                .par_iter_mut()
                .enumerate()
                .for_each_init(|| t.clock(), |_, (c, p)| *p = part(chunk(nodes.len(), c)))
        });
        partials.iter().fold(NodeSums::<D>::empty(), |a, p| a.then(p))
    };
    sums.settle_finite(x, v)
}

/// A method's node update that also returns the [`NodeSums`] of what it wrote, so that
/// the run loop need not pass over the nodes again ([`crate::method::Integrator::measure_output`]).
/// `update(first, positions, velocities, sums)` writes the nodes `first..first + len` (the
/// slices) and, when `sums` is `Some`, adds each node to it with [`NodeSums::add`] in node
/// order right after writing it; it is called on the whole state on small scenes and on
/// the fixed chunks of [`node_sums`] in parallel on large ones, so the sums have the bits
/// of [`node_sums`] of the output on any number of threads (and the writes, one per node,
/// are the same whatever the split). Without `measure`, the update runs alone (no sums,
/// `None`). Never allocates.
pub(crate) fn update_nodes_summing<const D: usize>(
    positions: &mut [Vector<D>],
    velocities: &mut [Vector<D>],
    measure: bool,
    update: impl Fn(usize, &mut [Vector<D>], &mut [Vector<D>], Option<&mut NodeSums<D>>) + Sync,
) -> Option<NodeSums<D>> {
    let len = positions.len();
    assert_eq!(len, velocities.len());
    if !is_large(len) {
        let mut sums = NodeSums::<D>::empty();
        update(0, positions, velocities, measure.then_some(&mut sums));
        return measure.then(|| sums.settle_finite(positions, velocities));
    }
    // The fixed chunks as disjoint slices (on the stack: no allocation in a step).
    let mut xs_rest = &mut *positions;
    let mut vs_rest = &mut *velocities;
    let mut parts: [(usize, &mut [Vector<D>], &mut [Vector<D>], NodeSums<D>); SUM_CHUNKS] = std::array::from_fn(|c| {
        let r = chunk(len, c);
        let (xs, x_tail) = std::mem::take(&mut xs_rest).split_at_mut(r.len());
        let (vs, v_tail) = std::mem::take(&mut vs_rest).split_at_mut(r.len());
        (xs_rest, vs_rest) = (x_tail, v_tail);
        (r.start, xs, vs, NodeSums::<D>::empty())
    });
    crate::cpu::parallel(|t| {
        parts
            .par_iter_mut()
            .for_each_init(|| t.clock(), |_, (first, xs, vs, sums)| update(*first, xs, vs, measure.then_some(sums)))
    });
    if !measure {
        return None;
    }
    let sums = parts.iter().fold(NodeSums::<D>::empty(), |a, p| a.then(&p.3));
    Some(sums.settle_finite(positions, velocities))
}

/// Kinetic, elastic and gravity energy of a state (J).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Energies {
    /// Kinetic energy (J).
    pub kinetic: f64,
    /// Elastic energy of the springs (J).
    pub elastic: f64,
    /// Gravity potential, zero at y = 0 (J).
    pub gravity: f64,
}

impl Energies {
    /// The energies of positions `x` and velocities `v`.
    pub fn of<const D: usize>(scene: &Scene<D>, x: &[Vector<D>], v: &[Vector<D>]) -> Self {
        Self { kinetic: kinetic_energy(scene, v), elastic: elastic_energy(scene, x), gravity: gravity_energy(scene, x) }
    }
    /// Total mechanical energy (J).
    pub fn total(&self) -> f64 {
        self.kinetic + self.elastic + self.gravity
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spring() -> Spring {
        Spring { i: 0, j: 1, rest_length: 0.7, stiffness: 123.0, damping: 0.0 }
    }

    #[test]
    fn gradient_and_hessian_together_agree_with_the_separate_functions() {
        let s = spring();
        let xi = Vector::<3>::new(0.1, -0.2, 0.3);
        let mut checked = 0;
        for k in 0..2000 {
            let t = k as f64 * 0.0137;
            // Stretched, compressed (l < l0: the projection acts) and zero-length springs.
            let scale = [0.01, 0.5, 1.0, 3.0][k % 4];
            let xj =
                if k % 97 == 0 { xi } else { xi + Vector::<3>::new(t.cos(), t.sin() * 0.3, (2.0 * t).sin()) * scale };
            for project in [false, true] {
                let (g, h) = spring_gradient_hessian(s.stiffness, s.rest_length, &xi, &xj, project);
                let g0 = spring_terms(&s, &xi, &xj).gradient;
                let h0 = spring_hessian(&s, &xi, &xj, project);
                // A few ulps of the largest entry (products by 1/l against quotients).
                let close = |a: f64, b: f64, scale: f64| (a - b).abs() <= 8.0 * f64::EPSILON * scale;
                let (gs, hs) = (g0.amax(), h0.amax().max(s.stiffness * 1e-3));
                assert!(g.iter().zip(g0.iter()).all(|(a, b)| close(*a, *b, gs)), "{g} vs {g0}");
                assert!(h.iter().zip(h0.iter()).all(|(a, b)| close(*a, *b, hs)), "{h} vs {h0}");
                assert!((h - h.transpose()).amax() == 0.0, "symmetric: {h}");
                checked += 1;
            }
        }
        assert_eq!(checked, 4000);
    }

    #[test]
    fn one_pass_sums_have_the_bits_of_the_separate_functions() {
        for nodes in [10usize, 12_001] {
            let scene: Scene<2> = crate::Rope::with_nodes(nodes).build().unwrap();
            // Irregular values so that summation order shows in the last bits.
            let x: Vec<Vector<2>> = (0..nodes)
                .map(|n| scene.nodes()[n].position + Vector::<2>::new((n as f64).cos() * 1e-3, (n as f64).sin() * 0.3))
                .collect();
            let v: Vec<Vector<2>> =
                (0..nodes).map(|n| Vector::<2>::new((n as f64 * 0.7).sin(), (n as f64).cos() * 3.1)).collect();
            let s = node_sums(&scene, &x, &v);
            assert!(s.finite);
            assert_eq!(s.kinetic.to_bits(), kinetic_energy(&scene, &v).to_bits(), "{nodes}");
            assert_eq!(s.gravity.to_bits(), gravity_energy(&scene, &x).to_bits(), "{nodes}");
            assert_eq!(s.extent().to_bits(), crate::run::extent(&x).to_bits(), "{nodes}");
            let mut grad = vec![Vector::<2>::zeros(); nodes];
            let sums = if nodes > 10_000 {
                SpringGather::new(&scene).accumulate_measuring(&scene, &x, &mut grad)
            } else {
                elastic_gradient_measuring(&scene, &x, &mut grad)
            };
            let mut plain = vec![Vector::<2>::zeros(); nodes];
            elastic_gradient(&scene, &x, &mut plain);
            assert_eq!(grad, plain, "{nodes}");
            assert_eq!(sums.elastic_j.to_bits(), elastic_energy(&scene, &x).to_bits(), "{nodes}");
            assert_eq!(sums.max_stretch_m.to_bits(), max_stretch(&scene, &x).to_bits(), "{nodes}");
            let mut bad = v.clone();
            bad[nodes / 2].x = f64::NAN;
            assert!(!node_sums(&scene, &x, &bad).finite);
        }
    }

    #[test]
    fn gathered_gradient_has_the_serial_scatters_bits() {
        let mut rope = crate::Rope::with_nodes(3000);
        rope.span = Some(0.9);
        let scene: Scene<2> = rope.build().unwrap();
        let x: Vec<Vector<2>> = scene
            .nodes()
            .iter()
            .enumerate()
            .map(|(n, p)| p.position + Vector::<2>::new(0.0, (n as f64).sin() * 1e-3))
            .collect();
        let mut serial = vec![Vector::<2>::zeros(); scene.len()];
        elastic_gradient(&scene, &x, &mut serial);
        let mut gathered = vec![Vector::<2>::zeros(); scene.len()];
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        pool.install(|| {
            SpringGather::new(&scene).accumulate(&scene, &x, None, |_| Vector::<2>::zeros(), &mut gathered)
        });
        assert!(
            serial.iter().zip(&gathered).all(|(a, b)| a.iter().zip(b.iter()).all(|(p, q)| p.to_bits() == q.to_bits()))
        );
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let s = spring();
        for (xi, xj) in [
            (Vector::<3>::new(0.3, -0.2, 0.5), Vector::<3>::new(-0.4, 0.1, 0.2)), // stretched
            (Vector::<3>::new(0.1, 0.05, 0.0), Vector::<3>::new(-0.2, 0.1, 0.1)), // compressed
        ] {
            let t = spring_terms(&s, &xi, &xj);
            let h = 1e-6;
            for c in 0..3 {
                let mut p = xi;
                p[c] += h;
                let mut m = xi;
                m[c] -= h;
                let fd = (spring_terms(&s, &p, &xj).energy - spring_terms(&s, &m, &xj).energy) / (2.0 * h);
                assert!((fd - t.gradient[c]).abs() < 1e-6 * (1.0 + fd.abs()), "c={c} fd={fd} g={}", t.gradient[c]);
            }
        }
    }

    #[test]
    fn hessian_matches_finite_differences_and_projection_is_psd() {
        let s = spring();
        for (xi, xj) in [
            (Vector::<3>::new(0.3, -0.2, 0.5), Vector::<3>::new(-0.4, 0.1, 0.2)),
            (Vector::<3>::new(0.1, 0.05, 0.0), Vector::<3>::new(-0.2, 0.1, 0.1)),
        ] {
            let hess = spring_hessian(&s, &xi, &xj, false);
            let h = 1e-6;
            for c in 0..3 {
                let mut p = xi;
                p[c] += h;
                let mut m = xi;
                m[c] -= h;
                let fd = (spring_terms(&s, &p, &xj).gradient - spring_terms(&s, &m, &xj).gradient) / (2.0 * h);
                for r in 0..3 {
                    assert!((fd[r] - hess[(r, c)]).abs() < 1e-5 * (1.0 + fd[r].abs()), "r={r} c={c}");
                }
            }
            let projected = spring_hessian(&s, &xi, &xj, true);
            let eig = projected.symmetric_eigenvalues();
            assert!(eig.iter().all(|&e| e >= -1e-12), "{eig:?}");
            // The projection changes nothing for a stretched spring.
            if (xi - xj).norm() > s.rest_length {
                assert!((projected - hess).norm() < 1e-12);
            } else {
                assert!(hess.symmetric_eigenvalues().iter().any(|&e| e < 0.0));
            }
        }
    }

    /// A two-node dashpot by hand: xᵢ − xⱼ = (3, 4), n̂ = (0.6, 0.8); vᵢ − vⱼ = (2, 1.5),
    /// n̂·Δv = 1.2 + 1.2 = 2.4; c = 0.5: the force on i is −0.5·2.4·n̂ = (−0.72, −0.96),
    /// on j its opposite; with j pinned, j gets nothing and i the same force.
    #[test]
    fn two_node_dashpot_by_hand() {
        let spring = Spring { i: 0, j: 1, rest_length: 4.0, stiffness: 10.0, damping: 0.5 };
        let x = [Vector::<2>::new(3.0, 4.0), Vector::<2>::new(0.0, 0.0)];
        for j_pinned in [false, true] {
            let node = |position, pinned| crate::Node { position, mass: 2.0, pinned };
            let scene =
                Scene::new(vec![node(x[0], false), node(x[1], j_pinned)], vec![spring], Vector::zeros()).unwrap();
            let vj = if j_pinned { Vector::<2>::zeros() } else { Vector::<2>::new(-1.0, 0.5) };
            let vi = vj + Vector::<2>::new(2.0, 1.5);
            let mut f = [Vector::<2>::new(1.0, 1.0); 2];
            add_damping_force(&scene, &x, &[vi, vj], &mut f);
            let on_i = Vector::<2>::new(1.0 - 0.72, 1.0 - 0.96);
            assert!((f[0] - on_i).norm() < 1e-14, "{:?}", f[0]);
            let on_j = if j_pinned { Vector::<2>::new(1.0, 1.0) } else { Vector::<2>::new(1.72, 1.96) };
            assert!((f[1] - on_j).norm() < 1e-14, "{:?}", f[1]);
            // Power dissipated: c·(n̂·Δv)² = 0.5·2.4² = 2.88 W.
            assert!((damping_power(&scene, &x, &[vi, vj]) - 2.88).abs() < 1e-13);
            // A rigid translation, or a motion across the spring, is not damped.
            let mut f = [Vector::<2>::zeros(); 2];
            if !j_pinned {
                add_damping_force(&scene, &x, &[vj, vj], &mut f);
            }
            add_damping_force(&scene, &x, &[Vector::<2>::new(0.8, -0.6), Vector::zeros()], &mut f);
            assert!(f.iter().all(|v| v.norm() < 1e-15), "{f:?}");
        }
    }

    fn stretched_rope(rayleigh: Rayleigh) -> (Scene<3>, Vec<Vector<3>>, Vec<Vector<3>>) {
        let rope = crate::Rope { span: Some(1.2), ..crate::Rope::with_nodes(6) };
        let scene: Scene<3> = rope.build::<3>().unwrap().with_rayleigh(rayleigh).unwrap();
        // Sagged (every spring stretched beyond l₀ = 0.2) and moving out of plane.
        let x: Vec<Vector<3>> = (0..6)
            .map(|n| {
                let t = n as f64 / 5.0;
                Vector::<3>::new(1.2 * t, -0.5 * t * (1.0 - t), 0.05 * (3.0 * t).sin())
            })
            .collect();
        let v: Vec<Vector<3>> = (0..6)
            .map(|n| {
                if scene.is_pinned(n) {
                    Vector::zeros()
                } else {
                    Vector::<3>::new((n as f64).sin(), (2.0 * n as f64).cos(), 0.3 * n as f64 - 0.7)
                }
            })
            .collect();
        (scene, x, v)
    }

    /// Rayleigh force −αMv − βK(x)v, with K(x)v from a central finite difference of the
    /// elastic gradient (∇E(x + εv) − ∇E(x − εv))/2ε, not from the Hessian code.
    #[test]
    fn rayleigh_force_matches_a_finite_difference_of_the_elastic_gradient() {
        let (alpha, beta) = (0.3, 2e-3);
        let (scene, x, v) = stretched_rope(Rayleigh { mass: alpha, stiffness: beta });
        assert!(scene.springs().iter().all(|s| (x[s.i] - x[s.j]).norm() > s.rest_length));
        let eps = 1e-6;
        let shifted = |sign: f64| -> Vec<Vector<3>> {
            let xs: Vec<_> = x.iter().zip(&v).map(|(a, b)| a + b * (sign * eps)).collect();
            let mut g = vec![Vector::<3>::zeros(); x.len()];
            elastic_gradient(&scene, &xs, &mut g);
            g
        };
        let (gp, gm) = (shifted(1.0), shifted(-1.0));
        let mut f = vec![Vector::<3>::zeros(); x.len()];
        add_damping_force(&scene, &x, &v, &mut f);
        for n in 0..x.len() {
            if scene.is_pinned(n) {
                assert_eq!(f[n], Vector::<3>::zeros());
                continue;
            }
            let kv = (gp[n] - gm[n]) / (2.0 * eps);
            let expected = -(v[n] * (alpha * scene.mass(n))) - kv * beta;
            assert!((f[n] - expected).norm() < 1e-6 * (1.0 + expected.norm()), "node {n}: {:?} vs {expected:?}", f[n]);
        }
        // The power is −v·f_d (pinned nodes are at rest), and positive.
        let power: f64 = -(0..x.len()).map(|n| v[n].dot(&f[n])).sum::<f64>();
        assert!(power > 0.0);
        assert!((damping_power(&scene, &x, &v) - power).abs() < 1e-12 * power);
    }

    /// The sparse C(x) assembled by `add_damping_matrix`, times v over the free
    /// coordinates, is −f_d; and C is PSD even with compressed springs (the projection).
    #[test]
    fn assembled_damping_matrix_times_v_is_minus_the_force() {
        for compress in [1.0, 0.3] {
            let (scene, x, v) = stretched_rope(Rayleigh { mass: 0.2, stiffness: 1e-3 });
            let scene = scene.with_spring_damping(0.7).unwrap();
            let x: Vec<Vector<3>> = x.iter().map(|p| p * compress).collect();
            let (mut system, slots) = BlockSlots::build(&scene, 3, 1);
            let values = system.values_mut();
            add_damping_matrix(&scene, &x, 2.0, &slots, values);
            let free = scene.free_nodes();
            let vf: Vec<f64> = free.iter().flat_map(|&n| v[n].iter().copied().collect::<Vec<_>>()).collect();
            let mut cv = vec![0.0; vf.len()];
            system.multiply(&vf, &mut cv);
            let mut f = vec![Vector::<3>::zeros(); x.len()];
            add_damping_force(&scene, &x, &v, &mut f);
            for (k, &n) in free.iter().enumerate() {
                for a in 0..3 {
                    assert!((cv[k * 3 + a] + 2.0 * f[n][a]).abs() < 1e-12, "node {n} axis {a}");
                }
            }
            // PSD: vᵀCv ≥ 0 for many directions, and the power agrees with C.
            let dot: f64 = vf.iter().zip(&cv).map(|(a, b)| a * b).sum();
            assert!((dot - 2.0 * damping_power(&scene, &x, &v)).abs() < 1e-10 * dot.abs().max(1.0));
            assert!(dot > 0.0);
            assert!(system.factorize("damping matrix").is_ok(), "α > 0 makes C positive definite");
        }
    }

    #[test]
    fn undamped_scene_adds_nothing() {
        let (scene, x, v) = stretched_rope(Rayleigh::NONE);
        assert!(!scene.is_damped());
        let mut f = vec![Vector::<3>::new(1.0, 2.0, 3.0); x.len()];
        add_damping_force(&scene, &x, &v, &mut f);
        assert!(f.iter().all(|p| *p == Vector::<3>::new(1.0, 2.0, 3.0)));
        assert_eq!(damping_power(&scene, &x, &v), 0.0);
    }
}
