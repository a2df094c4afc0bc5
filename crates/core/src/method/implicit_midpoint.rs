//! Implicit midpoint rule with Newton's method (Hauth & Etzmuss 2001, "A high performance
//! solver for the animation of deformable objects using advanced numerical methods",
//! Eurographics; Volino & Magnenat-Thalmann, "Implicit midpoint integration and adaptive
//! damping for efficient cloth simulation", CAVW 2005).
//!
//! The rule evaluates the force at the midpoint of the step:
//! `xₙ₊₁ = xₙ + dt·(vₙ + vₙ₊₁)/2`, `M(vₙ₊₁ − vₙ) = dt·F((xₙ + xₙ₊₁)/2)`,
//! F = M g − ∇E. With the midpoint x_m = (xₙ + xₙ₊₁)/2 as unknown, the first equation gives
//! vₙ₊₁ = 4(x_m − xₙ)/dt − vₙ, and the second becomes the method's residual
//!
//! `r(x_m) = M(x_m − y)/h² + ∇E(x_m) = M(vₙ₊₁ − vₙ)/dt − F(x_m) = 0`,
//! `h = dt/2`, `y = xₙ + h·vₙ + h²·g`,
//!
//! the stationarity of `Φ(x_m) = ½‖x_m − y‖²_M/h² + E(x_m)` (Gast & Schroeder 2014's
//! optimisation form): a backward-Euler solve of half the step, then the extrapolation
//! `xₙ₊₁ = 2x_m − xₙ`. Newton on x_m is Newton on xₙ₊₁ (the map is affine and Newton is
//! affine-invariant), from x_m⁰ = xₙ, with [`super::newton`]'s solver (pins eliminated,
//! PSD-projected Hessian, optional Armijo line search, the tolerance in N on max|r|).
//!
//! Properties: second order, symmetric, conserves every quadratic invariant (the energy of
//! a linear spring exactly), no numerical damping: the stiff modes keep their amplitude
//! (|R(∞)| = 1, A-stable but not L-stable), so nothing absorbs the error of an unconverged
//! Newton step. On the rope with k ≥ 1e4–1e5 N/m and dt ≥ 0.03 s, 1 or 5 Newton
//! iterations diverge while converged Newton stays bounded (docs/implicit-methods.md).

use super::newton::{self, Newton, NewtonConfig};
use super::options::MethodConfig;
use super::{
    Footprint, Integrator, MethodInfo, MethodOptions, Resources, StepReport, inertial_prediction, write_state,
};
use crate::error::Error;
use crate::model::scene::{Scene, State};

/// Registry entry.
pub const INFO: MethodInfo = MethodInfo {
    name: "implicit-midpoint",
    summary: "implicit midpoint rule, Newton on the half-step incremental potential (no numerical damping)",
    reference: "Hauth & Etzmuss 2001; Volino & Magnenat-Thalmann 2005, Implicit midpoint integration and adaptive damping",
    options: <NewtonConfig as MethodConfig>::OPTIONS,
    study: None,
    role: super::Role::Integrator,
    uses_stiffness: true,
    damping: super::DampingSupport::ALL,
    family: super::Family::Implicit,
    color: [140, 86, 75],
    accelerations: &[],
    converges_to_implicit: false,
    extended: None,
};

/// What a run needs (see [`super::Resources`]): Newton's sparse matrix and its factor with
/// fill-in; `iterations` Newton iterations a step at most.
pub fn resources<const D: usize>(fp: &Footprint<D>, _dt: f64, options: &MethodOptions) -> Result<Resources, Error> {
    let config = NewtonConfig::parse(INFO.name, options)?;
    Ok(newton::resources(fp, config.iterations))
}

/// Builds the integrator from registry options.
pub fn build<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<ImplicitMidpoint<D>, Error> {
    Ok(ImplicitMidpoint::new(scene, dt, NewtonConfig::parse(INFO.name, options)?))
}

/// The implicit midpoint rule with Newton; see the module docs.
pub struct ImplicitMidpoint<const D: usize> {
    scene: Scene<D>,
    dt: f64,
    newton: Newton<D>,
    /// The elastic energy of the last step's output ([`Integrator::output_elastic`]).
    output_elastic: Option<f64>,
}

impl<const D: usize> ImplicitMidpoint<D> {
    /// The integrator for `scene` with time step `dt` (s).
    pub fn new(scene: &Scene<D>, dt: f64, config: NewtonConfig) -> Self {
        Self {
            output_elastic: None,
            newton: Newton::new(scene, config, "implicit-midpoint Newton matrix"),
            scene: scene.clone(),
            dt,
        }
    }
}

impl<const D: usize> Integrator<D> for ImplicitMidpoint<D> {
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
        let h = 0.5 * self.dt;
        inertial_prediction(&self.scene, current, h, self.newton.y_mut());
        // Damping sees the midpoint velocity (x_m − xₙ)/(dt/2) = (vₙ + vₙ₊₁)/2.
        self.newton.set_damping_base(h, &current.positions);
        let (iterations, residual) = self.newton.solve(&self.scene, h * h, &current.positions)?;
        let (xm, dt) = (self.newton.solution(), self.dt);
        write_state(&self.scene, current, next, |n| {
            (xm[n] * 2.0 - current.positions[n], (xm[n] - current.positions[n]) * (4.0 / dt) - current.velocities[n])
        });
        Ok(StepReport {
            iterations,
            residual,
            max_violation_m: super::output_stretch(&self.scene, &next.positions, &mut self.output_elastic),
        })
    }
}
