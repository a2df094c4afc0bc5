//! Extended Position-Based Dynamics (Macklin, Müller, Chentanez 2016, Algorithm 1),
//! with optional substepping (Macklin, Storey, Lu, Terdiman, Chentanez, Jeschke, Müller
//! 2019, "Small steps in physics simulation").
//!
//! Per (sub)step of length h: predict `x* = xₙ + h·vₙ + h²·g`, reset λ = 0 once, then
//! `iterations` Gauss–Seidel sweeps in spring-index order of
//! `Δλ = (−C − α̃λ)/(wᵢ + wⱼ + α̃)` (eq. 18), `Δx = M⁻¹∇Cᵀ Δλ` (eq. 17), `λ += Δλ`, with
//! compliance α = 1/k and α̃ = α/h²; finally `v = (x − xₙ)/h`. The multipliers are
//! accumulated over the iterations of a step and never reset inside them (resetting
//! them per iteration makes the stiffness depend on the iteration count). Like the
//! paper, the update drops the residual term of the full Newton step (eq. 15 → 17), so
//! its fixed point differs from the backward-Euler step by a term that shrinks with h.
//!
//! `order` chooses the Gauss–Seidel order: `serial` is the spring-index order above;
//! `coloured` projects colour by colour of a greedy spring colouring
//! (`SpringColouring` in `constraint.rs`, no two springs of a colour share a node), each
//! colour's projections in parallel; `auto` (the default) is coloured only for scenes with
//! at least [`crate::parallel::PARALLEL_MIN_ITEMS`] springs, so the study's rope keeps the
//! serial order. A colour's projections commute, so the coloured result is the same on
//! any number of threads; it differs from the serial order's within the convergence of
//! the sweeps (the same fixed point, `tests/parallel.rs`).
//!
//! Damping (docs/damping.md "XPBD"):
//! - a spring's dashpot c is the paper's constraint damping (§3.5, eq. 26) with the
//!   Rayleigh dissipation D = ½·βⱼ·Ċ², βⱼ = c (for C = |xᵢ − xⱼ| − l₀, ∇C·v is the
//!   stretching rate, so −∇Cᵀβⱼ∇C·v is the dashpot's force): β̃ = h²c, γ = α̃β̃/h and
//!   `Δλ = (−C − α̃λ − γ∇C·(x − xⁿ))/((1 + γ)(wᵢ + wⱼ) + α̃)`;
//! - Rayleigh mass damping α·M enters the step exactly: the damped incremental potential
//!   is that of masses (1 + α·h)·M around `ỹ = xₙ + (h·vₙ + h²·g)/(1 + α·h)`, so XPBD
//!   projects with inverse masses w/(1 + α·h) from ỹ;
//! - Rayleigh stiffness damping β·K(x) is refused: eq. 26 damps only along ∇C, i.e. the
//!   axial part β·k·n̂n̂ᵀ of β·K (c = β·k); K's transverse part β·k·(1 − l₀/l) is beyond
//!   it, and on the hanging rope that part carries 96 % (k = 1e3) to all but 6e-6
//!   (k = 1e6) of the second mode's β-damping. Use `damping` = β·k for the axial part.

use super::constraint::{
    ColouredSprings, Order, SpringColouring, SweepDamping, coloured_sweep, project_distance, project_distance_damped,
};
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
    name: "xpbd",
    summary: "extended PBD: compliant constraints with accumulated Lagrange multipliers",
    reference: "Macklin, Müller, Chentanez 2016, XPBD: position-based simulation of compliant constrained dynamics",
    options: <XpbdConfig as MethodConfig>::OPTIONS,
    study: Some(&[1, 20, 50]),
    role: super::Role::Integrator,
    uses_stiffness: true,
    damping: super::DampingSupport { dashpots: true, rayleigh_mass: true, rayleigh_stiffness: false },
    family: super::Family::PositionBased,
    color: [0, 114, 178],
    accelerations: &[],
    converges_to_implicit: true,
    extended: None,
};

method_config! {
    /// Configuration of [`Xpbd`].
    pub struct XpbdConfig {
        iterations: usize = "20", "1", "Gauss-Seidel sweeps per substep";
        substeps: usize = "1", "1", "split each step into this many substeps (Macklin et al. 2019, Small steps)";
        order: Order = "auto", "-",
            "projection order: serial (spring index, the paper's), coloured (colour by colour, each colour in parallel; same result on any thread count) or auto (coloured from 10000 springs)";
    }
}

/// What a run needs (see [`super::Resources`]): a multiplier and a colour per spring;
/// `iterations` × `substeps` sweeps a step.
pub fn resources<const D: usize>(fp: &Footprint<D>, _dt: f64, options: &MethodOptions) -> Result<Resources, Error> {
    let config: XpbdConfig = parse_config(INFO.name, options)?;
    Ok(Resources {
        bytes: 16.0 * fp.scene.springs().len() as f64,
        work_per_step: config.iterations as f64 * config.substeps as f64,
    })
}

/// Builds the integrator from registry options.
pub fn build<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<Xpbd<D>, Error> {
    let config: XpbdConfig = parse_config(INFO.name, options)?;
    at_least_one(INFO.name, "iterations", config.iterations)?;
    at_least_one(INFO.name, "substeps", config.substeps)?;
    Ok(Xpbd::new(scene, dt, config))
}

/// XPBD; see the module docs.
pub struct Xpbd<const D: usize> {
    scene: Scene<D>,
    dt: f64,
    config: XpbdConfig,
    /// α̃ = 1/(k h²) per spring, in colour order when coloured.
    alpha_tilde: Vec<f64>,
    /// The spring colouring of the damped coloured sweep (coloured and damped only; in
    /// the coloured order `lambda` and `alpha_tilde` follow its order).
    colouring: Option<SpringColouring>,
    /// The undamped coloured sweep's springs (coloured and undamped only).
    coloured: Option<ColouredSprings>,
    lambda: Vec<f64>,
    /// (wᵢ, wⱼ) of each spring in scene order, for the serial sweep: looked up once, not
    /// divided out of the masses in every iteration (the same values, so the same bits).
    weights: Vec<(f64, f64)>,
    x: Vec<Vector<D>>,
    sub: State<D>,
    /// Damping (None on an undamped scene: the undamped code runs unchanged).
    damping: Option<XpbdDamping>,
    /// The elastic energy of the last step's output ([`Integrator::output_elastic`]).
    output_elastic: Option<f64>,
    /// While measuring its output ([`Integrator::measure_output`]): the sums of the last
    /// step's output.
    output: Option<NodeSums<D>>,
}

/// XPBD's damping terms (module docs).
struct XpbdDamping {
    /// γ = α̃β̃/h per spring (eq. 26), in colour order when coloured.
    gamma: Vec<f64>,
    /// 1 + α·h, Rayleigh mass damping's mass scale.
    mass_scale: f64,
}

impl<const D: usize> Xpbd<D> {
    /// The integrator for `scene` with time step `dt` (s).
    pub fn new(scene: &Scene<D>, dt: f64, config: XpbdConfig) -> Self {
        let h = dt / config.substeps as f64;
        let colouring = config.order.is_coloured(scene).then(|| SpringColouring::new(scene));
        let springs = colouring.as_ref().map_or(scene.springs(), |c| &c.springs);
        let alpha_tilde: Vec<f64> = springs.iter().map(|s| 1.0 / (s.stiffness * h * h)).collect();
        let damping = scene.is_damped().then(|| XpbdDamping {
            // β̃ = h²·c, γ = α̃·β̃/h (eq. 26).
            gamma: springs.iter().zip(&alpha_tilde).map(|(s, a)| a * (h * h * s.damping) / h).collect(),
            mass_scale: 1.0 + scene.rayleigh().mass * h,
        });
        let w = damping.as_ref().map_or(1.0, |d| 1.0 / d.mass_scale);
        let weights = if w == 1.0 {
            scene.springs().iter().map(|s| (scene.inverse_mass(s.i), scene.inverse_mass(s.j))).collect()
        } else {
            scene.springs().iter().map(|s| (scene.inverse_mass(s.i) * w, scene.inverse_mass(s.j) * w)).collect()
        };
        let coloured = colouring
            .as_ref()
            .filter(|_| damping.is_none())
            .map(|c| ColouredSprings::new(scene, c, Some(&alpha_tilde), 1.0));
        // The table holds what the undamped sweep reads; the colouring is the damped one's.
        let colouring = colouring.filter(|_| damping.is_some());
        Self {
            output_elastic: None,
            output: None,
            scene: scene.clone(),
            dt,
            alpha_tilde,
            colouring,
            coloured,
            lambda: vec![0.0; scene.springs().len()],
            weights,
            x: vec![Vector::<D>::zeros(); scene.len()],
            sub: State::initial(scene),
            config,
            damping,
        }
    }
}

impl<const D: usize> Xpbd<D> {
    /// The iterations of one damped (sub)step on `self.x` from `self.sub` (eq. 26);
    /// returns the last sweep's largest |C + α̃λ + γ∇C·(x − xⁿ)| (m).
    fn damped_sweeps(&mut self, d: &XpbdDamping) -> f64 {
        let mut residual = 0.0f64;
        for _ in 0..self.config.iterations {
            if let Some(colouring) = &self.colouring {
                let damping =
                    SweepDamping { gamma: &d.gamma, xn: &self.sub.positions, inverse_mass_scale: 1.0 / d.mass_scale };
                residual =
                    coloured_sweep(&self.scene, colouring, &mut self.x, &self.alpha_tilde, &mut self.lambda, damping);
                continue;
            }
            residual = 0.0;
            for (k, s) in self.scene.springs().iter().enumerate() {
                let (wi, wj) = self.weights[k];
                let r = project_distance_damped(
                    &mut self.x,
                    &self.sub.positions,
                    s.i,
                    s.j,
                    wi,
                    wj,
                    s.rest_length,
                    self.alpha_tilde[k],
                    d.gamma[k],
                    &mut self.lambda[k],
                );
                residual = residual.max(r.abs());
            }
        }
        residual
    }
}

/// The prediction of the damped step, `ỹ = xₙ + (h·vₙ + h²·g)/(1 + α·h)` on free nodes
/// (pinned nodes keep xₙ): with masses (1 + α·h)·M it makes the XPBD fixed point the
/// backward-Euler step with the force −α·M·v (module docs).
fn damped_prediction<const D: usize>(
    scene: &Scene<D>,
    current: &State<D>,
    h: f64,
    mass_scale: f64,
    y: &mut [Vector<D>],
) {
    let g = scene.gravity();
    for n in 0..scene.len() {
        let (xn, vn) = (current.positions[n], current.velocities[n]);
        y[n] = if scene.is_pinned(n) { xn } else { xn + (vn * h + g * (h * h)) / mass_scale };
    }
}

impl<const D: usize> Integrator<D> for Xpbd<D> {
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

    /// The residual reported is max |C + α̃λ| in the last sweep (m).
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        let h = self.dt / self.config.substeps as f64;
        self.sub.positions.copy_from_slice(&current.positions);
        self.sub.velocities.copy_from_slice(&current.velocities);
        let mut residual = 0.0;
        let damping = self.damping.take();
        // Only the last substep's output is the step's: the others' node sums are not taken.
        let mut output = self.output.take();
        for substep in 1..=self.config.substeps {
            let sums = if substep == self.config.substeps { &mut output } else { &mut None };
            match &damping {
                None => inertial_prediction(&self.scene, &self.sub, h, &mut self.x),
                Some(d) => damped_prediction(&self.scene, &self.sub, h, d.mass_scale, &mut self.x),
            }
            self.lambda.fill(0.0);
            if let Some(d) = &damping {
                residual = self.damped_sweeps(d);
                finish_step(&self.scene, &self.sub, &self.x, h, next, sums);
                self.sub.positions.copy_from_slice(&next.positions);
                self.sub.velocities.copy_from_slice(&next.velocities);
                continue;
            }
            if let Some(table) = &self.coloured {
                for it in 1..=self.config.iterations {
                    // Only the last sweep's residual is reported.
                    residual = table.sweep(&mut self.x, &mut self.lambda, it == self.config.iterations);
                }
            }
            for _ in 0..if self.coloured.is_some() { 0 } else { self.config.iterations } {
                residual = 0.0f64;
                for (k, s) in self.scene.springs().iter().enumerate() {
                    let (wi, wj) = self.weights[k];
                    let r = project_distance(
                        &mut self.x,
                        s.i,
                        s.j,
                        wi,
                        wj,
                        s.rest_length,
                        self.alpha_tilde[k],
                        &mut self.lambda[k],
                        1.0,
                    );
                    residual = residual.max(r.abs());
                }
            }
            finish_step(&self.scene, &self.sub, &self.x, h, next, sums);
            self.sub.positions.copy_from_slice(&next.positions);
            self.sub.velocities.copy_from_slice(&next.velocities);
        }
        self.damping = damping;
        self.output = output;
        Ok(StepReport {
            iterations: self.config.iterations * self.config.substeps,
            residual,
            max_violation_m: super::output_stretch(&self.scene, &next.positions, &mut self.output_elastic),
        })
    }
}
