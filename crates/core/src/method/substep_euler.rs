//! Symplectic Euler with substeps: each time step dt is `substeps` steps of symplectic
//! Euler with h = dt/n, `v ← v + h·M⁻¹F(x, v)`, `x ← x + h·v` (Hairer, Lubich, Wanner 2006,
//! §I.1; the "small steps" of Macklin et al. 2019 applied to explicit integration).
//!
//! The explicit stability limit h < 2/ω_max becomes dt < 2n/ω_max: n force evaluations a
//! step buy an n times larger stable time step, the cost the implicit methods avoid. Pinned
//! nodes keep their positions and zero velocity in every substep; physical damping enters
//! through the force as in [`super::symplectic_euler`].

use super::options::{MethodConfig, method_config};
use super::symplectic_euler::{self, SymplecticEuler};
use super::{Footprint, Integrator, MethodInfo, MethodOptions, Resources, StepReport, parse_config};
use crate::error::Error;
use crate::model::scene::{Scene, State};

/// Registry entry.
pub const INFO: MethodInfo = MethodInfo {
    name: "substep-euler",
    summary: "symplectic Euler in n substeps of dt/n, stable for dt < 2n/omega_max",
    reference: "Hairer, Lubich, Wanner 2006, §I.1; substepping as in Macklin et al. 2019, Small Steps in Physics Simulation",
    options: <SubstepConfig as MethodConfig>::OPTIONS,
    study: None,
    role: super::Role::Integrator,
    uses_stiffness: true,
    damping: super::DampingSupport::ALL,
    family: super::Family::Explicit,
    color: [102, 153, 0],
    accelerations: &[],
    converges_to_implicit: false,
    extended: None,
};

method_config! {
    /// Configuration of [`SubstepEuler`].
    pub struct SubstepConfig {
        substeps: usize = "10", "1", "symplectic Euler substeps per step";
    }
}

fn substeps(options: &MethodOptions) -> Result<usize, Error> {
    let config: SubstepConfig = parse_config(INFO.name, options)?;
    super::at_least_one(INFO.name, "substeps", config.substeps)
}

/// What a run needs (see [`super::Resources`]): one state of scratch beyond the scene's
/// estimate (counted there); `substeps` force evaluations a step.
pub fn resources<const D: usize>(_fp: &Footprint<D>, _dt: f64, options: &MethodOptions) -> Result<Resources, Error> {
    Ok(Resources { bytes: 0.0, work_per_step: substeps(options)? as f64 })
}

/// Builds the integrator from registry options.
pub fn build<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<SubstepEuler<D>, Error> {
    let n = substeps(options)?;
    Ok(SubstepEuler {
        inner: symplectic_euler::build(scene, dt / n as f64, &MethodOptions::new())?,
        substeps: n,
        dt,
        scratch: State::initial(scene),
    })
}

/// Symplectic Euler in substeps; see the module docs.
pub struct SubstepEuler<const D: usize> {
    /// Symplectic Euler at h = dt/n.
    inner: SymplecticEuler<D>,
    substeps: usize,
    dt: f64,
    /// The state between substeps (allocated once).
    scratch: State<D>,
}

impl<const D: usize> Integrator<D> for SubstepEuler<D> {
    fn name(&self) -> &'static str {
        INFO.name
    }

    fn time_step(&self) -> f64 {
        self.dt
    }

    /// `substeps` substeps: iterations n, no residual (NaN), the last substep's stretch.
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        let mut report = self.inner.step(current, next)?;
        for _ in 1..self.substeps {
            std::mem::swap(next, &mut self.scratch);
            report = self.inner.step(&self.scratch, next)?;
        }
        Ok(StepReport { iterations: self.substeps, ..report })
    }
}

#[cfg(test)]
mod tests {
    use crate::model::scene::{Node, Scene, Spring, State, Vector};

    /// A free node of m = 0.5 kg hanging from a pinned one by a spring of k = 100 N/m,
    /// no gravity, started 0.1 m stretched: ω = √(k/m) = √200 ≈ 14.14 rad/s.
    fn oscillator() -> (Scene<2>, State<2>) {
        let scene = Scene::new(
            vec![
                Node { position: Vector::<2>::new(0.0, 0.0), mass: 0.0, pinned: true },
                Node { position: Vector::<2>::new(0.0, -1.0), mass: 0.5, pinned: false },
            ],
            vec![Spring { i: 0, j: 1, rest_length: 1.0, stiffness: 100.0, damping: 0.0 }],
            Vector::<2>::zeros(),
        )
        .unwrap();
        let mut state = State::initial(&scene);
        state.positions[1] = Vector::<2>::new(0.0, -1.1);
        (scene, state)
    }

    /// The largest stretch |u| over `steps` steps (m).
    fn largest_stretch(substeps: i64, dt: f64, steps: usize) -> f64 {
        let (scene, mut state) = oscillator();
        let mut it = crate::method::build_integrator("substep-euler", &scene, dt, &with_substeps(substeps)).unwrap();
        let mut next = state.clone();
        let mut largest = 0.0f64;
        for _ in 0..steps {
            it.step(&state, &mut next).unwrap();
            std::mem::swap(&mut state, &mut next);
            largest = largest.max((state.positions[1][1] + 1.0).abs());
        }
        largest
    }

    fn with_substeps(n: i64) -> crate::method::MethodOptions {
        [("substeps".to_string(), crate::method::OptionValue::Int(n))].into_iter().collect()
    }

    /// Hand-computed: two substeps of h = 0.05 s from u = 0.1 m stretch, at rest.
    /// Force on node 1 is −k·u = −10 N (up, +y), a = 20 m/s².
    /// Substep 1: v = 0 + 0.05·20 = 1, y = −1.1 + 0.05·1 = −1.05.
    /// Substep 2: u = 0.05, a = 10, v = 1 + 0.05·10 = 1.5, y = −1.05 + 0.075 = −0.975.
    #[test]
    fn two_substeps_by_hand() {
        let (scene, state) = oscillator();
        let mut it = crate::method::build_integrator("substep-euler", &scene, 0.1, &with_substeps(2)).unwrap();
        let mut next = state.clone();
        let report = it.step(&state, &mut next).unwrap();
        assert!((next.positions[1][1] + 0.975).abs() < 1e-12, "{:?}", next.positions[1]);
        assert!((next.velocities[1][1] - 1.5).abs() < 1e-12, "{:?}", next.velocities[1]);
        assert_eq!(next.positions[0], Vector::<2>::zeros());
        assert_eq!(report.iterations, 2);
    }

    /// The explicit limit hω < 2. The motion stays below the pin (u > −1 m), where the
    /// spring force is exactly −k·u, so the linear analysis of symplectic Euler on
    /// ü = −ω²u holds: per step `v ← v − hω²u`, `u ← u + hv`, whose amplification matrix
    /// has trace 2 − h²ω² and determinant 1. At dt·ω = 2.2 one step per dt is unstable
    /// (eigenvalue −2.43): from u₀ = 0.1 m at rest, u₁ = −0.384 m, u₂ = 0.99056 m. Two
    /// substeps (hω = 1.1) are stable: |u| ≤ u₀/√(1 − (hω/2)²) = 0.1197 m forever.
    #[test]
    fn substeps_move_the_stability_limit() {
        let omega = 200f64.sqrt();
        let dt = 2.2 / omega;
        assert!((largest_stretch(1, dt, 2) - 0.99056).abs() < 1e-9);
        let bound = 0.1 / (1.0 - (1.1f64 / 2.0).powi(2)).sqrt();
        let stable = largest_stretch(2, dt, 600);
        assert!(stable <= bound + 1e-12 && stable > 0.9 * bound, "{stable} vs bound {bound}");
        let scene = oscillator().0;
        let refused = crate::method::build_integrator("substep-euler", &scene, dt, &with_substeps(0));
        assert!(matches!(refused, Err(crate::Error::MethodOption { .. })));
    }
}
