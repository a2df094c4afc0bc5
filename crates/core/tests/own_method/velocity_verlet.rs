//! Velocity Verlet (leapfrog, kick-drift-kick), defined outside core: the whole method in
//! one file, registered with one line (`Methods::builtin().register(velocity_verlet::METHOD)`).
//!
//! Second order and symplectic, with the same stability limit as symplectic Euler,
//! dt < 2/ω_max (both are the Störmer–Verlet scheme read at different points of the step).

use springbench_core::energy::{elastic_gradient, max_stretch};
use springbench_core::method::Family;
use springbench_core::method::options::read_option;
use springbench_core::{
    DampingSupport, Error, Integrator, Method, MethodInfo, MethodOptions, OptionInfo, Role, Scene, State, StepReport,
    Vector,
};

/// Its one option: KDK substeps per time step.
const SUBSTEPS: OptionInfo = OptionInfo {
    name: "substeps",
    default: "1",
    unit: "1",
    doc: "kick-drift-kick substeps of dt/substeps each per time step",
    aliases: &[],
};

/// Its catalogue entry: the same struct as the built-in methods'.
pub const INFO: MethodInfo = MethodInfo {
    name: "velocity-verlet",
    summary: "velocity Verlet (leapfrog, kick-drift-kick), explicit, second order, stable for dt < 2/omega_max",
    reference: "Verlet 1967, Phys. Rev. 159, 98; Hairer, Lubich, Wanner 2003, Acta Numerica 12, eq. (1.5)",
    options: &[SUBSTEPS],
    study: Some(&[]),
    role: Role::Integrator,
    uses_stiffness: true,
    damping: DampingSupport::NONE,
    family: Family::Explicit,
    // A teal no built-in method uses (the test checks it is distinct).
    color: [0, 128, 128],
    accelerations: &[],
    converges_to_implicit: false,
    extended: None,
};

/// What `Methods::register` takes: the entry and its factories.
pub const METHOD: Method = Method { info: &INFO, build_2d: build::<2>, build_3d: build::<3>, resources: None };

/// Builds it for `scene` at time step `dt` (s) with its `substeps` option.
pub fn build<const D: usize>(
    scene: &Scene<D>,
    dt: f64,
    options: &MethodOptions,
) -> Result<Box<dyn Integrator<D>>, Error> {
    let substeps: usize = read_option(INFO.name, &SUBSTEPS, options)?;
    if substeps == 0 {
        return Err(Error::MethodOption {
            method: INFO.name.into(),
            message: "substeps = 0: must be at least 1".into(),
        });
    }
    let n = scene.len();
    Ok(Box::new(VelocityVerlet { scene: scene.clone(), dt, substeps, grad: vec![Vector::<D>::zeros(); n] }))
}

/// v ← v + h/2·a(x), x ← x + h·v, v ← v + h/2·a(x) with a(x) = −M⁻¹∇E(x) + g (Hairer et al. 2003, eq. 1.5).
struct VelocityVerlet<const D: usize> {
    scene: Scene<D>,
    dt: f64,
    substeps: usize,
    grad: Vec<Vector<D>>,
}

impl<const D: usize> VelocityVerlet<D> {
    /// v += h·a(x) on the free nodes (∇E at x in `self.grad`).
    fn kick(&mut self, x: &[Vector<D>], v: &mut [Vector<D>], h: f64) {
        elastic_gradient(&self.scene, x, &mut self.grad);
        let g = self.scene.gravity();
        for (i, (vi, grad)) in v.iter_mut().zip(&self.grad).enumerate() {
            if !self.scene.is_pinned(i) {
                *vi += (g - grad / self.scene.mass(i)) * h;
            }
        }
    }
}

impl<const D: usize> Integrator<D> for VelocityVerlet<D> {
    fn name(&self) -> &str {
        INFO.name
    }

    fn time_step(&self) -> f64 {
        self.dt
    }

    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        next.positions.copy_from_slice(&current.positions);
        next.velocities.copy_from_slice(&current.velocities);
        let h = self.dt / self.substeps as f64;
        let (mut x, mut v) = (std::mem::take(&mut next.positions), std::mem::take(&mut next.velocities));
        for _ in 0..self.substeps {
            self.kick(&x, &mut v, 0.5 * h);
            for (i, (xi, vi)) in x.iter_mut().zip(&v).enumerate() {
                if !self.scene.is_pinned(i) {
                    *xi += vi * h;
                }
            }
            self.kick(&x, &mut v, 0.5 * h);
        }
        (next.positions, next.velocities) = (x, v);
        // One kick-drift-kick per substep (no iterations: the residual is NaN).
        let max_violation_m = max_stretch(&self.scene, &next.positions);
        Ok(StepReport { iterations: self.substeps, residual: f64::NAN, max_violation_m })
    }
}
