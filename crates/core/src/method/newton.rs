//! Newton's method on an incremental potential of backward-Euler shape, shared by every
//! Newton-solved implicit integrator (backward Euler, implicit midpoint, BDF2, Newmark).
//!
//! Each of those methods reduces its step to one nonlinear system over the free nodes,
//! `r(u) = M(u − y)/h² + ∇E(u) = 0` (N), the stationarity condition of
//! `Φ_h(u) = ½‖u − y‖²_M/h² + E(u)` (Gast & Schroeder 2014's optimisation form; Liu et al.
//! 2013 eq. 7 for backward Euler): only the unknown u, the prediction y and the scale h²
//! differ (backward Euler u = xₙ₊₁, h² = dt²; implicit midpoint u = x_{n+½}, h² = dt²/4;
//! BDF2 h² = 4dt²/9; Newmark h² = β·dt²). Newton solves `(M + h²·H(u)) Δu = −h²·r(u)` with
//! pinned nodes eliminated (docs/STUDY.md §3), H the spring Hessian with the PSD
//! projection of [`crate::energy::spring_hessian`], an optional backtracking (Armijo)
//! line search on Φ_h, and stops once max|r| is below the tolerance (or its round-off
//! floor). The symbolic factorisation is done once; each iteration refactors in place.
//!
//! Physical damping (docs/damping.md) is the force f_d = −C(u)·v(u) with the velocity the
//! method sees at u, v(u) = (u − b)/h_v (backward Euler b = xₙ, h_v = dt; implicit midpoint
//! b = xₙ, h_v = dt/2, the midpoint velocity; BDF2 b = (4xₙ − xₙ₋₁)/3, h_v = 2dt/3; Newmark
//! b = x̂ − h_v·v̂, h_v = β·dt/γ). It enters the residual as `r(u) − f_d(u, v(u))` and
//! Newton's matrix as `M + h²H + (h²/h_v)·C(u)` — f_d's ∂/∂v times ∂v/∂u = 1/h_v. The term
//! (∂C/∂u)·v is dropped, as Baraff & Witkin 1998 (their damping-forces section) drop the
//! non-symmetric part of a damping force's Jacobian: it is not symmetric (dashpots) or needs
//! E's third derivatives (β·K), and without it the matrix stays symmetric positive definite
//! for the same Cholesky. Newton then converges linearly, still to the exact root of r. With
//! damping r is no longer the gradient of Φ_h, so the line search's merit function is the
//! residual norm: a step α is accepted when ‖r(u + α·Δu)‖₂ ≤ (1 − 10⁻⁴α)‖r(u)‖₂ (the Armijo
//! rule for nonlinear equations, Kelley 2003, Solving Nonlinear Equations with Newton's
//! Method, §1.6). Undamped scenes run exactly the undamped arithmetic.

use super::options::method_config;
use super::{MethodOptions, at_least_one, non_negative, parse_config};
use crate::error::Error;
use crate::model::scene::{Scene, Vector};
use crate::parallel::{Disjoint, MIN_TASK_LEN, is_large, parallel_max};
use crate::physics::blocks::BlockSlots;
use crate::physics::energy::{
    SpringGather, add_damping_force, add_damping_matrix, elastic_energy, spring_hessian, spring_terms,
};
use crate::physics::linsys::SparseCholesky;
use nalgebra::SMatrix;
use rayon::prelude::*;

method_config! {
    /// Newton's settings: the configuration of backward Euler, implicit midpoint and BDF2,
    /// and Newmark's shared part.
    pub struct NewtonConfig {
        iterations: usize = "5", "1", alias "newton_iterations",
            "Newton iterations per step (alias newton_iterations); 1 = the study's linearised step";
        /// Newton also stops below the residual's round-off floor
        /// 64·ε·(max k·l₀ + max m·(extent + 1 m)/h²); 0 runs every iteration.
        tolerance: f64 = "1e-9", "N",
            "stop early once the force imbalance max|M(x−y)/dt² + ∇E| is below this";
        line_search: bool = "false", "-", "backtracking (Armijo) line search on the incremental potential";
    }
}

impl NewtonConfig {
    /// Parses and checks the options of `method` (iterations ≥ 1, tolerance finite ≥ 0).
    pub(crate) fn parse(method: &str, options: &MethodOptions) -> Result<Self, Error> {
        let config: Self = parse_config(method, options)?;
        config.check(method)?;
        Ok(config)
    }

    /// Checks iterations ≥ 1 and a finite tolerance ≥ 0.
    pub(crate) fn check(&self, method: &str) -> Result<(), Error> {
        at_least_one(method, "iterations", self.iterations)?;
        non_negative(method, "tolerance", self.tolerance)?;
        Ok(())
    }
}

/// What a Newton-solved method's run needs (see [`super::Resources`]): Newton's sparse
/// matrix and its factor with fill-in, and at most `iterations` Newton iterations a step.
pub(crate) fn resources<const D: usize>(fp: &super::Footprint<D>, iterations: usize) -> super::Resources {
    super::Resources { bytes: fp.newton_solver_bytes(), work_per_step: iterations as f64 }
}

/// Newton's solver of `r(u) = 0` for one scene: matrix, pattern and buffers allocated once.
pub(crate) struct Newton<const D: usize> {
    config: NewtonConfig,
    context: &'static str,
    system: SparseCholesky,
    slots: BlockSlots,
    /// The iterate u (all nodes; pinned entries are the start's).
    x: Vec<Vector<D>>,
    /// The prediction y, filled by the caller before [`Newton::solve`].
    y: Vec<Vector<D>>,
    trial: Vec<Vector<D>>,
    /// h²·r = M(u − y) + h²∇E(u) over all nodes (rows of pinned nodes unused).
    r: Vec<Vector<D>>,
    /// Newton's step, in the factor's permuted order: unknown i (free node i / D, axis
    /// i % D) is `dx[at[i]]` (`SparseCholesky::positions`), so that the solve reads and
    /// writes it in place (two copies a solve fewer; the same bits).
    dx: Vec<f64>,
    at: Vec<usize>,
    /// max k·l₀ and max m·(extent + 1 m): the scales of the residual's round-off floor.
    spring_scale: f64,
    mass_extent: f64,
    /// The parallel residual of large scenes (same bits as the serial one).
    gather: Option<SpringGather<D>>,
    /// Large scenes: each spring's h²-scaled Hessian block, for the parallel assembly
    /// ([`BlockSlots::assemble_gathered`]; empty otherwise).
    blocks: Vec<SMatrix<f64, D, D>>,
    /// Whether the scene is damped; then `base` b and `h_v` give the damping's velocity
    /// v(u) = (u − b)/h_v, and `v`, `fd` are scratch (all three empty when undamped).
    damped: bool,
    base: Vec<Vector<D>>,
    h_v: f64,
    v: Vec<Vector<D>>,
    fd: Vec<Vector<D>>,
}

impl<const D: usize> Newton<D> {
    /// The solver for `scene`; `context` names the matrix in a factorisation error.
    pub(crate) fn new(scene: &Scene<D>, config: NewtonConfig, context: &'static str) -> Self {
        let (system, slots) = BlockSlots::build(scene, D, 1);
        let slots = slots.with_spring_table(scene);
        let n = scene.len();
        let spring_scale = scene.springs().iter().map(|s| s.stiffness * s.rest_length).fold(0.0, f64::max);
        let extent = scene.nodes().iter().map(|n| n.position.amax()).fold(0.0, f64::max) + 1.0;
        let mass_extent = scene.nodes().iter().map(|n| n.mass).fold(0.0, f64::max) * extent;
        let damped = scene.is_damped();
        let damped_len = if damped { n } else { 0 };
        Self {
            damped,
            base: vec![Vector::<D>::zeros(); damped_len],
            h_v: 1.0,
            v: vec![Vector::<D>::zeros(); damped_len],
            fd: vec![Vector::<D>::zeros(); damped_len],
            gather: is_large(scene.springs().len()).then(|| SpringGather::new(scene)),
            blocks: if is_large(scene.springs().len()) {
                vec![SMatrix::zeros(); scene.springs().len()]
            } else {
                Vec::new()
            },
            config,
            context,
            dx: vec![0.0; system.dim()],
            at: system.positions().map_or_else(|| (0..system.dim()).collect(), <[usize]>::to_vec),
            system,
            slots,
            x: vec![Vector::<D>::zeros(); n],
            y: vec![Vector::<D>::zeros(); n],
            trial: vec![Vector::<D>::zeros(); n],
            r: vec![Vector::<D>::zeros(); n],
            spring_scale,
            mass_extent,
        }
    }

    /// The prediction y, to fill before [`Newton::solve`] (pinned entries unused).
    pub(crate) fn y_mut(&mut self) -> &mut [Vector<D>] {
        &mut self.y
    }

    /// With damping, sets h_v (s) and returns the base b to fill before [`Newton::solve`]:
    /// the damping force sees v(u) = (u − b)/h_v (module docs). Empty when undamped.
    pub(crate) fn damping_base_mut(&mut self, h_v: f64) -> &mut [Vector<D>] {
        self.h_v = h_v;
        &mut self.base
    }

    /// With damping, sets h_v (s) and the base b = `base` (the usual b = xₙ); a no-op when
    /// undamped.
    pub(crate) fn set_damping_base(&mut self, h_v: f64, base: &[Vector<D>]) {
        if self.damped {
            self.h_v = h_v;
            self.base.copy_from_slice(base);
        }
    }

    /// Whether the scene is damped (then [`Newton::damping_base_mut`] must be filled).
    pub(crate) fn is_damped(&self) -> bool {
        self.damped
    }

    /// The last solve's iterate u.
    pub(crate) fn solution(&self) -> &[Vector<D>] {
        &self.x
    }

    /// h²·Φ_h(u) = ½‖u − y‖²_M + h²·E(u), the line search's merit function.
    fn potential(&self, scene: &Scene<D>, h2: f64, x: &[Vector<D>]) -> f64 {
        let inertia: f64 =
            scene.free_nodes().iter().map(|&n| 0.5 * scene.mass(n) * (x[n] - self.y[n]).norm_squared()).sum();
        inertia + h2 * elastic_energy(scene, x)
    }

    /// Fills `r` = M(u − y) + h²∇E(u) (− h²·f_d(u, v(u)) with damping) and returns
    /// max|r|/h² (N).
    fn residual(&mut self, scene: &Scene<D>, h2: f64) -> f64 {
        if let Some(gather) = &mut self.gather {
            // Large scenes: the same sums in parallel, with the serial loop's bits.
            let (x, y) = (&self.x, &self.y);
            gather.accumulate(scene, x, Some(h2), |n| (x[n] - y[n]) * scene.mass(n), &mut self.r);
        } else {
            for n in 0..scene.len() {
                self.r[n] = (self.x[n] - self.y[n]) * scene.mass(n);
            }
            for s in scene.springs() {
                let g = spring_terms(s, &self.x[s.i], &self.x[s.j]).gradient * h2;
                self.r[s.i] += g;
                self.r[s.j] -= g;
            }
        }
        if self.damped {
            for n in 0..scene.len() {
                self.v[n] = (self.x[n] - self.base[n]) / self.h_v;
            }
            self.fd.fill(Vector::<D>::zeros());
            add_damping_force(scene, &self.x, &self.v, &mut self.fd);
            for &n in scene.free_nodes() {
                self.r[n] -= self.fd[n] * h2;
            }
        }
        // A non-finite iterate must never look converged. A maximum: the order (and the
        // parallel split of large scenes) does not matter.
        let size = |c: f64| if c.is_finite() { c.abs() } else { f64::INFINITY };
        let free = scene.free_nodes();
        let worst = if self.gather.is_some() {
            let r = &self.r;
            parallel_max(free.len(), |f| r[free[f]].iter().fold(0.0, |w: f64, &c| w.max(size(c))))
        } else {
            free.iter().flat_map(|&n| self.r[n].iter()).fold(0.0, |w: f64, &c| w.max(size(c)))
        };
        worst / h2
    }

    /// ‖h²·r‖₂ over the free nodes (the merit function of the damped line search).
    fn residual_norm(&self, scene: &Scene<D>) -> f64 {
        scene.free_nodes().iter().map(|&n| self.r[n].norm_squared()).sum::<f64>().sqrt()
    }

    /// Assembles M + h²·H(u) (+ (h²/h_v)·C(u) with damping) and factors it.
    fn factor(&mut self, scene: &Scene<D>, h2: f64) -> Result<(), Error> {
        let values = self.system.values_mut();
        // Large scenes on two or more threads: the Hessian blocks, then the matrix, in
        // parallel, with the serial loop's bits.
        if let Some(gather) = self.gather.as_ref().filter(|_| rayon::current_num_threads() > 1) {
            let x = &self.x;
            crate::cpu::parallel(|t| {
                self.blocks
                    .par_iter_mut()
                    .zip(scene.springs())
                    .with_min_len(MIN_TASK_LEN)
                    .for_each_init(|| t.clock(), |_, (h, s)| *h = spring_hessian(s, &x[s.i], &x[s.j], true) * h2)
            });
            self.slots.assemble_gathered(values, scene, gather.springs(), &self.blocks);
            if self.damped {
                add_damping_matrix(scene, &self.x, h2 / self.h_v, &self.slots, values);
            }
            return self.system.factorize(self.context);
        }
        values.fill(0.0);
        for (f, &n) in scene.free_nodes().iter().enumerate() {
            let m = scene.mass(n);
            self.slots.add_diagonal(values, f, |a, b| if a == b { m } else { 0.0 });
        }
        for (k, s) in scene.springs().iter().enumerate() {
            let h = spring_hessian(s, &self.x[s.i], &self.x[s.j], true) * h2;
            self.slots.add_spring(values, scene, k, &h);
        }
        if self.damped {
            add_damping_matrix(scene, &self.x, h2 / self.h_v, &self.slots, values);
        }
        self.system.factorize(self.context)
    }

    /// dx = −r over the free nodes, in the factor's order (in parallel on large scenes).
    fn fill_step(&mut self, scene: &Scene<D>) {
        let (r, at, free) = (&self.r, &self.at, scene.free_nodes());
        if self.gather.is_none() {
            for (f, &n) in free.iter().enumerate() {
                for a in 0..D {
                    self.dx[at[f * D + a]] = -r[n][a];
                }
            }
            return;
        }
        let dx = Disjoint::new(&mut self.dx);
        crate::cpu::parallel(|t| {
            free.par_iter().enumerate().with_min_len(MIN_TASK_LEN).for_each_init(
                || t.clock(),
                |_, (f, &n)| {
                    for a in 0..D {
                        // SAFETY: `at` is a permutation: unknown f·D + a's entry is its own.
                        unsafe { dx.set(at[f * D + a], -r[n][a]) };
                    }
                },
            )
        });
    }

    /// u += α·dx over the free nodes (in parallel on large scenes).
    fn take_step(&mut self, scene: &Scene<D>, alpha: f64) {
        let (dx, at, free) = (&self.dx, &self.at, scene.free_nodes());
        let step = |f: usize, x: &mut Vector<D>| {
            for a in 0..D {
                x[a] += alpha * dx[at[f * D + a]];
            }
        };
        if self.gather.is_none() {
            for (f, &n) in free.iter().enumerate() {
                step(f, &mut self.x[n]);
            }
            return;
        }
        let x = Disjoint::new(&mut self.x);
        crate::cpu::parallel(|t| {
            free.par_iter().enumerate().with_min_len(MIN_TASK_LEN).for_each_init(
                || t.clock(),
                |_, (f, &n)| {
                    // SAFETY: each free node is its own.
                    let mut v = unsafe { x.get(n) };
                    step(f, &mut v);
                    unsafe { x.set(n, v) };
                },
            )
        });
    }

    /// Solves r(u) = 0 with scale `h2` = h² (s²) from u⁰ = `start` (pinned nodes keep
    /// their `start` positions), with the prediction y set beforehand. Returns the
    /// iterations used and the final max|r| (N).
    pub(crate) fn solve(&mut self, scene: &Scene<D>, h2: f64, start: &[Vector<D>]) -> Result<(usize, f64), Error> {
        // The residual cannot be computed more precisely than the rounding of its terms:
        // spring forces k·(l − l₀) and inertia m·(u − y)/h². A tolerance below that floor
        // would make Newton spend every iteration on round-off (e.g. k = 1e8 N/m).
        let floor = 64.0 * f64::EPSILON * (self.spring_scale + self.mass_extent / h2);
        // Zero asks for every iteration, whatever the residual.
        let tolerance = if self.config.tolerance == 0.0 { 0.0 } else { self.config.tolerance.max(floor) };
        self.x.copy_from_slice(start);
        let mut residual = self.residual(scene, h2);
        let mut used = 0;
        while used < self.config.iterations && residual > tolerance {
            self.factor(scene, h2)?;
            self.fill_step(scene);
            self.system.solve_permuted_in_place(&mut self.dx, 1);
            let mut alpha = 1.0;
            if self.config.line_search && self.damped {
                // Armijo on ‖r‖ (module docs): r is not a gradient with damping.
                let merit0 = self.residual_norm(scene);
                for _ in 0..40 {
                    self.trial.copy_from_slice(&self.x);
                    for (f, &n) in scene.free_nodes().iter().enumerate() {
                        for a in 0..D {
                            self.trial[n][a] += alpha * self.dx[self.at[f * D + a]];
                        }
                    }
                    std::mem::swap(&mut self.x, &mut self.trial);
                    self.residual(scene, h2);
                    let merit = self.residual_norm(scene);
                    std::mem::swap(&mut self.x, &mut self.trial);
                    if merit <= (1.0 - 1e-4 * alpha) * merit0 {
                        break;
                    }
                    alpha *= 0.5;
                }
                // r now holds the last trial's residual; the update below recomputes it.
            } else if self.config.line_search {
                let phi0 = self.potential(scene, h2, &self.x);
                // Directional derivative of h²·Φ_h along dx.
                let slope: f64 = scene
                    .free_nodes()
                    .iter()
                    .enumerate()
                    .map(|(f, &n)| (0..D).map(|a| self.r[n][a] * self.dx[self.at[f * D + a]]).sum::<f64>())
                    .sum();
                for _ in 0..40 {
                    self.trial.copy_from_slice(&self.x);
                    for (f, &n) in scene.free_nodes().iter().enumerate() {
                        for a in 0..D {
                            self.trial[n][a] += alpha * self.dx[self.at[f * D + a]];
                        }
                    }
                    if self.potential(scene, h2, &self.trial) <= phi0 + 1e-4 * alpha * slope {
                        break;
                    }
                    alpha *= 0.5;
                }
            }
            self.take_step(scene, alpha);
            used += 1;
            residual = self.residual(scene, h2);
        }
        Ok((used, residual))
    }
}
