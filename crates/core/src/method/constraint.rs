//! The distance-constraint projection shared by PBD and XPBD, and the spring colouring
//! that lets large scenes project one colour in parallel.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::model::scene::{Scene, Spring, Vector};
use crate::parallel::{Disjoint, MIN_TASK_LEN};

/// One Gauss–Seidel update of the distance constraint C = |xᵢ − xⱼ| − l₀ (XPBD eq. 17–18,
/// docs/STUDY.md §4): `Δλ = s·(−C − α̃λ)/(wᵢ + wⱼ + α̃)`, `Δxᵢ = wᵢ n Δλ`, `Δxⱼ = −wⱼ n Δλ`,
/// `λ += Δλ`, with n = (xᵢ − xⱼ)/|xᵢ − xⱼ| (∇C = [n, −n]). PBD is α̃ = 0 with its
/// stiffness factor `s`; XPBD is `s = 1`. Returns the constraint residual C + α̃λ before
/// the update (m), whose magnitude measures how far the iteration is from converged.
#[inline]
#[allow(clippy::too_many_arguments)]
pub(crate) fn project_distance<const D: usize>(
    x: &mut [Vector<D>],
    i: usize,
    j: usize,
    wi: f64,
    wj: f64,
    rest_length: f64,
    alpha_tilde: f64,
    lambda: &mut f64,
    s: f64,
) -> f64 {
    let d = x[i] - x[j];
    let l = d.norm();
    let denominator = wi + wj + alpha_tilde;
    if l == 0.0 || denominator == 0.0 {
        // Coincident nodes have no constraint direction; two pinned ends cannot move.
        return 0.0;
    }
    let c = l - rest_length;
    let residual = c + alpha_tilde * *lambda;
    let delta_lambda = s * (-c - alpha_tilde * *lambda) / denominator;
    let n = d / l;
    x[i] += n * (wi * delta_lambda);
    x[j] -= n * (wj * delta_lambda);
    *lambda += delta_lambda;
    residual
}

/// One Gauss–Seidel update of a damped distance constraint (XPBD, Macklin et al. 2016
/// §3.5, eq. 26): `Δλ = (−C − α̃λ − γ∇C·(x − xⁿ))/((1 + γ)(wᵢ + wⱼ) + α̃)`, γ = α̃β̃/h,
/// with ∇C·(x − xⁿ) = n·((xᵢ − xᵢⁿ) − (xⱼ − xⱼⁿ)), `xn` the positions at the start of the
/// (sub)step; then `Δx = M⁻¹∇CᵀΔλ` and `λ += Δλ` as in [`project_distance`]. Returns the
/// damped constraint's residual `C + α̃λ + γ∇C·(x − xⁿ)` before the update (m).
#[inline]
#[allow(clippy::too_many_arguments)]
pub(crate) fn project_distance_damped<const D: usize>(
    x: &mut [Vector<D>],
    xn: &[Vector<D>],
    i: usize,
    j: usize,
    wi: f64,
    wj: f64,
    rest_length: f64,
    alpha_tilde: f64,
    gamma: f64,
    lambda: &mut f64,
) -> f64 {
    let (dxi, dxj, r) =
        damped_distance_correction(&x[i], &x[j], &xn[i], &xn[j], wi, wj, rest_length, alpha_tilde, gamma, lambda);
    x[i] += dxi;
    x[j] -= dxj;
    r
}

/// The correction of [`project_distance_damped`] at endpoint positions `xi`, `xj` (start
/// of the step `xni`, `xnj`), returned as `(Δxᵢ, −Δxⱼ, residual)` like
/// [`distance_correction`]; updates `lambda`.
#[inline]
#[allow(clippy::too_many_arguments)]
fn damped_distance_correction<const D: usize>(
    xi: &Vector<D>,
    xj: &Vector<D>,
    xni: &Vector<D>,
    xnj: &Vector<D>,
    wi: f64,
    wj: f64,
    rest_length: f64,
    alpha_tilde: f64,
    gamma: f64,
    lambda: &mut f64,
) -> (Vector<D>, Vector<D>, f64) {
    let d = xi - xj;
    let l = d.norm();
    let denominator = (1.0 + gamma) * (wi + wj) + alpha_tilde;
    if l == 0.0 || denominator == 0.0 {
        return (Vector::<D>::zeros(), Vector::<D>::zeros(), 0.0);
    }
    let n = d / l;
    let c = l - rest_length;
    // ∇C·(x − xⁿ): the constraint's change over the step so far, h·Ċ.
    let motion = n.dot(&((xi - xni) - (xj - xnj)));
    let residual = c + alpha_tilde * *lambda + gamma * motion;
    let delta_lambda = -residual / denominator;
    *lambda += delta_lambda;
    (n * (wi * delta_lambda), n * (wj * delta_lambda), residual)
}

/// The correction of one distance-constraint update at endpoint positions `xi`, `xj`:
/// the same arithmetic as [`project_distance`] (which applies it), for callers that
/// write the endpoints themselves. Returns `(Δxᵢ, −Δxⱼ, residual)` (xᵢ += the first,
/// xⱼ −= the second) and updates `lambda`; zero corrections when the constraint has no
/// direction or cannot move.
#[inline]
#[allow(clippy::too_many_arguments)]
fn distance_correction<const D: usize>(
    xi: &Vector<D>,
    xj: &Vector<D>,
    wi: f64,
    wj: f64,
    rest_length: f64,
    alpha_tilde: f64,
    lambda: &mut f64,
    s: f64,
) -> (Vector<D>, Vector<D>, f64) {
    let d = xi - xj;
    let l = d.norm();
    let denominator = wi + wj + alpha_tilde;
    if l == 0.0 || denominator == 0.0 {
        return (Vector::<D>::zeros(), Vector::<D>::zeros(), 0.0);
    }
    let c = l - rest_length;
    let residual = c + alpha_tilde * *lambda;
    let delta_lambda = s * (-c - alpha_tilde * *lambda) / denominator;
    let n = d / l;
    *lambda += delta_lambda;
    (n * (wi * delta_lambda), n * (wj * delta_lambda), residual)
}

/// A deterministic greedy colouring of a scene's springs (edges), computed once per
/// scene: springs are taken in index order and each gets the smallest colour that no
/// spring already coloured at either of its nodes has, so no two springs of one colour
/// share a node. The projections of one colour then touch disjoint nodes and commute:
/// a colour can be projected in parallel, with the result of any serial order. The
/// colouring depends on the scene only, never on the thread count. A rope gets two
/// colours (red–black), a cloth with shear springs about a dozen.
#[derive(Debug, Clone)]
pub(crate) struct SpringColouring {
    /// The springs in colour order (ascending index within a colour), copied so that a
    /// colour is a contiguous slice.
    pub(crate) springs: Vec<Spring>,
    /// Colour c is `springs[starts[c]..starts[c + 1]]`.
    pub(crate) starts: Vec<usize>,
}

impl SpringColouring {
    /// Colours the springs of `scene`.
    pub(crate) fn new<const D: usize>(scene: &Scene<D>) -> Self {
        let springs = scene.springs();
        // Colours already used at each node (a node's degree is small: a short list).
        let mut used: Vec<Vec<usize>> = vec![Vec::new(); scene.len()];
        let mut colour = vec![0usize; springs.len()];
        let mut count: Vec<usize> = Vec::new();
        for (k, s) in springs.iter().enumerate() {
            let c = (0..).find(|c| !used[s.i].contains(c) && !used[s.j].contains(c)).expect("a free colour exists");
            used[s.i].push(c);
            used[s.j].push(c);
            colour[k] = c;
            if c == count.len() {
                count.push(0);
            }
            count[c] += 1;
        }
        let mut starts = vec![0usize; count.len() + 1];
        for c in 0..count.len() {
            starts[c + 1] = starts[c] + count[c];
        }
        let mut fill = starts.clone();
        let mut index = vec![0usize; springs.len()];
        for (k, &c) in colour.iter().enumerate() {
            index[fill[c]] = k;
            fill[c] += 1;
        }
        Self { springs: index.iter().map(|&k| springs[k]).collect(), starts }
    }

    /// Number of colours.
    pub(crate) fn colours(&self) -> usize {
        self.starts.len() - 1
    }

    /// The range of colour `c` in `springs`.
    pub(crate) fn range(&self, c: usize) -> std::ops::Range<usize> {
        self.starts[c]..self.starts[c + 1]
    }
}

/// How PBD and XPBD order their Gauss–Seidel projections.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Order {
    /// Spring-index order, serial (the papers' and the study's order).
    Serial,
    /// Colour by colour (`SpringColouring`), each colour's springs in parallel when
    /// the colour is large; identical results on any number of threads.
    Coloured,
    /// Coloured for scenes with at least [`crate::parallel::PARALLEL_MIN_ITEMS`]
    /// springs, serial below (so the study's rope keeps its order and its numbers).
    Auto,
}

impl Order {
    /// Whether `scene` is projected colour by colour under this order.
    pub(crate) fn is_coloured<const D: usize>(self, scene: &Scene<D>) -> bool {
        match self {
            Order::Serial => false,
            Order::Coloured => true,
            Order::Auto => crate::parallel::is_large(scene.springs().len()),
        }
    }
}

/// A colour with at least this many springs is projected in parallel; smaller colours
/// (a cloth's corners, a small scene forced to `coloured`) run serially, with the same
/// result.
pub(crate) const PARALLEL_COLOUR_MIN: usize = 4096;

/// XPBD's damping in a [`coloured_sweep`]: the constraint damping γ per spring (colour
/// order) with the positions at the start of the (sub)step, and the scale of every inverse
/// mass (1/(1 + α·h) for Rayleigh mass damping, docs/damping.md "XPBD").
#[derive(Clone, Copy)]
pub(crate) struct SweepDamping<'a, const D: usize> {
    /// γ = α̃β̃/h per spring, in colour order (eq. 26).
    pub(crate) gamma: &'a [f64],
    /// xⁿ, the positions at the start of the (sub)step.
    pub(crate) xn: &'a [Vector<D>],
    /// Factor on every inverse mass.
    pub(crate) inverse_mass_scale: f64,
}

/// One coloured Gauss–Seidel sweep of distance constraints over `x` (XPBD eq. 17–18 /
/// PBD with α̃ = 0 and factor `s`): colour by colour, each colour's updates computed and
/// written in parallel when it has at least [`PARALLEL_COLOUR_MIN`] springs. `alpha_tilde`
/// and `lambda` are in colour order (`colouring.springs`). With `damping`, each update is
/// eq. 26's ([`project_distance_damped`]). Returns max |C + α̃λ| (damped: + γ∇C·(x − xⁿ))
/// before the updates (m): a maximum, so independent of the split.
pub(crate) fn coloured_sweep<const D: usize>(
    scene: &Scene<D>,
    colouring: &SpringColouring,
    x: &mut [Vector<D>],
    alpha_tilde: Option<&[f64]>,
    lambda: &mut [f64],
    s: f64,
    damping: Option<SweepDamping<'_, D>>,
) -> f64 {
    let mut residual = 0.0f64;
    for c in 0..colouring.colours() {
        let range = colouring.range(c);
        let springs = &colouring.springs[range.clone()];
        let lambda = &mut lambda[range.clone()];
        let alpha = |k: usize| alpha_tilde.map_or(0.0, |a| a[range.start + k]);
        if let Some(damping) = damping {
            residual = residual.max(damped_colour(scene, springs, x, lambda, range.start, &alpha, damping));
            continue;
        }
        if springs.len() >= PARALLEL_COLOUR_MIN {
            let shared = Disjoint::new(x);
            let r = crate::cpu::parallel(|t| {
                lambda
                    .par_iter_mut()
                    .enumerate()
                    .with_min_len(MIN_TASK_LEN)
                    .map_init(
                        || t.clock(),
                        |_, (k, lambda)| {
                            let sp = &springs[k];
                            let (wi, wj) = (scene.inverse_mass(sp.i), scene.inverse_mass(sp.j));
                            // SAFETY: the springs of one colour share no node (SpringColouring), so
                            // nodes sp.i and sp.j are read and written by this task only.
                            unsafe {
                                let (xi, xj) = (shared.get(sp.i), shared.get(sp.j));
                                let (dxi, dxj, r) =
                                    distance_correction(&xi, &xj, wi, wj, sp.rest_length, alpha(k), lambda, s);
                                shared.set(sp.i, xi + dxi);
                                shared.set(sp.j, xj - dxj);
                                r.abs()
                            }
                        },
                    )
                    .reduce(|| 0.0, f64::max)
            });
            residual = residual.max(r);
        } else {
            for (k, (sp, lambda)) in springs.iter().zip(lambda.iter_mut()).enumerate() {
                let (wi, wj) = (scene.inverse_mass(sp.i), scene.inverse_mass(sp.j));
                let (dxi, dxj, r) =
                    distance_correction(&x[sp.i], &x[sp.j], wi, wj, sp.rest_length, alpha(k), lambda, s);
                x[sp.i] += dxi;
                x[sp.j] -= dxj;
                residual = residual.max(r.abs());
            }
        }
    }
    residual
}

/// One colour of a damped [`coloured_sweep`] (`first` is the colour's offset in colour
/// order); returns the colour's largest |residual|.
fn damped_colour<const D: usize>(
    scene: &Scene<D>,
    springs: &[Spring],
    x: &mut [Vector<D>],
    lambda: &mut [f64],
    first: usize,
    alpha: &(dyn Fn(usize) -> f64 + Sync),
    damping: SweepDamping<'_, D>,
) -> f64 {
    let scale = damping.inverse_mass_scale;
    let update = |k: usize, sp: &Spring, xi: &Vector<D>, xj: &Vector<D>, lambda: &mut f64| {
        let (wi, wj) = (scene.inverse_mass(sp.i) * scale, scene.inverse_mass(sp.j) * scale);
        let (xni, xnj) = (&damping.xn[sp.i], &damping.xn[sp.j]);
        damped_distance_correction(xi, xj, xni, xnj, wi, wj, sp.rest_length, alpha(k), damping.gamma[first + k], lambda)
    };
    if springs.len() >= PARALLEL_COLOUR_MIN {
        let shared = Disjoint::new(x);
        return crate::cpu::parallel(|t| {
            lambda
                .par_iter_mut()
                .enumerate()
                .with_min_len(MIN_TASK_LEN)
                .map_init(
                    || t.clock(),
                    |_, (k, lambda)| {
                        let sp = &springs[k];
                        // SAFETY: the springs of one colour share no node (SpringColouring), so
                        // nodes sp.i and sp.j are read and written by this task only.
                        unsafe {
                            let (xi, xj) = (shared.get(sp.i), shared.get(sp.j));
                            let (dxi, dxj, r) = update(k, sp, &xi, &xj, lambda);
                            shared.set(sp.i, xi + dxi);
                            shared.set(sp.j, xj - dxj);
                            r.abs()
                        }
                    },
                )
                .reduce(|| 0.0, f64::max)
        });
    }
    let mut residual = 0.0f64;
    for (k, (sp, lambda)) in springs.iter().zip(lambda.iter_mut()).enumerate() {
        let (dxi, dxj, r) = update(k, sp, &x[sp.i], &x[sp.j], lambda);
        x[sp.i] += dxi;
        x[sp.j] -= dxj;
        residual = residual.max(r.abs());
    }
    residual
}
