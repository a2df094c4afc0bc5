//! Position-Based Dynamics (Müller, Heidelberger, Hennix, Ratcliff 2007, Algorithm 1).
//!
//! Predict `x* = xₙ + dt·vₙ + dt²·g`, project every spring's distance constraint in
//! spring-index order (Gauss–Seidel) `iterations` times with stiffness factor s, then
//! `v = (x − xₙ)/dt`. Pinned nodes have inverse mass 0. PBD's stiffness s ∈ (0, 1] is
//! dimensionless and ignores the springs' physical k: the effective stiffness depends on
//! the iteration count and the time step (the study's rope after 20 and 160 iterations).
//! With `iteration_corrected`, s' = 1 − (1 − s)^(1/iterations) (paper §3.3), which makes
//! the per-step stiffness independent of the iteration count.
//!
//! `order` chooses the Gauss–Seidel order: `serial` is the spring-index order above;
//! `coloured` projects colour by colour of a greedy spring colouring
//! (`SpringColouring` in `constraint.rs`, no two springs of a colour share a node), each
//! colour's projections in parallel; `auto` (the default) is coloured only for scenes with
//! at least [`crate::parallel::PARALLEL_MIN_ITEMS`] springs, so the study's rope keeps the
//! serial order. A colour's projections commute, so the coloured result is the same on
//! any number of threads; it differs from the serial order's within the convergence of
//! the sweeps (the same fixed point).
//!
//! Damping (docs/damping.md "PBD"): the paper damps velocities before the prediction
//! (Algorithm 1 line 6, §3.5). Of the scene's kinds PBD models Rayleigh mass damping α·M,
//! a drag on every node's velocity that needs no stiffness: the old velocity is damped
//! implicitly over the step, `y = xₙ + dt·vₙ/(1 + α·dt) + dt²·g`. Only vₙ is damped, not
//! gravity's increment (the paper's order would damp it too), so a rope at rest (vₙ = 0)
//! steps exactly as undamped and its rest shape cannot move. Dashpots and Rayleigh
//! stiffness damping are refused: both are forces of the springs' physical k and c
//! (c·Ċ, β·K(x)·v), and PBD's projection has no force or stiffness model to carry them (its
//! s ignores k); XPBD models dashpots.

use super::constraint::{ColouredSprings, Order, SpringColouring, project_distance};
use super::options::{MethodConfig, method_config};
use super::{
    Footprint, Integrator, MethodInfo, MethodOptions, Resources, StepReport, at_least_one, finish_step,
    inertial_prediction, parse_config,
};
use crate::error::Error;
use crate::model::scene::{Scene, State, Vector};
use crate::physics::energy::NodeSums;

/// Registry entry.
pub const INFO: MethodInfo = MethodInfo {
    name: "pbd",
    summary: "position-based dynamics, Gauss-Seidel constraint projection; ignores the physical k",
    reference: "Müller, Heidelberger, Hennix, Ratcliff 2007, Position based dynamics",
    options: <PbdConfig as MethodConfig>::OPTIONS,
    study: Some(&[1, 20, 50]),
    role: super::Role::Integrator,
    uses_stiffness: false,
    damping: super::DampingSupport { dashpots: false, rayleigh_mass: true, rayleigh_stiffness: false },
    family: super::Family::PositionBased,
    color: [230, 159, 0],
    accelerations: &[],
    converges_to_implicit: false,
    extended: None,
};

method_config! {
    /// Configuration of [`Pbd`].
    pub struct PbdConfig {
        iterations: usize = "20", "1", "constraint projection sweeps per step";
        stiffness: f64 = "1", "1", "PBD stiffness s in (0, 1], dimensionless; the springs' k is ignored";
        iteration_corrected: bool = "false", "-",
            "use s' = 1 - (1 - s)^(1/iterations) so stiffness does not depend on iterations";
        order: Order = "auto", "-",
            "projection order: serial (spring index, the paper's), coloured (colour by colour, each colour in parallel; same result on any thread count) or auto (coloured from 10000 springs)";
    }
}

/// What a run needs (see [`super::Resources`]): a multiplier and a colour per spring;
/// `iterations` sweeps a step.
pub fn resources<const D: usize>(fp: &Footprint<D>, _dt: f64, options: &MethodOptions) -> Result<Resources, Error> {
    let config: PbdConfig = parse_config(INFO.name, options)?;
    Ok(Resources { bytes: 16.0 * fp.scene.springs().len() as f64, work_per_step: config.iterations as f64 })
}

/// Builds the integrator from registry options.
pub fn build<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<Pbd<D>, Error> {
    let config: PbdConfig = parse_config(INFO.name, options)?;
    at_least_one(INFO.name, "iterations", config.iterations)?;
    if !(config.stiffness > 0.0 && config.stiffness <= 1.0) {
        return Err(Error::MethodOption {
            method: INFO.name.into(),
            message: format!("stiffness = {}: must be in (0, 1]", config.stiffness),
        });
    }
    Ok(Pbd::new(scene, dt, config))
}

/// PBD; see the module docs.
pub struct Pbd<const D: usize> {
    scene: Scene<D>,
    dt: f64,
    iterations: usize,
    /// The stiffness factor applied per projection (s or the corrected s').
    s: f64,
    x: Vec<Vector<D>>,
    /// The coloured sweep's springs when the order is coloured.
    colouring: Option<ColouredSprings>,
    /// PBD has no multipliers; the coloured sweep's λ slots, one per spring (unused).
    lambda: Vec<f64>,
    /// (wᵢ, wⱼ) of each spring in scene order, for the serial sweep: looked up once, not
    /// divided out of the masses in every iteration (the same values, so the same bits).
    weights: Vec<(f64, f64)>,
    /// The elastic energy of the last step's output ([`Integrator::output_elastic`]).
    output_elastic: Option<f64>,
    /// While measuring its output ([`Integrator::measure_output`]): the sums of the last
    /// step's output.
    output: Option<NodeSums<D>>,
}

impl<const D: usize> Pbd<D> {
    /// The integrator for `scene` with time step `dt` (s).
    pub fn new(scene: &Scene<D>, dt: f64, config: PbdConfig) -> Self {
        let s = if config.iteration_corrected {
            1.0 - (1.0 - config.stiffness).powf(1.0 / config.iterations as f64)
        } else {
            config.stiffness
        };
        let colouring =
            config.order.is_coloured(scene).then(|| ColouredSprings::new(scene, &SpringColouring::new(scene), None, s));
        let lambda = vec![0.0; if colouring.is_some() { scene.springs().len() } else { 0 }];
        Self {
            output_elastic: None,
            output: None,
            scene: scene.clone(),
            dt,
            iterations: config.iterations,
            s,
            x: vec![Vector::<D>::zeros(); scene.len()],
            weights: scene.springs().iter().map(|s| (scene.inverse_mass(s.i), scene.inverse_mass(s.j))).collect(),
            colouring,
            lambda,
        }
    }
}

impl<const D: usize> Integrator<D> for Pbd<D> {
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

    /// The residual reported is max |C| over the springs in the last sweep (m).
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        let alpha = self.scene.rayleigh().mass;
        if alpha == 0.0 {
            inertial_prediction(&self.scene, current, self.dt, &mut self.x);
        } else {
            // Rayleigh mass damping: vₙ damped implicitly over the step, gravity's increment not.
            let (dt, g) = (self.dt, self.scene.gravity());
            let damped = dt / (1.0 + alpha * dt);
            for n in 0..self.scene.len() {
                let (xn, vn) = (current.positions[n], current.velocities[n]);
                self.x[n] = if self.scene.is_pinned(n) { xn } else { xn + vn * damped + g * (dt * dt) };
            }
        }
        let mut residual = 0.0;
        if let Some(colouring) = &self.colouring {
            for it in 1..=self.iterations {
                // Only the last sweep's residual is reported.
                residual = colouring.sweep(&mut self.x, &mut self.lambda, it == self.iterations);
            }
        }
        for _ in 0..if self.colouring.is_some() { 0 } else { self.iterations } {
            residual = 0.0f64;
            for (s, &(wi, wj)) in self.scene.springs().iter().zip(&self.weights) {
                let mut unused_lambda = 0.0;
                let c = project_distance(&mut self.x, s.i, s.j, wi, wj, s.rest_length, 0.0, &mut unused_lambda, self.s);
                residual = residual.max(c.abs());
            }
        }
        finish_step(&self.scene, current, &self.x, self.dt, next, &mut self.output);
        Ok(StepReport {
            iterations: self.iterations,
            residual,
            max_violation_m: super::output_stretch(&self.scene, &next.positions, &mut self.output_elastic),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A coloured step (a large rope under the default `auto` order) reports its last
    /// sweep's residual, though only that sweep measures it: the bits of the residual of
    /// the same sweeps all measured, and not zero.
    #[test]
    fn a_coloured_step_reports_its_last_sweeps_residual() {
        let scene: Scene<2> = crate::Rope::with_nodes(12_001).build().unwrap();
        let config: PbdConfig = parse_config(INFO.name, &MethodOptions::new()).unwrap();
        let (mut pbd, mut all) = (Pbd::new(&scene, 0.01, config.clone()), Pbd::new(&scene, 0.01, config));
        assert!(pbd.colouring.is_some());
        let current = State::initial(&scene);
        let mut next = current.clone();
        let report = pbd.step(&current, &mut next).unwrap();
        inertial_prediction(&scene, &current, 0.01, &mut all.x);
        let table = all.colouring.as_ref().unwrap();
        let mut residual = f64::NAN;
        for _ in 0..all.iterations {
            residual = table.sweep(&mut all.x, &mut all.lambda, true);
        }
        assert!(residual > 0.0);
        assert_eq!(report.residual.to_bits(), residual.to_bits());
        assert!(all.x == next.positions);
    }
}
