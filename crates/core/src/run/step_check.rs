//! The one checked step ([`StepCheck`]): the divergence bounds every run, static fixed
//! point and stability probe is judged by, and the scales they are built from
//! ([`extent`], [`energy_scale`]).

use crate::error::Error;
use crate::method::{Integrator, StepReport};
use crate::model::scene::{Scene, State, Vector};
use crate::physics::energy::{Energies, NodeSums};

use super::options::RunOptions;
use super::outcome::Divergence;

/// The one checked step of springbench: validates states against the scene and classifies
/// every step by the same divergence bounds, for `run`, the static fixed point, the
/// stability maps and Python's `Simulation`.
///
/// The energy rule (docs: README, "diverges"). Without damping and external forces other
/// than gravity, the total energy E = Ek + V (V = elastic + gravity potential) is
/// conserved, and with damping it can only fall; the exact equilibrium x_eq minimises V,
/// so E(t) − V(x_eq) never exceeds A = E₀ − V(x_eq), the energy available above the
/// equilibrium at the start. A run has diverged at the first step where
///
///   E(t) − V_ref > F · (A + S/10),  A = max(E₀ − V_ref, 0),
///
/// with F = [`RunOptions::blow_up_factor`] (default 10), S = [`energy_scale`]
/// (Σ m·|g|·(extent + 1 m), the work of lowering the whole mass by the extent + 1 m; S/10
/// is the floor for scenes that start at equilibrium, A = 0) and V_ref the reference
/// potential:
/// - V(x_eq) for a method that uses k, solved once with [`crate::equilibrium()`] (and
///   never above V at the start);
/// - for a method that ignores k (PBD), whose motion must get a verdict that does not
///   depend on k: E leaves out the elastic energy (computed with the k it ignores) and
///   V_ref is the gravity potential of the start; the floor covers how far it may fall;
/// - with nothing pinned, in the centre-of-mass frame: E is the kinetic energy relative
///   to the centre of mass (plus elastic), gravity, which does no work on the shape, is
///   left out and V_ref = 0, the elastic minimum;
/// - when the equilibrium cannot be solved (a free part under gravity, the solver's
///   limit), the gravity potential of the start (elastic ≥ 0 is the lower bound).
///
/// Every term is one the step loop already has ([`Energies`] of the new state), so the
/// check adds no pass over the springs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepCheck {
    /// Bound on the checked energy (J): [`StepCheck::energy`] above it has diverged.
    pub energy_bound: f64,
    /// Count the elastic energy (the method uses k).
    counts_elastic: bool,
    /// Bounding-box diagonal bound (m).
    pub extent_bound: f64,
    /// Measure kinetic energy in the centre-of-mass frame (nothing pinned: the scene may
    /// fall freely without diverging) and leave gravity out.
    centre_of_mass_frame: bool,
    /// The reference potential V_ref (J), or `None` for the gravity potential of the start.
    reference: Option<f64>,
    /// F, [`RunOptions::blow_up_factor`].
    factor: f64,
    /// The floor S/10 (J) added to the available energy.
    floor: f64,
    /// V(x_eq) (J) when it was solved (a pinned scene, a method that uses k): the rest
    /// threshold reuses it rather than solving again.
    pub(super) exact_potential: Option<f64>,
}

impl StepCheck {
    /// The bounds of `scene` with the factors of `options`, for the registered method
    /// `method` (unknown names count as using k), from the scene's initial state.
    pub fn new<const D: usize>(scene: &Scene<D>, options: &RunOptions, method: &str) -> Self {
        Self::counting_elastic(scene, options, crate::method_info(method).map_or(true, |m| m.uses_stiffness))
    }

    /// The bounds of `scene` with the factors of `options` for a method that uses the
    /// stiffness k (`uses_stiffness`, see [`crate::MethodInfo::uses_stiffness`]) or not:
    /// what [`run`](super::run) uses, from [`Integrator::uses_stiffness`], so that a custom method
    /// ([`crate::custom`]) is judged by its own flag. The energy bound is that of a run
    /// from the scene's initial state; [`StepCheck::start_at`] moves it to another start.
    pub fn counting_elastic<const D: usize>(scene: &Scene<D>, options: &RunOptions, uses_stiffness: bool) -> Self {
        let centre_of_mass_frame = scene.free_nodes().len() == scene.len();
        let exact_potential = if !centre_of_mass_frame && uses_stiffness {
            // A scene without an equilibrium (or whose solve fails) keeps the fallback.
            crate::equilibrium(scene).ok().map(|eq| {
                crate::physics::energy::elastic_energy(scene, &eq.positions)
                    + crate::physics::energy::gravity_energy(scene, &eq.positions)
            })
        } else {
            None
        };
        let reference = if centre_of_mass_frame { Some(0.0) } else { exact_potential };
        let mut check = Self {
            energy_bound: f64::INFINITY,
            counts_elastic: uses_stiffness,
            extent_bound: options.blow_up_extent * (extent(&scene.initial_positions()) + 1.0),
            centre_of_mass_frame,
            reference,
            factor: options.blow_up_factor,
            floor: energy_scale(scene) / 10.0,
            exact_potential,
        };
        check.start_at(scene, &State::initial(scene));
        check
    }

    /// Bounds in size only (no energy bound, no equilibrium solved): the static fixed
    /// point, whose velocities are reset every step, fails by going non-finite or running
    /// away in size, not by energy.
    pub fn size_only<const D: usize>(scene: &Scene<D>, options: &RunOptions) -> Self {
        Self {
            energy_bound: f64::INFINITY,
            counts_elastic: false,
            extent_bound: options.blow_up_extent * (extent(&scene.initial_positions()) + 1.0),
            centre_of_mass_frame: false,
            reference: None,
            factor: options.blow_up_factor,
            floor: energy_scale(scene) / 10.0,
            exact_potential: None,
        }
    }

    /// Sets the energy bound for a run that starts at `state` (E₀ is its energy).
    pub fn start_at<const D: usize>(&mut self, scene: &Scene<D>, state: &State<D>) {
        let e = Energies::of(scene, &state.positions, &state.velocities);
        let start = self.energy(scene, state, &e);
        let potential = start - self.kinetic(scene, state, e.kinetic);
        let reference = match self.reference {
            // A local equilibrium above the start would make A negative: the lower is safe.
            Some(v) => v.min(potential),
            None => e.gravity,
        };
        self.energy_bound = reference + self.factor * ((start - reference).max(0.0) + self.floor);
    }

    /// The checked energy of `state` whose [`Energies`] are `e` (J): kinetic (relative to
    /// the centre of mass when nothing is pinned), plus elastic if the method uses k, plus
    /// gravity unless nothing is pinned.
    pub fn energy<const D: usize>(&self, scene: &Scene<D>, state: &State<D>, e: &Energies) -> f64 {
        let elastic = if self.counts_elastic { e.elastic } else { 0.0 };
        let gravity = if self.centre_of_mass_frame { 0.0 } else { e.gravity };
        self.kinetic(scene, state, e.kinetic) + elastic + gravity
    }

    /// Checks that `state` fits `scene`: one position and velocity per node, every
    /// coordinate finite, pinned nodes at their scene positions with zero velocity (every
    /// method and its precomputed fixed-node terms use the scene's anchors).
    pub fn validate<const D: usize>(scene: &Scene<D>, state: &State<D>, what: &str) -> Result<(), Error> {
        for (name, len) in [("positions", state.positions.len()), ("velocities", state.velocities.len())] {
            if len != scene.len() {
                return Err(Error::parameter(
                    &format!("{what} {name}"),
                    format!("{len} nodes"),
                    format!("must have {} nodes, as the scene", scene.len()),
                ));
            }
        }
        for (name, points) in [("positions", &state.positions), ("velocities", &state.velocities)] {
            if let Some(n) = points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
                return Err(Error::parameter(
                    &format!("{what} {name}[{n}]"),
                    format!("{:?}", points[n].as_slice()),
                    "every coordinate must be finite",
                ));
            }
        }
        for n in 0..scene.len() {
            if scene.is_pinned(n)
                && (state.positions[n] != scene.nodes()[n].position || state.velocities[n].norm() != 0.0)
            {
                return Err(Error::parameter(
                    &format!("{what} of pinned node {n}"),
                    format!(
                        "position {:?}, velocity {:?}",
                        state.positions[n].as_slice(),
                        state.velocities[n].as_slice()
                    ),
                    format!(
                        "a pinned node must stay at its scene position {:?} with zero velocity",
                        scene.nodes()[n].position.as_slice()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// One step of `integrator` from `current` into `next`, classified: the energies of
    /// `next`, or why it diverged (solver failure, non-finite state, energy or extent
    /// above the bounds, see [`StepCheck`]). `next` holds the bad state on divergence.
    pub fn step<const D: usize>(
        &self,
        scene: &Scene<D>,
        integrator: &mut dyn Integrator<D>,
        current: &State<D>,
        next: &mut State<D>,
    ) -> Result<(StepReport, Energies), Divergence> {
        let report = integrator.step(current, next).map_err(|e| Divergence::Solver(e.to_string()))?;
        Ok((report, self.judge_with(scene, next, integrator.output_elastic(), integrator.output_sums())?))
    }

    /// The verdict on `state`, a step's output: its energies, or why it diverged
    /// (non-finite, then energy, then extent above the bounds). `elastic` is V(state) (J)
    /// when the caller has it with the bits of [`crate::physics::energy::elastic_energy`] (a
    /// method's force pass, [`Integrator::measure_input`]); `None` computes it.
    pub fn judge<const D: usize>(
        &self,
        scene: &Scene<D>,
        state: &State<D>,
        elastic: Option<f64>,
    ) -> Result<Energies, Divergence> {
        self.judge_with(scene, state, elastic, None)
    }

    /// [`StepCheck::judge`] that also takes the [`NodeSums`] of `state` when the caller
    /// has them with the bits of [`crate::physics::energy::node_sums`] (the method's node update,
    /// [`Integrator::measure_output`]); `None` passes over the nodes.
    pub(crate) fn judge_with<const D: usize>(
        &self,
        scene: &Scene<D>,
        state: &State<D>,
        elastic: Option<f64>,
        nodes: Option<NodeSums<D>>,
    ) -> Result<Energies, Divergence> {
        // One pass over the nodes for finiteness, Ek, gravity and the box (same bits),
        // unless the method's update summed them.
        let nodes =
            nodes.unwrap_or_else(|| crate::physics::energy::node_sums(scene, &state.positions, &state.velocities));
        if !nodes.finite {
            return Err(Divergence::NonFinite);
        }
        let energies = Energies {
            kinetic: nodes.kinetic,
            elastic: elastic.unwrap_or_else(|| crate::physics::energy::elastic_energy(scene, &state.positions)),
            gravity: nodes.gravity,
        };
        if self.energy(scene, state, &energies) > self.energy_bound {
            return Err(Divergence::Energy);
        }
        if nodes.extent() > self.extent_bound {
            return Err(Divergence::Extent);
        }
        Ok(energies)
    }

    fn kinetic<const D: usize>(&self, scene: &Scene<D>, state: &State<D>, kinetic: f64) -> f64 {
        if !self.centre_of_mass_frame {
            return kinetic;
        }
        let mass: f64 = scene.nodes().iter().map(|n| n.mass).sum();
        let momentum =
            scene.nodes().iter().zip(&state.velocities).fold(Vector::<D>::zeros(), |p, (n, v)| p + v * n.mass);
        (kinetic - 0.5 * momentum.norm_squared() / mass).max(0.0)
    }
}

/// The diagonal of the bounding box of `positions` (m).
pub fn extent<const D: usize>(positions: &[Vector<D>]) -> f64 {
    let lo = positions.iter().fold(Vector::<D>::repeat(f64::INFINITY), |a, b| a.inf(b));
    let hi = positions.iter().fold(Vector::<D>::repeat(f64::NEG_INFINITY), |a, b| a.sup(b));
    (hi - lo).norm()
}

/// The energy scale of the blow-up bound: Σ m·|g|·(extent + 1 m) (J), with the extent
/// the diagonal of the initial bounding box and |g| at least 1 m/s²; a tenth of it is
/// the floor of the available energy (see [`StepCheck`]).
pub fn energy_scale<const D: usize>(scene: &Scene<D>) -> f64 {
    let weight: f64 = scene.nodes().iter().map(|n| n.mass).sum::<f64>() * scene.gravity().norm().max(1.0);
    weight * (extent(&scene.initial_positions()) + 1.0)
}
