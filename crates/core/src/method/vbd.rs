//! Vertex Block Descent (Chen, Liu, Yang, Yuksel 2024, "Vertex Block Descent", ACM TOG
//! 43(4), article 116).
//!
//! Backward Euler as `x = argmin G(x)`, `G(x) = ½‖x − y‖²_M / dt² + E(x)` (eq. 2),
//! `y = xₙ + dt·vₙ + dt²·g`, minimised by block coordinate descent over vertices: each
//! iteration visits every free vertex i once, Gauss–Seidel, and takes one Newton step on G
//! restricted to xᵢ (eq. 5–6): `Hᵢ Δxᵢ = fᵢ` with
//! `fᵢ = −mᵢ(xᵢ − yᵢ)/dt² − Σₛ∋ᵢ ∂Eₛ/∂xᵢ` and `Hᵢ = mᵢ/dt² I + Σₛ∋ᵢ ∂²Eₛ/∂xᵢ²`, the spring
//! Hessian blocks PSD-projected as backward Euler's. A step whose Hᵢ is numerically
//! not positive definite is skipped (the paper's guard on a singular Hᵢ). Vertices are visited colour by
//! colour (a greedy colouring computed once per scene: no two vertices of one colour share
//! a spring, so each colour's updates are independent and may run in parallel; the order,
//! and so the result, is the same whatever the thread count). Initial guess (§3.5):
//! `previous` x⁰ = xₙ, `inertial` x⁰ = y, or `adaptive` (the paper's)
//! `x⁰ = xₙ + dt·vₙ + dt²·ã`, with ã the previous step's acceleration projected on the
//! direction of gravity and clamped to [0, |g|] (so a scene at rest starts at rest).
//! Optional Chebyshev acceleration (`acceleration = chebyshev`, §3.6, after Wang 2015) by the
//! shared `acceleration::Chebyshev` over whole sweeps, like fast mass-spring and
//! ADMM: plain sweeps until the delayed start S = `chebyshev_delay` (default 10, Wang's),
//! then `x⁽ᵏ⁺¹⁾ = ωₖ₊₁(γ(x̂ − x⁽ᵏ⁾) + x⁽ᵏ⁾ − x⁽ᵏ⁻¹⁾) + x⁽ᵏ⁻¹⁾` with `ω_{S+1} = 2/(2 − ρ²)`,
//! `ωₖ₊₁ = 4/(4 − ρ²ωₖ)`, γ = `chebyshev_gamma`; ρ = `chebyshev_rho`, or with 0 (the
//! default) estimated from the plain sweeps of the scene's first step
//! ([`super::acceleration::estimate_spectral_radius`]). The paper's Alg. 1 extrapolates from
//! the second sweep on (`chebyshev_delay = 1`); from the scene at rest that start overshoots
//! (the first sweeps are far from the asymptotic regime ρ describes), hence the delay.
//! `v = (x − xₙ)/dt`.
//!
//! Damping (docs/damping.md "VBD"): the paper's damping term in the local Newton step
//! (its damping paragraph; warp's `integrator_vbd.py` likewise): each force element's
//! Hessian block times k_d/h is added to Hᵢ, and a damping force to fᵢ. An element's damping
//! matrix here is the scene's, Bₛ = cₛn̂n̂ᵀ + β·Hₛ ([`crate::energy::damping_block`]: the
//! dashpot, and the paper's Rayleigh k_d = β), plus α·mᵢ·I for Rayleigh mass damping:
//! `Hᵢ += Σₛ Bₛ/h + α·mᵢ/h·I`, `fᵢ −= Σₛ Bₛ·((xᵢ − xᵢⁿ) − (xⱼ − xⱼⁿ))/h + α·mᵢ(xᵢ − xᵢⁿ)/h`.
//! The force is the element's damping force on its relative motion, −Bₛ(vᵢ − vⱼ), with the
//! neighbour's current iterate (`damping_form = relative`, the default). The paper and warp
//! multiply the vertex's own displacement, −Bₛ(xᵢ − xᵢⁿ)/h (`damping_form = paper`): that
//! force damps rigid translation (a spring falling along its axis reaches a terminal speed
//! m·g/(β·k)) and its fixed point is not the damped backward-Euler step. With the relative
//! motion each vertex update is a block Gauss–Seidel step on the damped backward-Euler
//! residual (C held at the iterate, as backward Euler holds it): the sweeps converge to it.

use nalgebra::SMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::acceleration::{
    Acceleration, Accelerator, ChebyshevConfig, estimate_spectral_radius, pack_free, unpack_free,
};
pub use super::options::InitialGuess;
use super::options::{MethodConfig, method_config};
use super::{
    Footprint, Integrator, MethodInfo, MethodOptions, Resources, StepReport, at_least_one, finish_step, parse_config,
};
use crate::error::Error;
use crate::model::scene::{Rayleigh, Scene, State, Vector};
use crate::parallel::{Disjoint, MIN_TASK_LEN};
use crate::physics::energy::NodeSums;
use crate::physics::energy::{SpringNeighbours, damping_block, spring_gradient_hessian};
use crate::physics::linsys::spd_solve;

/// Registry entry.
pub const INFO: MethodInfo = MethodInfo {
    name: "vbd",
    summary: "vertex block descent: Gauss-Seidel Newton steps per vertex on implicit Euler, graph-coloured",
    reference: "Chen, Liu, Yang, Yuksel 2024, Vertex Block Descent",
    options: <VbdConfig as MethodConfig>::OPTIONS,
    study: None,
    role: super::Role::Integrator,
    uses_stiffness: true,
    damping: super::DampingSupport::ALL,
    family: super::Family::Implicit,
    color: [86, 180, 233],
    accelerations: &[super::acceleration::Acceleration::Chebyshev],
    converges_to_implicit: true,
    extended: Some(&[1, 20, 50]),
};

/// The initial guesses VBD implements: the paper's adaptive one, y and xₙ.
const GUESSES: [InitialGuess; 3] = [InitialGuess::Adaptive, InitialGuess::Inertial, InitialGuess::Previous];

/// Which motion an element's damping matrix multiplies in a vertex's damping force
/// (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DampingForm {
    /// −Bₛ((xᵢ − xᵢⁿ) − (xⱼ − xⱼⁿ))/h: the element's damping force; the sweeps converge to
    /// the damped backward-Euler step.
    Relative,
    /// −Bₛ(xᵢ − xᵢⁿ)/h, the vertex's own displacement, as the paper and warp write it;
    /// damps rigid motion too.
    Paper,
}

method_config! {
    /// Configuration of [`Vbd`].
    pub struct VbdConfig {
        iterations: usize = "20", "1", "sweeps over all vertices per step";
        initial_guess: InitialGuess = "adaptive", "-",
            "x0: adaptive (the paper's, gravity-projected previous acceleration), inertial (y) or previous (x_n)";
        acceleration: Acceleration = "none", "-",
            "none (plain Gauss-Seidel sweeps) or chebyshev (the paper's, after Wang 2015)";
        damping_form: DampingForm = "relative", "-",
            "damping force of an element on a vertex: relative (its damping matrix times the element's relative motion, converges to damped backward Euler) or paper (times the vertex's own displacement, as the paper and warp; damps rigid motion)";
        parallel_threshold: usize = "2048", "1",
            "colours with at least this many vertices are updated in parallel (results are identical)";
        ..chebyshev: ChebyshevConfig;
    }
}

/// What a run needs (see [`super::Resources`]): the vertex colouring (every vertex in
/// one colour list) and Chebyshev's two iterates; `iterations` sweeps a step.
pub fn resources<const D: usize>(fp: &Footprint<D>, _dt: f64, options: &MethodOptions) -> Result<Resources, Error> {
    let config: VbdConfig = parse_config(INFO.name, options)?;
    let n = fp.scene.len();
    let colours = 2.0 * (n * std::mem::size_of::<usize>()) as f64;
    let chebyshev = Accelerator::buffer_bytes(config.acceleration, 0, fp.scene.free_nodes().len() * D);
    Ok(Resources { bytes: colours + chebyshev, work_per_step: config.iterations as f64 })
}

/// Builds the integrator from registry options.
pub fn build<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<Vbd<D>, Error> {
    let config: VbdConfig = parse_config(INFO.name, options)?;
    at_least_one(INFO.name, "iterations", config.iterations)?;
    config.initial_guess.check(INFO.name, "initial_guess", &GUESSES)?;
    config.chebyshev.check(INFO.name, config.acceleration)?;
    if config.acceleration == Acceleration::Anderson {
        return Err(Error::MethodOption {
            method: INFO.name.to_string(),
            message: "acceleration = anderson: vbd supports none or chebyshev".into(),
        });
    }
    Ok(Vbd::new(scene, dt, config))
}

/// Greedy colouring of the free vertices: each gets the smallest colour none of its
/// spring neighbours has. Returns the vertices grouped by colour (each group ascending).
pub fn colour_vertices<const D: usize>(scene: &Scene<D>) -> Vec<Vec<usize>> {
    let n = scene.len();
    let mut neighbours = vec![Vec::new(); n];
    for s in scene.springs() {
        neighbours[s.i].push(s.j);
        neighbours[s.j].push(s.i);
    }
    let mut colour: Vec<Option<usize>> = vec![None; n];
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut taken = Vec::new();
    for &v in scene.free_nodes() {
        taken.clear();
        taken.extend(neighbours[v].iter().filter_map(|&u| colour[u]));
        let c = (0..).find(|c| !taken.contains(c)).expect("a free colour exists");
        colour[v] = Some(c);
        if c == groups.len() {
            groups.push(Vec::new());
        }
        groups[c].push(v);
    }
    groups
}

/// Vertex Block Descent; see the module docs.
pub struct Vbd<const D: usize> {
    scene: Scene<D>,
    dt: f64,
    config: VbdConfig,
    /// Free vertices grouped by colour.
    colours: Vec<Vec<usize>>,
    /// Springs of each node, ascending (the spring gathers' table), packed.
    springs: SpringNeighbours,
    x: Vec<Vector<D>>,
    y: Vec<Vector<D>>,
    /// The shared Chebyshev extrapolation (or none) and its packed free positions.
    accelerator: Accelerator,
    q: Vec<f64>,
    /// New positions of one colour, computed (in parallel) before they are written.
    updates: Vec<Vector<D>>,
    /// Velocity of the previous step, for the adaptive initial guess.
    previous_velocity: Vec<Vector<D>>,
    has_previous: bool,
    /// Whether the scene is damped, and the positions at the start of the step (xⁿ) for
    /// its damping terms.
    damped: bool,
    xn: Vec<Vector<D>>,
    /// The elastic energy of the last step's output ([`Integrator::output_elastic`]).
    output_elastic: Option<f64>,
    /// While measuring its output ([`Integrator::measure_output`]): the sums of the last
    /// step's output.
    output: Option<NodeSums<D>>,
}

/// The damping terms of one vertex update (module docs).
#[derive(Clone, Copy)]
struct VertexDamping<'a, const D: usize> {
    /// xⁿ, the positions at the start of the step.
    xn: &'a [Vector<D>],
    rayleigh: Rayleigh,
    /// 1/h.
    inv_dt: f64,
    /// Whether the force uses the vertex's own displacement only.
    paper: bool,
}

impl<const D: usize> Vbd<D> {
    /// The integrator for `scene` with time step `dt` (s); colours the vertices once.
    pub fn new(scene: &Scene<D>, dt: f64, config: VbdConfig) -> Self {
        let n = scene.len();
        let colours = colour_vertices(scene);
        let largest = colours.iter().map(Vec::len).max().unwrap_or(0);
        let zeros = vec![Vector::<D>::zeros(); n];
        let mut vbd = Self {
            output_elastic: None,
            output: None,
            scene: scene.clone(),
            dt,
            config,
            colours,
            springs: SpringNeighbours::new(scene),
            x: zeros.clone(),
            y: zeros.clone(),
            accelerator: Accelerator::None,
            q: vec![0.0; scene.free_nodes().len() * D],
            updates: vec![Vector::<D>::zeros(); largest],
            previous_velocity: zeros.clone(),
            has_previous: false,
            damped: scene.is_damped(),
            xn: zeros,
        };
        let c = &vbd.config;
        let (acceleration, chebyshev) = (c.acceleration, c.chebyshev.clone());
        let len = vbd.q.len();
        // Anderson is refused by `build`; its window is unused here.
        vbd.accelerator = Accelerator::new(acceleration, &chebyshev, 1, len, || vbd.estimate_rho());
        vbd
    }

    /// One Gauss–Seidel sweep over the colours on `self.x`; returns the largest vertex move
    /// (m) if `measure`, else 0 without taking it (a step reports its last sweep's; the
    /// positions are the same either way).
    fn sweep(&mut self, measure: bool) -> f64 {
        let inv_dt2 = 1.0 / (self.dt * self.dt);
        let damping = self.damped.then(|| VertexDamping {
            xn: &self.xn,
            rayleigh: self.scene.rayleigh(),
            inv_dt: 1.0 / self.dt,
            paper: self.config.damping_form == DampingForm::Paper,
        });
        let mut residual = 0.0f64;
        for colour in &self.colours {
            let (scene, springs, x, y) = (&self.scene, &self.springs, &self.x, &self.y);
            let out = &mut self.updates[..colour.len()];
            if colour.len() >= self.config.parallel_threshold {
                crate::cpu::parallel(|t| {
                    out.par_iter_mut().zip(colour.par_iter()).with_min_len(MIN_TASK_LEN).for_each_init(
                        || t.clock(),
                        |_, (o, &i)| *o = vertex_update(scene, springs, x, y, inv_dt2, damping, i),
                    )
                });
                // The writes in parallel too (a serial write-back would cap the speed-up):
                // a colour's vertices are distinct, and the move's maximum is order independent.
                let shared = Disjoint::new(&mut self.x);
                let updates = &self.updates[..colour.len()];
                if !measure {
                    crate::cpu::parallel(|t| {
                        updates.par_iter().zip(colour.par_iter()).with_min_len(MIN_TASK_LEN).for_each_init(
                            || t.clock(),
                            // SAFETY: as below.
                            |_, (o, &i)| unsafe { shared.set(i, *o) },
                        )
                    });
                    continue;
                }
                let moved = crate::cpu::parallel(|t| {
                    updates
                        .par_iter()
                        .zip(colour.par_iter())
                        .with_min_len(MIN_TASK_LEN)
                        .map_init(
                            || t.clock(),
                            |_, (o, &i)| {
                                // SAFETY: each vertex appears once in a colour, so element i is
                                // read and written by this task only.
                                unsafe {
                                    let d = (*o - shared.get(i)).norm_squared();
                                    shared.set(i, *o);
                                    d
                                }
                            },
                        )
                        .reduce(|| 0.0, f64::max)
                });
                residual = residual.max(moved);
            } else {
                // In place: a colour's vertices share no spring, so no update of this
                // colour reads another's position (the same result as staging them).
                for &i in colour {
                    let new = vertex_update(scene, springs, &self.x, y, inv_dt2, damping, i);
                    if measure {
                        residual = residual.max((new - self.x[i]).norm_squared());
                    }
                    self.x[i] = new;
                }
            }
        }
        // The largest move's square root once, not a root per vertex: √ is monotone and
        // correctly rounded, so this is the largest of the moves' norms to the bit.
        residual.sqrt()
    }

    /// ρ of the plain sweeps on the first step from the scene's initial state (at rest).
    fn estimate_rho(&mut self) -> f64 {
        let g = self.scene.gravity();
        for n in 0..self.scene.len() {
            let x0 = self.scene.nodes()[n].position;
            self.x[n] = x0;
            self.y[n] = if self.scene.is_pinned(n) { x0 } else { x0 + g * (self.dt * self.dt) };
        }
        self.xn.copy_from_slice(&self.x);
        let scene = self.scene.clone();
        let mut q = vec![0.0; scene.free_nodes().len() * D];
        pack_free(&scene, &self.x, &mut q, 0);
        estimate_spectral_radius(&mut q, |q| {
            unpack_free(&scene, q, 0, &mut self.x);
            self.sweep(false);
            pack_free(&scene, &self.x, q, 0);
        })
    }

    /// The Chebyshev ρ in use (None without acceleration).
    pub fn chebyshev_rho(&self) -> Option<f64> {
        self.accelerator.chebyshev_rho()
    }

    /// The vertex colouring (free vertices by colour).
    pub fn colours(&self) -> &[Vec<usize>] {
        &self.colours
    }
}

/// One vertex's Newton step on G (eq. 5–6), with the scene's damping terms when
/// `damping` is given (module docs): its new position.
#[inline]
#[allow(clippy::too_many_arguments)]
fn vertex_update<const D: usize>(
    scene: &Scene<D>,
    springs: &SpringNeighbours,
    x: &[Vector<D>],
    y: &[Vector<D>],
    inv_dt2: f64,
    damping: Option<VertexDamping<'_, D>>,
    i: usize,
) -> Vector<D> {
    let m = scene.mass(i) * inv_dt2;
    let mut f = (y[i] - x[i]) * m;
    let mut h = SMatrix::<f64, D, D>::identity() * m;
    if let Some(d) = damping {
        // Rayleigh mass damping: −α·mᵢ·vᵢ with vᵢ = (xᵢ − xᵢⁿ)/h, and its derivative.
        let a = d.rayleigh.mass * scene.mass(i) * d.inv_dt;
        if a != 0.0 {
            f -= (x[i] - d.xn[i]) * a;
            h += SMatrix::<f64, D, D>::identity() * a;
        }
    }
    for e in springs.start[i]..springs.start[i + 1] {
        // The spring's terms with this vertex first: the gradient is then ∂Eₛ/∂xᵢ.
        let other = springs.other[e];
        let (gradient, hessian) =
            spring_gradient_hessian(springs.stiffness[e], springs.rest_length[e], &x[i], &x[other], true);
        f -= gradient;
        h += hessian;
        if let Some(d) = damping {
            let s = &scene.springs()[springs.spring[e]];
            // The element's damping force −Bₛ(vᵢ − vⱼ) and its Hessian term Bₛ/h (the paper's (k_d/h)·Hₛ).
            let b = damping_block(s, &d.rayleigh, &x[i], &x[other]) * d.inv_dt;
            let motion = if d.paper { x[i] - d.xn[i] } else { (x[i] - d.xn[i]) - (x[other] - d.xn[other]) };
            f -= b * motion;
            h += b;
        }
    }
    // H ⪰ m/dt² I > 0, so Cholesky succeeds unless round-off says otherwise: then the
    // vertex is skipped this sweep (the paper's guard on a singular Hᵢ).
    match spd_solve(&h, &f) {
        Some(dx) => x[i] + dx,
        None => x[i],
    }
}

impl<const D: usize> Integrator<D> for Vbd<D> {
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

    /// The residual reported is the largest vertex move of the last sweep (m).
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        let dt = self.dt;
        let g = self.scene.gravity();
        let g_norm = g.norm();
        for n in 0..self.scene.len() {
            let (xn, vn) = (current.positions[n], current.velocities[n]);
            if self.scene.is_pinned(n) {
                self.y[n] = xn;
                self.x[n] = xn;
                continue;
            }
            self.y[n] = xn + vn * dt + g * (dt * dt);
            self.x[n] = match self.config.initial_guess {
                InitialGuess::Previous => xn,
                // `build` refuses extrapolated (not the paper's; VBD starts from y or xₙ).
                InitialGuess::Inertial | InitialGuess::Extrapolated => self.y[n],
                InitialGuess::Adaptive => {
                    let a =
                        if self.has_previous { (vn - self.previous_velocity[n]) / dt } else { Vector::<D>::zeros() };
                    let along = if g_norm > 0.0 { (a.dot(&g) / g_norm).clamp(0.0, g_norm) } else { 0.0 };
                    let a_tilde = if g_norm > 0.0 { g * (along / g_norm) } else { Vector::<D>::zeros() };
                    xn + vn * dt + a_tilde * (dt * dt)
                }
            };
        }
        self.previous_velocity.copy_from_slice(&current.velocities);
        self.has_previous = true;
        if self.damped {
            self.xn.copy_from_slice(&current.positions);
        }

        let mut residual = 0.0f64;
        let mut accelerator = std::mem::replace(&mut self.accelerator, Accelerator::None);
        match &mut accelerator {
            Accelerator::Chebyshev(c) => {
                pack_free(&self.scene, &self.x, &mut self.q, 0);
                c.start(&self.q);
                for k in 0..self.config.iterations {
                    residual = self.sweep(k + 1 == self.config.iterations);
                    pack_free(&self.scene, &self.x, &mut self.q, 0);
                    c.apply(k, &mut self.q);
                    unpack_free(&self.scene, &self.q, 0, &mut self.x);
                }
            }
            _ => {
                for k in 0..self.config.iterations {
                    // Only the last sweep's residual is reported.
                    residual = self.sweep(k + 1 == self.config.iterations);
                }
            }
        }
        self.accelerator = accelerator;
        finish_step(&self.scene, current, &self.x, dt, next, &mut self.output);
        Ok(StepReport {
            iterations: self.config.iterations,
            residual,
            max_violation_m: super::output_stretch(&self.scene, &next.positions, &mut self.output_elastic),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An unmeasured sweep (each sweep of a step but the last) moves the vertices exactly
    /// as a measured one, and returns 0; a measured one returns the largest move's norm
    /// (to the bit): on the study's rope (colours updated in place) and on a rope whose
    /// colours are updated in parallel.
    #[test]
    fn an_unmeasured_sweep_moves_the_vertices_as_a_measured_one() {
        for nodes in [10, 12_001] {
            let scene: Scene<2> = crate::Rope::with_nodes(nodes).build().unwrap();
            let config: VbdConfig = parse_config(INFO.name, &MethodOptions::new()).unwrap();
            assert_eq!(config.parallel_threshold < nodes / 2, nodes > 10);
            let (mut a, mut b) = (Vbd::new(&scene, 0.01, config.clone()), Vbd::new(&scene, 0.01, config));
            for v in [&mut a, &mut b] {
                let g = scene.gravity();
                for n in 0..scene.len() {
                    let x0 = scene.nodes()[n].position;
                    v.x[n] = x0;
                    v.y[n] = if scene.is_pinned(n) { x0 } else { x0 + g * 1e-4 };
                }
            }
            for sweep in 0..3 {
                let before = a.x.clone();
                let (measured, unmeasured) = (a.sweep(true), b.sweep(false));
                assert_eq!(unmeasured, 0.0);
                assert!(a.x == b.x, "{nodes} nodes, sweep {sweep}");
                let largest = a.x.iter().zip(&before).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max);
                assert_eq!(measured.to_bits(), largest.to_bits(), "{nodes} nodes, sweep {sweep}");
                assert!(largest > 0.0);
            }
        }
    }
}
