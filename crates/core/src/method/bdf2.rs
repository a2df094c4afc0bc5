//! BDF2, the second-order backward differentiation formula, with Newton's method (Hauth &
//! Etzmuss 2001 for cloth; Choi & Ko 2002; optimisation form: Gast & Schroeder 2014).
//!
//! BDF2 applied to ẋ = v, M v̇ = F(x) (F = M g − ∇E):
//!
//! `xₙ₊₁ − (4/3)xₙ + (1/3)xₙ₋₁ = (2/3)·dt·vₙ₊₁`,
//! `vₙ₊₁ − (4/3)vₙ + (1/3)vₙ₋₁ = (2/3)·dt·M⁻¹F(xₙ₊₁)`.
//!
//! Eliminating vₙ₊₁ = (3xₙ₊₁ − 4xₙ + xₙ₋₁)/(2dt) gives the method's residual
//!
//! `r(xₙ₊₁) = M(xₙ₊₁ − y)/h² + ∇E(xₙ₊₁) = 0`, `h² = (4/9)·dt²`,
//! `y = (4/3)xₙ − (1/3)xₙ₋₁ + (2/9)·dt·(4vₙ − vₙ₋₁) + h²·g`,
//!
//! the stationarity of `Φ(x) = ½‖x − y‖²_M/h² + E(x)`, solved by [`super::newton`]'s
//! Newton (pins eliminated, PSD-projected Hessian, optional Armijo line search) from
//! x⁰ = xₙ. Second order, with a little numerical damping of high frequencies (far less
//! than backward Euler's at the same dt).
//!
//! Starting: BDF2 needs two states. [`Integrator::step`] is state in, state out, so the
//! integrator remembers the state it was given and the state it produced last; it takes a
//! BDF2 step only when `current` is exactly (bit for bit) the state it produced last, with
//! the state before as xₙ₋₁, vₙ₋₁. Otherwise — the first step, or a caller stepping some
//! other state (e.g. Python's `Simulation` after the state was set) — it takes ONE
//! backward-Euler step (h² = dt², y = xₙ + dt·vₙ + dt²·g) with the same Newton settings and
//! then continues with BDF2.

use super::newton::{self, Newton, NewtonConfig};
use super::options::MethodConfig;
use super::{
    Footprint, Integrator, MethodInfo, MethodOptions, Resources, StepReport, finish_step, inertial_prediction,
    write_state,
};
use crate::error::Error;
use crate::model::scene::{Scene, State, Vector};

/// Registry entry.
pub const INFO: MethodInfo = MethodInfo {
    name: "bdf2",
    summary: "second-order backward differentiation, Newton on its incremental potential; first step backward Euler",
    reference: "Hauth & Etzmuss 2001; Choi & Ko 2002, Stable but responsive cloth",
    options: <NewtonConfig as MethodConfig>::OPTIONS,
    study: None,
    role: super::Role::Integrator,
    uses_stiffness: true,
    damping: super::DampingSupport::ALL,
    family: super::Family::Implicit,
    color: [160, 140, 0],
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
pub fn build<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<Bdf2<D>, Error> {
    Ok(Bdf2::new(scene, dt, NewtonConfig::parse(INFO.name, options)?))
}

/// BDF2 with Newton; see the module docs.
pub struct Bdf2<const D: usize> {
    scene: Scene<D>,
    dt: f64,
    newton: Newton<D>,
    /// The state before the last step (xₙ₋₁, vₙ₋₁ of the next BDF2 step).
    previous: State<D>,
    /// The state the last step produced; BDF2 continues only from exactly this state.
    produced: State<D>,
    /// Whether `previous` and `produced` hold a step.
    has_history: bool,
    /// The elastic energy of the last step's output ([`Integrator::output_elastic`]).
    output_elastic: Option<f64>,
}

impl<const D: usize> Bdf2<D> {
    /// The integrator for `scene` with time step `dt` (s).
    pub fn new(scene: &Scene<D>, dt: f64, config: NewtonConfig) -> Self {
        Self {
            output_elastic: None,
            newton: Newton::new(scene, config, "bdf2 Newton matrix"),
            previous: State::initial(scene),
            produced: State::initial(scene),
            has_history: false,
            scene: scene.clone(),
            dt,
        }
    }

    /// Whether `current` is, bit for bit, the state this integrator produced last.
    fn continues(&self, current: &State<D>) -> bool {
        let same = |a: &[Vector<D>], b: &[Vector<D>]| {
            a.len() == b.len()
                && a.iter().zip(b).all(|(p, q)| p.iter().zip(q.iter()).all(|(s, t)| s.to_bits() == t.to_bits()))
        };
        self.has_history
            && same(&current.positions, &self.produced.positions)
            && same(&current.velocities, &self.produced.velocities)
    }
}

impl<const D: usize> Integrator<D> for Bdf2<D> {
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
        let dt = self.dt;
        let (iterations, residual) = if self.continues(current) {
            let h2 = 4.0 / 9.0 * dt * dt;
            let g = self.scene.gravity();
            let (previous, y) = (&self.previous, self.newton.y_mut());
            for n in 0..self.scene.len() {
                y[n] = if self.scene.is_pinned(n) {
                    current.positions[n]
                } else {
                    (current.positions[n] * 4.0 - previous.positions[n]) / 3.0
                        + (current.velocities[n] * 4.0 - previous.velocities[n]) * (2.0 / 9.0 * dt)
                        + g * h2
                };
            }
            // Damping sees the BDF2 velocity (3x − 4xₙ + xₙ₋₁)/(2dt) = (x − b)/(2dt/3).
            let base = self.newton.damping_base_mut(2.0 / 3.0 * dt);
            for (n, b) in base.iter_mut().enumerate() {
                *b = (current.positions[n] * 4.0 - previous.positions[n]) / 3.0;
            }
            let report = self.newton.solve(&self.scene, h2, &current.positions)?;
            let x = self.newton.solution();
            write_state(&self.scene, current, next, |n| {
                (x[n], (x[n] * 3.0 - current.positions[n] * 4.0 + previous.positions[n]) / (2.0 * dt))
            });
            report
        } else {
            // The start (or a restart from a state it did not produce): one backward-Euler step.
            inertial_prediction(&self.scene, current, dt, self.newton.y_mut());
            self.newton.set_damping_base(dt, &current.positions);
            let report = self.newton.solve(&self.scene, dt * dt, &current.positions)?;
            finish_step(&self.scene, current, self.newton.solution(), dt, next, &mut None);
            report
        };
        // Remember (current, next) for the next step; no allocation when the sizes match.
        self.previous.positions.clone_from(&current.positions);
        self.previous.velocities.clone_from(&current.velocities);
        self.produced.positions.clone_from(&next.positions);
        self.produced.velocities.clone_from(&next.velocities);
        self.has_history = true;
        Ok(StepReport {
            iterations,
            residual,
            max_violation_m: super::output_stretch(&self.scene, &next.positions, &mut self.output_elastic),
        })
    }
}
