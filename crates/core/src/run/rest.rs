//! The rest rule: the scene's own rest threshold ([`scene_rest_threshold`]) and the clock
//! that decides when a run is at rest ([`RestClock`]).

use crate::model::scene::{Scene, State, Vector};
use crate::physics::energy::Energies;

use super::options::RunOptions;
use super::step_check::energy_scale;

/// The study's rest threshold (J, docs/STUDY.md §5): what [`scene_rest_threshold`] gives
/// its rope, exactly.
pub const STUDY_REST_THRESHOLD: f64 = 1e-3;

/// [`energy_scale`] of the study's rope (J): 10 nodes of 0.1 kg summed in f64
/// (0.9999999999999999 kg) × 9.81 m/s² × (1 m extent + 1 m). The weight term of
/// [`scene_rest_threshold`] is [`STUDY_REST_THRESHOLD`] × S/S_rope, so on that rope the
/// ratio is exactly 1 and the term exactly 1e-3 J (a test checks the bits).
pub const STUDY_ENERGY_SCALE: f64 = 19.619999999999997;

/// η of [`scene_rest_threshold`]: the fraction of the energy released by the fall below
/// which Ek may be at rest. The study's 1e-3 J is 1.47 % of the 0.0679 J its rope releases
/// at k = 1e6 (0.15 % at k = 1e3); 2 % is the round value above it, so the weight term
/// still governs that rope at both stiffnesses.
pub const REST_FRACTION: f64 = 0.02;

/// The scene's own rest threshold (J), what a run uses unless given an absolute one
/// ([`RunOptions::rest_threshold`]):
///
///   threshold = min(1e-3 J × S / S_rope, η · A),
///
/// S = [`energy_scale`] (Σ m·|g|·(extent + 1 m)), S_rope = [`STUDY_ENERGY_SCALE`], η =
/// [`REST_FRACTION`] and A = E₀ − V(x_eq) the energy the scene releases between its initial
/// state and the exact equilibrium (the most Ek the true motion can reach). The first term
/// is the study's rule carried to the scene's weight and size (Ek/M below ≈ 1e-4·g·L, a
/// speed); the second makes a scene that barely moves (a stiff block releases 8.7e-4 J) rest
/// when its motion has died out rather than never, since its Ek never reaches 1e-3 J. The
/// study's rope keeps exactly 1e-3 J (A = 0.683 J and 0.0679 J at k = 1e3 and 1e6). The
/// second term is left out (the first alone) when A is not known or not meaningful: nothing
/// pinned, no equilibrium found, a start in static equilibrium, or A below 1e-12 S
/// (round-off). `exact_potential` is V(x_eq) (J) if the caller has it; `None` solves it.
/// docs/rest-rule.md.
pub fn scene_rest_threshold<const D: usize>(scene: &Scene<D>, exact_potential: Option<f64>) -> f64 {
    let scale = energy_scale(scene);
    let weight_term = STUDY_REST_THRESHOLD * (scale / STUDY_ENERGY_SCALE);
    let initial = State::initial(scene);
    if scene.free_nodes().len() == scene.len() || starts_in_equilibrium(scene, &initial) {
        return weight_term;
    }
    let Some(v_eq) = exact_potential.or_else(|| {
        crate::equilibrium(scene).ok().map(|eq| {
            crate::physics::energy::elastic_energy(scene, &eq.positions)
                + crate::physics::energy::gravity_energy(scene, &eq.positions)
        })
    }) else {
        return weight_term;
    };
    let released = Energies::of(scene, &initial.positions, &initial.velocities).total() - v_eq;
    if released > 1e-12 * scale { weight_term.min(REST_FRACTION * released) } else { weight_term }
}

impl RunOptions {
    /// The rest threshold (J) a run of `scene` uses: [`RunOptions::rest_threshold`] if
    /// set, else [`scene_rest_threshold`] (`exact_potential` as there).
    pub fn rest_threshold_for<const D: usize>(&self, scene: &Scene<D>, exact_potential: Option<f64>) -> f64 {
        self.rest_threshold.unwrap_or_else(|| scene_rest_threshold(scene, exact_potential))
    }
}

/// The rest rule: Ek has exceeded the threshold once (or, under the scene's threshold,
/// passed its first peak) and then stayed below it for `settle` seconds; or the scene
/// starts in static equilibrium and stays still that long.
pub(crate) struct RestClock {
    armed: bool,
    below_since: Option<f64>,
    time_to_rest: Option<f64>,
    /// The threshold in use (J).
    pub(crate) threshold: f64,
    settle: f64,
    /// Arm at the first fall of Ek (the scene's threshold): a method that damps the fall
    /// so hard that Ek never reaches η·A has still moved and passed its fastest instant.
    arm_at_peak: bool,
    previous: f64,
}

impl RestClock {
    /// The clock of a run from `initial` under `options`' threshold and settle time
    /// (`exact_potential` as in [`scene_rest_threshold`]).
    pub(crate) fn new<const D: usize>(
        scene: &Scene<D>,
        initial: &State<D>,
        options: &RunOptions,
        exact_potential: Option<f64>,
    ) -> Self {
        let armed = starts_in_equilibrium(scene, initial);
        Self {
            armed,
            below_since: armed.then_some(0.0),
            time_to_rest: None,
            threshold: options.rest_threshold_for(scene, exact_potential),
            settle: options.settle,
            arm_at_peak: options.rest_threshold.is_none(),
            previous: 0.0,
        }
    }

    /// Takes the sample Ek = `kinetic` (J) at time `t` (s), steps `dt` apart; returns the
    /// start of the below-threshold window once it has lasted `settle` (the run is at
    /// rest), `None` while it has not (or no longer has).
    pub(crate) fn sample(&mut self, t: f64, kinetic: f64, dt: f64) -> Option<f64> {
        if kinetic >= self.threshold {
            self.armed = true;
            self.below_since = None;
            self.time_to_rest = None;
        } else {
            if self.arm_at_peak && kinetic < self.previous {
                self.armed = true;
            }
            if self.below_since.is_none() && self.armed {
                self.below_since = Some(t);
            }
        }
        self.previous = kinetic;
        if let Some(since) = self.below_since
            && t - since >= self.settle - 1e-9 * dt
        {
            self.time_to_rest = Some(since);
        }
        self.time_to_rest
    }
}

/// Whether `positions` (with zero velocity) is a static equilibrium of `scene` to
/// round-off: no free node feels a net force above 1e-9 of the scene's force scale.
fn starts_in_equilibrium<const D: usize>(scene: &Scene<D>, state: &State<D>) -> bool {
    if state.velocities.iter().any(|v| v.norm() != 0.0) {
        return false;
    }
    let mut gradient = vec![Vector::<D>::zeros(); scene.len()];
    crate::physics::energy::elastic_gradient(scene, &state.positions, &mut gradient);
    let g = scene.gravity();
    let weight: f64 = scene.nodes().iter().map(|n| n.mass * g.norm()).sum();
    let springs: f64 = scene.springs().iter().map(|s| s.stiffness * s.rest_length).sum();
    let scale = weight.max(springs).max(f64::MIN_POSITIVE);
    scene.free_nodes().iter().all(|&n| (g * scene.mass(n) - gradient[n]).norm() <= 1e-9 * scale)
}
