//! Newmark's method with Newton's method (Newmark 1959, "A method of computation for
//! structural dynamics", J. Eng. Mech. Div. ASCE 85(EM3); optimisation form: Gast &
//! Schroeder 2014).
//!
//! Newmark's update, with accelerations a = M⁻¹F(x), F = M g − ∇E:
//!
//! `xₙ₊₁ = xₙ + dt·vₙ + dt²·((½ − β)·aₙ + β·aₙ₊₁)`,
//! `vₙ₊₁ = vₙ + dt·((1 − γ)·aₙ + γ·aₙ₊₁)`.
//!
//! With aₙ₊₁ = M⁻¹F(xₙ₊₁), the position equation is the method's residual
//!
//! `r(xₙ₊₁) = M(xₙ₊₁ − y)/h² + ∇E(xₙ₊₁) = 0`, `h² = β·dt²`,
//! `y = xₙ + dt·vₙ + dt²·(½ − β)·aₙ + β·dt²·g`,
//!
//! the stationarity of `Φ(x) = ½‖x − y‖²_M/h² + E(x)`, solved by [`super::newton`]'s
//! Newton (pins eliminated, PSD-projected Hessian, optional Armijo line search) from
//! x⁰ = xₙ. The state carries no acceleration, so aₙ = M⁻¹F(xₙ) is evaluated from the
//! state each step (the value a converged previous step produced). The new acceleration
//! is then read from the position equation, aₙ₊₁ = (xₙ₊₁ − y)/h² + g — equal to
//! M⁻¹F(xₙ₊₁) at convergence, and the value that makes the velocity update exact for the
//! positions returned (for β = ¼, γ = ½: xₙ₊₁ − xₙ = dt·(vₙ + vₙ₊₁)/2 to round-off).
//!
//! Defaults β = ¼, γ = ½: the average-acceleration method, i.e. the trapezoidal rule —
//! second order, unconditionally stable on linear problems, conserves the energy of a
//! linear spring, no numerical damping. γ > ½ adds numerical damping (and drops to first
//! order); γ < ½ would add energy and is refused. Linear unconditional stability needs
//! 2β ≥ γ; β = 0 is the explicit central-difference method (no Newton) and is refused.
//! Accepted: 0 < β ≤ ½, ½ ≤ γ ≤ 1.

use super::newton::{self, Newton, NewtonConfig};
use super::options::{MethodConfig, method_config};
use super::{Footprint, Integrator, MethodInfo, MethodOptions, Resources, StepReport, parse_config, write_state};
use crate::error::Error;
use crate::model::scene::{Scene, State, Vector};
use crate::physics::energy::{add_damping_force, elastic_gradient};

/// Registry entry.
pub const INFO: MethodInfo = MethodInfo {
    name: "newmark",
    summary: "Newmark-beta, Newton on its incremental potential; beta 1/4, gamma 1/2 = trapezoidal rule",
    reference: "Newmark 1959, A method of computation for structural dynamics",
    options: <NewmarkConfig as MethodConfig>::OPTIONS,
    study: None,
    role: super::Role::Integrator,
    uses_stiffness: true,
    damping: super::DampingSupport::ALL,
    family: super::Family::Implicit,
    color: [136, 34, 85],
    accelerations: &[],
    converges_to_implicit: false,
    extended: None,
};

method_config! {
    /// Configuration of [`Newmark`]: β, γ and Newton's settings.
    pub struct NewmarkConfig {
        beta: f64 = "0.25", "1", "Newmark beta, 0 < beta <= 1/2 (1/4: average acceleration = trapezoidal rule)";
        gamma: f64 = "0.5", "1", "Newmark gamma, 1/2 <= gamma <= 1 (> 1/2 adds numerical damping, first order)";
        ..newton: NewtonConfig;
    }
}

fn out_of_range(name: &str, value: f64, range: &str) -> Error {
    Error::MethodOption { method: INFO.name.to_string(), message: format!("{name} = {value}: must be in {range}") }
}

/// What a run needs (see [`super::Resources`]): Newton's sparse matrix and its factor with
/// fill-in; `iterations` Newton iterations a step at most.
pub fn resources<const D: usize>(fp: &Footprint<D>, _dt: f64, options: &MethodOptions) -> Result<Resources, Error> {
    let config: NewmarkConfig = parse_config(INFO.name, options)?;
    Ok(newton::resources(fp, config.newton.iterations))
}

/// Builds the integrator from registry options; refuses β outside (0, ½] and γ outside [½, 1].
pub fn build<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<Newmark<D>, Error> {
    let config: NewmarkConfig = parse_config(INFO.name, options)?;
    Newmark::new(scene, dt, config)
}

/// Newmark-β with Newton; see the module docs.
pub struct Newmark<const D: usize> {
    scene: Scene<D>,
    dt: f64,
    beta: f64,
    gamma: f64,
    newton: Newton<D>,
    /// aₙ = M⁻¹F(xₙ) per node (scratch, zero on pinned nodes).
    acceleration: Vec<Vector<D>>,
    /// With damping, f_d(xₙ, vₙ) (scratch; empty when undamped).
    damping_force: Vec<Vector<D>>,
    /// The elastic energy of the last step's output ([`Integrator::output_elastic`]).
    output_elastic: Option<f64>,
}

impl<const D: usize> Newmark<D> {
    /// The integrator for `scene` with time step `dt` (s); checks β and γ.
    pub fn new(scene: &Scene<D>, dt: f64, config: NewmarkConfig) -> Result<Self, Error> {
        let newton = config.newton.clone();
        newton.check(INFO.name)?;
        if !(config.beta > 0.0 && config.beta <= 0.5) {
            return Err(out_of_range("beta", config.beta, "(0, 1/2] (beta = 0 is explicit central difference)"));
        }
        if !(0.5..=1.0).contains(&config.gamma) {
            return Err(out_of_range("gamma", config.gamma, "[1/2, 1] (gamma < 1/2 adds energy)"));
        }
        Ok(Self {
            output_elastic: None,
            newton: Newton::new(scene, newton, "newmark Newton matrix"),
            scene: scene.clone(),
            dt,
            beta: config.beta,
            gamma: config.gamma,
            acceleration: vec![Vector::<D>::zeros(); scene.len()],
            damping_force: vec![Vector::<D>::zeros(); if scene.is_damped() { scene.len() } else { 0 }],
        })
    }
}

impl<const D: usize> Integrator<D> for Newmark<D> {
    fn name(&self) -> &'static str {
        INFO.name
    }

    fn time_step(&self) -> f64 {
        self.dt
    }

    fn output_elastic(&self) -> Option<f64> {
        self.output_elastic
    }

    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        let (dt, beta, gamma) = (self.dt, self.beta, self.gamma);
        let h2 = beta * dt * dt;
        let g = self.scene.gravity();
        // aₙ = g − M⁻¹∇E(xₙ).
        elastic_gradient(&self.scene, &current.positions, &mut self.acceleration);
        for n in 0..self.scene.len() {
            self.acceleration[n] = g - self.acceleration[n] / self.scene.mass(n);
        }
        if self.newton.is_damped() {
            // F includes the damping force: aₙ = M⁻¹(M g − ∇E(xₙ) − C(xₙ)·vₙ).
            self.damping_force.fill(Vector::<D>::zeros());
            add_damping_force(&self.scene, &current.positions, &current.velocities, &mut self.damping_force);
            for &n in self.scene.free_nodes() {
                self.acceleration[n] += self.damping_force[n] / self.scene.mass(n);
            }
            // Damping sees vₙ₊₁ = v̂ + (x − x̂)·γ/(β·dt) = (x − b)/h_v, h_v = β·dt/γ,
            // x̂ = xₙ + dt·vₙ + dt²(½ − β)aₙ, v̂ = vₙ + dt(1 − γ)aₙ, b = x̂ − h_v·v̂.
            let h_v = beta * dt / gamma;
            let (a, base) = (&self.acceleration, self.newton.damping_base_mut(h_v));
            for n in 0..self.scene.len() {
                if self.scene.is_pinned(n) {
                    // A pinned node's velocity is zero: b = xₙ.
                    base[n] = current.positions[n];
                    continue;
                }
                let x_hat = current.positions[n] + current.velocities[n] * dt + a[n] * (dt * dt * (0.5 - beta));
                let v_hat = current.velocities[n] + a[n] * (dt * (1.0 - gamma));
                base[n] = x_hat - v_hat * h_v;
            }
        }
        // y = xₙ + dt·vₙ + dt²(½ − β)aₙ + β·dt²·g on free nodes.
        let y = self.newton.y_mut();
        for n in 0..self.scene.len() {
            y[n] = current.positions[n];
            if !self.scene.is_pinned(n) {
                y[n] += current.velocities[n] * dt + self.acceleration[n] * (dt * dt * (0.5 - beta)) + g * h2;
            }
        }
        let (iterations, residual) = self.newton.solve(&self.scene, h2, &current.positions)?;
        let (x, a) = (self.newton.solution(), &self.acceleration);
        write_state(&self.scene, current, next, |n| {
            // aₙ₊₁ from the position equation: (xₙ₊₁ − xₙ − dt·vₙ − dt²(½ − β)aₙ)/(β·dt²).
            let a_next =
                (x[n] - current.positions[n] - current.velocities[n] * dt - a[n] * (dt * dt * (0.5 - beta))) / h2;
            (x[n], current.velocities[n] + (a[n] * (1.0 - gamma) + a_next * gamma) * dt)
        });
        Ok(StepReport {
            iterations,
            residual,
            max_violation_m: super::output_stretch(&self.scene, &next.positions, &mut self.output_elastic),
        })
    }
}
