//! Dormand–Prince 8(5,3), the explicit embedded Runge–Kutta pair of Hairer, Nørsett and
//! Wanner, *Solving Ordinary Differential Equations I* (2nd ed., 1993), §II.10 (the code
//! DOP853 of its appendix; scipy's `solve_ivp(method="DOP853")`), on the first-order form
//! y = (x, v), y' = f(y) = (v, a(x, v)) with a = g − M⁻¹(∇E(x) + C(x)·v) on free nodes.
//!
//! One step of size h: twelve stages kᵢ = f(y₀ + h·Σⱼ<ᵢ aᵢⱼ·kⱼ), the eighth-order solution
//! y₁ = y₀ + h·Σⱼ bⱼ·kⱼ, and its error estimated by the fifth- and third-order differences
//! err₅ = Σⱼ (bⱼ − b̃ⱼ)·kⱼ, err₃ = Σⱼ (bⱼ − b̂ⱼ)·kⱼ (HNW §II.10, "embedded formulas of
//! orders 5 and 3"), combined as err = h·‖err₅‖²/√(‖err₅‖² + 0.01·‖err₃‖²) in the RMS norm
//! weighted by sᵢ = atol + rtol·max(|y₀ᵢ|, |y₁ᵢ|) over the free coordinates (positions
//! and velocities). A step is accepted when err ≤ 1; the next h is h·min(10, max(0.2,
//! 0.9·err^(−1/8))) (HNW eq. (4.13) with q = 8; no growth right after a rejection). The
//! thirteenth evaluation f(y₁) is the next step's first stage (FSAL).
//!
//! Dense output (HNW §II.6, the 7th-order continuous extension of DOP853): three more
//! stages k₁₄…k₁₆ and, for θ = (t − t₀)/h ∈ [0, 1], θ₁ = 1 − θ,
//! y(θ) = y₀ + θ(r₁ + θ₁(r₂ + θ(r₃ + θ₁(r₄ + θ(r₅ + θ₁(r₆ + θ·r₇)))))) with r₁ = y₁ − y₀,
//! r₂ = h·k₁ − r₁, r₃ = r₁ − h·k₁₃ − r₂ and r₄…r₇ = h·Σⱼ dᵢⱼ·kⱼ: samples are taken at the
//! user's dt from the continuous solution, so the step is never shortened to land on them.
//!
//! The coefficients are those of the published method (Hairer's dop853.f, as scipy ships
//! them in `dop853_coefficients.py`), printed here as the nearest f64.

use crate::error::Error;
use crate::model::scene::{Scene, State, Vector};
use crate::physics::energy::{add_damping_force, elastic_gradient};

/// Stage weights aᵢⱼ (nonzero entries; row i = stage i): rows 1–11 the twelve stages,
/// row 12 the eighth-order weights bⱼ (the step's solution y₁, whose f is stage 12 by
/// FSAL), rows 13–15 the three extra stages of the dense output.
const A: [&[(usize, f64)]; 16] = [
    &[],
    &[(0, 0.05260015195876773)],
    &[(0, 0.0197250569845379), (1, 0.0591751709536137)],
    &[(0, 0.02958758547680685), (2, 0.08876275643042054)],
    &[(0, 0.2413651341592667), (2, -0.8845494793282861), (3, 0.924834003261792)],
    &[(0, 0.037037037037037035), (3, 0.17082860872947386), (4, 0.12546768756682242)],
    &[(0, 0.037109375), (3, 0.17025221101954405), (4, 0.06021653898045596), (5, -0.017578125)],
    &[
        (0, 0.03709200011850479),
        (3, 0.17038392571223998),
        (4, 0.10726203044637328),
        (5, -0.015319437748624402),
        (6, 0.008273789163814023),
    ],
    &[
        (0, 0.6241109587160757),
        (3, -3.3608926294469414),
        (4, -0.868219346841726),
        (5, 27.59209969944671),
        (6, 20.154067550477894),
        (7, -43.48988418106996),
    ],
    &[
        (0, 0.47766253643826434),
        (3, -2.4881146199716677),
        (4, -0.590290826836843),
        (5, 21.230051448181193),
        (6, 15.279233632882423),
        (7, -33.28821096898486),
        (8, -0.020331201708508627),
    ],
    &[
        (0, -0.9371424300859873),
        (3, 5.186372428844064),
        (4, 1.0914373489967295),
        (5, -8.149787010746927),
        (6, -18.52006565999696),
        (7, 22.739487099350505),
        (8, 2.4936055526796523),
        (9, -3.0467644718982196),
    ],
    &[
        (0, 2.273310147516538),
        (3, -10.53449546673725),
        (4, -2.0008720582248625),
        (5, -17.9589318631188),
        (6, 27.94888452941996),
        (7, -2.8589982771350235),
        (8, -8.87285693353063),
        (9, 12.360567175794303),
        (10, 0.6433927460157636),
    ],
    &[
        (0, 0.054293734116568765),
        (5, 4.450312892752409),
        (6, 1.8915178993145003),
        (7, -5.801203960010585),
        (8, 0.3111643669578199),
        (9, -0.1521609496625161),
        (10, 0.20136540080403034),
        (11, 0.04471061572777259),
    ],
    &[
        (0, 0.056167502283047954),
        (6, 0.25350021021662483),
        (7, -0.2462390374708025),
        (8, -0.12419142326381637),
        (9, 0.15329179827876568),
        (10, 0.00820105229563469),
        (11, 0.007567897660545699),
        (12, -0.008298),
    ],
    &[
        (0, 0.03183464816350214),
        (5, 0.028300909672366776),
        (6, 0.053541988307438566),
        (7, -0.05492374857139099),
        (10, -0.00010834732869724932),
        (11, 0.0003825710908356584),
        (12, -0.00034046500868740456),
        (13, 0.1413124436746325),
    ],
    &[
        (0, -0.42889630158379194),
        (5, -4.697621415361164),
        (6, 7.683421196062599),
        (7, 4.06898981839711),
        (8, 0.3567271874552811),
        (12, -0.0013990241651590145),
        (13, 2.9475147891527724),
        (14, -9.15095847217987),
    ],
];
/// Fifth-order error weights bⱼ − b̃ⱼ (nonzero entries): err₅ = Σⱼ E5ⱼ·kⱼ.
const E5: [(usize, f64); 8] = [
    (0, 0.01312004499419488),
    (5, -1.2251564463762044),
    (6, -0.4957589496572502),
    (7, 1.6643771824549864),
    (8, -0.35032884874997366),
    (9, 0.3341791187130175),
    (10, 0.08192320648511571),
    (11, -0.022355307863886294),
];
/// The third-order weights b̂ⱼ (nonzero entries): err₃ = (y₁ − y₀)/h − Σⱼ b̂ⱼ·kⱼ.
const BHH: [(usize, f64); 3] = [(0, 0.2440944881889764), (8, 0.7338466882816118), (11, 0.022058823529411766)];
/// Dense-output coefficients dᵢⱼ of r₄…r₇ (rows), over the sixteen stages.
const DENSE: [&[(usize, f64)]; 4] = [
    &[
        (0, -8.428938276109013),
        (5, 0.5667149535193777),
        (6, -3.0689499459498917),
        (7, 2.38466765651207),
        (8, 2.117034582445028),
        (9, -0.871391583777973),
        (10, 2.2404374302607883),
        (11, 0.6315787787694688),
        (12, -0.08899033645133331),
        (13, 18.148505520854727),
        (14, -9.194632392478356),
        (15, -4.436036387594894),
    ],
    &[
        (0, 10.427508642579134),
        (5, 242.28349177525817),
        (6, 165.20045171727028),
        (7, -374.5467547226902),
        (8, -22.113666853125306),
        (9, 7.733432668472264),
        (10, -30.674084731089398),
        (11, -9.332130526430229),
        (12, 15.697238121770845),
        (13, -31.139403219565178),
        (14, -9.35292435884448),
        (15, 35.81684148639408),
    ],
    &[
        (0, 19.985053242002433),
        (5, -387.0373087493518),
        (6, -189.17813819516758),
        (7, 527.8081592054236),
        (8, -11.57390253995963),
        (9, 6.8812326946963),
        (10, -1.0006050966910838),
        (11, 0.7777137798053443),
        (12, -2.778205752353508),
        (13, -60.19669523126412),
        (14, 84.32040550667716),
        (15, 11.99229113618279),
    ],
    &[
        (0, -25.69393346270375),
        (5, -154.18974869023643),
        (6, -231.5293791760455),
        (7, 357.6391179106141),
        (8, 93.40532418362432),
        (9, -37.45832313645163),
        (10, 104.0996495089623),
        (11, 29.8402934266605),
        (12, -43.53345659001114),
        (13, 96.32455395918828),
        (14, -39.17726167561544),
        (15, -149.72683625798564),
    ],
];

/// Safety factor of the step-size controller.
const SAFETY: f64 = 0.9;
/// Largest and smallest step-size ratios from one step to the next.
const MAX_FACTOR: f64 = 10.0;
const MIN_FACTOR: f64 = 0.2;
/// A step shrunk below this fraction of the first step's size (set from the scene's
/// fastest rate) ends the run: rejections that cannot meet the tolerance (a non-finite
/// or non-smooth motion) would otherwise shrink h for ever.
const SMALLEST_STEP_RATIO: f64 = 1e-8;

/// The accelerations a = g − M⁻¹(∇E(x) + C(x)·v) of free nodes (zero on pinned ones) into
/// `out`: the right-hand side both reference schemes evaluate (`grad`, `damping` scratch).
#[allow(clippy::too_many_arguments)]
pub(crate) fn accelerations<const D: usize>(
    scene: &Scene<D>,
    damped: bool,
    x: &[Vector<D>],
    v: &[Vector<D>],
    grad: &mut [Vector<D>],
    damping: &mut [Vector<D>],
    out: &mut [Vector<D>],
) {
    elastic_gradient(scene, x, grad);
    let g = scene.gravity();
    if damped {
        damping.fill(Vector::<D>::zeros());
        add_damping_force(scene, x, v, damping);
        for n in 0..scene.len() {
            out[n] = if scene.is_pinned(n) { Vector::<D>::zeros() } else { g + (damping[n] - grad[n]) / scene.mass(n) };
        }
        return;
    }
    for n in 0..scene.len() {
        out[n] = if scene.is_pinned(n) { Vector::<D>::zeros() } else { g - grad[n] / scene.mass(n) };
    }
}

/// The DOP853 integration of one scene with samples every `dt`: its continuous solution
/// runs ahead of the samples and is carried from one sample to the next while each step
/// starts from the state the last one returned (any other state restarts it there).
pub(crate) struct Dop853<const D: usize> {
    scene: Scene<D>,
    damped: bool,
    dt: f64,
    rtol: f64,
    atol: f64,
    /// The first step's size (s): 1/(the scene's fastest rate), at most dt.
    first_step: f64,
    /// The next step's size (s).
    h: f64,
    /// Start and end (s, since the restart) of the last accepted step, and its size.
    t0: f64,
    t1: f64,
    h_done: f64,
    /// Whether an accepted step is held ([t0, t1] and y₀, y₁, the stages).
    have_step: bool,
    /// Whether its extra dense-output stages k₁₃…k₁₅ are computed.
    have_dense: bool,
    /// Samples returned since the restart.
    samples: usize,
    /// Whether a step has been taken at all (the first call restarts).
    started: bool,
    /// y₀ and y₁ of the last accepted step (positions, velocities).
    x0: Vec<Vector<D>>,
    v0: Vec<Vector<D>>,
    x1: Vec<Vector<D>>,
    v1: Vec<Vector<D>>,
    /// Stages: kx[i] = the velocity part, kv[i] the acceleration part of kᵢ.
    kx: [Vec<Vector<D>>; 16],
    kv: [Vec<Vector<D>>; 16],
    /// Scratch: a stage's positions, gradient and damping force.
    stage_x: Vec<Vector<D>>,
    grad: Vec<Vector<D>>,
    damping: Vec<Vector<D>>,
    /// The state the last step returned (the continuation test).
    last_x: Vec<Vector<D>>,
    last_v: Vec<Vector<D>>,
    /// Steps tried (accepted and rejected) and rejected, over the whole integration.
    tried: usize,
    rejected: usize,
}

impl<const D: usize> Dop853<D> {
    /// The integration of `scene` sampled every `dt` (s) at tolerances `rtol`, `atol`,
    /// its first step 1/`rate` (s, at most dt; `rate` the scene's fastest rate).
    pub(crate) fn new(scene: &Scene<D>, dt: f64, rtol: f64, atol: f64, rate: f64) -> Self {
        let zeros = vec![Vector::<D>::zeros(); scene.len()];
        let first_step = if rate > 0.0 { (1.0 / rate).min(dt) } else { dt };
        Self {
            scene: scene.clone(),
            damped: scene.is_damped(),
            dt,
            rtol,
            atol,
            first_step,
            h: first_step,
            t0: 0.0,
            t1: 0.0,
            h_done: 0.0,
            have_step: false,
            have_dense: false,
            samples: 0,
            started: false,
            x0: zeros.clone(),
            v0: zeros.clone(),
            x1: zeros.clone(),
            v1: zeros.clone(),
            kx: std::array::from_fn(|_| zeros.clone()),
            kv: std::array::from_fn(|_| zeros.clone()),
            stage_x: zeros.clone(),
            grad: zeros.clone(),
            damping: zeros.clone(),
            last_x: zeros.clone(),
            last_v: zeros,
            tried: 0,
            rejected: 0,
        }
    }

    /// The scene it integrates.
    pub(crate) fn scene(&self) -> &Scene<D> {
        &self.scene
    }

    /// Steps tried (accepted and rejected) and of them rejected, since construction.
    pub(crate) fn step_counts(&self) -> (usize, usize) {
        (self.tried, self.rejected)
    }

    /// kᵢ's acceleration part at the stage state (stage_x, kx[i]).
    fn evaluate(&mut self, i: usize) {
        accelerations(
            &self.scene,
            self.damped,
            &self.stage_x,
            &self.kx[i],
            &mut self.grad,
            &mut self.damping,
            &mut self.kv[i],
        );
    }

    /// Stage i from y₀ and the stages before it: stage_x, kx[i] = y₀ + h·Σⱼ aᵢⱼ·kⱼ, then kv[i].
    fn stage(&mut self, i: usize, h: f64) {
        for n in 0..self.scene.len() {
            let (mut x, mut v) = (self.x0[n], self.v0[n]);
            for &(j, a) in A[i] {
                x += self.kx[j][n] * (h * a);
                v += self.kv[j][n] * (h * a);
            }
            self.stage_x[n] = x;
            self.kx[i][n] = v;
        }
        self.evaluate(i);
    }

    /// Restarts the integration at `state` (time 0 of the new run of samples).
    fn restart(&mut self, state: &State<D>) {
        self.x0.copy_from_slice(&state.positions);
        self.v0.copy_from_slice(&state.velocities);
        self.stage_x.copy_from_slice(&state.positions);
        self.kx[0].copy_from_slice(&state.velocities);
        self.evaluate(0);
        self.t0 = 0.0;
        self.t1 = 0.0;
        self.h = self.first_step;
        self.have_step = false;
        self.have_dense = false;
        self.samples = 0;
        self.started = true;
    }

    /// One accepted step from y₀ (with k₀ = f(y₀)) into y₁ (and k₁₂ = f(y₁)), retrying
    /// with a smaller h until the error estimate meets the tolerance. Returns the steps
    /// tried.
    fn accepted_step(&mut self) -> Result<usize, Error> {
        let free = self.scene.free_nodes().len();
        let coordinates = (2 * D * free).max(1) as f64;
        let mut tries = 0;
        let mut rejected_once = false;
        loop {
            let h = self.h;
            tries += 1;
            self.tried += 1;
            for i in 1..12 {
                self.stage(i, h);
            }
            // y₁ and the error norms over the free coordinates.
            let (mut e5, mut e3) = (0.0, 0.0);
            for n in 0..self.scene.len() {
                if self.scene.is_pinned(n) {
                    self.x1[n] = self.x0[n];
                    self.v1[n] = self.v0[n];
                    continue;
                }
                let (mut dx, mut dv) = (Vector::<D>::zeros(), Vector::<D>::zeros());
                for &(j, b) in A[12] {
                    dx += self.kx[j][n] * b;
                    dv += self.kv[j][n] * b;
                }
                self.x1[n] = self.x0[n] + dx * h;
                self.v1[n] = self.v0[n] + dv * h;
                let (mut x5, mut v5) = (Vector::<D>::zeros(), Vector::<D>::zeros());
                for &(j, e) in &E5 {
                    x5 += self.kx[j][n] * e;
                    v5 += self.kv[j][n] * e;
                }
                let (mut x3, mut v3) = (dx, dv);
                for &(j, b) in &BHH {
                    x3 -= self.kx[j][n] * b;
                    v3 -= self.kv[j][n] * b;
                }
                for c in 0..D {
                    let sx = self.atol + self.rtol * self.x0[n][c].abs().max(self.x1[n][c].abs());
                    let sv = self.atol + self.rtol * self.v0[n][c].abs().max(self.v1[n][c].abs());
                    e5 += (x5[c] / sx).powi(2) + (v5[c] / sv).powi(2);
                    e3 += (x3[c] / sx).powi(2) + (v3[c] / sv).powi(2);
                }
            }
            let denominator = e5 + 0.01 * e3;
            let err = if denominator > 0.0 { h * e5 / (denominator * coordinates).sqrt() } else { 0.0 };
            if err <= 1.0 {
                let mut factor = if err == 0.0 { MAX_FACTOR } else { (SAFETY * err.powf(-1.0 / 8.0)).min(MAX_FACTOR) };
                if rejected_once {
                    factor = factor.min(1.0);
                }
                self.h = h * factor;
                self.h_done = h;
                // k₁₂ = f(y₁): the dense output's and the next step's first stage.
                self.stage_x.copy_from_slice(&self.x1);
                self.kx[12].copy_from_slice(&self.v1);
                self.evaluate(12);
                return Ok(tries);
            }
            // Rejected (a NaN error lands here too): shrink, or give up.
            self.rejected += 1;
            rejected_once = true;
            let factor = if err.is_finite() { (SAFETY * err.powf(-1.0 / 8.0)).max(MIN_FACTOR) } else { MIN_FACTOR };
            self.h = h * factor;
            if self.h < SMALLEST_STEP_RATIO * self.first_step {
                return Err(Error::ReferenceStepTooSmall {
                    time_s: self.t1,
                    step_s: self.h,
                    first_step_s: self.first_step,
                    rtol: self.rtol,
                    atol: self.atol,
                });
            }
        }
    }

    /// The extra stages k₁₃…k₁₅ of the held step, once.
    fn dense_stages(&mut self) {
        if self.have_dense {
            return;
        }
        for i in 13..16 {
            self.stage(i, self.h_done);
        }
        self.have_dense = true;
    }

    /// Writes the continuous solution at θ ∈ [0, 1] of the held step into `next`.
    fn interpolate(&self, theta: f64, current: &State<D>, next: &mut State<D>) {
        let h = self.h_done;
        let t1 = 1.0 - theta;
        for n in 0..self.scene.len() {
            if self.scene.is_pinned(n) {
                next.positions[n] = current.positions[n];
                next.velocities[n] = Vector::<D>::zeros();
                continue;
            }
            let dense = |y0: &Vector<D>, y1: &Vector<D>, k: &[Vec<Vector<D>>; 16]| -> Vector<D> {
                let r1 = y1 - y0;
                let r2 = k[0][n] * h - r1;
                let r3 = r1 - k[12][n] * h - r2;
                let mut r = [Vector::<D>::zeros(); 4];
                for (row, d) in r.iter_mut().zip(&DENSE) {
                    for &(j, c) in *d {
                        *row += k[j][n] * c;
                    }
                    *row *= h;
                }
                // Innermost first: r₆ + θ·r₇, then alternately × θ₁ and × θ outwards.
                let tail = r[2] + r[3] * theta;
                let tail = r[1] + tail * t1;
                let tail = r[0] + tail * theta;
                let tail = r3 + tail * t1;
                let tail = r2 + tail * theta;
                let tail = r1 + tail * t1;
                y0 + tail * theta
            };
            next.positions[n] = dense(&self.x0[n], &self.x1[n], &self.kx);
            next.velocities[n] = dense(&self.v0[n], &self.v1[n], &self.kv);
        }
    }

    /// The next sample, dt after `current`: continues the integration if `current` is the
    /// state the last call returned, else restarts at `current`. Returns the steps tried.
    pub(crate) fn sample(&mut self, current: &State<D>, next: &mut State<D>) -> Result<usize, Error> {
        if !self.started || current.positions != self.last_x || current.velocities != self.last_v {
            self.restart(current);
        }
        let target = (self.samples + 1) as f64 * self.dt;
        let mut tries = 0;
        while !self.have_step || self.t1 < target {
            if self.have_step {
                // y₁ becomes the next step's y₀, k₁₂ its k₀ (FSAL).
                std::mem::swap(&mut self.x0, &mut self.x1);
                std::mem::swap(&mut self.v0, &mut self.v1);
                self.kx.swap(0, 12);
                self.kv.swap(0, 12);
                self.t0 = self.t1;
            }
            self.have_step = false;
            self.have_dense = false;
            tries += self.accepted_step()?;
            self.t1 = self.t0 + self.h_done;
            self.have_step = true;
        }
        self.dense_stages();
        let theta = ((target - self.t0) / self.h_done).clamp(0.0, 1.0);
        self.interpolate(theta, current, next);
        self.samples += 1;
        self.last_x.copy_from_slice(&next.positions);
        self.last_v.copy_from_slice(&next.velocities);
        Ok(tries)
    }
}
