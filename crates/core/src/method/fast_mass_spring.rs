//! Fast simulation of mass-spring systems (Liu, Bargteil, O'Brien, Kavan 2013).
//!
//! Backward Euler as `min_{x, d∈U} ½ xᵀ(M + dt²L)x − dt² xᵀJd − xᵀMy` (eq. 14, with
//! `½k(|x₁−x₂| − l₀)² = min_{|d|=l₀} ½k|(x₁−x₂) − d|²`, eq. 12), solved by block
//! coordinate descent from x⁰ = y = xₙ + dt·vₙ + dt²·g: local step
//! `dₛ = l₀ (xᵢ − xⱼ)/|xᵢ − xⱼ|` per spring, then global step `(M + dt²L) x = dt² J d + M y`
//! with the constant matrix factored once (pinned nodes eliminated, docs/STUDY.md §3).
//! Each iteration cannot increase the incremental potential; with enough iterations
//! the step converges to the backward-Euler step. `v = (x − xₙ)/dt`.

use serde::{Deserialize, Serialize};

use super::global_step::{GlobalStep, WarmStart};
use super::{
    Integrator, MethodInfo, MethodOptions, OptionInfo, StepReport, at_least_one, finish_step, inertial_prediction,
    parse_config,
};
use crate::energy::max_stretch;
use crate::error::Error;
use crate::scene::{Scene, State, Vector};

/// Registry entry.
pub const INFO: MethodInfo = MethodInfo {
    name: "fast-mass-spring",
    summary: "local/global block descent on implicit Euler with a prefactored constant matrix",
    reference: "Liu, Bargteil, O'Brien, Kavan 2013, Fast simulation of mass-spring systems",
    options: &[
        OptionInfo { name: "iterations", default: "30", unit: "1", doc: "local/global iterations per step" },
        OptionInfo {
            name: "warm_start",
            default: "inertial",
            unit: "-",
            doc: "first iterate: inertial (x0 = y, the paper's) or previous (x0 = x_n)",
        },
    ],
    study: Some(&[1, 30, 70]),
    role: super::Role::Integrator,
    uses_stiffness: true,
};

/// Configuration of [`FastMassSpring`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FastMassSpringConfig {
    /// Local/global iterations per step (default 30).
    pub iterations: usize,
    /// First iterate (default inertial, x⁰ = y).
    pub warm_start: WarmStart,
}

impl Default for FastMassSpringConfig {
    fn default() -> Self {
        Self { iterations: 30, warm_start: WarmStart::Inertial }
    }
}

/// Builds the integrator from registry options.
pub fn build<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<FastMassSpring<D>, Error> {
    let config: FastMassSpringConfig = parse_config(INFO.name, options)?;
    at_least_one(INFO.name, "iterations", config.iterations)?;
    FastMassSpring::new(scene, dt, config)
}

/// Liu et al. 2013; see the module docs.
pub struct FastMassSpring<const D: usize> {
    scene: Scene<D>,
    dt: f64,
    config: FastMassSpringConfig,
    global: GlobalStep<D>,
    x: Vec<Vector<D>>,
    y: Vec<Vector<D>>,
    d: Vec<Vector<D>>,
}

impl<const D: usize> FastMassSpring<D> {
    /// The integrator for `scene` with time step `dt` (s); factors M + dt²L once.
    pub fn new(scene: &Scene<D>, dt: f64, config: FastMassSpringConfig) -> Result<Self, Error> {
        let stiffness: Vec<f64> = scene.springs().iter().map(|s| s.stiffness).collect();
        let global = GlobalStep::new(scene, dt, &stiffness, "fast-mass-spring global matrix")?;
        let n = scene.len();
        Ok(Self {
            scene: scene.clone(),
            dt,
            config,
            global,
            x: vec![Vector::<D>::zeros(); n],
            y: vec![Vector::<D>::zeros(); n],
            d: vec![Vector::<D>::zeros(); scene.springs().len()],
        })
    }

    /// Local step (eq. 12): the optimal spring directions for the current x.
    fn local_step(&mut self) {
        for (k, s) in self.scene.springs().iter().enumerate() {
            let e = self.x[s.i] - self.x[s.j];
            let l = e.norm();
            // A zero-length spring keeps its previous direction (any unit vector is optimal).
            if l > 0.0 {
                self.d[k] = e * (s.rest_length / l);
            }
        }
    }
}

impl<const D: usize> Integrator<D> for FastMassSpring<D> {
    fn name(&self) -> &'static str {
        INFO.name
    }

    fn time_step(&self) -> f64 {
        self.dt
    }

    /// The residual reported is max |(xᵢ − xⱼ) − dₛ| after the last global step (m).
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        inertial_prediction(&self.scene, current, self.dt, &mut self.y);
        self.config.warm_start.first_iterate(&self.y, current, &mut self.x);
        for _ in 0..self.config.iterations {
            self.local_step();
            self.global.solve(&self.scene, &self.y, &self.d, &mut self.x);
        }
        let residual = self
            .scene
            .springs()
            .iter()
            .zip(&self.d)
            .map(|(s, d)| (self.x[s.i] - self.x[s.j] - d).norm())
            .fold(0.0, f64::max);
        finish_step(&self.scene, current, &self.x, self.dt, next);
        Ok(StepReport {
            iterations: self.config.iterations,
            residual,
            max_violation_m: max_stretch(&self.scene, &next.positions),
        })
    }
}
