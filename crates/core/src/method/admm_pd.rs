//! ADMM ⊇ Projective Dynamics (Overby, Brown, Li, Narain 2017, Algorithm 1).
//!
//! From x = y (the inertial prediction `xₙ + dt·vₙ + dt²·g`), z = D x, ū = 0, each
//! iteration:
//! - local (eq. 11): `zₛ = argmin Uₛ(z) + ½ wₛ²|Dₛx − z + ūₛ|²`; for the spring energy
//!   `Uₛ = ½k(|z| − l₀)²` this is `z = q̂·(k l₀ + w²|q|)/(k + w²)` with `q = Dₛx + ūₛ`,
//!   which for w² = k is the study's `½(p + q)`, p = l₀ q̂ the projection onto |z| = l₀;
//! - dual (eq. 12): `ū ← ū + D x − z`;
//! - global (eq. 13): `(M + dt² DᵀWᵀWD) x = M y + dt² DᵀWᵀW (z − ū)`, a constant matrix
//!   factored once per (scene, dt); pinned nodes eliminated (docs/STUDY.md §3).
//!
//! Then `v = (x − xₙ)/dt`. The weights are `wₛ² = weight_scale·kₛ` (default 1: W² = k,
//! the study's choice).

use serde::{Deserialize, Serialize};

use super::global_step::{GlobalStep, WarmStart};
use super::{
    Integrator, MethodInfo, MethodOptions, OptionInfo, StepReport, at_least_one, finish_step, inertial_prediction,
    parse_config,
};
use crate::energy::max_stretch;
use crate::error::{Error, positive};
use crate::scene::{Scene, State, Vector};

/// Registry entry.
pub const INFO: MethodInfo = MethodInfo {
    name: "admm-pd",
    summary: "ADMM generalisation of projective dynamics: local/global with dual variables",
    reference: "Overby, Brown, Li, Narain 2017, ADMM ⊇ Projective Dynamics",
    options: &[
        OptionInfo { name: "iterations", default: "20", unit: "1", doc: "ADMM iterations per step" },
        OptionInfo {
            name: "weight_scale",
            default: "1",
            unit: "1",
            doc: "ADMM weights w^2 = weight_scale * k per spring (1 = the study's W^2 = k)",
        },
        OptionInfo {
            name: "warm_start",
            default: "inertial",
            unit: "-",
            doc: "first iterate: inertial (x0 = y, the paper's) or previous (x0 = x_n)",
        },
    ],
    study: Some(&[1, 20, 50]),
    role: super::Role::Integrator,
    uses_stiffness: true,
};

/// Configuration of [`AdmmPd`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdmmPdConfig {
    /// ADMM iterations per step (default 20).
    pub iterations: usize,
    /// w² = weight_scale·k (default 1).
    pub weight_scale: f64,
    /// First iterate (default inertial, x⁰ = y).
    pub warm_start: WarmStart,
}

impl Default for AdmmPdConfig {
    fn default() -> Self {
        Self { iterations: 20, weight_scale: 1.0, warm_start: WarmStart::Inertial }
    }
}

/// Builds the integrator from registry options.
pub fn build<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<AdmmPd<D>, Error> {
    let config: AdmmPdConfig = parse_config(INFO.name, options)?;
    at_least_one(INFO.name, "iterations", config.iterations)?;
    positive("admm-pd weight_scale", config.weight_scale)?;
    AdmmPd::new(scene, dt, config)
}

/// ADMM ⊇ PD; see the module docs.
pub struct AdmmPd<const D: usize> {
    scene: Scene<D>,
    dt: f64,
    config: AdmmPdConfig,
    /// w² per spring.
    w2: Vec<f64>,
    global: GlobalStep<D>,
    x: Vec<Vector<D>>,
    y: Vec<Vector<D>>,
    z: Vec<Vector<D>>,
    u: Vec<Vector<D>>,
    /// z − ū, the global step's targets.
    targets: Vec<Vector<D>>,
}

impl<const D: usize> AdmmPd<D> {
    /// The integrator for `scene` with time step `dt` (s); factors the global matrix once.
    pub fn new(scene: &Scene<D>, dt: f64, config: AdmmPdConfig) -> Result<Self, Error> {
        let w2: Vec<f64> = scene.springs().iter().map(|s| config.weight_scale * s.stiffness).collect();
        let global = GlobalStep::new(scene, dt, &w2, "admm-pd global matrix")?;
        let (n, m) = (scene.len(), scene.springs().len());
        Ok(Self {
            scene: scene.clone(),
            dt,
            config,
            w2,
            global,
            x: vec![Vector::<D>::zeros(); n],
            y: vec![Vector::<D>::zeros(); n],
            z: vec![Vector::<D>::zeros(); m],
            u: vec![Vector::<D>::zeros(); m],
            targets: vec![Vector::<D>::zeros(); m],
        })
    }
}

impl<const D: usize> Integrator<D> for AdmmPd<D> {
    fn name(&self) -> &'static str {
        INFO.name
    }

    fn time_step(&self) -> f64 {
        self.dt
    }

    /// The residual reported is the primal residual max |Dₛx − zₛ| after the last
    /// iteration's local step (m).
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        inertial_prediction(&self.scene, current, self.dt, &mut self.y);
        self.config.warm_start.first_iterate(&self.y, current, &mut self.x);
        let springs = self.scene.springs();
        for (k, s) in springs.iter().enumerate() {
            self.z[k] = self.x[s.i] - self.x[s.j];
        }
        self.u.fill(Vector::<D>::zeros());
        let mut residual = 0.0;
        for _ in 0..self.config.iterations {
            residual = 0.0f64;
            for (k, s) in springs.iter().enumerate() {
                let dx = self.x[s.i] - self.x[s.j];
                let q = dx + self.u[k];
                let l = q.norm();
                let (kk, w2) = (s.stiffness, self.w2[k]);
                // Local step; at |q| = 0 the minimiser is any z with |z| = k l₀/(k + w²): keep z's direction.
                let direction =
                    if l > 0.0 { q / l } else { self.z[k].try_normalize(0.0).unwrap_or_else(Vector::<D>::zeros) };
                self.z[k] = direction * ((kk * s.rest_length + w2 * l) / (kk + w2));
                self.u[k] += dx - self.z[k];
                self.targets[k] = self.z[k] - self.u[k];
                residual = residual.max((dx - self.z[k]).norm());
            }
            self.global.solve(&self.scene, &self.y, &self.targets, &mut self.x);
        }
        finish_step(&self.scene, current, &self.x, self.dt, next);
        Ok(StepReport {
            iterations: self.config.iterations,
            residual,
            max_violation_m: max_stretch(&self.scene, &next.positions),
        })
    }
}
