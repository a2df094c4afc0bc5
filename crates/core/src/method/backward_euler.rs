//! Backward (implicit) Euler with Newton's method (docs/STUDY.md §2; Baraff & Witkin 1998).
//!
//! The step solves `x = argmin Φ(x)`, `Φ(x) = 1/(2dt²)·‖x − y‖²_M + E(x)`,
//! `y = xₙ + dt·vₙ + dt²·g`, then sets `v = (x − xₙ)/dt`. Newton starts from x⁰ = xₙ
//! and solves `(M + dt²·H) Δx = −(M(x − y) + dt²·∇E(x))` each iteration, so ONE
//! iteration is exactly the study's linearised step `(M − dt² ∂F/∂x) v = M vₙ + dt F(xₙ)`.
//! H is the spring Hessian with the PSD projection of [`crate::energy::spring_hessian`]
//! (a deviation from the study's plain ∂F/∂x only for compressed springs; it keeps the
//! matrix positive definite). The Newton solver is [`super::newton`]'s, shared with the
//! other implicit methods (here u = xₙ₊₁, h = dt); the symbolic factorisation is done
//! once, each iteration refactors in place.

use super::newton::{self, Newton, NewtonConfig};
use super::options::MethodConfig;
use super::{
    Footprint, Integrator, MethodInfo, MethodOptions, Resources, StepReport, finish_step, inertial_prediction,
};
use crate::error::Error;
use crate::model::scene::{Scene, State};
use crate::physics::energy::NodeSums;

/// Registry entry.
pub const INFO: MethodInfo = MethodInfo {
    name: "backward-euler",
    summary: "implicit Euler, Newton iterations on the incremental potential",
    reference: "Baraff & Witkin 1998, Large steps in cloth simulation (docs/STUDY.md §2)",
    options: <NewtonConfig as MethodConfig>::OPTIONS,
    study: Some(&[1, 5]),
    role: super::Role::Integrator,
    uses_stiffness: true,
    damping: super::DampingSupport::ALL,
    family: super::Family::Implicit,
    color: [0, 0, 0],
    accelerations: &[],
    converges_to_implicit: true,
    extended: None,
};

/// Configuration of [`BackwardEuler`]: Newton's iterations, tolerance and line search.
pub type BackwardEulerConfig = NewtonConfig;

/// What a run needs (see [`super::Resources`]): Newton's sparse matrix and its factor with
/// fill-in; `iterations` Newton iterations a step at most.
pub fn resources<const D: usize>(fp: &Footprint<D>, _dt: f64, options: &MethodOptions) -> Result<Resources, Error> {
    let config = NewtonConfig::parse(INFO.name, options)?;
    Ok(newton::resources(fp, config.iterations))
}

/// Builds the integrator from registry options.
pub fn build<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<BackwardEuler<D>, Error> {
    Ok(BackwardEuler::new(scene, dt, NewtonConfig::parse(INFO.name, options)?))
}

/// Backward Euler with Newton; see the module docs.
pub struct BackwardEuler<const D: usize> {
    scene: Scene<D>,
    dt: f64,
    newton: Newton<D>,
    /// The elastic energy of the last step's output ([`Integrator::output_elastic`]).
    output_elastic: Option<f64>,
    /// While measuring its output ([`Integrator::measure_output`]): the sums of the last
    /// step's output.
    output: Option<NodeSums<D>>,
}

impl<const D: usize> BackwardEuler<D> {
    /// The integrator for `scene` with time step `dt` (s).
    pub fn new(scene: &Scene<D>, dt: f64, config: BackwardEulerConfig) -> Self {
        Self {
            output_elastic: None,
            output: None,
            newton: Newton::new(scene, config, "backward-euler Newton matrix"),
            scene: scene.clone(),
            dt,
        }
    }
}

impl<const D: usize> Integrator<D> for BackwardEuler<D> {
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

    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        inertial_prediction(&self.scene, current, self.dt, self.newton.y_mut());
        // Damping sees v = (x − xₙ)/dt (newton's module docs).
        self.newton.set_damping_base(self.dt, &current.positions);
        let (iterations, residual) = self.newton.solve(&self.scene, self.dt * self.dt, &current.positions)?;
        finish_step(&self.scene, current, self.newton.solution(), self.dt, next, &mut self.output);
        Ok(StepReport {
            iterations,
            residual,
            max_violation_m: super::output_stretch(&self.scene, &next.positions, &mut self.output_elastic),
        })
    }
}
