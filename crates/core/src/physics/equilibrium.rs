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
//!
//! Converged when ‖∇V‖₂ ≤ tolerance·‖Σ m g‖₂ (relative, default 1e-10) or when ‖∇V‖
//! reaches the round-off floor of the gradient, whichever is larger. The floor is the
//! larger of 64·ε·Σ k·l0 (the rest-length scale, the only floor of earlier versions,
//! which decides small scenes such as the default rope) and 4·‖σ‖₂, where σₙ bounds
//! the rounding error of node n's gradient entry at the current x: each spring force
//! k(l − l0)·d/l is computed from d = xⱼ − xᵢ, rounded at the scale of the coordinates,
//! so σₙ = ε·Σₛ∋ₙ kₛ(‖xᵢ‖ + ‖xⱼ‖ + l0ₛ) + ε·mₙ‖g‖. No gradient below σ can be computed:
//! a 10 000-node rope under its own weight hangs thousands of metres deep, and its
//! gradient stalls near 1e-9·‖Σ m g‖ however many iterations are made, while
//! 64·ε·Σ k·l0 stays at 1e-11.
//!
//! Compressed springs make the projected Hessian differ from the exact one, and Newton
//! with it converges only linearly (a 100×100 cloth took 953 iterations): scenes of more
//! than [`SMALL_SCENE_DOFS`] free coordinates therefore try the exact Hessian, shifted
//! until positive definite, once near the solution (comments in the loop). Smaller
//! scenes keep the original projected-only path, bit for bit: on the default cloth the
//! two paths agree to 1.6e-11 relative in lowest y at k = 1e3, 1.2e-8 at k = 1e6 and the
//! block to 1.2e-9 — differences the convergence tolerance allows (the rest-length floor
//! is loose for many stiff springs) but that would move published numbers.
//!
//! Failures are quick and name their cause: a set of free nodes connected to no pinned
//! node under nonzero gravity has no equilibrium (its net force is its weight) and is
//! refused before any iteration; and a run of 30 rejected steps in a row (μ grown by
//! 4³⁰ ≈ 1e18, the step far below round-off) ends the search with
//! [`Error::NoEquilibrium`] instead of spending the iteration limit.

use crate::error::{Error, SceneError};
use crate::model::scene::{Scene, Vector};
use crate::physics::blocks::BlockSlots;
use crate::physics::energy::{elastic_energy, elastic_gradient, gravity_energy, spring_hessian};

/// Scenes with at most this many free coordinates keep the solver's original path, Newton
/// with the projected Hessian only (see [`equilibrium_with`]).
pub const SMALL_SCENE_DOFS: usize = 1000;

/// Options of [`equilibrium`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EquilibriumOptions {
    /// Relative gradient norm ‖∇V‖/‖Σ m g‖ to reach (default 1e-10).
    pub relative_tolerance: f64,
    /// Iteration limit (default 1000).
    pub max_iterations: usize,
    /// Memory limit checked before the system is built: the generic per-node estimate,
    /// then Newton's factor with its fill-in from the symbolic analysis (default
    /// [`crate::model::limits::Limits::default`]).
    pub limits: crate::model::limits::Limits,
}

impl Default for EquilibriumOptions {
    fn default() -> Self {
        Self { relative_tolerance: 1e-10, max_iterations: 1000, limits: crate::model::limits::Limits::default() }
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
    /// The relative gradient that counted as converged: the larger of the requested
    /// tolerance and the round-off floor at the solution (module docs), / ‖Σ m g‖₂.
    pub relative_tolerance: f64,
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
    equilibrium_cancellable(scene, options, &crate::cancel::Cancel::never())
}

/// [`equilibrium_with`], polling `cancel` before each Newton iteration (it then returns
/// [`Error::Cancelled`]).
pub fn equilibrium_cancellable<const D: usize>(
    scene: &Scene<D>,
    options: &EquilibriumOptions,
    cancel: &crate::cancel::Cancel,
) -> Result<Equilibrium<D>, Error> {
    check_equilibrium_memory(&crate::physics::blocks::Footprint::new(scene), &options.limits)?;
    cancel.check("equilibrium")?;
    let free = scene.free_nodes();
    let (mut system, slots) = BlockSlots::build(scene, D, 1);
    cancel.check("equilibrium")?;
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
    if scene.gravity().norm() > 0.0
        && let Some(n) = unanchored_node(scene)
    {
        return Err(SceneError::new(
            format!("nodes[{n}].pinned"),
            false,
            format!(
                "node {n} is connected to no pinned node: under gravity {:?} m/s² the nodes connected to it fall \
                     freely and have no static equilibrium (pin one of them)",
                scene.gravity().as_slice()
            ),
        )
        .into());
    }
    let rest_floor = 64.0 * f64::EPSILON * force_scale.max(weight);
    let mut noise = vec![0.0; scene.len()];
    let mut floor_at = |x: &[Vector<D>]| rest_floor.max(4.0 * gradient_noise(scene, x, &mut noise));
    let scale = if weight > 0.0 { weight } else { force_scale.max(f64::MIN_POSITIVE) };

    let potential = |x: &[Vector<D>]| elastic_energy(scene, x) + gravity_energy(scene, x);
    let gradient = |x: &[Vector<D>], grad: &mut [Vector<D>]| -> f64 {
        elastic_gradient(scene, x, grad);
        let g = scene.gravity();
        free.iter().map(|&n| (grad[n] - g * scene.mass(n)).norm_squared()).sum::<f64>().sqrt()
    };

    let min_mass = free.iter().map(|&n| scene.mass(n)).fold(f64::INFINITY, f64::min);
    // μ has units of 1/s² (a squared frequency); start small against the stiffest spring.
    let mu0 = 1e-6 * scene.max_stiffness().max(1.0) / min_mass;
    let mut mu = mu0;
    let mut v = potential(&x);
    let mut gnorm = gradient(&x, &mut grad);
    let mut floor = floor_at(&x);
    let mut rejected_in_a_row = 0;
    for iteration in 0..options.max_iterations {
        cancel.check("equilibrium")?;
        if gnorm.is_finite() && (gnorm <= options.relative_tolerance * scale || gnorm <= floor) {
            return Ok(Equilibrium {
                positions: x,
                iterations: iteration,
                relative_gradient: gnorm / scale,
                relative_tolerance: options.relative_tolerance.max(floor / scale),
            });
        }
        if rejected_in_a_row >= 30 {
            return Err(Error::NoEquilibrium { iterations: iteration, relative_gradient: gnorm / scale });
        }
        // Near the solution (‖∇V‖ below a tenth of the weight), large scenes (and small
        // ones the projected path has not solved in 100 iterations) first try the exact
        // Hessian, shifted by up to 1000·μ₀·M until it is positive definite: Newton's
        // quadratic convergence also where springs are compressed, as in a sagging cloth.
        // Otherwise, and if that fails, the projected Hessian, always positive
        // semi-definite. Without a compressed spring the two are equal. Far from the
        // solution the projected steps are the robust ones (measured: a 100 000-node
        // rope, whose springs compress on the way, took 392 iterations with the exact
        // Hessian tried at every step, 30 with it tried near the solution only). The
        // projected-only path of small scenes is the solver's original, kept so that
        // their published rest shapes stay bit for bit (module docs).
        let exact_first = (free.len() * D > SMALL_SCENE_DOFS || iteration >= 100)
            && gnorm < 0.1 * scale
            && scene.springs().iter().any(|s| (x[s.i] - x[s.j]).norm() < s.rest_length);
        let mut attempts: [(bool, f64); 5] = [(true, mu); 5];
        let mut shift = mu;
        for attempt in attempts.iter_mut().take(4).filter(|_| exact_first) {
            *attempt = (false, shift);
            shift = (shift * 10.0).max(mu0);
        }
        let tries = if exact_first { 5 } else { 1 };
        let mut factored = false;
        for &(project, damping_rate) in &attempts[5 - tries..] {
            let values = system.values_mut();
            values.fill(0.0);
            for (f, &n) in free.iter().enumerate() {
                let damping = damping_rate * scene.mass(n);
                slots.add_diagonal(values, f, |a, b| if a == b { damping } else { 0.0 });
            }
            for (k, s) in scene.springs().iter().enumerate() {
                let h = spring_hessian(s, &x[s.i], &x[s.j], project);
                for end in [s.i, s.j] {
                    if let Some(f) = scene.free_index(end) {
                        slots.add_diagonal(values, f, |a, b| h[(a, b)]);
                    }
                }
                slots.add_off_diagonal(values, k, |a, b| -h[(a, b)]);
            }
            let ok = system.factorize("equilibrium Newton matrix").is_ok();
            cancel.check("equilibrium")?;
            if ok {
                factored = true;
                break;
            }
        }
        if !factored {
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
            floor = floor_at(&x);
            rejected_in_a_row = 0;
            mu /= 3.0;
            if mu < 1e-14 {
                mu = 0.0;
            }
        } else {
            rejected_in_a_row += 1;
            mu = if mu == 0.0 { 1e-8 } else { mu * 4.0 };
        }
    }
    Err(Error::NoEquilibrium { iterations: options.max_iterations, relative_gradient: gnorm / scale })
}

/// ‖σ‖₂, the bound on the rounding error of ∇V at `x` (N): σₙ = ε·Σₛ∋ₙ kₛ(‖xᵢ‖ + ‖xⱼ‖ +
/// l0ₛ) + ε·mₙ‖g‖ over the free nodes (module docs). `noise` is scratch of one entry per node.
fn gradient_noise<const D: usize>(scene: &Scene<D>, x: &[Vector<D>], noise: &mut [f64]) -> f64 {
    let g = scene.gravity().norm();
    for (n, e) in noise.iter_mut().enumerate() {
        *e = scene.mass(n) * g;
    }
    for s in scene.springs() {
        let e = s.stiffness * (x[s.i].norm() + x[s.j].norm() + s.rest_length);
        noise[s.i] += e;
        noise[s.j] += e;
    }
    f64::EPSILON * scene.free_nodes().iter().map(|&n| noise[n] * noise[n]).sum::<f64>().sqrt()
}

/// A free node connected (through springs) to no pinned node, if there is one: the
/// smallest such index. Union–find over the springs.
fn unanchored_node<const D: usize>(scene: &Scene<D>) -> Option<usize> {
    let mut parent: Vec<usize> = (0..scene.len()).collect();
    fn root(parent: &mut [usize], mut n: usize) -> usize {
        while parent[n] != n {
            parent[n] = parent[parent[n]];
            n = parent[n];
        }
        n
    }
    for s in scene.springs() {
        let (a, b) = (root(&mut parent, s.i), root(&mut parent, s.j));
        parent[a.max(b)] = a.min(b);
    }
    let mut anchored = vec![false; scene.len()];
    for n in 0..scene.len() {
        if scene.is_pinned(n) {
            let r = root(&mut parent, n);
            anchored[r] = true;
        }
    }
    scene.free_nodes().iter().copied().find(|&n| !anchored[root(&mut parent, n)])
}
/// Refuses, before it is built, an exact equilibrium (Newton on the D × D-block system,
/// its factor with fill-in) above `limits`' memory.
pub fn check_equilibrium_memory<const D: usize>(
    footprint: &crate::physics::blocks::Footprint<D>,
    limits: &crate::model::limits::Limits,
) -> Result<(), Error> {
    let scene = footprint.scene;
    let base = crate::model::limits::Limits::integrator_bytes(scene.len(), scene.springs().len(), D);
    limits.check_memory("exact equilibrium (generic estimate)", base)?;
    limits.check_memory("exact equilibrium (Newton's factor with fill-in)", base + footprint.newton_factor_bytes())
}
