//! The static fixed point of an integrator: the shape x with x = Φ(x), where Φ(x) is the
//! method's step from (x, v = 0) — the method's own rest shape (its quasi-static fixed
//! point, the `static_bias_max_m` column). Long explanation and measurements:
//! docs/fixed-points.md.
//!
//! Φ is applied as the sweep always did: from the given start (the exact equilibrium),
//! each application steps from the previous image with the velocities reset to zero,
//! checked by [`StepCheck::size_only`] (a blow-up is an error, never a NaN). Converged
//! means one application moves no node by more than the tolerance:
//! ‖Φ(x) − x‖ = max over nodes of |Φ(x)ₙ − xₙ| ≤ tol (m), and the result is that image
//! Φ(x).
//!
//! Solver: plain iteration x ← Φ(x) first, then, if it is contracting but predicted to
//! be expensive, **Anderson acceleration** (Walker & Ni 2011, "Anderson acceleration for
//! fixed-point iterations", SIAM J. Numer. Anal. 49(4), Alg. AA with mixing β = 1, the
//! "type-II" form of Fang & Saad): with fₖ = Φ(xₖ) − xₖ, gₖ = Φ(xₖ) and the last mₖ ≤ m
//! differences ΔFₖ = [Δf_{k−mₖ} … Δf_{k−1}], ΔGₖ likewise,
//!
//!   γₖ = argmin_γ ‖fₖ − ΔFₖ γ‖₂ (solved by a QR factorisation of ΔFₖ, §4 of the paper,
//!   updated each iteration rather than rebuilt, so a long window m = 32 costs O(m·n)),
//!   xₖ₊₁ = gₖ − ΔGₖ γₖ.
//!
//! Why Anderson and not Newton–Krylov: Φ is a black box (any registered or custom method,
//! PBD's non-smooth Gauss–Seidel projections, truncated inner solvers), so Anderson needs
//! nothing but one application of Φ per iteration; on a linear map it is essentially
//! GMRES (Walker & Ni, Thm 2.2) — Krylov speed without JFNK's finite-difference
//! directional derivatives, whose √ε error would stall the outer iteration long before a
//! 1e-14 m residual, and without its extra applications per Krylov vector.
//!
//! Why plain iteration first: it is the definition the study's numbers were computed with
//! (their `static_bias_max_m` stays byte-identical), and on a cheap problem its cost does
//! not matter. The switch is decided from the **measured contraction rate**: after
//! [`WARM_UP`] applications, ρ̂ = (δₖ/δₐ)^(1/(k−a)), the mean rate of the changes
//! δ = ‖Φ(x) − x‖ over the second half of the iteration so far (a the largest power of two
//! ≤ k/2), predicts the applications plain iteration still needs,
//! n̂ = ln(tol/δₖ)/ln ρ̂, and so its cost (applications × the step's iterations × the
//! scene's nodes + springs, "element visits"). Plain iteration continues while that total is
//! within [`FixedPointOptions::plain_budget`]; a contracting iteration (ρ̂ < 1) predicted
//! to cost more switches to Anderson from its current iterate. A non-contracting one
//! (ρ̂ ≥ 1) stays plain: Anderson could land on a fixed point the repeated step runs away
//! from, which is not what the repeated step defines; it diverges or runs out of budget
//! and is reported as such.
//!
//! Safeguards: the least-squares problem drops the older differences that are nearly
//! dependent on the newer ones (the diagonal of R below [`DROP_TOLERANCE`] × the column's
//! norm, Walker & Ni §4's condition control); the history restarts (cleared, next iterate
//! the plain image of the best iterate so far) when ‖fₖ‖₂ grows beyond [`GROWTH`] × the
//! best, when no new best has been seen for [`STAGNATION`] × [`PATIENCE_UNIT`]
//! applications, or when an extrapolated point fails the checked step; after
//! [`MAX_RESTARTS`] stagnation restarts in a row without a [`PROGRESS`]-fold reduction the
//! solver falls back to plain iteration from the best iterate, resumes Anderson once plain
//! iteration has halved that residual (past a non-monotone stretch, e.g. the shape passing
//! a fold), and stops, not converged, when it has not within four times the applications
//! that halving takes at the estimated rate 1 − σ̂ (below; at least [`STAGNATION`], at
//! most [`FALLBACK_PATIENCE`] × [`PATIENCE_UNIT`]). A failed step at a plain image is a divergence. Everything is
//! allocated once, before the first application.
//!
//! Stopping in the Anderson phase, with the error bound e = [`BOUND_SAFETY`] ·
//! ‖Φ(x) − x‖/σ̂ (the contraction-mapping bound ‖x − x*‖ ≤ ‖Φ(x) − x‖/(1 − L), with σ̂,
//! an estimate of the smallest singular value of I − Φ', for 1 − L: the smaller of 1 − ρ̂
//! and every secant ‖Δf‖₂/‖Δx‖₂ of the Anderson phase) and the bias b = ‖Φ(x) − start‖
//! (the distance from the exact equilibrium, the sweep's start):
//! **converged** when ‖Φ(x) − x‖ ≤ tol or e ≤ [`FixedPointOptions::relative_tolerance`] ·
//! b (the last decades of an absolute 1e-14 m cost applications and add no digit anyone
//! reads of a bias); **at its floor** ([`FixedPointStatus::Floor`]) when the residual has
//! not reached a new best for [`FLOOR_WINDOW`] applications — a step computed in floating
//! point has a residual floor of its own, above 1e-14 m for inner solvers with their own
//! stopping tests and accelerations — and the best point's e ≤ [`FLOOR_RATIO`] · b: it is
//! returned with its residual and bound. A floor with a larger bound is not accepted: the
//! restarts and the fallback above try to get below it, then the solve stops, not
//! converged, with the residual and the bound in its failure message.

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::method::{Integrator, StepReport};
use crate::model::scene::{Scene, State, Vector};
use crate::run::metrics::shape_error;
use crate::run::{Divergence, RunOptions, StepCheck};

/// Applications of plain iteration before its contraction rate is first estimated.
pub const WARM_UP: usize = 16;
/// A restart when ‖f‖₂ exceeds this many times the best so far.
pub const GROWTH: f64 = 10.0;
/// The unit of the patience counts below (applications): the window they were tuned with.
/// Not m itself: a longer window converges faster but must not make a stalled solve (a
/// step whose round-off floor is above the tolerance) wait proportionally longer.
pub const PATIENCE_UNIT: usize = 8;
/// A restart after this many × [`PATIENCE_UNIT`] applications without a new best ‖f‖₂.
pub const STAGNATION: usize = 4;
/// Stagnation restarts in a row without [`PROGRESS`] before the fallback to plain iteration.
pub const MAX_RESTARTS: usize = 2;
/// What counts as progress between stagnation restarts: the best ‖f‖₂ reduced this many
/// times since the streak of restarts began. A step with a noisy round-off floor keeps
/// producing slightly lower residuals by chance (seen: 3× within a few windows), which a
/// plain "new best" would count as progress, restarting forever.
pub const PROGRESS: f64 = 10.0;
/// The plain fallback stops (not converged) after this many × [`PATIENCE_UNIT`]
/// applications without a new best ‖f‖₂.
pub const FALLBACK_PATIENCE: usize = 100;
/// Applications without a new best ‖f‖₂ after which the solve checks for its round-off
/// floor ([`FixedPointStatus::Floor`]): short, because accepting there costs nothing in
/// accuracy — a floor is accepted only when its error bound is within [`FLOOR_RATIO`] of the
/// bias anyway.
pub const FLOOR_WINDOW: usize = 2 * PATIENCE_UNIT;
/// A stagnated solve is accepted at its round-off floor when the error bound of the
/// returned point ([`FixedPoint::error_bound_m`]) is at most this fraction of its
/// displacement from the start (the bias, when started at the exact equilibrium).
pub const FLOOR_RATIO: f64 = 1e-6;
/// The error bound's safety factor: [`FixedPoint::error_bound_m`] is this × residual/σ̂
/// (σ̂ the estimated smallest singular value of I − Φ', see [`solve`]'s notes). σ̂ is
/// estimated from above, so the bare ratio is low: on the 6 × 6 cloth it fell short of
/// the distance to the plain iteration's fixed point by up to 2.3× (fast-mass-spring 10).
pub const BOUND_SAFETY: f64 = 4.0;
/// The default [`FixedPointOptions::relative_tolerance`].
pub const RELATIVE_TOLERANCE: f64 = 1e-8;
/// A difference column whose orthogonal part is below this fraction of its norm is
/// (with every older one) left out of the least-squares problem.
pub const DROP_TOLERANCE: f64 = 1e-10;

/// The default [`FixedPointOptions::plain_budget`] (element visits): 5e7, about a second
/// of Gauss–Seidel sweeps on this project's machine. The study's costliest fixed point
/// (XPBD, 50 iterations, k = 1e3, dt = 0.001: 49 462 applications × 50 × 19) needs 4.7e7,
/// so every study row stays plain.
pub const PLAIN_BUDGET: f64 = 5e7;

/// How [`solve`] looks for the fixed point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedPointOptions {
    /// Convergence: max over nodes of |Φ(x) − x| at most this (m, default 1e-14, the sweep's).
    pub tolerance: f64,
    /// Convergence in the Anderson phase only (plain iteration keeps the absolute
    /// tolerance, so the study's numbers do not move): also converged when the error bound
    /// ([`FixedPoint::error_bound_m`]) is at most this fraction of the displacement
    /// ‖Φ(x) − start‖ (default [`RELATIVE_TOLERANCE`]; 0: the absolute tolerance only).
    pub relative_tolerance: f64,
    /// Applications of the step at most, over all phases (default 100 000, the sweep's).
    pub max_applications: usize,
    /// Anderson window m: differences kept (default 32).
    pub window: usize,
    /// Predicted cost, in element visits (applications × the step's reported iterations ×
    /// (nodes + springs)), up to which plain iteration is kept (default [`PLAIN_BUDGET`]);
    /// 0 switches a contracting iteration to Anderson as soon as its rate is measured,
    /// infinity keeps plain iteration throughout.
    pub plain_budget: f64,
}

impl Default for FixedPointOptions {
    fn default() -> Self {
        Self {
            tolerance: 1e-14,
            relative_tolerance: RELATIVE_TOLERANCE,
            max_applications: 100_000,
            window: 32,
            plain_budget: PLAIN_BUDGET,
        }
    }
}

impl FixedPointOptions {
    /// Checks every field, naming the bad one.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(Error::parameter("fixed point tolerance", self.tolerance, "must be a finite number > 0"));
        }
        if !(self.relative_tolerance.is_finite() && self.relative_tolerance >= 0.0) {
            return Err(Error::parameter(
                "fixed point relative_tolerance",
                self.relative_tolerance,
                "must be a finite number >= 0",
            ));
        }
        if self.max_applications == 0 {
            return Err(Error::parameter("fixed point max_applications", 0, "must be at least 1"));
        }
        if !(1..=64).contains(&self.window) {
            return Err(Error::parameter("fixed point window", self.window, "must be in 1..=64"));
        }
        if self.plain_budget.is_nan() || self.plain_budget < 0.0 {
            return Err(Error::parameter(
                "fixed point plain_budget",
                self.plain_budget,
                "must be >= 0 (inf: plain only)",
            ));
        }
        Ok(())
    }
}

/// How a fixed-point solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FixedPointStatus {
    /// Converged by plain iteration.
    Plain,
    /// Converged after switching to Anderson acceleration (or its plain fallback): the
    /// residual is within the tolerance, or its error bound within the relative tolerance.
    Anderson,
    /// Accepted at the step's own round-off floor: the Anderson phase stagnated above the
    /// tolerance, but the returned point's error bound ([`FixedPoint::error_bound_m`]) is
    /// at most [`FLOOR_RATIO`] of its bias.
    Floor,
    /// Not converged within the application budget.
    NotConverged,
    /// The plain iteration left the size bound, went non-finite or its solver failed.
    Diverged,
}

impl FixedPointStatus {
    /// `plain`, `anderson`, `floor`, `not-converged` or `diverged`.
    pub fn label(self) -> &'static str {
        match self {
            FixedPointStatus::Plain => "plain",
            FixedPointStatus::Anderson => "anderson",
            FixedPointStatus::Floor => "floor",
            FixedPointStatus::NotConverged => "not-converged",
            FixedPointStatus::Diverged => "diverged",
        }
    }

    /// Whether the fixed point was found (converged, or accepted at its floor with a small
    /// error bound).
    pub fn converged(self) -> bool {
        matches!(self, FixedPointStatus::Plain | FixedPointStatus::Anderson | FixedPointStatus::Floor)
    }
}

/// The outcome of [`solve`].
#[derive(Debug, Clone, PartialEq)]
pub struct FixedPoint<const D: usize> {
    /// Converged: the last image Φ(x). Not converged: the image of the iterate with the
    /// smallest residual. Diverged: the last finite iterate.
    pub positions: Vec<Vector<D>>,
    /// How it ended.
    pub status: FixedPointStatus,
    /// max over nodes of |Φ(x) − x| at the returned point's preimage (m): ≤ the tolerance
    /// when converged; the best reached otherwise (infinite if the first step diverged).
    pub residual_m: f64,
    /// Applications of the step.
    pub applications: usize,
    /// Applications of the plain phase (before any switch to Anderson).
    pub plain_applications: usize,
    /// Work: the step's reported iterations summed over all applications.
    pub work: usize,
    /// Anderson restarts.
    pub restarts: usize,
    /// The last measured contraction rate ρ̂ of the plain phase, if measured.
    pub contraction: Option<f64>,
    /// The estimated distance of the returned point to the fixed point (m):
    /// [`BOUND_SAFETY`] × residual/σ̂, the contraction-mapping bound with σ̂ for 1 − L (in
    /// the plain phase σ̂ = 1 − ρ̂; in the Anderson phase also the smallest secant, see the
    /// module docs) — an estimate, not a proof. `None` without a measured ρ̂ < 1 or when
    /// not converged.
    pub error_bound_m: Option<f64>,
    /// Why it did not converge (diverged or out of budget), if it did not.
    pub failure: Option<String>,
}

/// Solves x = Φ(x) for `integrator` on `scene` from `start` (normally the exact
/// equilibrium); see the module docs. Errors only for a bad start or bad options; a
/// diverged or unconverged solve is a [`FixedPoint`] with that status.
pub fn solve<const D: usize>(
    scene: &Scene<D>,
    integrator: &mut dyn Integrator<D>,
    start: &[Vector<D>],
    options: &FixedPointOptions,
) -> Result<FixedPoint<D>, Error> {
    options.validate()?;
    let mut current = State::at_rest(start.to_vec());
    StepCheck::validate(scene, &current, "static fixed point start")?;
    // Velocities are reset every step, so there is no motion whose energy could blow up: a
    // fixed-point iteration fails by going non-finite or running away in size, not by a
    // stretched (but still) rest shape's elastic energy.
    let check = StepCheck::size_only(scene, &RunOptions::default());
    let mut next = current.clone();
    let size = (scene.len() + scene.springs().len()) as f64;
    let tol = options.tolerance;
    let mut out = FixedPoint {
        positions: Vec::new(),
        status: FixedPointStatus::NotConverged,
        residual_m: f64::INFINITY,
        applications: 0,
        plain_applications: 0,
        work: 0,
        restarts: 0,
        contraction: None,
        error_bound_m: None,
        failure: None,
    };
    // The change at every power-of-two application (1, 2, 4, …), for ρ̂.
    let mut anchors = [0.0f64; 64];
    let mut cost = 0.0;
    // Phase 1: plain iteration, exactly the sweep's historical loop.
    while out.applications < options.max_applications {
        let report = match apply(scene, integrator, &check, &current, &mut next) {
            Ok(report) => report,
            Err(reason) => {
                out.applications += 1;
                out.status = FixedPointStatus::Diverged;
                out.failure = Some(format!("application {}: the iteration diverged: {reason}", out.applications));
                out.positions = current.positions;
                return Ok(out);
            }
        };
        out.applications += 1;
        out.work += report.iterations;
        cost += report.iterations.max(1) as f64 * size;
        let change = shape_error(&current.positions, &next.positions).0;
        current.positions.copy_from_slice(&next.positions);
        out.residual_m = out.residual_m.min(change);
        if change <= tol {
            out.status = FixedPointStatus::Plain;
            out.residual_m = change;
            out.error_bound_m = out.contraction.filter(|&r| r < 1.0).map(|r| BOUND_SAFETY * change / (1.0 - r));
            out.plain_applications = out.applications;
            out.positions = current.positions;
            return Ok(out);
        }
        let k = out.applications;
        if k.is_power_of_two() {
            anchors[k.trailing_zeros() as usize] = change;
        }
        if k >= WARM_UP {
            // The mean rate over the second half of the iteration so far: [a, k] with a the
            // largest power of two ≤ k/2 (single ratios are noisy near round-off, and
            // oscillate for non-normal maps such as ADMM's).
            let j = (k / 2).ilog2();
            let a = 1usize << j;
            let rho = (change / anchors[j as usize]).powf(1.0 / (k - a) as f64);
            out.contraction = Some(rho);
            if rho < 1.0 {
                let remaining = ((tol / change).ln() / rho.ln()).max(0.0);
                if cost + remaining * cost / k as f64 > options.plain_budget {
                    break;
                }
            }
        }
    }
    out.plain_applications = out.applications;
    if out.applications >= options.max_applications {
        out.failure = Some(not_converged(options, out.residual_m));
        out.positions = current.positions;
        return Ok(out);
    }
    anderson(scene, integrator, &check, start, current, next, options, out)
}

/// One application of Φ: the method's step from `current` into `next`, judged by `check`
/// (non-finite or outside the size bound is a divergence). `check` is [`solve`]'s
/// [`StepCheck::size_only`], whose verdict ignores the elastic energy, so it is given as 0
/// instead of computed by the pass over the springs [`StepCheck::judge`] would make (the
/// verdict is the same; the pass is ~1 % of a cloth step's time).
fn apply<const D: usize>(
    scene: &Scene<D>,
    integrator: &mut dyn Integrator<D>,
    check: &StepCheck,
    current: &State<D>,
    next: &mut State<D>,
) -> Result<StepReport, Divergence> {
    let report = integrator.step(current, next).map_err(|e| Divergence::Solver(e.to_string()))?;
    check.judge(scene, next, Some(0.0))?;
    Ok(report)
}

/// Max over nodes of the Euclidean distance between two packed free-node vectors (the
/// norm of [`shape_error`], pinned nodes contributing 0).
fn node_max<const D: usize>(a: &[f64], b: &[f64]) -> f64 {
    a.chunks_exact(D)
        .zip(b.chunks_exact(D))
        .map(|(p, q)| p.iter().zip(q).map(|(u, v)| (u - v) * (u - v)).sum::<f64>().sqrt())
        .fold(0.0, f64::max)
}

fn not_converged(options: &FixedPointOptions, residual: f64) -> String {
    format!(
        "not converged to {:e} m within {} applications (residual {residual:e} m)",
        options.tolerance, options.max_applications
    )
}

/// Phase 2: Anderson acceleration from `current` (a plain image), with its safeguards, the
/// plain fallback and the floor. `next` is scratch; `start` is where the solve began (the
/// bias is measured from it).
#[allow(clippy::too_many_arguments)]
fn anderson<const D: usize>(
    scene: &Scene<D>,
    integrator: &mut dyn Integrator<D>,
    check: &StepCheck,
    start: &[Vector<D>],
    mut current: State<D>,
    mut next: State<D>,
    options: &FixedPointOptions,
    mut out: FixedPoint<D>,
) -> Result<FixedPoint<D>, Error> {
    let n = scene.free_nodes().len() * D;
    let m = options.window;
    let tol = options.tolerance;
    // The error of a point x is at most ‖Φ(x) − x‖/σ with σ the smallest singular value of
    // I − Φ' (1 − L for a contraction with Lipschitz constant L). σ is estimated from above
    // — so the bound from below — by the smaller of 1 − ρ̂ (the plain phase's rate, often
    // measured over 16 applications only, before the slowest mode dominates) and every
    // secant ‖Δf‖₂/‖Δx‖₂ between two applications of the Anderson phase, whose directions
    // concentrate on the slowest modes as in GMRES. Without a measured ρ̂ < 1 (not reached:
    // the switch needs one) neither the relative tolerance nor the floor applies.
    let rho = out.contraction.filter(|&r| r < 1.0);
    let mut gap = rho.map_or(0.0, |r| 1.0 - r);
    let lift = |gap: f64| if gap > 0.0 { BOUND_SAFETY / gap } else { f64::INFINITY };
    let (mut x_last, mut f_last) = (vec![0.0; n], vec![0.0; n]);
    let mut has_last = false;
    // The plain fallback gives up after this many applications without a new best: four
    // times what plain iteration at the estimated rate 1 − σ̂ needs to halve the residual,
    // within [STAGNATION, FALLBACK_PATIENCE] × PATIENCE_UNIT (re-evaluated as σ̂ improves).
    let patience = |gap: f64| {
        let halving = match gap {
            g if g >= 1.0 => 1.0,
            g if g > 0.0 => (0.5f64.ln() / (1.0 - g).ln()).ceil(),
            _ => f64::INFINITY,
        };
        (4.0 * halving).clamp((STAGNATION * PATIENCE_UNIT) as f64, (FALLBACK_PATIENCE * PATIENCE_UNIT) as f64) as usize
    };
    let mut ls = LeastSquares::new(m, n);
    let (mut x, mut g, mut f) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut origin = vec![0.0; n];
    pack(scene, start, &mut origin);
    // The image of the last accepted iterate, and of the best one.
    let (mut g_prev, mut g_best) = (vec![0.0; n], vec![0.0; n]);
    let (mut prev, mut best) = (f64::INFINITY, f64::INFINITY);
    let mut best_residual = out.residual_m;
    // ‖Φ(x) − start‖ of the best iterate: its bias when started at the exact equilibrium.
    let mut best_bias = 0.0;
    let (mut since_best, mut restarts_since_best) = (0usize, 0usize);
    // ‖f‖₂² of the best iterate when the current streak of stagnation restarts began.
    let mut streak_best = f64::INFINITY;
    let mut plain_fallback = false;
    // ‖f‖₂² of the best iterate when the plain fallback began: Anderson resumes once the
    // plain iteration has halved its residual (a mere round-off "improvement" near the floor
    // would otherwise toggle between the two forever).
    let mut fallback_best = f64::INFINITY;
    // Whether x is a plain image (a failed step there is a divergence, not a bad guess).
    let mut x_is_plain = true;
    pack(scene, &current.positions, &mut x);
    out.status = FixedPointStatus::NotConverged;
    while out.applications < options.max_applications {
        // The round-off floor: no new best for FLOOR_WINDOW applications, and the best
        // point's error bound is small against its bias — accepted as it is (its residual
        // reported as it is), rather than waiting for restarts and the fallback to fail.
        if since_best >= FLOOR_WINDOW && best_residual * lift(gap) <= FLOOR_RATIO * best_bias {
            out.status = FixedPointStatus::Floor;
            out.residual_m = best_residual;
            out.error_bound_m = Some(best_residual * lift(gap));
            unpack(scene, &g_best, &mut current.positions);
            out.positions = current.positions;
            return Ok(out);
        }
        unpack(scene, &x, &mut current.positions);
        out.applications += 1;
        let stepped = apply(scene, integrator, check, &current, &mut next);
        let mut norm2 = f64::INFINITY;
        let mut residual = f64::INFINITY;
        let mut bias = 0.0;
        match &stepped {
            Ok(report) => {
                out.work += report.iterations;
                pack(scene, &next.positions, &mut g);
                norm2 = 0.0;
                for i in 0..n {
                    f[i] = g[i] - x[i];
                    norm2 += f[i] * f[i];
                }
                if has_last {
                    let (mut dx, mut df) = (0.0, 0.0);
                    for i in 0..n {
                        dx += (x[i] - x_last[i]) * (x[i] - x_last[i]);
                        df += (f[i] - f_last[i]) * (f[i] - f_last[i]);
                    }
                    if dx > 0.0 && df.is_finite() {
                        gap = gap.min((df / dx).sqrt());
                    }
                }
                x_last.copy_from_slice(&x);
                f_last.copy_from_slice(&f);
                has_last = true;
                residual = shape_error(&current.positions, &next.positions).0;
                bias = node_max::<D>(&g, &origin);
                if residual <= tol || residual * lift(gap) <= options.relative_tolerance * bias {
                    out.status = FixedPointStatus::Anderson;
                    out.residual_m = residual;
                    out.error_bound_m = rho.map(|_| residual * lift(gap));
                    out.positions = next.positions;
                    return Ok(out);
                }
            }
            Err(reason) if x_is_plain => {
                out.status = FixedPointStatus::Diverged;
                out.failure = Some(format!("application {}: the iteration diverged: {reason}", out.applications));
                out.positions = current.positions;
                return Ok(out);
            }
            Err(_) => {}
        }
        // Safeguard: an extrapolated point whose step failed or whose residual grew beyond
        // GROWTH × the last accepted one is rejected; the history restarts from the plain
        // image of the last accepted iterate.
        if !x_is_plain && (norm2.is_nan() || norm2 > GROWTH * GROWTH * prev) {
            out.restarts += 1;
            // A rejected application brings no new best either: repeated rejections end in
            // the stagnation restarts and the plain fallback, not in an endless loop.
            since_best += 1;
            ls.clear();
            x.copy_from_slice(&g_prev);
            x_is_plain = true;
            continue;
        }
        prev = norm2;
        g_prev.copy_from_slice(&g);
        if norm2 < best {
            best = norm2;
            best_residual = residual;
            best_bias = bias;
            g_best.copy_from_slice(&g);
            since_best = 0;
            if norm2 * PROGRESS * PROGRESS < streak_best {
                restarts_since_best = 0;
            }
            if plain_fallback && norm2 < 0.25 * fallback_best {
                // The plain iteration is past what stalled Anderson (a non-monotone stretch of
                // the residual, e.g. the shape passing a fold) and improving again: Anderson
                // resumes from here with a fresh history.
                plain_fallback = false;
                restarts_since_best = 0;
                ls.clear();
            }
        } else {
            since_best += 1;
        }
        if plain_fallback {
            // The rate is re-estimated as the fallback goes: its plain steps' secants show
            // the slow mode Anderson may not have revealed, so a slow but steady plain
            // iteration gets a long patience and one hovering at a floor a short one.
            if since_best > patience(gap) {
                // The plain iteration no longer improves on the best iterate: it is not
                // converging (it hovers at the step's floor or cycles near the fixed point).
                break;
            }
            x.copy_from_slice(&g);
            continue;
        }
        if since_best > STAGNATION * PATIENCE_UNIT {
            out.restarts += 1;
            if restarts_since_best == 0 {
                streak_best = best;
            }
            restarts_since_best += 1;
            plain_fallback = restarts_since_best >= MAX_RESTARTS;
            fallback_best = best;
            ls.clear();
            x.copy_from_slice(&g_best);
            x_is_plain = true;
            since_best = 0;
            continue;
        }
        x_is_plain = !ls.candidate(&g, &f, &mut x);
    }
    out.residual_m = best_residual;
    out.failure = Some(if out.applications < options.max_applications {
        format!(
            "not converged to {:e} m: stagnated at residual {best_residual:e} m after {} applications \
             (estimated error {:e} m, above {FLOOR_RATIO:e} of the bias {best_bias:e} m)",
            options.tolerance,
            out.applications,
            best_residual * lift(gap)
        )
    } else {
        not_converged(options, best_residual)
    });
    unpack(scene, &g_best, &mut current.positions);
    out.positions = current.positions;
    Ok(out)
}

fn pack<const D: usize>(scene: &Scene<D>, x: &[Vector<D>], q: &mut [f64]) {
    for (i, &node) in scene.free_nodes().iter().enumerate() {
        q[i * D..(i + 1) * D].copy_from_slice(x[node].as_slice());
    }
}

fn unpack<const D: usize>(scene: &Scene<D>, q: &[f64], x: &mut [Vector<D>]) {
    for (i, &node) in scene.free_nodes().iter().enumerate() {
        x[node].as_mut_slice().copy_from_slice(&q[i * D..(i + 1) * D]);
    }
}

/// The Anderson history and its least-squares problem, all allocated once: the last m
/// differences ΔF as a thin QR factorisation (Q: m orthonormal columns of length n, R: m × m
/// upper triangular), oldest column first, **updated, not rebuilt** (Walker & Ni 2011 §4):
/// a new column is orthogonalised against Q (classical Gram–Schmidt, applied twice so Q
/// stays orthonormal to round-off), and the oldest is removed by Givens rotations that
/// restore R's triangle, applied to Q's columns too — O(m·n) per iteration instead of a
/// rebuild's O(m²·n), which makes a long window (m = 32) affordable on large scenes. ΔG is
/// a ring of the same columns; γ solves R γ = Qᵀ f.
struct LeastSquares {
    window: usize,
    len: usize,
    /// ΔG's columns, ring: logical column j at physical (start + j) % window.
    dg: Vec<f64>,
    start: usize,
    f_last: Vec<f64>,
    g_last: Vec<f64>,
    has_last: bool,
    columns: usize,
    q: Vec<f64>,
    /// R, row-major: r[i * window + j] = Rᵢⱼ.
    r: Vec<f64>,
    c: Vec<f64>,
    v: Vec<f64>,
}

impl LeastSquares {
    fn new(window: usize, len: usize) -> Self {
        Self {
            window,
            len,
            dg: vec![0.0; window * len],
            start: 0,
            f_last: vec![0.0; len],
            g_last: vec![0.0; len],
            has_last: false,
            columns: 0,
            q: vec![0.0; window * len],
            r: vec![0.0; window * window],
            c: vec![0.0; window],
            v: vec![0.0; len],
        }
    }

    fn clear(&mut self) {
        self.has_last = false;
        self.columns = 0;
        self.start = 0;
    }

    /// Removes the oldest column: R without its first column is upper Hessenberg; the
    /// Givens rotation of rows (j, j+1) that zeroes its entry (j+1, j) is applied to R's
    /// rows and to Q's columns j, j+1, so Q R is still ΔF (without that column).
    fn drop_oldest(&mut self) {
        let (m, len, c) = (self.window, self.len, self.columns);
        for j in 1..c {
            for i in 0..=j {
                self.r[i * m + j - 1] = self.r[i * m + j];
            }
        }
        for j in 0..c.saturating_sub(1) {
            let (a, b) = (self.r[j * m + j], self.r[(j + 1) * m + j]);
            let h = a.hypot(b);
            if h == 0.0 {
                continue;
            }
            let (cs, sn) = (a / h, b / h);
            for k in j..c - 1 {
                let (x, y) = (self.r[j * m + k], self.r[(j + 1) * m + k]);
                self.r[j * m + k] = cs * x + sn * y;
                self.r[(j + 1) * m + k] = cs * y - sn * x;
            }
            self.r[(j + 1) * m + j] = 0.0;
            let (head, tail) = self.q.split_at_mut((j + 1) * len);
            for (x, y) in head[j * len..].iter_mut().zip(&mut tail[..len]) {
                let (a, b) = (*x, *y);
                *x = cs * a + sn * b;
                *y = cs * b - sn * a;
            }
        }
        self.start = (self.start + 1) % m;
        self.columns = c - 1;
    }

    /// Records (g, f) and writes xₖ₊₁ = g − ΔG γ into `x`; returns false (x = g) without
    /// a usable history.
    fn candidate(&mut self, g: &[f64], f: &[f64], x: &mut [f64]) -> bool {
        let (len, m) = (self.len, self.window);
        if self.has_last {
            for i in 0..len {
                self.v[i] = f[i] - self.f_last[i];
            }
            let norm0 = self.v.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm0.is_finite() && norm0 > 0.0 {
                if self.columns == m {
                    self.drop_oldest();
                }
                let j = self.columns;
                let slot = (self.start + j) % m;
                for (d, (a, b)) in self.dg[slot * len..(slot + 1) * len].iter_mut().zip(g.iter().zip(&self.g_last)) {
                    *d = a - b;
                }
                for i in 0..j {
                    self.r[i * m + j] = 0.0;
                }
                // Classical Gram–Schmidt, twice ("twice is enough", Giraud et al. 2005).
                for _ in 0..2 {
                    for i in 0..j {
                        let qi = &self.q[i * len..(i + 1) * len];
                        let h: f64 = qi.iter().zip(&self.v).map(|(a, b)| a * b).sum();
                        self.r[i * m + j] += h;
                        for (b, a) in self.v.iter_mut().zip(qi) {
                            *b -= h * a;
                        }
                    }
                }
                let rjj = self.v.iter().map(|v| v * v).sum::<f64>().sqrt();
                if rjj.is_finite() && rjj > 0.0 {
                    self.r[j * m + j] = rjj;
                    for (qv, v) in self.q[j * len..(j + 1) * len].iter_mut().zip(&self.v) {
                        *qv = v / rjj;
                    }
                    self.columns = j + 1;
                    // Condition control: while the newest column is nearly dependent on the
                    // older ones, drop the oldest (its diagonal only grows as they go).
                    while self.columns > 1
                        && self.r[(self.columns - 1) * m + self.columns - 1] <= DROP_TOLERANCE * norm0
                    {
                        self.drop_oldest();
                    }
                } else {
                    // Exactly dependent (or broken): the history restarts with this pair.
                    self.columns = 0;
                    self.start = 0;
                }
            }
        }
        self.f_last.copy_from_slice(f);
        self.g_last.copy_from_slice(g);
        self.has_last = true;
        x.copy_from_slice(g);
        let used = self.columns;
        if used == 0 {
            return false;
        }
        // c = Qᵀ f, then R γ = c (γ in c).
        for j in 0..used {
            self.c[j] = self.q[j * len..(j + 1) * len].iter().zip(f).map(|(a, b)| a * b).sum();
        }
        for j in (0..used).rev() {
            let mut v = self.c[j];
            for i in j + 1..used {
                v -= self.r[j * m + i] * self.c[i];
            }
            self.c[j] = v / self.r[j * m + j];
        }
        if !self.c[..used].iter().all(|v| v.is_finite()) {
            return false;
        }
        for j in 0..used {
            let (gamma, col) = (self.c[j], (self.start + j) % m);
            for (xi, d) in x.iter_mut().zip(&self.dg[col * len..(col + 1) * len]) {
                *xi -= gamma * d;
            }
        }
        true
    }
}

/// The quasi-static fixed point of an integrator: from `start` (normally the exact
/// equilibrium), its step with the velocity reset to zero applied until no position
/// moves by more than `tolerance` (m) in one application, at most `max_steps`
/// applications — plain iteration, Anderson-accelerated when that is predicted to be slow
/// ([`solve`] with its default window and plain budget). Returns the
/// positions and the applications taken, or an error if the iteration diverged or has not
/// converged within the budget. For methods whose fixed point is the exact equilibrium
/// this stays at `start`; for PBD and XPBD it is their own rest shape. Each application is
/// the checked step of [`crate::StepCheck`], so a blow-up is an error, never a NaN.
pub fn static_fixed_point<const D: usize>(
    scene: &Scene<D>,
    integrator: &mut dyn Integrator<D>,
    start: &[Vector<D>],
    tolerance: f64,
    max_steps: usize,
) -> Result<(Vec<Vector<D>>, usize), Error> {
    let options = FixedPointOptions { tolerance, max_applications: max_steps, ..Default::default() };
    let fp = solve(scene, integrator, start, &options)?;
    if fp.status.converged() {
        Ok((fp.positions, fp.applications))
    } else {
        let value = match fp.status {
            FixedPointStatus::Diverged => format!("application {}", fp.applications),
            _ => max_steps.to_string(),
        };
        Err(Error::parameter("static fixed point", value, fp.failure.unwrap_or_default()))
    }
}

#[cfg(test)]
mod tests {
    use super::LeastSquares;

    /// A deterministic pseudo-random number in [-1, 1) (no dependency for a unit test).
    fn noise(state: &mut u64) -> f64 {
        *state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (*state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    #[test]
    fn the_updated_qr_is_the_factorisation_of_the_last_window_differences() {
        // Feed more pairs than the window holds (so the oldest columns are dropped by the
        // Givens update many times), then check against the differences computed here:
        // Q orthonormal, Q R = ΔF column by column, ΔG the last differences of g, and the
        // candidate the least-squares one (its residual f − ΔF γ orthogonal to ΔF).
        let (m, n) = (5, 40);
        let mut ls = LeastSquares::new(m, n);
        let mut seed = 7u64;
        let mut fs: Vec<Vec<f64>> = Vec::new();
        let mut gs: Vec<Vec<f64>> = Vec::new();
        let mut x = vec![0.0; n];
        for _ in 0..17 {
            let f: Vec<f64> = (0..n).map(|_| noise(&mut seed)).collect();
            let g: Vec<f64> = (0..n).map(|_| noise(&mut seed)).collect();
            ls.candidate(&g, &f, &mut x);
            fs.push(f);
            gs.push(g);
        }
        assert_eq!(ls.columns, m);
        let k = fs.len();
        let (f, g) = (&fs[k - 1], &gs[k - 1]);
        for j in 0..m {
            // Logical column j: the difference between pairs k − m − 1 + j and k − m + j.
            let (a, b) = (k - m - 1 + j, k - m + j);
            let qj = &ls.q[j * n..(j + 1) * n];
            for i in 0..m {
                let qi = &ls.q[i * n..(i + 1) * n];
                let dot: f64 = qi.iter().zip(qj).map(|(u, v)| u * v).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((dot - want).abs() < 1e-12, "QᵀQ[{i}][{j}] = {dot}");
            }
            for t in 0..n {
                let qr: f64 = (0..=j).map(|i| ls.q[i * n + t] * ls.r[i * m + j]).sum();
                let df = fs[b][t] - fs[a][t];
                assert!((qr - df).abs() < 1e-12, "(QR − ΔF)[{t}][{j}] = {}", qr - df);
                let slot = (ls.start + j) % m;
                assert_eq!(ls.dg[slot * n + t], gs[b][t] - gs[a][t]);
            }
        }
        // x = g − ΔG γ: recover γ from ΔG's first coordinates would need a solve; instead
        // check the least-squares optimality f − ΔF γ ⟂ ΔF, with γ from R γ = Qᵀ f.
        let mut gamma = vec![0.0; m];
        for j in (0..m).rev() {
            let mut v: f64 = ls.q[j * n..(j + 1) * n].iter().zip(f).map(|(a, b)| a * b).sum();
            for i in j + 1..m {
                v -= ls.r[j * m + i] * gamma[i];
            }
            gamma[j] = v / ls.r[j * m + j];
        }
        let mut res = f.clone();
        for j in 0..m {
            let (a, b) = (k - m - 1 + j, k - m + j);
            for t in 0..n {
                res[t] -= gamma[j] * (fs[b][t] - fs[a][t]);
            }
        }
        for j in 0..m {
            let (a, b) = (k - m - 1 + j, k - m + j);
            let dot: f64 = (0..n).map(|t| res[t] * (fs[b][t] - fs[a][t])).sum();
            assert!(dot.abs() < 1e-10, "residual not orthogonal to column {j}: {dot}");
        }
        for t in 0..n {
            let want = g[t] - (0..m).map(|j| gamma[j] * (gs[k - m + j][t] - gs[k - m - 1 + j][t])).sum::<f64>();
            assert!((x[t] - want).abs() < 1e-10, "x[{t}] = {} want {want}", x[t]);
        }
    }
}
