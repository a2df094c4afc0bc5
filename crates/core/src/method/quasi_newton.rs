//! Quasi-Newton (L-BFGS) on the incremental potential (Liu, Bouaziz, Kavan 2017,
//! "Quasi-Newton Methods for Real-Time Simulation of Hyperelastic Materials", ACM TOG 36(3)).
//!
//! Backward Euler as `x = argmin Φ(x)`, `dt²Φ(x) = ½‖x − y‖²_M + dt² E(x)`,
//! `y = xₙ + dt·vₙ + dt²·g`, minimised by L-BFGS (Algorithm 1 of the paper, Nocedal &
//! Wright Alg. 7.4 two-loop recursion) whose initial Hessian is the constant matrix of
//! Projective Dynamics / fast mass-spring, `H₀ = M + dt²·L` (L the stiffness-weighted
//! graph Laplacian, §4.2 of the paper), factored once per (scene, dt) with pinned nodes
//! eliminated (docs/STUDY.md §3). Each iteration: gradient `∇ = M(x − y) + dt²∇E(x)`,
//! direction `d = −H∇` by the two-loop recursion over the last `history` pairs, then a
//! backtracking (Armijo) line search on Φ (§4.3) that, where Φ's change is within its
//! round-off, decides by the directional derivative (Hager & Zhang's approximate Wolfe
//! conditions, see the line search's docs), so Φ never rises beyond its round-off and
//! the step converges to the round-off floor. Pairs with non-positive curvature sᵀt are
//! skipped; when the line search finds no step along the L-BFGS direction the history is
//! dropped and H₀'s direction is tried. The iterations stop early once the gradient is
//! below its round-off floor, and the step reports the iterations it ran. Starts at x⁰ = y (`initial_guess =
//! inertial`, the paper's) or xₙ (`previous`). `v = (x − xₙ)/dt`.
//!
//! Physical damping (docs/damping.md): L-BFGS and its line search need a potential, and
//! the damping force −C(x)·v is not a gradient. The method therefore adds the Rayleigh
//! dissipation function (Goldstein, Classical Mechanics, §1.5) with C frozen at xₙ, as
//! optimisation integrators do (Gast, Schroeder, Stomakhin, Jiang, Teran 2015, "Optimization
//! integrator for large time steps", IEEE TVCG 21(10)):
//! `Φ(x) += (x − xₙ)ᵀC(xₙ)(x − xₙ)/(2dt)`, so `∇Φ += C(xₙ)·v`: the minimiser solves
//! backward Euler with the damping force −C(xₙ)·v (linearly implicit in C). That differs
//! from `backward-euler`, which evaluates C at the new positions, by O(dt·|Δx|) in C; both
//! are first order, and both leave every static equilibrium unchanged (v = 0 there).
//! H₀ stays M + dt²L (constant, factored once): L-BFGS learns the damping's curvature.

use super::options::{InitialGuess, MethodConfig, PREDICTIONS, method_config};
use super::{
    Footprint, Integrator, MethodInfo, MethodOptions, Resources, StepReport, at_least_one, finish_step, parse_config,
};
use crate::error::Error;
use crate::model::scene::{Scene, State, Vector};
use crate::physics::blocks::BlockSlots;
use crate::physics::energy::NodeSums;
use crate::physics::energy::{damping_block, elastic_energy, spring_terms};
use crate::physics::linsys::SparseCholesky;

/// Registry entry.
pub const INFO: MethodInfo = MethodInfo {
    name: "quasi-newton",
    summary: "L-BFGS on implicit Euler with the prefactored M + dt^2 L as initial Hessian and a line search",
    reference: "Liu, Bouaziz, Kavan 2017, Quasi-Newton methods for real-time simulation of hyperelastic materials",
    options: <QuasiNewtonConfig as MethodConfig>::OPTIONS,
    study: None,
    role: super::Role::Integrator,
    uses_stiffness: true,
    damping: super::DampingSupport::ALL,
    family: super::Family::Implicit,
    color: [117, 112, 179],
    accelerations: &[],
    converges_to_implicit: true,
    extended: Some(&[1, 10, 30]),
};

method_config! {
    /// Configuration of [`QuasiNewton`].
    pub struct QuasiNewtonConfig {
        iterations: usize = "10", "1", "L-BFGS iterations per step";
        history: usize = "5", "1", "L-BFGS history: (s, t) pairs kept";
        initial_guess: InitialGuess = "inertial", "-",
            "first iterate: inertial (x0 = y, with gravity), previous (x0 = x_n) or extrapolated (x0 = x_n + dt v_n, Liu et al. 2013)";
    }
}

/// What a run needs (see [`super::Resources`]): the prefactored initial Hessian with
/// fill-in and the L-BFGS `history` (s, t) pairs; `iterations` iterations a step.
pub fn resources<const D: usize>(fp: &Footprint<D>, _dt: f64, options: &MethodOptions) -> Result<Resources, Error> {
    let config: QuasiNewtonConfig = parse_config(INFO.name, options)?;
    let len = (fp.scene.free_nodes().len() * D) as f64;
    let history = config.history as f64;
    Ok(Resources {
        bytes: fp.laplacian_factor_bytes() + 8.0 * (2.0 * history * len + 2.0 * history),
        work_per_step: config.iterations as f64,
    })
}

/// Builds the integrator from registry options.
pub fn build<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<QuasiNewton<D>, Error> {
    let config: QuasiNewtonConfig = parse_config(INFO.name, options)?;
    at_least_one(INFO.name, "iterations", config.iterations)?;
    at_least_one(INFO.name, "history", config.history)?;
    config.initial_guess.check(INFO.name, "initial_guess", &PREDICTIONS)?;
    QuasiNewton::new(scene, dt, config)
}

/// L-BFGS with the Projective-Dynamics initial Hessian; see the module docs.
pub struct QuasiNewton<const D: usize> {
    scene: Scene<D>,
    dt: f64,
    config: QuasiNewtonConfig,
    /// H₀ = M + dt²L over the free nodes, factored once.
    h0: SparseCholesky,
    x: Vec<Vector<D>>,
    y: Vec<Vector<D>>,
    trial: Vec<Vector<D>>,
    /// Free-coordinate vectors, column-major (coordinate a of free node f at a·n_free + f).
    gradient: Vec<f64>,
    trial_gradient: Vec<f64>,
    direction: Vec<f64>,
    /// History ring: sₖ, tₖ and ρₖ = 1/(sₖᵀtₖ); `alpha` is the two-loop scratch.
    s: Vec<Vec<f64>>,
    t: Vec<Vec<f64>>,
    rho: Vec<f64>,
    alpha: Vec<f64>,
    /// Per-node scratch for ∇E.
    node_gradient: Vec<Vector<D>>,
    /// The frozen damping C(xₙ) of the current step, when the scene is damped.
    damping: Option<FrozenDamping<D>>,
    /// The elastic energy of the last step's output ([`Integrator::output_elastic`]).
    output_elastic: Option<f64>,
    /// While measuring its output ([`Integrator::measure_output`]): the sums of the last
    /// step's output.
    output: Option<NodeSums<D>>,
}

/// C(xₙ) of one step: α and each spring's block Bₛ(xₙ) ([`damping_block`]), with xₙ.
struct FrozenDamping<const D: usize> {
    alpha: f64,
    blocks: Vec<nalgebra::SMatrix<f64, D, D>>,
    xn: Vec<Vector<D>>,
}

impl<const D: usize> FrozenDamping<D> {
    /// Freezes C at `xn`.
    fn freeze(&mut self, scene: &Scene<D>, xn: &[Vector<D>]) {
        let r = scene.rayleigh();
        for (b, s) in self.blocks.iter_mut().zip(scene.springs()) {
            *b = damping_block(s, &r, &xn[s.i], &xn[s.j]);
        }
        self.xn.copy_from_slice(xn);
    }

    /// (x − xₙ)ᵀC(xₙ)(x − xₙ) (pinned nodes have x = xₙ).
    fn quadratic(&self, scene: &Scene<D>, x: &[Vector<D>]) -> f64 {
        let mass: f64 = scene.free_nodes().iter().map(|&n| scene.mass(n) * (x[n] - self.xn[n]).norm_squared()).sum();
        let springs: f64 = scene
            .springs()
            .iter()
            .zip(&self.blocks)
            .map(|(s, b)| {
                let u = (x[s.i] - self.xn[s.i]) - (x[s.j] - self.xn[s.j]);
                u.dot(&(b * u))
            })
            .sum();
        self.alpha * mass + springs
    }

    /// Adds C(xₙ)(x − xₙ)·`scale` to `node`.
    fn add_product(&self, scene: &Scene<D>, x: &[Vector<D>], scale: f64, node: &mut [Vector<D>]) {
        for &n in scene.free_nodes() {
            node[n] += (x[n] - self.xn[n]) * (self.alpha * scene.mass(n) * scale);
        }
        for (s, b) in scene.springs().iter().zip(&self.blocks) {
            let u = (x[s.i] - self.xn[s.i]) - (x[s.j] - self.xn[s.j]);
            let f = b * u * scale;
            node[s.i] += f;
            node[s.j] -= f;
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(p, q)| p * q).sum()
}

impl<const D: usize> QuasiNewton<D> {
    /// The integrator for `scene` with time step `dt` (s); factors M + dt²L once.
    pub fn new(scene: &Scene<D>, dt: f64, config: QuasiNewtonConfig) -> Result<Self, Error> {
        let (mut h0, slots) = BlockSlots::build(scene, 1, D);
        let dt2 = dt * dt;
        let values = h0.values_mut();
        for (f, &n) in scene.free_nodes().iter().enumerate() {
            slots.add_diagonal(values, f, |_, _| scene.mass(n));
        }
        for (k, s) in scene.springs().iter().enumerate() {
            let w = dt2 * s.stiffness;
            for f in [scene.free_index(s.i), scene.free_index(s.j)].into_iter().flatten() {
                slots.add_diagonal(values, f, |_, _| w);
            }
            slots.add_off_diagonal(values, k, |_, _| -w);
        }
        h0.factorize("quasi-newton initial Hessian M + dt^2 L")?;
        let n = scene.len();
        let len = scene.free_nodes().len() * D;
        let m = config.history;
        Ok(Self {
            output_elastic: None,
            output: None,
            scene: scene.clone(),
            dt,
            h0,
            x: vec![Vector::<D>::zeros(); n],
            y: vec![Vector::<D>::zeros(); n],
            trial: vec![Vector::<D>::zeros(); n],
            gradient: vec![0.0; len],
            trial_gradient: vec![0.0; len],
            direction: vec![0.0; len],
            s: vec![vec![0.0; len]; m],
            t: vec![vec![0.0; len]; m],
            rho: vec![0.0; m],
            alpha: vec![0.0; m],
            node_gradient: vec![Vector::<D>::zeros(); n],
            damping: scene.is_damped().then(|| FrozenDamping {
                alpha: scene.rayleigh().mass,
                blocks: vec![nalgebra::SMatrix::<f64, D, D>::zeros(); scene.springs().len()],
                xn: vec![Vector::<D>::zeros(); n],
            }),
            config,
        })
    }

    /// dt²Φ(x) = ½‖x − y‖²_M + dt²E(x) (+ dt·(x − xₙ)ᵀC(xₙ)(x − xₙ)/2 with damping).
    fn potential(&self, x: &[Vector<D>]) -> f64 {
        let inertia: f64 =
            self.scene.free_nodes().iter().map(|&n| 0.5 * self.scene.mass(n) * (x[n] - self.y[n]).norm_squared()).sum();
        let value = inertia + self.dt * self.dt * elastic_energy(&self.scene, x);
        match &self.damping {
            Some(c) => value + 0.5 * self.dt * c.quadratic(&self.scene, x),
            None => value,
        }
    }

    /// Writes ∇(dt²Φ)(x) = M(x − y) + dt²∇E(x) (+ dt·C(xₙ)(x − xₙ) with damping) over the
    /// free coordinates into `out`.
    fn gradient_into(
        scene: &Scene<D>,
        dt: f64,
        y: &[Vector<D>],
        x: &[Vector<D>],
        damping: Option<&FrozenDamping<D>>,
        node: &mut [Vector<D>],
        out: &mut [f64],
    ) {
        node.fill(Vector::<D>::zeros());
        for s in scene.springs() {
            let g = spring_terms(s, &x[s.i], &x[s.j]).gradient;
            node[s.i] += g;
            node[s.j] -= g;
        }
        if let Some(c) = damping {
            // node holds ∇E, scaled by dt² below: C(xₙ)(x − xₙ)/dt becomes dt·C(xₙ)(x − xₙ).
            c.add_product(scene, x, 1.0 / dt, node);
        }
        let nf = scene.free_nodes().len();
        for (f, &n) in scene.free_nodes().iter().enumerate() {
            let r = (x[n] - y[n]) * scene.mass(n) + node[n] * (dt * dt);
            for a in 0..D {
                out[a * nf + f] = r[a];
            }
        }
    }

    /// A bound on the round-off of [`Self::potential`] near `x` (J·s²): each term's value
    /// carries the rounding of the coordinates it is computed from, ε|x| times its
    /// derivative, so 4ε(|Φ| + Σₙ |xₙ|(mₙ|xₙ − yₙ| + dt² Σₛ∋ₙ |Tₛ|)). The terms' derivatives
    /// cancel at the solution while their roundings do not: on the rope at k = 1e6, dt = 0.1
    /// this is 1e-16 against 4ε|Φ| = 3e-18, and Φ's observed scatter is 4e-17.
    fn potential_round_off(&self, x: &[Vector<D>]) -> f64 {
        let scene = &self.scene;
        let dt2 = self.dt * self.dt;
        let mut sum = 0.0;
        for &n in scene.free_nodes() {
            sum += x[n].amax() * scene.mass(n) * (x[n] - self.y[n]).norm();
        }
        for s in scene.springs() {
            let tension = spring_terms(s, &x[s.i], &x[s.j]).gradient.norm();
            sum += dt2 * tension * (x[s.i].amax() + x[s.j].amax());
        }
        4.0 * f64::EPSILON * (self.potential(x).abs() + sum)
    }

    /// The gradient's round-off floor near `x` (its ∞-norm, J·s²/m): the error of its
    /// evaluation. Each component is a sum of m(x − y), whose difference carries ε|x|, and
    /// dt²Tₛ with Tₛ = kₛ(l − l₀), whose length carries ε·l: ε maxₙ(mₙ|xₙ|∞ + dt² Σₛ∋ₙ kₛlₛ)
    /// (plus the terms' own rounding, ε times their size). A gradient below it is converged:
    /// further iterations follow its rounding noise.
    fn gradient_floor(&mut self, x: &[Vector<D>]) -> f64 {
        let scene = &self.scene;
        let dt2 = self.dt * self.dt;
        let bound = &mut self.node_gradient;
        for b in bound.iter_mut() {
            b[0] = 0.0;
        }
        for s in scene.springs() {
            let t = spring_terms(s, &x[s.i], &x[s.j]);
            let term = dt2 * (t.gradient.norm() + s.stiffness * t.length);
            bound[s.i][0] += term;
            bound[s.j][0] += term;
        }
        let floor = scene
            .free_nodes()
            .iter()
            .fold(0.0f64, |w, &n| w.max(bound[n][0] + scene.mass(n) * ((x[n] - self.y[n]).amax() + x[n].amax())));
        f64::EPSILON * floor
    }

    /// x + α·d into `self.trial`.
    fn set_trial(&mut self, step: f64) {
        let nf = self.scene.free_nodes().len();
        self.trial.copy_from_slice(&self.x);
        for (f, &n) in self.scene.free_nodes().iter().enumerate() {
            for a in 0..D {
                self.trial[n][a] += step * self.direction[a * nf + f];
            }
        }
    }

    /// The line search along `self.direction` from `self.x` (Φ = `phi`, φ'(0) = `slope` < 0):
    /// the accepted Φ and step α, with `self.trial` = x + α·d and `self.trial_gradient` its
    /// gradient; None if no step is found. From α = 1: Armijo's sufficient decrease
    /// (c = 1e-4) on Φ, halving α while Φ rises beyond its round-off
    /// ([`Self::potential_round_off`]). Where Φ's change
    /// is within its round-off (near the solution Φ's decrease ½|φ'(0)| reaches it long
    /// before x is converged: at k = 1e6, dt = 0.1 on the rope at 2e-9 m), Φ cannot tell
    /// better from worse, so the step is judged by the directional derivative instead:
    /// Hager & Zhang's approximate Wolfe conditions (2005, "A new conjugate gradient method
    /// with guaranteed descent and an efficient line search", SIAM J. Optim. 16(1), eq. 23),
    /// σφ'(0) ≤ φ'(α) ≤ (2δ − 1)φ'(0) with δ = 0.1, σ = 0.9, and a step that fails them is
    /// moved to the zero of the secant model of φ' (exact for the quadratic Φ is near its
    /// minimum). This takes the step to the gradient's round-off floor, as Newton's.
    fn line_search(&mut self, phi: f64, slope: f64) -> Option<(f64, f64)> {
        const ARMIJO: f64 = 1e-4;
        const DELTA: f64 = 0.1;
        const SIGMA: f64 = 0.9;
        let round_off = self.potential_round_off(&self.x);
        let mut step = 1.0;
        for _ in 0..60 {
            self.set_trial(step);
            let value = self.potential(&self.trial);
            if !matches!(
                value.partial_cmp(&(phi + round_off)),
                Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
            ) {
                step *= 0.5; // Φ rose (or is not finite): backtrack
                continue;
            }
            Self::gradient_into(
                &self.scene,
                self.dt,
                &self.y,
                &self.trial,
                self.damping.as_ref(),
                &mut self.node_gradient,
                &mut self.trial_gradient,
            );
            if value <= phi + ARMIJO * step * slope {
                return Some((value, step));
            }
            // Φ unchanged within its round-off: the derivative decides.
            let derivative = dot(&self.trial_gradient, &self.direction);
            if SIGMA * slope <= derivative && derivative <= (2.0 * DELTA - 1.0) * slope {
                return Some((value, step));
            }
            let curvature = derivative - slope;
            if !(curvature > 0.0 && curvature.is_finite()) {
                step *= 0.5;
                continue;
            }
            let secant = step * -slope / curvature;
            if !(secant > 0.0 && secant.is_finite()) || secant == step {
                return None;
            }
            step = secant;
        }
        None
    }
}

impl<const D: usize> Integrator<D> for QuasiNewton<D> {
    fn name(&self) -> &'static str {
        INFO.name
    }

    fn time_step(&self) -> f64 {
        self.dt
    }

    fn output_elastic(&self) -> Option<f64> {
        self.output_elastic
    }

    fn measure_output(&mut self, on: bool) -> bool {
        // A placeholder until the first step sums (never read before it).
        self.output = on.then(|| NodeSums { finite: false, ..NodeSums::empty() });
        true
    }

    fn output_sums(&self) -> Option<NodeSums<D>> {
        self.output
    }

    /// The residual reported is the force imbalance max|∇(dt²Φ)|/dt² at the end (N).
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        let dt = self.dt;
        super::inertial_prediction(&self.scene, current, dt, &mut self.y);
        self.config.initial_guess.first_iterate(&self.scene, &self.y, current, self.dt, &mut self.x);
        if let Some(c) = &mut self.damping {
            c.freeze(&self.scene, &current.positions);
        }
        Self::gradient_into(
            &self.scene,
            dt,
            &self.y,
            &self.x,
            self.damping.as_ref(),
            &mut self.node_gradient,
            &mut self.gradient,
        );
        let mut phi = self.potential(&self.x);
        let (m, mut stored, mut newest) = (self.config.history, 0usize, 0usize);
        // Iterations run (each one direction solve), reported instead of the budget when
        // the step converges early: the sweep's mean_iterations is the method's cost.
        let mut used = 0;
        for _ in 0..self.config.iterations {
            let largest = self.gradient.iter().fold(0.0f64, |w, g| w.max(g.abs()));
            let x = std::mem::take(&mut self.x);
            let floor = self.gradient_floor(&x);
            self.x = x;
            if largest <= floor {
                break; // converged to the gradient's round-off
            }
            used += 1;
            // Two-loop recursion: direction = −H ∇, with H₀⁻¹ the prefactored solve.
            self.direction.copy_from_slice(&self.gradient);
            for back in 0..stored {
                let k = (newest + m - back) % m;
                self.alpha[k] = self.rho[k] * dot(&self.s[k], &self.direction);
                for (d, t) in self.direction.iter_mut().zip(&self.t[k]) {
                    *d -= self.alpha[k] * t;
                }
            }
            self.h0.solve_in_place(&mut self.direction, D);
            for forward in (0..stored).rev() {
                let k = (newest + m - forward) % m;
                let beta = self.rho[k] * dot(&self.t[k], &self.direction);
                for (d, s) in self.direction.iter_mut().zip(&self.s[k]) {
                    *d += (self.alpha[k] - beta) * s;
                }
            }
            for d in &mut self.direction {
                *d = -*d;
            }
            let slope = dot(&self.gradient, &self.direction);
            if slope.is_nan() || slope >= 0.0 {
                break; // converged to round-off (or no descent direction left)
            }
            let accepted = self.line_search(phi, slope);
            let Some((value, step)) = accepted else {
                if stored == 0 {
                    break; // not even H₀'s direction descends: converged to round-off
                }
                // A stale history can stop descending near round-off: restart from H₀.
                stored = 0;
                continue;
            };
            // The new pair s = x⁺ − x, t = ∇⁺ − ∇, kept only with positive curvature sᵀt
            // (checked before it overwrites the oldest pair).
            let curvature: f64 = self
                .direction
                .iter()
                .zip(self.trial_gradient.iter().zip(&self.gradient))
                .map(|(d, (g1, g0))| step * d * (g1 - g0))
                .sum();
            if curvature > 0.0 {
                let slot = if stored == 0 { 0 } else { (newest + 1) % m };
                for i in 0..self.direction.len() {
                    self.s[slot][i] = step * self.direction[i];
                    self.t[slot][i] = self.trial_gradient[i] - self.gradient[i];
                }
                self.rho[slot] = 1.0 / curvature;
                newest = slot;
                stored = (stored + 1).min(m);
            }
            std::mem::swap(&mut self.x, &mut self.trial);
            std::mem::swap(&mut self.gradient, &mut self.trial_gradient);
            phi = value;
        }
        let residual = self.gradient.iter().fold(0.0f64, |w, g| w.max(g.abs())) / (dt * dt);
        finish_step(&self.scene, current, &self.x, dt, next, &mut self.output);
        Ok(StepReport {
            iterations: used,
            residual,
            max_violation_m: super::output_stretch(&self.scene, &next.positions, &mut self.output_elastic),
        })
    }
}
