//! The exact static equilibrium: the rest shape that minimises the total potential
//! energy V(x) = E_elastic(x) − Σ mᵢ g·xᵢ, found without any time integrator.
//!
//! Method: Newton on V with the PSD-projected spring Hessian and Levenberg–Marquardt
//! damping `(H + μ·M) Δx = −∇V`. From the straight start of a rope H has no transverse
//! stiffness (every spring is at rest length), so pure Newton is singular there; the
//! damping term μ·M makes the first steps gradient-like, and μ shrinks by 3× after each
//! accepted step (grows 4× after a rejected one), so Newton's quadratic convergence
//! takes over near the solution. A step is accepted if V decreases, or — once V is at
//! its round-off floor — if V does not increase beyond round-off and ‖∇V‖ decreases.
//! Converged when ‖∇V‖₂ ≤ tolerance·‖Σ m g‖₂ (relative, default 1e-10) or when ‖∇V‖
//! reaches the round-off floor of the spring forces (64·ε·Σ k·l, reported as such).

use crate::energy::{elastic_energy, elastic_gradient, gravity_energy, spring_hessian};
use crate::error::Error;
use crate::linsys::BlockSlots;
use crate::scene::{Scene, Vector};

/// Options of [`equilibrium`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EquilibriumOptions {
    /// Relative gradient norm ‖∇V‖/‖Σ m g‖ to reach (default 1e-10).
    pub relative_tolerance: f64,
    /// Iteration limit (default 1000).
    pub max_iterations: usize,
}

impl Default for EquilibriumOptions {
    fn default() -> Self {
        Self { relative_tolerance: 1e-10, max_iterations: 1000 }
    }
}

/// A static equilibrium and how it was reached.
#[derive(Debug, Clone, PartialEq)]
pub struct Equilibrium<const D: usize> {
    /// Rest positions of every node (m).
    pub positions: Vec<Vector<D>>,
    /// Newton iterations (accepted and rejected steps).
    pub iterations: usize,
    /// Final ‖∇V‖₂ / ‖Σ m g‖₂.
    pub relative_gradient: f64,
}

impl<const D: usize> Equilibrium<D> {
    /// The lowest y coordinate of the rest shape (m).
    pub fn lowest_y(&self) -> f64 {
        self.positions.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min)
    }
}

/// The exact static equilibrium of `scene` with default options.
pub fn equilibrium<const D: usize>(scene: &Scene<D>) -> Result<Equilibrium<D>, Error> {
    equilibrium_with(scene, &EquilibriumOptions::default())
}

/// The exact static equilibrium of `scene`, started from its initial positions.
pub fn equilibrium_with<const D: usize>(
    scene: &Scene<D>,
    options: &EquilibriumOptions,
) -> Result<Equilibrium<D>, Error> {
    let free = scene.free_nodes();
    let (mut system, slots) = BlockSlots::build(scene, D, 1);
    let mut x = scene.initial_positions();
    let mut trial = x.clone();
    let mut grad = vec![Vector::<D>::zeros(); scene.len()];
    let mut trial_grad = grad.clone();
    let mut dx = vec![0.0; system.dim()];

    let weight = free.iter().map(|&n| (scene.gravity() * scene.mass(n)).norm_squared()).sum::<f64>().sqrt();
    let force_scale: f64 = scene.springs().iter().map(|s| s.stiffness * s.rest_length).sum();
    // With forces near f64's limit these sums overflow, and an infinite scale would make
    // the convergence tests below pass at once (∞ ≤ ∞) with a meaningless result.
    for (name, value) in [("weight ‖Σ m·g‖ (N)", weight), ("force scale Σ k·l (N)", force_scale)] {
        if !value.is_finite() {
            return Err(Error::parameter(name, value, "overflows f64: the scene's forces are too large"));
        }
    }
    let floor = 64.0 * f64::EPSILON * force_scale.max(weight);
    let scale = if weight > 0.0 { weight } else { force_scale.max(f64::MIN_POSITIVE) };

    let potential = |x: &[Vector<D>]| elastic_energy(scene, x) + gravity_energy(scene, x);
    let gradient = |x: &[Vector<D>], grad: &mut [Vector<D>]| -> f64 {
        elastic_gradient(scene, x, grad);
        let g = scene.gravity();
        free.iter().map(|&n| (grad[n] - g * scene.mass(n)).norm_squared()).sum::<f64>().sqrt()
    };

    let min_mass = free.iter().map(|&n| scene.mass(n)).fold(f64::INFINITY, f64::min);
    // μ has units of 1/s² (a squared frequency); start small against the stiffest spring.
    let mut mu = 1e-6 * scene.max_stiffness().max(1.0) / min_mass;
    let mut v = potential(&x);
    let mut gnorm = gradient(&x, &mut grad);
    for iteration in 0..options.max_iterations {
        if gnorm.is_finite() && (gnorm <= options.relative_tolerance * scale || gnorm <= floor) {
            return Ok(Equilibrium { positions: x, iterations: iteration, relative_gradient: gnorm / scale });
        }
        let values = system.values_mut();
        values.fill(0.0);
        for (f, &n) in free.iter().enumerate() {
            let damping = mu * scene.mass(n);
            slots.add_diagonal(values, f, |a, b| if a == b { damping } else { 0.0 });
        }
        for (k, s) in scene.springs().iter().enumerate() {
            let h = spring_hessian(s, &x[s.i], &x[s.j], true);
            for end in [s.i, s.j] {
                if let Some(f) = scene.free_index(end) {
                    slots.add_diagonal(values, f, |a, b| h[(a, b)]);
                }
            }
            slots.add_off_diagonal(values, k, |a, b| -h[(a, b)]);
        }
        if system.factorize("equilibrium Newton matrix").is_err() {
            mu = (mu * 10.0).max(1e-12);
            continue;
        }
        let g = scene.gravity();
        for (f, &n) in free.iter().enumerate() {
            for a in 0..D {
                dx[f * D + a] = -(grad[n][a] - g[a] * scene.mass(n));
            }
        }
        system.solve_in_place(&mut dx, 1);
        trial.copy_from_slice(&x);
        for (f, &n) in free.iter().enumerate() {
            for a in 0..D {
                trial[n][a] += dx[f * D + a];
            }
        }
        let v_trial = potential(&trial);
        let round_off = 16.0 * f64::EPSILON * (v.abs() + elastic_energy(scene, &x) + 1.0);
        let g_trial = gradient(&trial, &mut trial_grad);
        let accept = v_trial.is_finite() && (v_trial < v || (v_trial <= v + round_off && g_trial < gnorm));
        if accept {
            std::mem::swap(&mut x, &mut trial);
            std::mem::swap(&mut grad, &mut trial_grad);
            v = v_trial;
            gnorm = g_trial;
            mu /= 3.0;
            if mu < 1e-14 {
                mu = 0.0;
            }
        } else {
            mu = if mu == 0.0 { 1e-8 } else { mu * 4.0 };
        }
    }
    Err(Error::NoEquilibrium { iterations: options.max_iterations, relative_gradient: gnorm / scale })
}
