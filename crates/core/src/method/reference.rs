//! A high-accuracy reference for the "true" dynamics of ẋ = v, v̇ = g − M⁻¹(∇E(x) + C(x)·v)
//! (C the scene's physical damping: dashpots and Rayleigh, docs/damping.md; zero on an
//! undamped scene), sampled at the user's dt, by one of two schemes (`scheme`):
//!
//! - `rk4`: classical fourth-order Runge–Kutta with a fixed internal step from the
//!   scene's fastest rate (below), checked by step halving. Cheap on small scenes; its
//!   cost grows with ω_max × the scene's size.
//! - `dop853`: the Dormand–Prince 8(5,3) embedded pair with error control
//!   (Hairer, Nørsett, Wanner 1993, Solving ODEs I, §II.10; `super::dop853`): its step
//!   follows the accuracy asked for (solve_ivp-style `rtol`, `atol`, on positions and
//!   velocities) instead of an ω_max guess, and its 7th-order dense output samples the
//!   trajectory at dt without shortening steps. An undamped spring scene is oscillatory,
//!   not stiff: every excited mode must be resolved for trajectory accuracy anyway, and an
//!   eighth-order explicit pair does so at h·ω̂ ≈ 1.5 (measured on the 30 × 30 cloth at
//!   k = 1e4, rtol 1e-10) against RK4's 0.02 — 12 evaluations per step instead of 4, ≈ 27×
//!   fewer in all. Strong stiffness-proportional damping (β·ω̂² ≫ ω̂) makes the problem
//!   stiff; the explicit pair then stays stable only at h ≲ 3/(β·ω̂²) (its real stability
//!   interval), so its cost follows that rate as RK4's does, still at steps ~150× longer;
//!   no implicit scheme is needed for the damping the scenes use (docs/reference.md).
//! - `auto` (the default): `rk4` when its predicted cost — 4 spring evaluations per RK4
//!   step, [`rk4_cost`] — is at most [`AUTO_RK4_LIMIT`] spring evaluations per simulated
//!   second (≈ 1 s of wall time per simulated second on the development machine), else
//!   `dop853`. The study's rope (≤ 1.2e7 at k = 1e6) keeps RK4, byte for byte; the
//!   30 × 30 cloth at k = 1e4 (8e9) gets DOP853.
//!
//! RK4's internal step h is the largest with h·ω̂ ≤ `accuracy` that divides dt, where ω̂ ≥ ω_max is
//! Gershgorin's bound √(maxᵢ 2Σₛ∋ᵢ kₛ/mᵢ) (exact up to a few percent for a chain). With
//! damping, ω̂ is replaced by max(ω̂, γ̂), γ̂ = α + β·ω̂² + maxᵢ 2Σₛ∋ᵢ cₛ/mᵢ ≥ λ_max(M⁻¹C)
//! ([`damped_rate_bound`]): every eigenvalue λ of the damped first-order system solves
//! λ²·m + λ·c + k = 0 for some Rayleigh quotients c/m ∈ [0, γ̂], k/m ∈ [0, ω̂²], so
//! |λ| ≤ max(ω̂, γ̂) — with β > 0 the fastest mode has λ ≈ −βω²/2 ± iω, whose modulus
//! grows like βω² once βω > 2 — and h·|λ| ≤ `accuracy` keeps every mode deep inside
//! RK4's stability region (which reaches −2.78 on the real axis, ±2.83 on the imaginary).
//! The choice is checked by step halving: on the first step and every `check_every`
//! steps after, the step is also taken with h/2; if the two differ by more than
//! `halving_tolerance`, h is halved for good and the step redone — at most
//! [`MAX_HALVINGS`] times: a check that still fails then ends the run (diverged, with
//! [`Error::ReferenceUnresolved`] as its reason) instead of halving towards a step that
//! takes hours. DOP853's step control ends a run the same way when its step shrinks below
//! 1e-8 of its first ([`Error::ReferenceStepTooSmall`]).
//!
//! Each scheme reads its own options (`accuracy`, `halving_tolerance`, `check_every` for
//! RK4; `rtol`, `atol` for DOP853): with `auto` both sets may be given and the chosen
//! scheme's apply; with an explicit scheme, the other's options are refused.
//! [`error_estimate`] measures a reference's own error by a second solve at tighter
//! settings over a window.

use serde::{Deserialize, Serialize};

use super::dop853::Dop853;
use super::options::{MethodConfig, method_config};
use super::{
    Footprint, Integrator, MethodInfo, MethodOptions, Resources, StepReport, at_least_one, non_negative, parse_config,
};
use crate::error::{Error, positive};
use crate::model::scene::{Scene, State, Vector};
use crate::physics::energy::{add_damping_force, elastic_gradient, max_stretch};

/// Halvings of the internal step below the ω_max estimate's before a failing check ends
/// the run: 64 × the estimate's substeps (h·ω̂ = 3e-4 at the default accuracy), where RK4's
/// own error is far below any tolerance unless the motion is not smooth.
pub const MAX_HALVINGS: u32 = 6;

/// `auto` keeps RK4 while its predicted cost ([`rk4_cost`]) is at most this many spring
/// evaluations per simulated second: ≈ 1 s of wall time per simulated second at the
/// ≈ 9.4 ns per spring evaluation measured on the 30 × 30 cloth (77 s per simulated
/// second for 8.2e9). The study's rope is at 8e5 (k = 1e3) and 1.2e7 (k = 1e6).
pub const AUTO_RK4_LIMIT: f64 = 1e8;

/// DOP853's nominal step for the work estimate: h·ω̂ = 1 (measured 1.2–1.6 on the cloth at
/// the default tolerances; the run loop counts the steps actually tried against
/// [`crate::Limits::max_work`] as it goes).
pub const DOP853_NOMINAL_PHASE: f64 = 1.0;

/// Registry entry.
pub const INFO: MethodInfo = MethodInfo {
    name: "reference",
    summary: "the true dynamics: RK4 with an internal step from omega_max (small scenes) or error-controlled \
              DOP853 with dense output (large ones)",
    reference: "Kutta 1901; Dormand, Prince 1980; Hairer, Nørsett, Wanner 1993, Solving ODEs I, §II.1, §II.10",
    options: <ReferenceConfig as MethodConfig>::OPTIONS,
    study: Some(&[]),
    role: super::Role::Reference,
    uses_stiffness: true,
    damping: super::DampingSupport::ALL,
    family: super::Family::Explicit,
    color: [120, 120, 120],
    accelerations: &[],
    converges_to_implicit: false,
    extended: None,
};

/// The reference's scheme (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// RK4 while cheap ([`AUTO_RK4_LIMIT`]), else DOP853.
    Auto,
    /// Classical RK4 with a fixed internal step from ω̂, checked by halving.
    Rk4,
    /// Dormand–Prince 8(5,3) with error control and dense output.
    Dop853,
}

method_config! {
    /// Configuration of [`Reference`].
    pub struct ReferenceConfig {
        scheme: Scheme = "auto", "-",
            "auto (rk4 while its predicted cost is <= 1e8 spring evaluations per simulated second, else dop853), rk4 or dop853";
        rtol: f64 = "1e-10", "1", "dop853: relative tolerance of the local error (RMS over positions and velocities)";
        atol: f64 = "1e-12", "m, m/s", "dop853: absolute tolerance";
        accuracy: f64 = "0.02", "1", "rk4: h * omega_max, the internal step's phase per step";
        halving_tolerance: f64 = "1e-10", "m", "rk4: largest position change allowed when the internal step is halved";
        check_every: usize = "64", "1", "rk4: check the step by halving every this many steps";
    }
}

const RK4_OPTIONS: [&str; 3] = ["accuracy", "halving_tolerance", "check_every"];
const DOP853_OPTIONS: [&str; 2] = ["rtol", "atol"];

/// Parses and checks the options; the scheme `auto` resolves to on `scene` at `dt`.
fn configure<const D: usize>(
    scene: &Scene<D>,
    dt: f64,
    options: &MethodOptions,
) -> Result<(ReferenceConfig, Scheme), Error> {
    let config: ReferenceConfig = parse_config(INFO.name, options)?;
    positive("reference accuracy", config.accuracy)?;
    non_negative(INFO.name, "halving_tolerance", config.halving_tolerance)?;
    at_least_one(INFO.name, "check_every", config.check_every)?;
    for (name, value) in [("rtol", config.rtol), ("atol", config.atol)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(Error::MethodOption {
                method: INFO.name.to_string(),
                message: format!("{name} = {value}: must be finite and > 0"),
            });
        }
    }
    let other = match config.scheme {
        Scheme::Rk4 => Some(&DOP853_OPTIONS[..]),
        Scheme::Dop853 => Some(&RK4_OPTIONS[..]),
        Scheme::Auto => None,
    };
    if let Some(name) = other.and_then(|names| names.iter().find(|n| options.contains_key(**n))) {
        return Err(Error::MethodOption {
            method: INFO.name.to_string(),
            message: format!("{name} is not an option of scheme = {:?} (rk4 reads accuracy, halving_tolerance, check_every; dop853 reads rtol, atol)", config.scheme).to_lowercase(),
        });
    }
    let scheme = match config.scheme {
        Scheme::Auto if rk4_cost(scene, dt, config.accuracy) <= AUTO_RK4_LIMIT => Scheme::Rk4,
        Scheme::Auto => Scheme::Dop853,
        s => s,
    };
    Ok((config, scheme))
}

/// RK4's predicted cost on `scene` at `dt` with h·ω̂ = `accuracy`: spring evaluations per
/// simulated second, 4 per internal step (⌈dt·ω̂/accuracy⌉ per dt, ω̂ = [`damped_rate_bound`])
/// times the springs (at least 1). What `auto` compares with [`AUTO_RK4_LIMIT`].
pub fn rk4_cost<const D: usize>(scene: &Scene<D>, dt: f64, accuracy: f64) -> f64 {
    let substeps = (dt * damped_rate_bound(scene) / accuracy).ceil().max(1.0);
    4.0 * substeps / dt * scene.springs().len().max(1) as f64
}

/// The scheme `options` give on `scene` at `dt` (`auto` resolved).
pub fn scheme_in_effect<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<Scheme, Error> {
    Ok(configure(scene, dt, options)?.1)
}

/// What a run needs (see [`super::Resources`]). RK4: its stages (within the scene's
/// estimate); the internal RK4 steps a step takes from the ω_max bound, dt·ω̂/accuracy
/// (what [`Integrator::step`] reports as iterations). A failed halving check doubles
/// them (at most [`MAX_HALVINGS`] times). DOP853: 40 vectors of the scene's coordinates
/// (16 stages of positions and velocities, the step's ends, scratch); steps of
/// h·ω̂ = [`DOP853_NOMINAL_PHASE`], dt·ω̂ per dt, as the work estimate. Either way the run
/// loop counts the work it actually does against [`crate::Limits::max_work`] as it goes.
pub fn resources<const D: usize>(fp: &Footprint<D>, dt: f64, options: &MethodOptions) -> Result<Resources, Error> {
    let (config, scheme) = configure(fp.scene, dt, options)?;
    Ok(match scheme {
        Scheme::Dop853 => Resources {
            bytes: 40.0 * (fp.scene.len() * D * 8) as f64,
            work_per_step: (dt * damped_rate_bound(fp.scene) / DOP853_NOMINAL_PHASE).ceil().max(1.0),
        },
        _ => Resources { bytes: 0.0, work_per_step: (dt * omega_bound(fp.scene) / config.accuracy).ceil().max(1.0) },
    })
}

/// Builds the integrator from registry options.
pub fn build<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<Reference<D>, Error> {
    let (config, scheme) = configure(scene, dt, options)?;
    Ok(match scheme {
        Scheme::Dop853 => Reference {
            scheme: Inner::Dop853(Box::new(Dop853::new(scene, dt, config.rtol, config.atol, damped_rate_bound(scene)))),
            dt,
        },
        _ => Reference { scheme: Inner::Rk4(Box::new(Rk4::new(scene, dt, config))), dt },
    })
}

/// Gershgorin's upper bound on ω_max = √λ_max(M⁻¹K) (rad/s), valid while no spring is
/// compressed below half its rest length.
pub fn omega_bound<const D: usize>(scene: &Scene<D>) -> f64 {
    let mut row = vec![0.0; scene.len()];
    for s in scene.springs() {
        row[s.i] += 2.0 * s.stiffness;
        row[s.j] += 2.0 * s.stiffness;
    }
    scene.free_nodes().iter().map(|&n| row[n] / scene.mass(n)).fold(0.0, f64::max).sqrt()
}

/// A bound on the fastest rate of the damped scene, max(ω̂, γ̂) (1/s), with ω̂ =
/// [`omega_bound`] and γ̂ = α + β·ω̂² + maxᵢ 2Σₛ∋ᵢ cₛ/mᵢ ≥ λ_max(M⁻¹C) (Gershgorin on
/// each part of C): the modulus of every eigenvalue of the linearised damped system is at
/// most this (module docs). Equal to ω̂ on an undamped scene.
pub fn damped_rate_bound<const D: usize>(scene: &Scene<D>) -> f64 {
    let omega = omega_bound(scene);
    if !scene.is_damped() {
        return omega;
    }
    let r = scene.rayleigh();
    let mut row = vec![0.0; scene.len()];
    for s in scene.springs() {
        row[s.i] += 2.0 * s.damping;
        row[s.j] += 2.0 * s.damping;
    }
    let dashpots = scene.free_nodes().iter().map(|&n| row[n] / scene.mass(n)).fold(0.0, f64::max);
    let gamma = r.mass + r.stiffness * omega * omega + dashpots;
    omega.max(gamma)
}

/// The reference; see the module docs.
pub struct Reference<const D: usize> {
    scheme: Inner<D>,
    dt: f64,
}

enum Inner<const D: usize> {
    Rk4(Box<Rk4<D>>),
    Dop853(Box<Dop853<D>>),
}

impl<const D: usize> Reference<D> {
    /// The scheme it runs (`auto` resolved).
    pub fn scheme(&self) -> Scheme {
        match self.scheme {
            Inner::Rk4(_) => Scheme::Rk4,
            Inner::Dop853(_) => Scheme::Dop853,
        }
    }

    /// DOP853's steps tried (accepted and rejected) and rejected so far; `None` for RK4.
    pub fn dop853_steps(&self) -> Option<(usize, usize)> {
        match &self.scheme {
            Inner::Dop853(d) => Some(d.step_counts()),
            Inner::Rk4(_) => None,
        }
    }
}

/// The RK4 scheme (module docs).
struct Rk4<const D: usize> {
    scene: Scene<D>,
    dt: f64,
    config: ReferenceConfig,
    substeps: usize,
    /// The substeps the ω_max estimate gave ([`MAX_HALVINGS`] counts from it).
    estimated_substeps: usize,
    steps: usize,
    /// RK4 stages and scratch: k-vectors for x and v, a stage state and the fine solution.
    kx: [Vec<Vector<D>>; 4],
    kv: [Vec<Vector<D>>; 4],
    stage_x: Vec<Vector<D>>,
    grad: Vec<Vector<D>>,
    /// The damping force −C(x)·v at a stage (unused on an undamped scene).
    damping: Vec<Vector<D>>,
    /// Whether the scene has damping (cached: checked at every stage).
    damped: bool,
    fine: State<D>,
}

impl<const D: usize> Rk4<D> {
    /// The integrator for `scene`, sampled every `dt` (s).
    fn new(scene: &Scene<D>, dt: f64, config: ReferenceConfig) -> Self {
        let omega = damped_rate_bound(scene);
        let substeps = ((dt * omega / config.accuracy).ceil() as usize).max(1);
        let zeros = vec![Vector::<D>::zeros(); scene.len()];
        Self {
            scene: scene.clone(),
            dt,
            config,
            substeps,
            estimated_substeps: substeps,
            steps: 0,
            kx: std::array::from_fn(|_| zeros.clone()),
            kv: std::array::from_fn(|_| zeros.clone()),
            stage_x: zeros.clone(),
            damping: zeros.clone(),
            damped: scene.is_damped(),
            grad: zeros,
            fine: State::initial(scene),
        }
    }

    fn acceleration(&mut self, stage: usize) {
        elastic_gradient(&self.scene, &self.stage_x, &mut self.grad);
        let g = self.scene.gravity();
        if self.damped {
            // The stage velocity is kx[stage]; the damping force at the stage state.
            self.damping.fill(Vector::<D>::zeros());
            add_damping_force(&self.scene, &self.stage_x, &self.kx[stage], &mut self.damping);
            for n in 0..self.scene.len() {
                self.kv[stage][n] = if self.scene.is_pinned(n) {
                    Vector::<D>::zeros()
                } else {
                    g + (self.damping[n] - self.grad[n]) / self.scene.mass(n)
                };
            }
            return;
        }
        for n in 0..self.scene.len() {
            self.kv[stage][n] =
                if self.scene.is_pinned(n) { Vector::<D>::zeros() } else { g - self.grad[n] / self.scene.mass(n) };
        }
    }

    /// Advances `state` in place by `substeps` RK4 steps of dt/substeps.
    fn integrate(&mut self, state: &mut State<D>, substeps: usize) {
        let h = self.dt / substeps as f64;
        let n = self.scene.len();
        for _ in 0..substeps {
            for stage in 0..4 {
                let c = [0.0, 0.5, 0.5, 1.0][stage] * h;
                for i in 0..n {
                    if stage == 0 {
                        self.stage_x[i] = state.positions[i];
                        self.kx[0][i] = state.velocities[i];
                    } else {
                        self.stage_x[i] = state.positions[i] + self.kx[stage - 1][i] * c;
                        self.kx[stage][i] = state.velocities[i] + self.kv[stage - 1][i] * c;
                    }
                }
                self.acceleration(stage);
            }
            for i in 0..n {
                if self.scene.is_pinned(i) {
                    continue;
                }
                let dx = (self.kx[0][i] + (self.kx[1][i] + self.kx[2][i]) * 2.0 + self.kx[3][i]) * (h / 6.0);
                let dv = (self.kv[0][i] + (self.kv[1][i] + self.kv[2][i]) * 2.0 + self.kv[3][i]) * (h / 6.0);
                state.positions[i] += dx;
                state.velocities[i] += dv;
            }
        }
    }
}

impl<const D: usize> Integrator<D> for Reference<D> {
    fn name(&self) -> &'static str {
        INFO.name
    }

    fn time_step(&self) -> f64 {
        self.dt
    }

    /// RK4: `iterations` reports the internal RK4 steps; the residual is the last
    /// measured step-halving difference (m), or NaN on steps without a check.
    /// DOP853: `iterations` reports the steps tried (accepted and rejected, 12 force
    /// evaluations each, plus 3 for the dense output of a sample); the residual is NaN
    /// (its error control bounds every accepted step's estimate by the tolerance).
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        match &mut self.scheme {
            Inner::Rk4(r) => r.step(current, next),
            Inner::Dop853(d) => {
                let iterations = d.sample(current, next)?;
                Ok(StepReport {
                    iterations,
                    residual: f64::NAN,
                    max_violation_m: max_stretch(d.scene(), &next.positions),
                })
            }
        }
    }
}

impl<const D: usize> Rk4<D> {
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        let check = self.steps.is_multiple_of(self.config.check_every);
        self.steps += 1;
        let mut residual = f64::NAN;
        loop {
            next.positions.copy_from_slice(&current.positions);
            next.velocities.copy_from_slice(&current.velocities);
            let mut coarse = std::mem::take(&mut self.fine.positions);
            let mut coarse_v = std::mem::take(&mut self.fine.velocities);
            self.integrate(next, self.substeps);
            if !check || self.substeps >= 1 << 24 {
                self.fine.positions = coarse;
                self.fine.velocities = coarse_v;
                break;
            }
            coarse.copy_from_slice(&current.positions);
            coarse_v.copy_from_slice(&current.velocities);
            let mut fine = State { positions: coarse, velocities: coarse_v };
            self.integrate(&mut fine, 2 * self.substeps);
            let diff = fine.positions.iter().zip(&next.positions).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
            self.fine = fine;
            residual = diff;
            if diff <= self.config.halving_tolerance || !diff.is_finite() {
                break;
            }
            let halvings = (self.substeps / self.estimated_substeps).ilog2();
            if halvings >= MAX_HALVINGS {
                return Err(Error::ReferenceUnresolved {
                    substeps: self.substeps,
                    internal_step_s: self.dt / self.substeps as f64,
                    halvings,
                    difference_m: diff,
                });
            }
            self.substeps *= 2;
        }
        Ok(StepReport {
            iterations: self.substeps,
            residual,
            max_violation_m: max_stretch(&self.scene, &next.positions),
        })
    }
}

/// A reference's own error ([`error_estimate`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ErrorEstimate {
    /// The scheme measured (`auto` resolved).
    pub scheme: Scheme,
    /// The largest node distance between the reference and its tighter twin over the
    /// window's samples (m): an estimate of the reference's trajectory error there.
    pub max_deviation_m: f64,
    /// The window compared (s): the samples up to it.
    pub window_s: f64,
    /// What the twin tightened: `rtol/100, atol/100` (DOP853) or `accuracy/2` (RK4).
    pub tighter: &'static str,
}

/// The error of the reference `options` give on `scene` at `dt`, estimated over the first
/// `window` seconds by a second solve at tighter settings (DOP853: rtol and atol / 100,
/// whose own error is ~100× smaller; RK4: half the internal step, ~16× smaller): the
/// largest distance between the two at the samples. Chaotic scenes amplify any
/// difference like e^(λt), so the estimate holds for its window and grows beyond it
/// (docs/reference.md). `cancel` is polled every 16 samples.
pub fn error_estimate<const D: usize>(
    scene: &Scene<D>,
    dt: f64,
    options: &MethodOptions,
    window: f64,
    cancel: &crate::Cancel,
) -> Result<ErrorEstimate, Error> {
    positive("time_step", dt)?;
    if !(window.is_finite() && window > 0.0) {
        return Err(Error::parameter("reference error window", window, "must be finite and > 0"));
    }
    let (config, scheme) = configure(scene, dt, options)?;
    let mut tight = options.clone();
    let tighter = match scheme {
        Scheme::Dop853 => {
            tight.insert("rtol".into(), super::OptionValue::Float(config.rtol / 100.0));
            tight.insert("atol".into(), super::OptionValue::Float(config.atol / 100.0));
            "rtol/100, atol/100"
        }
        _ => {
            tight.insert("accuracy".into(), super::OptionValue::Float(config.accuracy / 2.0));
            "accuracy/2"
        }
    };
    // The twin keeps the resolved scheme even where `auto` would choose otherwise.
    let name = if scheme == Scheme::Dop853 { "dop853" } else { "rk4" };
    tight.insert("scheme".into(), super::OptionValue::Text(name.into()));
    let mut a = build(scene, dt, options)?;
    let mut b = build(scene, dt, &tight)?;
    let samples = ((window / dt) * (1.0 + 1e-12)).floor().max(1.0) as usize;
    let (mut xa, mut xb) = (State::initial(scene), State::initial(scene));
    let (mut na, mut nb) = (xa.clone(), xb.clone());
    let mut worst = 0.0f64;
    for n in 1..=samples {
        if n % 16 == 0 {
            cancel.check("reference error estimate")?;
        }
        a.step(&xa, &mut na)?;
        b.step(&xb, &mut nb)?;
        std::mem::swap(&mut xa, &mut na);
        std::mem::swap(&mut xb, &mut nb);
        let d = xa.positions.iter().zip(&xb.positions).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max);
        worst = worst.max(d);
        if !worst.is_finite() {
            break;
        }
    }
    Ok(ErrorEstimate { scheme, max_deviation_m: worst, window_s: samples as f64 * dt, tighter })
}

/// The options of a looser twin of the reference `options` give on `scene` at `dt`, and
/// the factor by which its error is expected to exceed the reference's: DOP853 with rtol
/// and atol × 100 (its error follows the tolerance: ≈ 100×), RK4 with its internal step
/// doubled (`accuracy` × 2: a fourth-order error ≈ 16×). The scheme is pinned to the one
/// in effect. Where the two differ by d, the reference's own error is ≈ d/(factor − 1):
/// what `sweep`'s `reference_agreement` ends the trusted window with (docs/accuracy.md).
pub fn looser_twin<const D: usize>(
    scene: &Scene<D>,
    dt: f64,
    options: &MethodOptions,
) -> Result<(MethodOptions, f64), Error> {
    let (config, scheme) = configure(scene, dt, options)?;
    let mut twin = options.clone();
    let factor = match scheme {
        Scheme::Dop853 => {
            twin.insert("rtol".into(), super::OptionValue::Float(config.rtol * 100.0));
            twin.insert("atol".into(), super::OptionValue::Float(config.atol * 100.0));
            100.0
        }
        _ => {
            twin.insert("accuracy".into(), super::OptionValue::Float(config.accuracy * 2.0));
            16.0
        }
    };
    let name = if scheme == Scheme::Dop853 { "dop853" } else { "rk4" };
    twin.insert("scheme".into(), super::OptionValue::Text(name.into()));
    Ok((twin, factor))
}
