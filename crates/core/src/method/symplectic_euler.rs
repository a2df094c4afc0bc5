//! Symplectic (semi-implicit) Euler, the explicit baseline of most game engines:
//! `v ← v + dt·M⁻¹F(x)`, `x ← x + dt·v`. Stable only for dt < 2/ω_max; it is here to
//! show where explicit integration fails.
//!
//! Physical damping (docs/damping.md) enters through the force, explicitly, as in every
//! explicit integrator of a force f(x, v) (as in Baraff & Witkin 1998): `F = −∇E(xₙ) + M·g −
//! C(xₙ)·vₙ`, so the velocity update is `v ← vₙ + dt·M⁻¹(F(xₙ) − C(xₙ)vₙ)`. The damping's
//! explicit stability limit is dt·λ(M⁻¹C) < 2 on top of the elastic one.

use super::options::{MethodConfig, method_config};
use super::{Footprint, Integrator, MethodInfo, MethodOptions, Resources, StepReport, parse_config};
use crate::error::Error;
use crate::model::scene::{Node, Scene, State, Vector};
use crate::parallel::is_large;
use crate::physics::energy::{
    NodeSums, SpringGather, SpringSums, add_damping_force, elastic_gradient, elastic_gradient_measuring, max_stretch,
    update_nodes_summing,
};

/// Registry entry.
pub const INFO: MethodInfo = MethodInfo {
    name: "symplectic-euler",
    summary: "explicit symplectic Euler (velocity first), stable only for dt < 2/omega_max",
    reference: "e.g. Hairer, Lubich, Wanner 2006, Geometric numerical integration, §I.1",
    options: <NoOptions as MethodConfig>::OPTIONS,
    study: Some(&[]),
    role: super::Role::Integrator,
    uses_stiffness: true,
    damping: super::DampingSupport::ALL,
    family: super::Family::Explicit,
    color: [204, 121, 167],
    accelerations: &[],
    converges_to_implicit: false,
    extended: None,
};

method_config! {
    /// Symplectic Euler has no options.
    pub struct NoOptions {}
}

/// What a run needs (see [`super::Resources`]): nothing beyond the scene's estimate;
/// one force evaluation a step.
pub fn resources<const D: usize>(_fp: &Footprint<D>, _dt: f64, options: &MethodOptions) -> Result<Resources, Error> {
    let _: NoOptions = parse_config(INFO.name, options)?;
    Ok(Resources { bytes: 0.0, work_per_step: 1.0 })
}

/// Builds the integrator from registry options (it has none).
pub fn build<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<SymplecticEuler<D>, Error> {
    let _: NoOptions = parse_config(INFO.name, options)?;
    let gather = is_large(scene.springs().len()).then(|| SpringGather::new(scene));
    Ok(SymplecticEuler {
        scene: scene.clone(),
        dt,
        grad: vec![Vector::<D>::zeros(); scene.len()],
        gather,
        damped: scene.is_damped(),
        measured: None,
        output: None,
    })
}

/// Symplectic Euler; see the module docs.
pub struct SymplecticEuler<const D: usize> {
    scene: Scene<D>,
    dt: f64,
    grad: Vec<Vector<D>>,
    /// The parallel gradient of large scenes (same bits as the serial one).
    gather: Option<SpringGather<D>>,
    /// Whether the scene has damping (cached).
    damped: bool,
    /// While measuring ([`Integrator::measure_input`]): the sums of the last step's input.
    measured: Option<SpringSums>,
    /// While measuring its output ([`Integrator::measure_output`]): the sums of the last
    /// step's output.
    output: Option<NodeSums<D>>,
}

impl<const D: usize> Integrator<D> for SymplecticEuler<D> {
    fn name(&self) -> &'static str {
        INFO.name
    }

    fn time_step(&self) -> f64 {
        self.dt
    }

    /// No iteration: the residual is NaN.
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        let x = &current.positions;
        match (&mut self.gather, self.measured.is_some()) {
            (Some(gather), false) => gather.accumulate(&self.scene, x, None, |_| Vector::<D>::zeros(), &mut self.grad),
            (None, false) => elastic_gradient(&self.scene, x, &mut self.grad),
            (Some(gather), true) => self.measured = Some(gather.accumulate_measuring(&self.scene, x, &mut self.grad)),
            (None, true) => self.measured = Some(elastic_gradient_measuring(&self.scene, x, &mut self.grad)),
        }
        if self.damped {
            // grad holds ∇E = −F_elastic: subtracting the damping force adds C(xₙ)vₙ.
            for g in self.grad.iter_mut() {
                *g = -*g;
            }
            add_damping_force(&self.scene, &current.positions, &current.velocities, &mut self.grad);
            for g in self.grad.iter_mut() {
                *g = -*g;
            }
        }
        let (g, dt) = (self.scene.gravity(), self.dt);
        let (nodes, grad) = (self.scene.nodes(), &self.grad[..]);
        let (x0, v0) = (&current.positions[..], &current.velocities[..]);
        // One pass writes every node and, while measuring, sums Ek, gravity and the box of
        // what it wrote (the run loop's check then reads them instead of passing again).
        self.output = update_nodes_summing(
            &mut next.positions,
            &mut next.velocities,
            self.output.is_some(),
            move |first, xs, vs, sums| {
                let r = first..first + xs.len();
                let inputs = (&nodes[r.clone()], &x0[r.clone()], &v0[r.clone()], &grad[r]);
                match sums {
                    Some(sums) => *sums = update_chunk::<D, true>(inputs, g, dt, xs, vs),
                    None => _ = update_chunk::<D, false>(inputs, g, dt, xs, vs),
                }
            },
        );
        // While measuring, the run loop takes the stretch of `next` from the next step.
        let max_violation_m =
            if self.measured.is_some() { f64::NAN } else { max_stretch(&self.scene, &next.positions) };
        Ok(StepReport { iterations: 1, residual: f64::NAN, max_violation_m })
    }

    /// The force pass at xₙ gives V(xₙ) and the stretch of xₙ (see [`Integrator::measure_input`]).
    fn measure_input(&mut self, on: bool) -> bool {
        if on {
            if let Some(gather) = &mut self.gather {
                gather.reserve_measured();
            }
            // A placeholder until the first step measures (never read before it).
            self.measured = Some(SpringSums { elastic_j: f64::NAN, max_stretch_m: f64::NAN });
        } else {
            self.measured = None;
        }
        true
    }

    fn input_sums(&self) -> Option<SpringSums> {
        self.measured
    }

    /// The node update sums Ek, gravity and the box of xₙ₊₁, vₙ₊₁ as it writes them (see
    /// [`Integrator::measure_output`]).
    fn measure_output(&mut self, on: bool) -> bool {
        // A placeholder until the first step sums (never read before it).
        self.output = on.then(|| NodeSums { finite: false, ..NodeSums::empty() });
        true
    }

    fn output_sums(&self) -> Option<NodeSums<D>> {
        self.output
    }
}

/// The node update `v ← vₙ + dt·(g − ∇E/m)`, `x ← xₙ + dt·v` (pinned nodes kept, at rest)
/// of one run of nodes: `inputs` are their nodes, xₙ, vₙ and ∇E(xₙ), `xs` and `vs` receive
/// x, v. With `SUM`, also the [`NodeSums`] of what it wrote, added node by node in order
/// from [`NodeSums::empty`] (kept in registers, not behind the caller's reference, and
/// the test made once per run of nodes rather than per node); without, empty sums.
#[inline(always)]
fn update_chunk<const D: usize, const SUM: bool>(
    (nodes, x0, v0, grad): (&[Node<D>], &[Vector<D>], &[Vector<D>], &[Vector<D>]),
    g: Vector<D>,
    dt: f64,
    xs: &mut [Vector<D>],
    vs: &mut [Vector<D>],
) -> NodeSums<D> {
    let mut sums = NodeSums::<D>::empty();
    let inputs = nodes.iter().zip(x0).zip(v0).zip(grad);
    for ((((node, x0), v0), grad), (x, v)) in inputs.zip(xs.iter_mut().zip(vs.iter_mut())) {
        if node.pinned {
            *x = *x0;
            *v = Vector::<D>::zeros();
        } else {
            *v = v0 + (g - grad / node.mass) * dt;
            *x = x0 + *v * dt;
        }
        if SUM {
            sums.add(node.mass, &g, x, v);
        }
    }
    sums
}
