//! Hand-written "limit" kernels: for each method, exactly its arithmetic for one step
//! (the same prediction, the same iteration count, the same Gauss–Seidel order, the same
//! linear systems), without checks, reports or the generic scene layout, written for the
//! hardware: per-spring constants precomputed once in structure-of-arrays form (endpoint
//! indices, rest lengths, weights over the denominator), divisions hoisted to reciprocals,
//! node data packed `[f64; D]` (one cache line per gather), passes fused where the method
//! allows it (the rope's local step, right-hand side and forward substitution in one
//! sweep). Each kernel is checked against springbench's own step (tests/limits.rs): the
//! same positions after one step to 1e-12 relative, so a kernel is the same method.
//!
//! The solvers: Thomas (prefactored tridiagonal) for the rope's fast mass-spring and ADMM
//! global step, a fused block-tridiagonal Cholesky for the rope's backward-Euler Newton
//! iteration; on the cloth, faer's sparse Cholesky through `springbench::linsys` (the
//! same factorisation core uses: no hand-written sparse solve here beats it), with the
//! right-hand side gathered per node in one pass.
//!
//! Kernels run single-threaded; the scene's pinned nodes get inverse mass 0 and a zero
//! gravity increment, so that no per-node branch is needed (a pinned node then moves by
//! exactly 0.0).

// Index loops are the kernels' form (as in core, which allows the same lint): each index
// is read from several arrays. The sparse variants are one per solver, built once.
#![allow(clippy::needless_range_loop, clippy::large_enum_variant)]

use springbench::blocks::BlockSlots;
use springbench::linsys::SparseCholesky;
use springbench::parallel::PARALLEL_MIN_ITEMS;
use springbench::{MethodOptions, OptionValue, Scene, State, method_info};

/// A node's coordinates.
pub type P<const D: usize> = [f64; D];

#[inline(always)]
fn sub<const D: usize>(a: &P<D>, b: &P<D>) -> P<D> {
    std::array::from_fn(|k| a[k] - b[k])
}

#[inline(always)]
fn dot<const D: usize>(a: &P<D>, b: &P<D>) -> f64 {
    let mut s = 0.0;
    for k in 0..D {
        s += a[k] * b[k];
    }
    s
}

/// One step of a limit kernel, in place on packed positions and velocities.
pub trait Limit<const D: usize> {
    /// Advances (x, v) by one step.
    fn step(&mut self, x: &mut [P<D>], v: &mut [P<D>]);
}

/// Packs a state's positions and velocities.
pub fn pack<const D: usize>(state: &State<D>) -> (Vec<P<D>>, Vec<P<D>>) {
    let p = |v: &springbench::Vector<D>| std::array::from_fn(|k| v[k]);
    (state.positions.iter().map(p).collect(), state.velocities.iter().map(p).collect())
}

/// The per-node constants every kernel uses.
struct Nodes<const D: usize> {
    /// Inverse mass (0 for pinned nodes).
    w: Vec<f64>,
    /// Mass.
    m: Vec<f64>,
    /// g·dt² on free nodes, 0 on pinned ones.
    gdt2: Vec<P<D>>,
    /// g·dt on free nodes, 0 on pinned ones (symplectic Euler).
    gdt: Vec<P<D>>,
    dt: f64,
    inv_dt: f64,
}

impl<const D: usize> Nodes<D> {
    fn new(scene: &Scene<D>, dt: f64) -> Self {
        let g = scene.gravity();
        let masked = |n: usize, s: f64| -> P<D> {
            if scene.is_pinned(n) { [0.0; D] } else { std::array::from_fn(|k| g[k] * s) }
        };
        Self {
            w: (0..scene.len()).map(|n| scene.inverse_mass(n)).collect(),
            m: (0..scene.len()).map(|n| scene.mass(n)).collect(),
            gdt2: (0..scene.len()).map(|n| masked(n, dt * dt)).collect(),
            gdt: (0..scene.len()).map(|n| masked(n, 1.0)).collect(),
            dt,
            inv_dt: 1.0 / dt,
        }
    }

    /// y = xₙ + dt·vₙ + dt²·g (xₙ on pinned nodes, whose v is 0).
    #[inline(always)]
    fn predict(&self, x: &[P<D>], v: &[P<D>], y: &mut [P<D>]) {
        let dt = self.dt;
        for (((y, x), v), g) in y.iter_mut().zip(x).zip(v).zip(&self.gdt2) {
            *y = std::array::from_fn(|k| x[k] + v[k] * dt + g[k]);
        }
    }

    /// v = (x − xₙ)/dt, xₙ ← x.
    #[inline(always)]
    fn finish(&self, new: &[P<D>], x: &mut [P<D>], v: &mut [P<D>]) {
        let inv = self.inv_dt;
        for ((n, x), v) in new.iter().zip(x.iter_mut()).zip(v.iter_mut()) {
            *v = std::array::from_fn(|k| (n[k] - x[k]) * inv);
            *x = *n;
        }
    }
}

/// The greedy spring colouring core uses for PBD/XPBD on large scenes: springs in index
/// order, each the smallest colour unused at both ends; returns the springs in colour order.
fn spring_colour_order<const D: usize>(scene: &Scene<D>) -> Vec<usize> {
    let mut used: Vec<Vec<usize>> = vec![Vec::new(); scene.len()];
    let mut colour = Vec::with_capacity(scene.springs().len());
    for s in scene.springs() {
        let c = (0..).find(|c| !used[s.i].contains(c) && !used[s.j].contains(c)).unwrap();
        used[s.i].push(c);
        used[s.j].push(c);
        colour.push(c);
    }
    let mut order: Vec<usize> = (0..colour.len()).collect();
    order.sort_by_key(|&k| (colour[k], k));
    order
}

/// Springs in sweep order as structure-of-arrays.
struct SweepSprings {
    i: Vec<u32>,
    j: Vec<u32>,
    l0: Vec<f64>,
    /// PBD: s·wᵢ/(wᵢ + wⱼ); XPBD: wᵢ.
    ai: Vec<f64>,
    aj: Vec<f64>,
    /// XPBD: α̃ and 1/(wᵢ + wⱼ + α̃).
    alpha: Vec<f64>,
    inv_den: Vec<f64>,
}

impl SweepSprings {
    fn new<const D: usize>(scene: &Scene<D>, alpha_tilde: Option<&dyn Fn(usize) -> f64>, s: f64) -> Self {
        // Core's `auto` order: coloured from PARALLEL_MIN_ITEMS springs.
        let order: Vec<usize> = if scene.springs().len() >= PARALLEL_MIN_ITEMS {
            spring_colour_order(scene)
        } else {
            (0..scene.springs().len()).collect()
        };
        let mut out =
            SweepSprings { i: vec![], j: vec![], l0: vec![], ai: vec![], aj: vec![], alpha: vec![], inv_den: vec![] };
        for &k in &order {
            let sp = &scene.springs()[k];
            let (wi, wj) = (scene.inverse_mass(sp.i), scene.inverse_mass(sp.j));
            let a = alpha_tilde.map_or(0.0, |f| f(k));
            let den = wi + wj + a;
            let inv = if den == 0.0 { 0.0 } else { 1.0 / den };
            out.i.push(sp.i as u32);
            out.j.push(sp.j as u32);
            out.l0.push(sp.rest_length);
            if alpha_tilde.is_some() {
                out.ai.push(wi);
                out.aj.push(wj);
            } else {
                out.ai.push(s * wi * inv);
                out.aj.push(s * wj * inv);
            }
            out.alpha.push(a);
            out.inv_den.push(inv);
        }
        out
    }
}

/// PBD (Müller et al. 2007): prediction, `iterations` Gauss–Seidel sweeps with factor s,
/// v = (x − xₙ)/dt.
pub struct PbdLimit<const D: usize> {
    nodes: Nodes<D>,
    springs: SweepSprings,
    iterations: usize,
    p: Vec<P<D>>,
}

impl<const D: usize> PbdLimit<D> {
    /// The kernel of `scene` at `dt` with PBD stiffness factor `s`.
    pub fn new(scene: &Scene<D>, dt: f64, iterations: usize, s: f64) -> Self {
        Self {
            nodes: Nodes::new(scene, dt),
            springs: SweepSprings::new(scene, None, s),
            iterations,
            p: vec![[0.0; D]; scene.len()],
        }
    }
}

impl<const D: usize> Limit<D> for PbdLimit<D> {
    fn step(&mut self, x: &mut [P<D>], v: &mut [P<D>]) {
        self.nodes.predict(x, v, &mut self.p);
        let s = &self.springs;
        let p = &mut self.p[..];
        for _ in 0..self.iterations {
            for k in 0..s.i.len() {
                let (i, j) = (s.i[k] as usize, s.j[k] as usize);
                let d = sub(&p[i], &p[j]);
                let l = dot(&d, &d).sqrt();
                let inv_l = 1.0 / l;
                let f = (s.l0[k] - l) * inv_l;
                let (fi, fj) = (f * s.ai[k], f * s.aj[k]);
                for a in 0..D {
                    p[i][a] += d[a] * fi;
                    p[j][a] -= d[a] * fj;
                }
            }
        }
        self.nodes.finish(&self.p, x, v);
    }
}

/// XPBD (Macklin et al. 2016, Alg. 1) without substeps: λ = 0, `iterations` sweeps of
/// Δλ = (−C − α̃λ)/(wᵢ + wⱼ + α̃), Δx = w∇CΔλ.
pub struct XpbdLimit<const D: usize> {
    nodes: Nodes<D>,
    springs: SweepSprings,
    lambda: Vec<f64>,
    iterations: usize,
    p: Vec<P<D>>,
}

impl<const D: usize> XpbdLimit<D> {
    /// The kernel of `scene` at `dt` (α̃ = 1/(k·dt²)).
    pub fn new(scene: &Scene<D>, dt: f64, iterations: usize) -> Self {
        let alpha = |k: usize| 1.0 / (scene.springs()[k].stiffness * dt * dt);
        Self {
            nodes: Nodes::new(scene, dt),
            springs: SweepSprings::new(scene, Some(&alpha), 1.0),
            lambda: vec![0.0; scene.springs().len()],
            iterations,
            p: vec![[0.0; D]; scene.len()],
        }
    }
}

impl<const D: usize> Limit<D> for XpbdLimit<D> {
    fn step(&mut self, x: &mut [P<D>], v: &mut [P<D>]) {
        self.nodes.predict(x, v, &mut self.p);
        self.lambda.fill(0.0);
        let s = &self.springs;
        let (p, lambda) = (&mut self.p[..], &mut self.lambda[..]);
        for _ in 0..self.iterations {
            for k in 0..s.i.len() {
                let (i, j) = (s.i[k] as usize, s.j[k] as usize);
                let d = sub(&p[i], &p[j]);
                let l = dot(&d, &d).sqrt();
                let inv_l = 1.0 / l;
                let dl = (s.l0[k] - l - s.alpha[k] * lambda[k]) * s.inv_den[k];
                lambda[k] += dl;
                let f = dl * inv_l;
                let (fi, fj) = (f * s.ai[k], f * s.aj[k]);
                for a in 0..D {
                    p[i][a] += d[a] * fi;
                    p[j][a] -= d[a] * fj;
                }
            }
        }
        self.nodes.finish(&self.p, x, v);
    }
}

/// Symplectic Euler: v ← v + dt·(g − M⁻¹∇E(x)), x ← x + dt·v.
pub struct SymplecticEulerLimit<const D: usize> {
    nodes: Nodes<D>,
    i: Vec<u32>,
    j: Vec<u32>,
    l0: Vec<f64>,
    k: Vec<f64>,
    grad: Vec<P<D>>,
}

impl<const D: usize> SymplecticEulerLimit<D> {
    /// The kernel of `scene` at `dt`.
    pub fn new(scene: &Scene<D>, dt: f64) -> Self {
        let sp = scene.springs();
        Self {
            nodes: Nodes::new(scene, dt),
            i: sp.iter().map(|s| s.i as u32).collect(),
            j: sp.iter().map(|s| s.j as u32).collect(),
            l0: sp.iter().map(|s| s.rest_length).collect(),
            k: sp.iter().map(|s| s.stiffness).collect(),
            grad: vec![[0.0; D]; scene.len()],
        }
    }
}

impl<const D: usize> Limit<D> for SymplecticEulerLimit<D> {
    fn step(&mut self, x: &mut [P<D>], v: &mut [P<D>]) {
        self.grad.fill([0.0; D]);
        let g = &mut self.grad[..];
        for s in 0..self.i.len() {
            let (i, j) = (self.i[s] as usize, self.j[s] as usize);
            let d = sub(&x[i], &x[j]);
            let l = dot(&d, &d).sqrt();
            let f = self.k[s] * (l - self.l0[s]) / l;
            for a in 0..D {
                g[i][a] += d[a] * f;
                g[j][a] -= d[a] * f;
            }
        }
        let n = &self.nodes;
        let dt = n.dt;
        for q in 0..x.len() {
            let w = n.w[q];
            for a in 0..D {
                v[q][a] += (n.gdt[q][a] - g[q][a] * w) * dt;
                x[q][a] += v[q][a] * dt;
            }
        }
    }
}

/// Whether `scene` is core's rope: nodes 0..n in a chain (spring k joins k and k + 1),
/// only the two ends pinned.
fn is_rope<const D: usize>(scene: &Scene<D>) -> bool {
    let n = scene.len();
    n >= 4
        && scene.springs().len() == n - 1
        && scene.springs().iter().enumerate().all(|(k, s)| s.i == k && s.j == k + 1)
        && scene.free_nodes().len() == n - 2
        && scene.is_pinned(0)
        && scene.is_pinned(n - 1)
}

/// The local/global solve of the constant matrix M + dt²·Σ wₛAₛAₛᵀ: Thomas on a rope
/// (fused with the right-hand side), faer's prefactored sparse Cholesky otherwise.
enum Global {
    /// Prefactored tridiagonal over free nodes f (node f + 1), `sub[f]` coupling f − 1
    /// and f: `inv[f]` = 1/pivot, `upper[f]` = sub[f + 1]·inv[f] and `down[f]` =
    /// upper[f − 1] (0 for f = 0), which the forward sweep carries its unscaled rows with.
    Thomas { down: Vec<f64>, inv: Vec<f64>, upper: Vec<f64> },
    /// faer's sparse Cholesky, with each free node's springs (spring, +1/−1) in CSR.
    Sparse { system: SparseCholesky, start: Vec<u32>, entries: Vec<(u32, f64)>, rhs: Vec<f64> },
}

/// Shared state of fast mass-spring and ADMM.
struct LocalGlobal<const D: usize> {
    nodes: Nodes<D>,
    global: Global,
    free: Vec<u32>,
    /// m·y + pinned columns per free node, once per step.
    base: Vec<P<D>>,
    /// Spring endpoints (the sparse path's target pass).
    i: Vec<u32>,
    j: Vec<u32>,
    pinned_rhs: Vec<P<D>>,
    y: Vec<P<D>>,
    p: Vec<P<D>>,
    /// Weighted targets per spring (the sparse path).
    t: Vec<P<D>>,
    iterations: usize,
}

impl<const D: usize> LocalGlobal<D> {
    fn new(scene: &Scene<D>, dt: f64, weights: &[f64], iterations: usize) -> Self {
        let dt2 = dt * dt;
        let nf = scene.free_nodes().len();
        let mut pinned_rhs = vec![[0.0; D]; nf];
        for (k, s) in scene.springs().iter().enumerate() {
            let w = dt2 * weights[k];
            let (fi, fj) = (scene.free_index(s.i), scene.free_index(s.j));
            let add = |f: usize, p: usize, out: &mut Vec<P<D>>| {
                let x = scene.nodes()[p].position;
                for a in 0..D {
                    out[f][a] += x[a] * w;
                }
            };
            match (fi, fj) {
                (Some(f), None) => add(f, s.j, &mut pinned_rhs),
                (None, Some(f)) => add(f, s.i, &mut pinned_rhs),
                _ => {}
            }
        }
        let global = if is_rope(scene) {
            let mut diag: Vec<f64> = scene.free_nodes().iter().map(|&n| scene.mass(n)).collect();
            let mut sub = vec![0.0; nf];
            for (k, s) in scene.springs().iter().enumerate() {
                let w = dt2 * weights[k];
                for f in [scene.free_index(s.i), scene.free_index(s.j)].into_iter().flatten() {
                    diag[f] += w;
                }
                if let (Some(_), Some(b)) = (scene.free_index(s.i), scene.free_index(s.j)) {
                    sub[b] = -w;
                }
            }
            let (mut inv, mut upper) = (vec![0.0; nf], vec![0.0; nf]);
            let mut prev = 0.0;
            for f in 0..nf {
                inv[f] = 1.0 / (diag[f] - sub[f] * prev);
                upper[f] = if f + 1 < nf { sub[f + 1] * inv[f] } else { 0.0 };
                prev = upper[f];
            }
            let down = (0..nf).map(|f| if f == 0 { 0.0 } else { upper[f - 1] }).collect();
            Global::Thomas { down, inv, upper }
        } else {
            let (mut system, slots) = BlockSlots::build(scene, 1, D);
            let values = system.values_mut();
            for (f, &n) in scene.free_nodes().iter().enumerate() {
                slots.add_diagonal(values, f, |_, _| scene.mass(n));
            }
            for (k, s) in scene.springs().iter().enumerate() {
                let w = dt2 * weights[k];
                for f in [scene.free_index(s.i), scene.free_index(s.j)].into_iter().flatten() {
                    slots.add_diagonal(values, f, |_, _| w);
                }
                slots.add_off_diagonal(values, k, |_, _| -w);
            }
            system.factorize("limit global matrix").unwrap();
            let mut lists: Vec<Vec<(u32, f64)>> = vec![Vec::new(); nf];
            for (k, s) in scene.springs().iter().enumerate() {
                if let Some(f) = scene.free_index(s.i) {
                    lists[f].push((k as u32, 1.0));
                }
                if let Some(f) = scene.free_index(s.j) {
                    lists[f].push((k as u32, -1.0));
                }
            }
            let mut start = vec![0u32];
            let mut entries = Vec::new();
            for l in lists {
                entries.extend(l);
                start.push(entries.len() as u32);
            }
            Global::Sparse { system, start, entries, rhs: vec![0.0; nf * D] }
        };
        let sp = scene.springs();
        Self {
            nodes: Nodes::new(scene, dt),
            global,
            free: scene.free_nodes().iter().map(|&n| n as u32).collect(),
            base: vec![[0.0; D]; nf],
            i: sp.iter().map(|s| s.i as u32).collect(),
            j: sp.iter().map(|s| s.j as u32).collect(),
            pinned_rhs,
            y: vec![[0.0; D]; scene.len()],
            p: vec![[0.0; D]; scene.len()],
            t: vec![[0.0; D]; sp.len()],
            iterations,
        }
    }

    /// Prediction y, the first iterate p = y, and the constant part of the right-hand side.
    fn start(&mut self, x: &[P<D>], v: &[P<D>]) {
        self.nodes.predict(x, v, &mut self.y);
        self.p.copy_from_slice(&self.y);
        for (f, &n) in self.free.iter().enumerate() {
            let (y, m) = (&self.y[n as usize], self.nodes.m[n as usize]);
            self.base[f] = std::array::from_fn(|a| y[a] * m + self.pinned_rhs[f][a]);
        }
    }

    /// One iteration on a rope: `target(k, p)` is spring k's weighted target (it may
    /// update per-spring state); the right-hand side and Thomas's forward substitution
    /// run in the same sweep (node f's row is complete once its right spring is seen),
    /// then the back substitution. The forward sweep carries each row unscaled,
    /// vf = rf − down[f]·vf₋₁, and scales it off the chain (zf = vf·inv[f]): a
    /// multiplication and a subtraction a link, as core's long ropes
    /// (`global_step::SCALED_MIN_ROWS`).
    #[inline(always)]
    fn rope_iteration(&mut self, mut target: impl FnMut(usize, &P<D>, &P<D>) -> P<D>) {
        let Global::Thomas { down, inv, upper } = &self.global else { unreachable!() };
        let p = &mut self.p[..];
        let nf = self.base.len();
        let mut left = target(0, &p[0], &p[1]);
        let mut prev = [0.0; D];
        for f in 0..nf {
            let n = f + 1;
            let right = target(n, &p[n], &p[n + 1]);
            let (dn, iv, b) = (down[f], inv[f], &self.base[f]);
            let v: P<D> = std::array::from_fn(|a| (b[a] - left[a] + right[a]) - dn * prev[a]);
            p[n] = std::array::from_fn(|a| v[a] * iv);
            prev = v;
            left = right;
        }
        for f in (0..nf - 1).rev() {
            let n = f + 1;
            let u = upper[f];
            for a in 0..D {
                p[n][a] -= u * p[n + 1][a];
            }
        }
    }

    /// One iteration on a general scene: the targets, then each free node's row gathered,
    /// faer's solve, the free nodes written back.
    #[inline(always)]
    fn sparse_iteration(&mut self, mut target: impl FnMut(usize, &P<D>, &P<D>) -> P<D>) {
        for k in 0..self.i.len() {
            let (i, j) = (self.i[k] as usize, self.j[k] as usize);
            self.t[k] = target(k, &self.p[i], &self.p[j]);
        }
        let Global::Sparse { system, start, entries, rhs } = &mut self.global else { unreachable!() };
        let nf = self.free.len();
        for f in 0..nf {
            let mut b = self.base[f];
            for &(k, sign) in &entries[start[f] as usize..start[f + 1] as usize] {
                let t = &self.t[k as usize];
                for a in 0..D {
                    b[a] += sign * t[a];
                }
            }
            for a in 0..D {
                rhs[a * nf + f] = b[a];
            }
        }
        system.solve_in_place(rhs, D);
        for (f, &n) in self.free.iter().enumerate() {
            self.p[n as usize] = std::array::from_fn(|a| rhs[a * nf + f]);
        }
    }
}

/// Fast mass-spring (Liu et al. 2013): `iterations` of local step dₛ = l₀ ŝ and global
/// solve from x⁰ = y.
pub struct FastMassSpringLimit<const D: usize> {
    lg: LocalGlobal<D>,
    /// l₀·dt²·kₛ per spring.
    l0w: Vec<f64>,
}

impl<const D: usize> FastMassSpringLimit<D> {
    /// The kernel of `scene` at `dt`.
    pub fn new(scene: &Scene<D>, dt: f64, iterations: usize) -> Self {
        let k: Vec<f64> = scene.springs().iter().map(|s| s.stiffness).collect();
        let l0w = scene.springs().iter().map(|s| s.rest_length * (s.stiffness * (dt * dt))).collect();
        Self { lg: LocalGlobal::new(scene, dt, &k, iterations), l0w }
    }
}

impl<const D: usize> Limit<D> for FastMassSpringLimit<D> {
    fn step(&mut self, x: &mut [P<D>], v: &mut [P<D>]) {
        self.lg.start(x, v);
        let rope = matches!(self.lg.global, Global::Thomas { .. });
        let l0w = &self.l0w;
        let target = |k: usize, pi: &P<D>, pj: &P<D>| {
            let e = sub(pi, pj);
            let f = l0w[k] / dot(&e, &e).sqrt();
            e.map(|c| c * f)
        };
        for _ in 0..self.lg.iterations {
            if rope {
                self.lg.rope_iteration(target);
            } else {
                self.lg.sparse_iteration(target);
            }
        }
        self.lg.nodes.finish(&self.lg.p, x, v);
    }
}

/// ADMM ⊇ PD (Overby et al. 2017, Alg. 1) with W² = k: from x = y, ū = 0, `iterations`
/// of local (z = q̂(k l₀ + w²|q|)/(k + w²), q = Dx + ū), dual (ū += Dx − z) and global
/// (targets z − ū) steps.
pub struct AdmmLimit<const D: usize> {
    lg: LocalGlobal<D>,
    u: Vec<P<D>>,
    /// dt²·w² per spring.
    w: Vec<f64>,
    /// k l₀/(k + w²) and w²/(k + w²) per spring.
    a: Vec<f64>,
    b: Vec<f64>,
}

impl<const D: usize> AdmmLimit<D> {
    /// The kernel of `scene` at `dt` (weights w² = k).
    pub fn new(scene: &Scene<D>, dt: f64, iterations: usize) -> Self {
        let w2: Vec<f64> = scene.springs().iter().map(|s| s.stiffness).collect();
        let sp = scene.springs();
        Self {
            lg: LocalGlobal::new(scene, dt, &w2, iterations),
            u: vec![[0.0; D]; sp.len()],
            w: w2.iter().map(|w| w * (dt * dt)).collect(),
            a: sp.iter().zip(&w2).map(|(s, w2)| s.stiffness * s.rest_length / (s.stiffness + w2)).collect(),
            b: sp.iter().zip(&w2).map(|(s, w2)| w2 / (s.stiffness + w2)).collect(),
        }
    }
}

impl<const D: usize> Limit<D> for AdmmLimit<D> {
    fn step(&mut self, x: &mut [P<D>], v: &mut [P<D>]) {
        self.lg.start(x, v);
        self.u.fill([0.0; D]);
        let rope = matches!(self.lg.global, Global::Thomas { .. });
        let (w, a, b) = (&self.w, &self.a, &self.b);
        let u = &mut self.u;
        for _ in 0..self.lg.iterations {
            let target = |k: usize, pi: &P<D>, pj: &P<D>| {
                let dx = sub(pi, pj);
                let uk = &mut u[k];
                let q: P<D> = std::array::from_fn(|c| dx[c] + uk[c]);
                let f = a[k] / dot(&q, &q).sqrt() + b[k];
                let mut t = [0.0; D];
                for c in 0..D {
                    let z = q[c] * f;
                    uk[c] += dx[c] - z;
                    t[c] = (z - uk[c]) * w[k];
                }
                t
            };
            if rope {
                self.lg.rope_iteration(target);
            } else {
                self.lg.sparse_iteration(target);
            }
        }
        self.lg.nodes.finish(&self.lg.p, x, v);
    }
}

/// The PSD-projected Hessian block of a spring, k·(t·I + (1 − t)·n nᵀ) with
/// t = max(1 − l₀/l, 0), and its gradient k(l − l₀)/l·d, both times `scale`.
#[inline(always)]
fn spring_block<const D: usize>(d: &P<D>, k: f64, l0: f64, scale: f64) -> (P<D>, [[f64; D]; D]) {
    let l = dot(d, d).sqrt();
    let inv_l = 1.0 / l;
    let ks = k * scale;
    let g = ks * (l - l0) * inv_l;
    let t = (1.0 - l0 * inv_l).max(0.0);
    let along = ks * (1.0 - t) * inv_l * inv_l;
    let mut h = [[0.0; D]; D];
    for r in 0..D {
        for c in 0..D {
            h[r][c] = along * d[r] * d[c];
        }
        h[r][r] += ks * t;
    }
    (d.map(|c| c * g), h)
}

/// Cholesky factor (lower) of an SPD D × D block, with the reciprocal of its diagonal.
#[inline(always)]
fn chol<const D: usize>(a: &[[f64; D]; D]) -> ([[f64; D]; D], P<D>) {
    let mut l = [[0.0; D]; D];
    let mut inv = [0.0; D];
    for c in 0..D {
        let mut s = a[c][c];
        for k in 0..c {
            s -= l[c][k] * l[c][k];
        }
        let d = s.sqrt();
        l[c][c] = d;
        inv[c] = 1.0 / d;
        for r in c + 1..D {
            let mut s = a[r][c];
            for k in 0..c {
                s -= l[r][k] * l[c][k];
            }
            l[r][c] = s * inv[c];
        }
    }
    (l, inv)
}

/// L z = b (forward).
#[inline(always)]
fn forward<const D: usize>(l: &[[f64; D]; D], inv: &P<D>, b: &P<D>) -> P<D> {
    let mut z = [0.0; D];
    for r in 0..D {
        let mut s = b[r];
        for k in 0..r {
            s -= l[r][k] * z[k];
        }
        z[r] = s * inv[r];
    }
    z
}

/// Lᵀ x = z (backward).
#[inline(always)]
fn backward<const D: usize>(l: &[[f64; D]; D], inv: &P<D>, z: &P<D>) -> P<D> {
    let mut x = [0.0; D];
    for r in (0..D).rev() {
        let mut s = z[r];
        for k in r + 1..D {
            s -= l[k][r] * x[k];
        }
        x[r] = s * inv[r];
    }
    x
}

/// VBD (Chen et al. 2024): adaptive initial guess, `iterations` Gauss–Seidel sweeps over
/// core's vertex colouring of one Newton step per vertex (Hᵢ Δxᵢ = fᵢ).
pub struct VbdLimit<const D: usize> {
    nodes: Nodes<D>,
    /// Free vertices in colour order.
    order: Vec<u32>,
    /// Per vertex: its springs `start[i]..start[i + 1]` as (other end, k, l₀).
    start: Vec<u32>,
    other: Vec<u32>,
    k: Vec<f64>,
    l0: Vec<f64>,
    /// m/dt² per node.
    m_dt2: Vec<f64>,
    /// ĝ (unit gravity) and |g|.
    ghat: P<D>,
    g_norm: f64,
    y: Vec<P<D>>,
    p: Vec<P<D>>,
    previous: Vec<P<D>>,
    has_previous: bool,
    iterations: usize,
}

impl<const D: usize> VbdLimit<D> {
    /// The kernel of `scene` at `dt`.
    pub fn new(scene: &Scene<D>, dt: f64, iterations: usize) -> Self {
        let n = scene.len();
        let mut lists: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut neighbours: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (k, s) in scene.springs().iter().enumerate() {
            lists[s.i].push(k);
            lists[s.j].push(k);
            neighbours[s.i].push(s.j);
            neighbours[s.j].push(s.i);
        }
        // Core's greedy vertex colouring of the free nodes, in node order.
        let mut colour: Vec<Option<usize>> = vec![None; n];
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for &v in scene.free_nodes() {
            let taken: Vec<usize> = neighbours[v].iter().filter_map(|&u| colour[u]).collect();
            let c = (0..).find(|c| !taken.contains(c)).unwrap();
            colour[v] = Some(c);
            if c == groups.len() {
                groups.push(Vec::new());
            }
            groups[c].push(v);
        }
        let (mut start, mut other, mut k, mut l0) = (vec![0u32], vec![], vec![], vec![]);
        for (i, list) in lists.iter().enumerate() {
            for &s in list {
                let sp = &scene.springs()[s];
                other.push(if sp.i == i { sp.j } else { sp.i } as u32);
                k.push(sp.stiffness);
                l0.push(sp.rest_length);
            }
            start.push(other.len() as u32);
        }
        let g = scene.gravity();
        let g_norm = g.norm();
        Self {
            nodes: Nodes::new(scene, dt),
            order: groups.concat().into_iter().map(|v| v as u32).collect(),
            start,
            other,
            k,
            l0,
            m_dt2: (0..n).map(|i| scene.mass(i) / (dt * dt)).collect(),
            ghat: std::array::from_fn(|a| if g_norm > 0.0 { g[a] / g_norm } else { 0.0 }),
            g_norm,
            y: vec![[0.0; D]; n],
            p: vec![[0.0; D]; n],
            previous: vec![[0.0; D]; n],
            has_previous: false,
            iterations,
        }
    }
}

impl<const D: usize> Limit<D> for VbdLimit<D> {
    fn step(&mut self, x: &mut [P<D>], v: &mut [P<D>]) {
        self.nodes.predict(x, v, &mut self.y);
        if !self.has_previous {
            // No previous step: ã = 0 (vₙ − vₙ = 0 exactly).
            self.previous.copy_from_slice(v);
            self.has_previous = true;
        }
        let (dt, inv_dt) = (self.nodes.dt, self.nodes.inv_dt);
        let dt2 = dt * dt;
        for n in 0..x.len() {
            let (xn, vn, vp) = (&x[n], &v[n], &self.previous[n]);
            let acc: P<D> = std::array::from_fn(|a| (vn[a] - vp[a]) * inv_dt);
            let along = dot(&acc, &self.ghat).clamp(0.0, self.g_norm);
            self.p[n] = std::array::from_fn(|a| xn[a] + vn[a] * dt + self.ghat[a] * (along * dt2));
        }
        self.previous.copy_from_slice(v);
        let p = &mut self.p[..];
        for _ in 0..self.iterations {
            for &i in &self.order {
                let i = i as usize;
                let m = self.m_dt2[i];
                let xi = p[i];
                let mut f: P<D> = std::array::from_fn(|a| (self.y[i][a] - xi[a]) * m);
                let mut h = [[0.0; D]; D];
                for a in 0..D {
                    h[a][a] = m;
                }
                for e in self.start[i] as usize..self.start[i + 1] as usize {
                    let d = sub(&xi, &p[self.other[e] as usize]);
                    let (g, hs) = spring_block(&d, self.k[e], self.l0[e], 1.0);
                    for r in 0..D {
                        f[r] -= g[r];
                        for c in 0..D {
                            h[r][c] += hs[r][c];
                        }
                    }
                }
                let (l, inv) = chol(&h);
                let dx = backward(&l, &inv, &forward(&l, &inv, &f));
                p[i] = std::array::from_fn(|a| xi[a] + dx[a]);
            }
        }
        self.nodes.finish(&self.p, x, v);
    }
}

/// One backward-Euler step by `iterations` full Newton iterations from x⁰ = xₙ:
/// (M + dt²H) Δx = −(M(x − y) + dt²∇E(x)), H PSD-projected. On a rope the matrix is
/// block tridiagonal: residual, Hessian, block Cholesky and forward substitution in one
/// sweep, back substitution in a second. Elsewhere faer's sparse Cholesky (core's
/// factorisation) refactors the matrix assembled through core's slot map.
pub struct BackwardEulerLimit<const D: usize> {
    nodes: Nodes<D>,
    i: Vec<u32>,
    j: Vec<u32>,
    k: Vec<f64>,
    l0: Vec<f64>,
    free: Vec<u32>,
    y: Vec<P<D>>,
    p: Vec<P<D>>,
    iterations: usize,
    solver: NewtonSolver<D>,
}

enum NewtonSolver<const D: usize> {
    /// Per free node: diagonal factor block and its reciprocal diagonal, the
    /// sub-diagonal factor block L(f, f − 1), and the forward-substituted vector.
    Band {
        l: Vec<[[f64; D]; D]>,
        inv: Vec<P<D>>,
        off: Vec<[[f64; D]; D]>,
        z: Vec<P<D>>,
    },
    Sparse {
        system: SparseCholesky,
        slots: BlockSlots,
        free_index: Vec<u32>,
        r: Vec<P<D>>,
        dx: Vec<f64>,
    },
}

impl<const D: usize> BackwardEulerLimit<D> {
    /// The kernel of `scene` at `dt`.
    pub fn new(scene: &Scene<D>, dt: f64, iterations: usize) -> Self {
        let nf = scene.free_nodes().len();
        let solver = if is_rope(scene) {
            NewtonSolver::Band {
                l: vec![[[0.0; D]; D]; nf],
                inv: vec![[0.0; D]; nf],
                off: vec![[[0.0; D]; D]; nf],
                z: vec![[0.0; D]; nf],
            }
        } else {
            let (system, slots) = BlockSlots::build(scene, D, 1);
            NewtonSolver::Sparse {
                dx: vec![0.0; system.dim()],
                system,
                slots,
                free_index: (0..scene.len()).map(|n| scene.free_index(n).map_or(u32::MAX, |f| f as u32)).collect(),
                r: vec![[0.0; D]; scene.len()],
            }
        };
        let sp = scene.springs();
        Self {
            nodes: Nodes::new(scene, dt),
            i: sp.iter().map(|s| s.i as u32).collect(),
            j: sp.iter().map(|s| s.j as u32).collect(),
            k: sp.iter().map(|s| s.stiffness).collect(),
            l0: sp.iter().map(|s| s.rest_length).collect(),
            free: scene.free_nodes().iter().map(|&n| n as u32).collect(),
            y: vec![[0.0; D]; scene.len()],
            p: vec![[0.0; D]; scene.len()],
            iterations,
            solver,
        }
    }

    fn band_iteration(&mut self, h2: f64) {
        let NewtonSolver::Band { l, inv, off, z } = &mut self.solver else { unreachable!() };
        let p = &mut self.p[..];
        let nf = self.free.len();
        let (mut g_left, mut h_left) = spring_block(&sub(&p[0], &p[1]), self.k[0], self.l0[0], h2);
        for f in 0..nf {
            let n = f + 1;
            let (g_right, h_right) = spring_block(&sub(&p[n], &p[n + 1]), self.k[n], self.l0[n], h2);
            let m = self.nodes.m[n];
            // −r = −(M(x − y) + dt²∇E).
            let rhs: P<D> = std::array::from_fn(|a| -((p[n][a] - self.y[n][a]) * m - g_left[a] + g_right[a]));
            let mut a_ff = [[0.0; D]; D];
            for r in 0..D {
                for c in 0..D {
                    a_ff[r][c] = h_left[r][c] + h_right[r][c];
                }
                a_ff[r][r] += m;
            }
            let mut b = rhs;
            if f > 0 {
                // L(f, f−1) = A(f, f−1)·L(f−1, f−1)⁻ᵀ with A(f, f−1) = −H_left (symmetric).
                let (lp, ip) = (&l[f - 1], &inv[f - 1]);
                let mut o = [[0.0; D]; D];
                for r in 0..D {
                    let row: P<D> = std::array::from_fn(|c| -h_left[r][c]);
                    o[r] = forward(lp, ip, &row);
                }
                for r in 0..D {
                    for c in 0..D {
                        a_ff[r][c] -= dot(&o[r], &o[c]);
                    }
                    b[r] -= dot(&o[r], &z[f - 1]);
                }
                off[f] = o;
            }
            let (lf, iv) = chol(&a_ff);
            z[f] = forward(&lf, &iv, &b);
            l[f] = lf;
            inv[f] = iv;
            g_left = g_right;
            h_left = h_right;
        }
        // Back substitution: Lᵀ(f,f) Δx_f = z_f − L(f+1, f)ᵀ Δx_{f+1}; x += Δx.
        let mut next = [0.0; D];
        for f in (0..nf).rev() {
            let mut b = z[f];
            if f + 1 < nf {
                let o = &off[f + 1];
                for c in 0..D {
                    for r in 0..D {
                        b[c] -= o[r][c] * next[r];
                    }
                }
            }
            let dx = backward(&l[f], &inv[f], &b);
            let n = f + 1;
            for a in 0..D {
                p[n][a] += dx[a];
            }
            next = dx;
        }
    }

    fn sparse_iteration(&mut self, h2: f64) {
        let NewtonSolver::Sparse { system, slots, free_index, r, dx } = &mut self.solver else { unreachable!() };
        let p = &mut self.p[..];
        for n in 0..p.len() {
            let m = self.nodes.m[n];
            r[n] = std::array::from_fn(|a| (p[n][a] - self.y[n][a]) * m);
        }
        let values = system.values_mut();
        values.fill(0.0);
        for (f, &n) in self.free.iter().enumerate() {
            let m = self.nodes.m[n as usize];
            slots.add_diagonal(values, f, |a, b| if a == b { m } else { 0.0 });
        }
        for s in 0..self.i.len() {
            let (i, j) = (self.i[s] as usize, self.j[s] as usize);
            let (g, h) = spring_block(&sub(&p[i], &p[j]), self.k[s], self.l0[s], h2);
            for a in 0..D {
                r[i][a] += g[a];
                r[j][a] -= g[a];
            }
            for end in [i, j] {
                let f = free_index[end];
                if f != u32::MAX {
                    slots.add_diagonal(values, f as usize, |a, b| h[a][b]);
                }
            }
            slots.add_off_diagonal(values, s, |a, b| -h[a][b]);
        }
        system.factorize("limit newton matrix").unwrap();
        for (f, &n) in self.free.iter().enumerate() {
            for a in 0..D {
                dx[f * D + a] = -r[n as usize][a];
            }
        }
        system.solve_in_place(dx, 1);
        for (f, &n) in self.free.iter().enumerate() {
            for a in 0..D {
                p[n as usize][a] += dx[f * D + a];
            }
        }
    }
}

impl<const D: usize> Limit<D> for BackwardEulerLimit<D> {
    fn step(&mut self, x: &mut [P<D>], v: &mut [P<D>]) {
        self.nodes.predict(x, v, &mut self.y);
        self.p.copy_from_slice(x);
        let h2 = self.nodes.dt * self.nodes.dt;
        let band = matches!(self.solver, NewtonSolver::Band { .. });
        for _ in 0..self.iterations {
            if band {
                self.band_iteration(h2);
            } else {
                self.sparse_iteration(h2);
            }
        }
        self.nodes.finish(&self.p, x, v);
    }
}

/// The limit kernel of method `label` (one of [`METHODS`]) on `scene` at `dt` with
/// `iterations` (ignored by symplectic Euler).
pub fn build<const D: usize>(label: &str, scene: &Scene<D>, dt: f64, iterations: usize) -> Box<dyn Limit<D>> {
    match label {
        "pbd" => Box::new(PbdLimit::new(scene, dt, iterations, 1.0)),
        "xpbd" => Box::new(XpbdLimit::new(scene, dt, iterations)),
        "fast-mass-spring" => Box::new(FastMassSpringLimit::new(scene, dt, iterations)),
        "admm-pd" => Box::new(AdmmLimit::new(scene, dt, iterations)),
        "vbd" => Box::new(VbdLimit::new(scene, dt, iterations)),
        "symplectic-euler" => Box::new(SymplecticEulerLimit::new(scene, dt)),
        "backward-euler" => Box::new(BackwardEulerLimit::new(scene, dt, iterations)),
        other => panic!("no limit kernel for {other}"),
    }
}

/// The methods with a limit kernel.
pub const METHODS: [&str; 7] =
    ["pbd", "xpbd", "fast-mass-spring", "admm-pd", "vbd", "symplectic-euler", "backward-euler"];

/// The study's middle iteration count of `label` (1 for a method without iterations):
/// what the limits table measures and tests/limits.rs checks, from one place.
pub fn iterations(label: &str) -> usize {
    method_info(label).unwrap().study_middle_iterations().unwrap_or(1)
}

/// `label`'s options for the table: [`iterations`], and backward Euler's full Newton
/// iterations (tolerance 0, so it never stops early).
pub fn options(label: &str) -> MethodOptions {
    let mut o = MethodOptions::new();
    if label != "symplectic-euler" {
        o.insert("iterations".into(), OptionValue::Int(iterations(label) as i64));
    }
    if label == "backward-euler" {
        o.insert("tolerance".into(), OptionValue::Float(0.0));
    }
    o
}

/// A stable time step: 0.01 s, or half symplectic Euler's bound 2/ω_max (ω_max² ≤ max Σ2k/m, Gershgorin).
pub fn time_step<const D: usize>(label: &str, scene: &Scene<D>) -> f64 {
    if label != "symplectic-euler" {
        return 0.01;
    }
    let mut row = vec![0.0; scene.len()];
    for s in scene.springs() {
        row[s.i] += 2.0 * s.stiffness;
        row[s.j] += 2.0 * s.stiffness;
    }
    let w2 = (0..scene.len()).map(|n| row[n] / scene.mass(n)).fold(0.0, f64::max);
    (1.0 / w2.sqrt()).min(0.01)
}
