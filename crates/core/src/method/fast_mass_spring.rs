//! Fast simulation of mass-spring systems (Liu, Bargteil, O'Brien, Kavan 2013).
//!
//! Backward Euler as `min_{x, d∈U} ½ xᵀ(M + dt²L)x − dt² xᵀJd − xᵀMy` (eq. 14, with
//! `½k(|x₁−x₂| − l₀)² = min_{|d|=l₀} ½k|(x₁−x₂) − d|²`, eq. 12), solved by block
//! coordinate descent from x⁰ = y = xₙ + dt·vₙ + dt²·g: local step
//! `dₛ = l₀ (xᵢ − xⱼ)/|xᵢ − xⱼ|` per spring, then global step `(M + dt²L) x = dt² J d + M y`
//! with the constant matrix factored once (pinned nodes eliminated, docs/STUDY.md §3).
//! Each iteration cannot increase the incremental potential; with enough iterations
//! the step converges to the backward-Euler step. `v = (x − xₙ)/dt`.
//!
//! Optional `acceleration` of the iterations (default none, the paper's):
//! - `chebyshev` (Wang 2015 Alg. 1) on the free positions, ρ given or estimated from the
//!   scene (`chebyshev_rho = 0`: [`super::acceleration::estimate_spectral_radius`] over the
//!   plain iterations of the first step from the scene's initial state, once per scene and
//!   dt), delayed start S = `chebyshev_delay`, under-relaxation γ = `chebyshev_gamma`;
//! - `anderson` (Peng et al. 2018) on the free positions with window m = `anderson_window`
//!   and the paper's energy safeguard: the candidate is kept only if its incremental
//!   potential Φ is below that of the plain iterate, which is itself never above the
//!   previous iterate's (block descent), so Φ never rises across iterations.
//!
//! Damping (docs/damping.md "Fast mass-spring and ADMM-PD"): the paper has none (its
//! authors' later code, GenPD's `dampVelocity`, scales velocities after each step). Here a
//! damped scene's C(x) enters the same constant global matrix
//! (`global_step::GlobalDamping`): Rayleigh α exactly as (1 + α·dt)·M, dashpots
//! and Rayleigh β as a constant bₛ/dt = (cₛ + β·kₛ)/dt on each spring's weight (Li, Liu,
//! Kavan 2018's Laplacian damping) with the x-dependent remainder lagged, so that the
//! iterations converge to the damped backward-Euler step. Anderson's energy safeguard
//! needs a potential the lagged damping does not have: it is refused on a damped scene.
//!
//! On scenes of at least [`crate::parallel::PARALLEL_MIN_ITEMS`] springs the local step
//! (one independent projection per spring) runs in parallel, bit-identical to the serial
//! loop; the global step's sparse triangular solves stay serial.

use rayon::prelude::*;

use super::acceleration::{
    Acceleration, Accelerator, AndersonConfig, ChebyshevConfig, estimate_spectral_radius, pack_free, unpack_free,
};
use super::global_step::{GlobalDamping, GlobalStep};
use super::options::{InitialGuess, MethodConfig, PREDICTIONS, method_config};
use super::{
    Footprint, Integrator, MethodInfo, MethodOptions, Resources, StepReport, at_least_one, finish_step,
    inertial_prediction, parse_config,
};
use crate::error::Error;
use crate::model::scene::{Scene, State, Vector};
use crate::parallel::{MIN_TASK_LEN, is_large, parallel_max};
use crate::physics::energy::NodeSums;
use crate::physics::energy::incremental_potential;

/// Registry entry.
pub const INFO: MethodInfo = MethodInfo {
    name: "fast-mass-spring",
    summary: "local/global block descent on implicit Euler with a prefactored constant matrix",
    reference: "Liu, Bargteil, O'Brien, Kavan 2013, Fast simulation of mass-spring systems",
    options: <FastMassSpringConfig as MethodConfig>::OPTIONS,
    study: Some(&[1, 30, 70]),
    role: super::Role::Integrator,
    uses_stiffness: true,
    damping: super::DampingSupport::ALL,
    family: super::Family::LocalGlobal,
    color: [0, 158, 115],
    accelerations: &[super::acceleration::Acceleration::Chebyshev, super::acceleration::Acceleration::Anderson],
    converges_to_implicit: true,
    extended: None,
};

method_config! {
    /// Configuration of [`FastMassSpring`].
    pub struct FastMassSpringConfig {
        iterations: usize = "30", "1", "local/global iterations per step";
        warm_start: InitialGuess = "inertial", "-",
            "first iterate: inertial (x0 = y, with gravity), previous (x0 = x_n) or extrapolated (x0 = x_n + dt v_n, Liu et al. 2013)";
        acceleration: Acceleration = "none", "-",
            "none (the paper's), chebyshev (Wang 2015) or anderson (Peng et al. 2018, energy-safeguarded)";
        ..chebyshev: ChebyshevConfig;
        ..anderson: AndersonConfig;
    }
}

/// What a run needs (see [`super::Resources`]): the prefactored global matrix with
/// fill-in and the accelerator's buffers (Anderson's grow with `anderson_window`);
/// `iterations` local/global iterations a step.
pub fn resources<const D: usize>(fp: &Footprint<D>, _dt: f64, options: &MethodOptions) -> Result<Resources, Error> {
    let config: FastMassSpringConfig = parse_config(INFO.name, options)?;
    let len = fp.scene.free_nodes().len() * D;
    Ok(Resources {
        bytes: fp.laplacian_factor_bytes()
            + Accelerator::buffer_bytes(config.acceleration, config.anderson.anderson_window, len),
        work_per_step: config.iterations as f64,
    })
}

/// Builds the integrator from registry options.
pub fn build<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<FastMassSpring<D>, Error> {
    let config: FastMassSpringConfig = parse_config(INFO.name, options)?;
    at_least_one(INFO.name, "iterations", config.iterations)?;
    config.warm_start.check(INFO.name, "warm_start", &PREDICTIONS)?;
    config.chebyshev.check(INFO.name, config.acceleration)?;
    config.anderson.check(INFO.name)?;
    if scene.is_damped() && config.acceleration == Acceleration::Anderson {
        return Err(Error::MethodOption {
            method: INFO.name.into(),
            message: "acceleration = anderson on a damped scene: its safeguard compares incremental potentials, \
                      and the lagged damping of the global step has none (docs/damping.md); use none or chebyshev"
                .into(),
        });
    }
    FastMassSpring::new(scene, dt, config)
}

/// Liu et al. 2013; see the module docs.
pub struct FastMassSpring<const D: usize> {
    scene: Scene<D>,
    dt: f64,
    config: FastMassSpringConfig,
    global: GlobalStep<D>,
    /// The scene's damping in the global step (None when undamped).
    damping: Option<GlobalDamping<D>>,
    x: Vec<Vector<D>>,
    y: Vec<Vector<D>>,
    d: Vec<Vector<D>>,
    accelerator: Accelerator,
    /// Packed free positions: the iterate, the plain image and the candidate.
    q: Vec<f64>,
    g: Vec<f64>,
    candidate: Vec<f64>,
    trial: Vec<Vector<D>>,
    /// The elastic energy of the last step's output ([`Integrator::output_elastic`]).
    output_elastic: Option<f64>,
    /// While measuring its output ([`Integrator::measure_output`]): the sums of the last
    /// step's output.
    output: Option<NodeSums<D>>,
}

impl<const D: usize> FastMassSpring<D> {
    /// The integrator for `scene` with time step `dt` (s); factors M + dt²L once.
    pub fn new(scene: &Scene<D>, dt: f64, config: FastMassSpringConfig) -> Result<Self, Error> {
        let stiffness: Vec<f64> = scene.springs().iter().map(|s| s.stiffness).collect();
        let damping = GlobalDamping::new(scene, dt, &stiffness);
        let global = match &damping {
            None => GlobalStep::new(scene, dt, &stiffness, "fast-mass-spring global matrix")?,
            Some(d) => GlobalStep::with_mass_scale(
                scene,
                dt,
                d.weights(),
                d.mass_scale(),
                "fast-mass-spring damped global matrix",
            )?,
        };
        let n = scene.len();
        let len = scene.free_nodes().len() * D;
        let mut method = Self {
            output_elastic: None,
            output: None,
            scene: scene.clone(),
            dt,
            config,
            global,
            damping,
            x: vec![Vector::<D>::zeros(); n],
            y: vec![Vector::<D>::zeros(); n],
            d: vec![Vector::<D>::zeros(); scene.springs().len()],
            accelerator: Accelerator::None,
            q: vec![0.0; len],
            g: vec![0.0; len],
            candidate: vec![0.0; len],
            trial: vec![Vector::<D>::zeros(); n],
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

    /// ρ of the plain iteration on the first step from the scene's initial state (at rest).
    fn estimate_rho(&mut self) -> f64 {
        let scene = self.scene.clone();
        let start = State::initial(&scene);
        inertial_prediction(&scene, &start, self.dt, &mut self.y);
        if let Some(damping) = &mut self.damping {
            damping.start(&self.y, &start.positions);
        }
        self.config.warm_start.first_iterate(&scene, &self.y, &start, self.dt, &mut self.x);
        let mut q = vec![0.0; self.q.len()];
        pack_free(&scene, &self.x, &mut q, 0);
        estimate_spectral_radius(&mut q, |q| {
            unpack_free(&scene, q, 0, &mut self.x);
            self.iterate();
            pack_free(&scene, &self.x, q, 0);
        })
    }

    /// One plain iteration: local step, then global step, on `self.x`.
    fn iterate(&mut self) {
        self.local_step();
        match &mut self.damping {
            None => self.global.solve(&self.scene, &self.y, &self.d, &mut self.x),
            Some(damping) => {
                damping.combine(&self.scene, &self.x, &self.d);
                self.global.solve(&self.scene, &damping.y, &damping.targets, &mut self.x);
            }
        }
    }

    /// Local step (eq. 12): the optimal spring directions for the current x.
    fn local_step(&mut self) {
        if is_large(self.d.len()) {
            // Each spring writes only its own dₛ: the parallel loop gives the serial bits.
            let (springs, x) = (self.scene.springs(), &self.x);
            let d = &mut self.d;
            crate::cpu::parallel(|t| {
                d.par_iter_mut().zip(springs.par_iter()).with_min_len(MIN_TASK_LEN).for_each_init(
                    || t.clock(),
                    |_, (d, s)| {
                        let e = x[s.i] - x[s.j];
                        let l = e.norm();
                        if l > 0.0 {
                            *d = e * (s.rest_length / l);
                        }
                    },
                )
            });
            return;
        }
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

    /// The residual reported is max |(xᵢ − xⱼ) − dₛ| after the last global step (m).
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        inertial_prediction(&self.scene, current, self.dt, &mut self.y);
        if let Some(damping) = &mut self.damping {
            damping.start(&self.y, &current.positions);
        }
        self.config.warm_start.first_iterate(&self.scene, &self.y, current, self.dt, &mut self.x);
        let iterations = self.config.iterations;
        let mut accelerator = std::mem::replace(&mut self.accelerator, Accelerator::None);
        match &mut accelerator {
            Accelerator::None => {
                for _ in 0..iterations {
                    self.iterate();
                }
            }
            Accelerator::Chebyshev(c) => {
                pack_free(&self.scene, &self.x, &mut self.q, 0);
                c.start(&self.q);
                for k in 0..iterations {
                    self.iterate();
                    pack_free(&self.scene, &self.x, &mut self.q, 0);
                    c.apply(k, &mut self.q);
                    unpack_free(&self.scene, &self.q, 0, &mut self.x);
                }
            }
            Accelerator::Anderson(a) => {
                a.reset();
                for _ in 0..iterations {
                    pack_free(&self.scene, &self.x, &mut self.q, 0);
                    self.iterate();
                    pack_free(&self.scene, &self.x, &mut self.g, 0);
                    if a.candidate(&self.q, &self.g, &mut self.candidate) {
                        // The safeguard: keep the candidate only if it lowers Φ below the plain iterate's.
                        self.trial.copy_from_slice(&self.x);
                        unpack_free(&self.scene, &self.candidate, 0, &mut self.trial);
                        let plain = incremental_potential(&self.scene, &self.y, self.dt, &self.x);
                        let accelerated = incremental_potential(&self.scene, &self.y, self.dt, &self.trial);
                        if accelerated < plain {
                            self.x.copy_from_slice(&self.trial);
                        }
                    }
                }
            }
        }
        self.accelerator = accelerator;
        let (springs, x, d) = (self.scene.springs(), &self.x, &self.d);
        // The largest norm is the root of the largest square (√ is monotone and correctly
        // rounded): the same bits for one root a step instead of one a spring.
        let residual = if is_large(springs.len()) {
            parallel_max(springs.len(), |k| (x[springs[k].i] - x[springs[k].j] - d[k]).norm_squared())
        } else {
            springs.iter().zip(d).map(|(s, d)| (x[s.i] - x[s.j] - d).norm_squared()).fold(0.0, f64::max)
        }
        .sqrt();
        finish_step(&self.scene, current, &self.x, self.dt, next, &mut self.output);
        Ok(StepReport {
            iterations: self.config.iterations,
            residual,
            max_violation_m: super::output_stretch(&self.scene, &next.positions, &mut self.output_elastic),
        })
    }
}
