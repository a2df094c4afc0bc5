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
//!
//! Damping (docs/damping.md "Fast mass-spring and ADMM-PD"): neither Overby et al. nor
//! Bouaziz et al. 2014 model it. A damped scene's C(x) is a quadratic term of the x-update
//! (ADMM's smooth part, next to the inertia), not split into the local step: it enters the
//! constant global matrix as fast mass-spring's does (`global_step::GlobalDamping`:
//! (1 + α·dt)·M, spring weights wₛ² + (cₛ + β·kₛ)/dt, the x-dependent remainder lagged), so
//! that the fixed point (Dx = z, ū = W⁻²∇U) is the damped backward-Euler step.
//!
//! On scenes of at least [`crate::parallel::PARALLEL_MIN_ITEMS`] springs the local and
//! dual steps (independent per spring) run in parallel, bit-identical to the serial loop;
//! the global step's sparse triangular solves stay serial.
//!
//! Optional `acceleration` (default none, the paper's) of the fixed-point iteration on the
//! pair (x, ū) (z follows from them in the next local step):
//! - `chebyshev` (Wang 2015 Alg. 1), ρ given or estimated from the scene's first step
//!   (`chebyshev_rho = 0`), delayed start `chebyshev_delay`, under-relaxation `chebyshev_gamma`;
//! - `anderson` (Peng et al. 2018) with window `anderson_window`. ADMM is not a descent
//!   method (its incremental potential may rise between plain iterations), so the safeguard
//!   is the fixed-point residual, as in Zhang, Peng, Ouyang, Deng 2019 ("Accelerating
//!   ADMM for efficient simulation and optimization"): an accelerated iterate whose residual
//!   ‖F(q) − q‖ exceeds the previous accepted one's is dropped for the plain image of that
//!   accepted iterate and the history is reset; the step ends on a plain image.

use rayon::prelude::*;

use super::acceleration::{
    Acceleration, Accelerator, AndersonConfig, ChebyshevConfig, estimate_spectral_radius, pack_all, pack_free,
    unpack_all, unpack_free,
};
use super::global_step::{GlobalDamping, GlobalStep};
use super::options::{InitialGuess, MethodConfig, PREDICTIONS, method_config};
use super::{
    Footprint, Integrator, MethodInfo, MethodOptions, Resources, StepReport, at_least_one, finish_step,
    inertial_prediction, parse_config,
};
use crate::error::{Error, positive};
use crate::model::scene::{Scene, State, Vector};
use crate::parallel::{MIN_TASK_LEN, is_large};
use crate::physics::energy::NodeSums;

/// Registry entry.
pub const INFO: MethodInfo = MethodInfo {
    name: "admm-pd",
    summary: "ADMM generalisation of projective dynamics: local/global with dual variables",
    reference: "Overby, Brown, Li, Narain 2017, ADMM ⊇ Projective Dynamics",
    options: <AdmmPdConfig as MethodConfig>::OPTIONS,
    study: Some(&[1, 20, 50]),
    role: super::Role::Integrator,
    uses_stiffness: true,
    damping: super::DampingSupport::ALL,
    family: super::Family::LocalGlobal,
    color: [213, 94, 0],
    accelerations: &[super::acceleration::Acceleration::Chebyshev, super::acceleration::Acceleration::Anderson],
    converges_to_implicit: true,
    extended: None,
};

method_config! {
    /// Configuration of [`AdmmPd`].
    pub struct AdmmPdConfig {
        iterations: usize = "20", "1", "ADMM iterations per step";
        weight_scale: f64 = "1", "1", "ADMM weights w^2 = weight_scale * k per spring (1 = the study's W^2 = k)";
        warm_start: InitialGuess = "inertial", "-",
            "first iterate: inertial (x0 = y, with gravity), previous (x0 = x_n) or extrapolated (x0 = x_n + dt v_n, Liu et al. 2013)";
        acceleration: Acceleration = "none", "-",
            "none (the paper's), chebyshev (Wang 2015) or anderson (residual-safeguarded)";
        ..chebyshev: ChebyshevConfig;
        ..anderson: AndersonConfig;
    }
}

/// What a run needs (see [`super::Resources`]): the prefactored global matrix with
/// fill-in and the accelerator's buffers (Anderson's grow with `anderson_window`);
/// `iterations` ADMM iterations a step.
pub fn resources<const D: usize>(fp: &Footprint<D>, _dt: f64, options: &MethodOptions) -> Result<Resources, Error> {
    let config: AdmmPdConfig = parse_config(INFO.name, options)?;
    let len = fp.scene.free_nodes().len() * D;
    Ok(Resources {
        bytes: fp.laplacian_factor_bytes()
            + Accelerator::buffer_bytes(config.acceleration, config.anderson.anderson_window, len),
        work_per_step: config.iterations as f64,
    })
}

/// Builds the integrator from registry options.
pub fn build<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<AdmmPd<D>, Error> {
    let config: AdmmPdConfig = parse_config(INFO.name, options)?;
    at_least_one(INFO.name, "iterations", config.iterations)?;
    positive("admm-pd weight_scale", config.weight_scale)?;
    config.warm_start.check(INFO.name, "warm_start", &PREDICTIONS)?;
    config.chebyshev.check(INFO.name, config.acceleration)?;
    config.anderson.check(INFO.name)?;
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
    /// The scene's damping in the global step (None when undamped).
    damping: Option<GlobalDamping<D>>,
    x: Vec<Vector<D>>,
    y: Vec<Vector<D>>,
    z: Vec<Vector<D>>,
    u: Vec<Vector<D>>,
    /// z − ū, the global step's targets.
    targets: Vec<Vector<D>>,
    accelerator: Accelerator,
    /// Packed (free x, ū): the iterate, its plain image, the candidate, the fallback.
    q: Vec<f64>,
    g: Vec<f64>,
    candidate: Vec<f64>,
    fallback: Vec<f64>,
    /// The elastic energy of the last step's output ([`Integrator::output_elastic`]).
    output_elastic: Option<f64>,
    /// While measuring its output ([`Integrator::measure_output`]): the sums of the last
    /// step's output.
    output: Option<NodeSums<D>>,
}

impl<const D: usize> AdmmPd<D> {
    /// The integrator for `scene` with time step `dt` (s); factors the global matrix once.
    pub fn new(scene: &Scene<D>, dt: f64, config: AdmmPdConfig) -> Result<Self, Error> {
        let w2: Vec<f64> = scene.springs().iter().map(|s| config.weight_scale * s.stiffness).collect();
        let damping = GlobalDamping::new(scene, dt, &w2);
        let global = match &damping {
            None => GlobalStep::new(scene, dt, &w2, "admm-pd global matrix")?,
            Some(d) => {
                GlobalStep::with_mass_scale(scene, dt, d.weights(), d.mass_scale(), "admm-pd damped global matrix")?
            }
        };
        let (n, m) = (scene.len(), scene.springs().len());
        let len = (scene.free_nodes().len() + m) * D;
        let mut method = Self {
            output_elastic: None,
            output: None,
            scene: scene.clone(),
            dt,
            config,
            w2,
            global,
            damping,
            x: vec![Vector::<D>::zeros(); n],
            y: vec![Vector::<D>::zeros(); n],
            z: vec![Vector::<D>::zeros(); m],
            u: vec![Vector::<D>::zeros(); m],
            targets: vec![Vector::<D>::zeros(); m],
            accelerator: Accelerator::None,
            q: vec![0.0; len],
            g: vec![0.0; len],
            candidate: vec![0.0; len],
            fallback: vec![0.0; len],
        };
        let c = method.config.clone();
        method.accelerator =
            Accelerator::new(c.acceleration, &c.chebyshev, c.anderson.anderson_window, len, || method.estimate_rho());
        Ok(method)
    }

    /// The Chebyshev ρ in use (None without Chebyshev acceleration).
    pub fn chebyshev_rho(&self) -> Option<f64> {
        self.accelerator.chebyshev_rho()
    }

    /// The start of a step's iterations: x from the warm start, z = D x, ū = 0.
    fn start(&mut self, current: &State<D>) {
        inertial_prediction(&self.scene, current, self.dt, &mut self.y);
        if let Some(damping) = &mut self.damping {
            damping.start(&self.y, &current.positions);
        }
        self.config.warm_start.first_iterate(&self.scene, &self.y, current, self.dt, &mut self.x);
        for (k, s) in self.scene.springs().iter().enumerate() {
            self.z[k] = self.x[s.i] - self.x[s.j];
        }
        self.u.fill(Vector::<D>::zeros());
    }

    fn pack(&self, q: &mut [f64]) {
        pack_free(&self.scene, &self.x, q, 0);
        pack_all(&self.u, q, self.scene.free_nodes().len() * D);
    }

    fn unpack(&mut self, q: &[f64]) {
        unpack_free(&self.scene, q, 0, &mut self.x);
        unpack_all(q, self.scene.free_nodes().len() * D, &mut self.u);
    }

    /// ρ of the plain iteration on the first step from the scene's initial state (at rest).
    fn estimate_rho(&mut self) -> f64 {
        self.start(&State::initial(&self.scene));
        let mut q = vec![0.0; self.q.len()];
        self.pack(&mut q);
        estimate_spectral_radius(&mut q, |q| {
            self.unpack(q);
            self.iterate();
            self.pack(q);
        })
    }

    /// One plain iteration (local, dual, global); returns the primal residual max |Dₛx − zₛ|.
    fn iterate(&mut self) -> f64 {
        let springs = self.scene.springs();
        if is_large(springs.len()) {
            // Each spring writes only its own zₛ, ūₛ and target, and the residual is a
            // maximum: the parallel loop gives the serial bits on any number of threads.
            let (x, w2) = (&self.x, &self.w2);
            let (z, u, targets) = (&mut self.z, &mut self.u, &mut self.targets);
            let residual = crate::cpu::parallel(|t| {
                (z, u, targets)
                    .into_par_iter()
                    .zip(springs.par_iter().zip(w2.par_iter()))
                    .with_min_len(MIN_TASK_LEN)
                    .map_init(
                        || t.clock(),
                        |_, ((z, u, target), (s, &w2))| {
                            let dx = x[s.i] - x[s.j];
                            let q = dx + *u;
                            let l = q.norm();
                            let kk = s.stiffness;
                            let direction =
                                if l > 0.0 { q / l } else { z.try_normalize(0.0).unwrap_or_else(Vector::<D>::zeros) };
                            *z = direction * ((kk * s.rest_length + w2 * l) / (kk + w2));
                            *u += dx - *z;
                            *target = *z - *u;
                            (dx - *z).norm_squared()
                        },
                    )
                    .reduce(|| 0.0, f64::max)
            });
            self.global_solve();
            return residual.sqrt();
        }
        let mut residual = 0.0f64;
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
            residual = residual.max((dx - self.z[k]).norm_squared());
        }
        self.global_solve();
        // The largest norm is the root of the largest square (√ is monotone and correctly
        // rounded): the same bits for one root an iteration instead of one a spring.
        residual.sqrt()
    }

    /// The global step (eq. 13) on `self.targets`, with the scene's damping if any.
    fn global_solve(&mut self) {
        match &mut self.damping {
            None => self.global.solve(&self.scene, &self.y, &self.targets, &mut self.x),
            Some(damping) => {
                damping.combine(&self.scene, &self.x, &self.targets);
                self.global.solve(&self.scene, &damping.y, &damping.targets, &mut self.x);
            }
        }
    }
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
}

impl<const D: usize> Integrator<D> for AdmmPd<D> {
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

    /// The residual reported is the primal residual max |Dₛx − zₛ| after the last
    /// iteration's local step (m).
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        self.start(current);
        let iterations = self.config.iterations;
        let mut residual = 0.0;
        let (mut q, mut g, mut candidate, mut fallback) = (
            std::mem::take(&mut self.q),
            std::mem::take(&mut self.g),
            std::mem::take(&mut self.candidate),
            std::mem::take(&mut self.fallback),
        );
        let mut accelerator = std::mem::replace(&mut self.accelerator, Accelerator::None);
        match &mut accelerator {
            Accelerator::None => {
                for _ in 0..iterations {
                    residual = self.iterate();
                }
            }
            Accelerator::Chebyshev(c) => {
                self.pack(&mut q);
                c.start(&q);
                for k in 0..iterations {
                    residual = self.iterate();
                    self.pack(&mut q);
                    c.apply(k, &mut q);
                    self.unpack(&q);
                }
            }
            Accelerator::Anderson(a) => {
                a.reset();
                let mut accepted_residual = f64::INFINITY;
                let mut accelerated = false;
                self.pack(&mut q);
                for _ in 0..iterations {
                    residual = self.iterate();
                    self.pack(&mut g);
                    let r = distance(&g, &q);
                    if accelerated && (r.is_nan() || r > accepted_residual) {
                        // Rejected: back to the plain image of the last accepted iterate.
                        q.copy_from_slice(&fallback);
                        self.unpack(&q);
                        a.reset();
                        accelerated = false;
                        continue;
                    }
                    accepted_residual = r;
                    fallback.copy_from_slice(&g);
                    accelerated = a.candidate(&q, &g, &mut candidate);
                    q.copy_from_slice(&candidate);
                    self.unpack(&q);
                }
                if accelerated {
                    self.unpack(&fallback);
                }
            }
        }
        self.accelerator = accelerator;
        (self.q, self.g, self.candidate, self.fallback) = (q, g, candidate, fallback);
        finish_step(&self.scene, current, &self.x, self.dt, next, &mut self.output);
        Ok(StepReport {
            iterations: self.config.iterations,
            residual,
            max_violation_m: super::output_stretch(&self.scene, &next.positions, &mut self.output_elastic),
        })
    }
}
