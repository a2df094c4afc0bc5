//! The prefactored global step shared by fast mass-spring and ADMM ⊇ PD:
//! `(M + dt²·Σₛ wₛ AₛAₛᵀ) x = M y + dt²·Σₛ wₛ Aₛ tₛ` over the free nodes, where Aₛ is the
//! spring's incidence (+1 at i, −1 at j) and tₛ a per-spring target vector (Liu et al.'s
//! d, or ADMM's z − ū). The matrix is the same for every coordinate and does not depend
//! on x, so the n_free × n_free matrix is factored once per (scene, dt) and the D
//! coordinates are solved together. Pinned nodes are eliminated (docs/STUDY.md §3): their
//! columns, dt²·wₛ·x̄ₚ for each spring to a pinned node p, are precomputed once.

use crate::error::Error;
use crate::linsys::{BlockSlots, SparseCholesky};
use crate::scene::{Scene, Vector};

/// A factored global-step matrix with its pinned-node right-hand side.
pub(crate) struct GlobalStep<const D: usize> {
    system: SparseCholesky,
    /// dt²·Σ wₛ x̄ₚ per free node (the moved columns of the fixed nodes).
    pinned_rhs: Vec<Vector<D>>,
    /// dt²·wₛ per spring.
    dt2_weight: Vec<f64>,
    /// Column-major n_free × D right-hand side / solution.
    rhs: Vec<f64>,
}

impl<const D: usize> GlobalStep<D> {
    /// Assembles and factors `M + dt²·Σ wₛ AₛAₛᵀ` for `scene`, one weight per spring.
    pub(crate) fn new(scene: &Scene<D>, dt: f64, weights: &[f64], context: &'static str) -> Result<Self, Error> {
        let (mut system, slots) = BlockSlots::build(scene, 1, D);
        let dt2 = dt * dt;
        let nf = scene.free_nodes().len();
        let mut pinned_rhs = vec![Vector::<D>::zeros(); nf];
        let values = system.values_mut();
        for (f, &n) in scene.free_nodes().iter().enumerate() {
            slots.add_diagonal(values, f, |_, _| scene.mass(n));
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
        Ok(Self { system, pinned_rhs, dt2_weight: weights.iter().map(|w| w * dt2).collect(), rhs: vec![0.0; nf * D] })
    }

    /// Solves for the free nodes of `x` given the inertial prediction `y` and one target
    /// vector per spring; pinned entries of `x` are left untouched.
    pub(crate) fn solve(&mut self, scene: &Scene<D>, y: &[Vector<D>], targets: &[Vector<D>], x: &mut [Vector<D>]) {
        let nf = scene.free_nodes().len();
        for (f, &n) in scene.free_nodes().iter().enumerate() {
            let b = y[n] * scene.mass(n) + self.pinned_rhs[f];
            for a in 0..D {
                self.rhs[a * nf + f] = b[a];
            }
        }
        for (k, s) in scene.springs().iter().enumerate() {
            let t = targets[k] * self.dt2_weight[k];
            if let Some(f) = scene.free_index(s.i) {
                for a in 0..D {
                    self.rhs[a * nf + f] += t[a];
                }
            }
            if let Some(f) = scene.free_index(s.j) {
                for a in 0..D {
                    self.rhs[a * nf + f] -= t[a];
                }
            }
        }
        self.system.solve_in_place(&mut self.rhs, D);
        for (f, &n) in scene.free_nodes().iter().enumerate() {
            for a in 0..D {
                x[n][a] = self.rhs[a * nf + f];
            }
        }
    }
}

/// How the local/global iterations of a step are started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WarmStart {
    /// x⁰ = y, the inertial prediction (the papers' choice).
    Inertial,
    /// x⁰ = xₙ, the previous positions.
    Previous,
}

impl WarmStart {
    /// Writes the first iterate into `x`: the inertial prediction `y` or the previous positions.
    pub(crate) fn first_iterate<const D: usize>(self, y: &[Vector<D>], current: &crate::State<D>, x: &mut [Vector<D>]) {
        x.copy_from_slice(match self {
            WarmStart::Inertial => y,
            WarmStart::Previous => &current.positions,
        });
    }
}
