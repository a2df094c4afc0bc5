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
/// of the step `xni`, `xnj`), returned as `(Δxᵢ, −Δxⱼ, residual)` (xᵢ += the first, xⱼ −=
/// the second) for callers that write the endpoints themselves; updates `lambda`.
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

/// The springs of the undamped coloured sweep in colour order ([`coloured_sweep`] is the
/// damped one), with everything that does not change during a step hoisted out of the
/// sweep: the end indices side by side, the rest length, α̃, s/(wᵢ + wⱼ + α̃) and the
/// inverse masses. Each update then costs one square root and one division (eq. 18
/// rearranged: Δλ = (l₀ − l − α̃λ)·s/(wᵢ + wⱼ + α̃),
/// Δxᵢ = +wᵢ·Δλ·(xᵢ − xⱼ)/l, Δxⱼ = −wⱼ·Δλ·(xᵢ − xⱼ)/l), where [`project_distance`]
/// divides four times (by the denominator and by l per coordinate). The same update up to
/// rounding; the serial sweep — the study's rope, whose bits the baseline fixes — keeps
/// its own arithmetic. docs/performance.md, "Limits".
pub(crate) struct ColouredSprings {
    /// Colour c is `starts[c]..starts[c + 1]`.
    starts: Vec<usize>,
    ends: Vec<(u32, u32)>,
    rest: Vec<f64>,
    alpha: Vec<f64>,
    /// s/(wᵢ + wⱼ + α̃); 0 for a spring that cannot move (both ends pinned, α̃ = 0).
    coefficient: Vec<f64>,
    /// Whether wᵢ + wⱼ + α̃ = 0: no update and no residual, as in [`project_distance`].
    fixed: Vec<bool>,
    weights: Vec<(f64, f64)>,
    /// Whether any α̃ is non-zero (XPBD); without, the sweep neither reads nor writes λ
    /// (PBD: α̃λ = 0 whatever λ).
    compliant: bool,
}

impl ColouredSprings {
    /// The table of `colouring` on `scene`: α̃ per spring in colour order (None: 0, PBD)
    /// and the stiffness factor `s` (XPBD: 1).
    pub(crate) fn new<const D: usize>(
        scene: &Scene<D>,
        colouring: &SpringColouring,
        alpha_tilde: Option<&[f64]>,
        s: f64,
    ) -> Self {
        let springs = &colouring.springs;
        let alpha: Vec<f64> = (0..springs.len()).map(|k| alpha_tilde.map_or(0.0, |a| a[k])).collect();
        let weights: Vec<(f64, f64)> =
            springs.iter().map(|sp| (scene.inverse_mass(sp.i), scene.inverse_mass(sp.j))).collect();
        let denominators: Vec<f64> = weights.iter().zip(&alpha).map(|(&(wi, wj), a)| wi + wj + a).collect();
        let fixed = denominators.iter().map(|&d| d == 0.0).collect();
        let coefficient = denominators.iter().map(|&d| if d == 0.0 { 0.0 } else { s / d }).collect();
        // u32 halves the table's index traffic; a scene this large is refused long before
        // (its memory estimate), and a silent wrap would break the colouring's safety.
        let index = |n: usize| u32::try_from(n).expect("node index fits in u32");
        Self {
            compliant: alpha.iter().any(|&a| a != 0.0),
            fixed,
            starts: colouring.starts.clone(),
            ends: springs.iter().map(|sp| (index(sp.i), index(sp.j))).collect(),
            rest: springs.iter().map(|sp| sp.rest_length).collect(),
            alpha,
            coefficient,
            weights,
        }
    }

    /// One sweep over `x` (`lambda` in colour order), colour by colour, a colour's
    /// springs in parallel when it has at least [`PARALLEL_COLOUR_MIN`]: identical
    /// results on any number of threads. Returns max |C + α̃λ| before the updates (m) if
    /// `measure`, else 0 without taking it: a step reports its last sweep's, and the
    /// maximum is a dependency chain through every spring of a sweep (the positions are
    /// the same either way).
    pub(crate) fn sweep<const D: usize>(&self, x: &mut [Vector<D>], lambda: &mut [f64], measure: bool) -> f64 {
        match (self.compliant, measure) {
            (true, true) => self.sweep_with::<D, true, true>(x, lambda),
            (true, false) => self.sweep_with::<D, true, false>(x, lambda),
            (false, true) => self.sweep_with::<D, false, true>(x, lambda),
            (false, false) => self.sweep_with::<D, false, false>(x, lambda),
        }
    }

    /// [`ColouredSprings::sweep`], with or without the α̃λ terms (`COMPLIANT`) and the
    /// residual (`MEASURE`).
    fn sweep_with<const D: usize, const COMPLIANT: bool, const MEASURE: bool>(
        &self,
        x: &mut [Vector<D>],
        lambda: &mut [f64],
    ) -> f64 {
        assert_eq!(lambda.len(), self.ends.len());
        let shared = Disjoint::new(x);
        let mut residual = 0.0f64;
        for c in 0..self.starts.len() - 1 {
            let (start, end) = (self.starts[c], self.starts[c + 1]);
            let lambda = &mut lambda[start..end];
            let r = if end - start >= PARALLEL_COLOUR_MIN {
                crate::cpu::parallel(|t| {
                    lambda
                        .par_chunks_mut(MIN_TASK_LEN)
                        .enumerate()
                        .map_init(
                            || t.clock(),
                            |_, (n, chunk)| {
                                // SAFETY: the springs of one colour share no node.
                                unsafe {
                                    self.project::<D, COMPLIANT, MEASURE>(&shared, chunk, start + n * MIN_TASK_LEN)
                                }
                            },
                        )
                        .reduce(|| 0.0, f64::max)
                })
            } else {
                // SAFETY: one task.
                unsafe { self.project::<D, COMPLIANT, MEASURE>(&shared, lambda, start) }
            };
            residual = residual.max(r);
        }
        residual
    }

    /// The updates of springs `first..first + lambda.len()` (one colour's); returns their
    /// largest |C + α̃λ| before the update.
    ///
    /// # Safety
    /// No other task may read or write these springs' nodes meanwhile.
    #[inline]
    unsafe fn project<const D: usize, const COMPLIANT: bool, const MEASURE: bool>(
        &self,
        x: &Disjoint<'_, Vector<D>>,
        lambda: &mut [f64],
        first: usize,
    ) -> f64 {
        let k = first..first + lambda.len();
        let (ends, rest, alpha) = (&self.ends[k.clone()], &self.rest[k.clone()], &self.alpha[k.clone()]);
        let (coefficient, weights, fixed) = (&self.coefficient[k.clone()], &self.weights[k.clone()], &self.fixed[k]);
        let mut residual = 0.0f64;
        for (n, lambda) in lambda.iter_mut().enumerate() {
            let (i, j) = (ends[n].0 as usize, ends[n].1 as usize);
            // SAFETY: the caller's (`get` checks the bounds).
            let (xi, xj) = unsafe { (x.get(i), x.get(j)) };
            let d = xi - xj;
            let l = d.norm();
            if l == 0.0 || fixed[n] {
                // No direction, or nothing can move: no update, as in `project_distance`.
                continue;
            }
            let stretch = l - rest[n];
            let delta = if COMPLIANT {
                if MEASURE {
                    residual = residual.max((stretch + alpha[n] * *lambda).abs());
                }
                let delta = (-stretch - alpha[n] * *lambda) * coefficient[n];
                *lambda += delta;
                delta
            } else {
                if MEASURE {
                    residual = residual.max(stretch.abs());
                }
                -stretch * coefficient[n]
            };
            let f = delta / l;
            let (wi, wj) = weights[n];
            // SAFETY: as above.
            unsafe {
                x.set(i, xi + d * (f * wi));
                x.set(j, xj - d * (f * wj));
            }
        }
        residual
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

/// One coloured Gauss–Seidel sweep of damped distance constraints over `x` (XPBD eq. 26,
/// [`project_distance_damped`]): colour by colour, each colour's updates computed and
/// written in parallel when it has at least [`PARALLEL_COLOUR_MIN`] springs.
/// `alpha_tilde` and `lambda` are in colour order (`colouring.springs`). Returns
/// max |C + α̃λ + γ∇C·(x − xⁿ)| before the updates (m): a maximum, so independent of the
/// split. (The undamped sweep is [`ColouredSprings::sweep`].)
pub(crate) fn coloured_sweep<const D: usize>(
    scene: &Scene<D>,
    colouring: &SpringColouring,
    x: &mut [Vector<D>],
    alpha_tilde: &[f64],
    lambda: &mut [f64],
    damping: SweepDamping<'_, D>,
) -> f64 {
    let mut residual = 0.0f64;
    for c in 0..colouring.colours() {
        let range = colouring.range(c);
        let springs = &colouring.springs[range.clone()];
        let lambda = &mut lambda[range.clone()];
        let alpha = |k: usize| alpha_tilde[range.start + k];
        residual = residual.max(damped_colour(scene, springs, x, lambda, range.start, &alpha, damping));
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The hoisted sweep does [`project_distance`]'s updates, colour by colour, up to
    /// rounding: PBD (s = 0.9) and XPBD (α̃ > 0, λ carried over two sweeps) on a perturbed
    /// cloth with a spring of zero length (no update, residual 0) and one between two
    /// pinned nodes (no motion; PBD: no update, residual 0).
    #[test]
    fn the_hoisted_sweep_is_project_distances_update() {
        let cloth = crate::Cloth { nx: 6, ny: 5, ..Default::default() }.build().unwrap();
        let mut springs = cloth.springs().to_vec();
        let pinned: Vec<usize> = (0..cloth.len()).filter(|&n| cloth.is_pinned(n)).collect();
        springs.push(Spring { i: pinned[0], j: pinned[1], ..springs[0] });
        let scene = Scene::new(cloth.nodes().to_vec(), springs, cloth.gravity()).unwrap();
        let colouring = SpringColouring::new(&scene);
        let m = scene.springs().len();
        let x0: Vec<Vector<3>> = scene
            .nodes()
            .iter()
            .enumerate()
            .map(|(n, p)| p.position + Vector::<3>::new(0.0, -0.01 * (n as f64).sin(), 0.003 * (n as f64).cos()))
            .collect::<Vec<_>>();
        // A spring of zero length (both its nodes free) in the first colour, so that no
        // other update moves its nodes before its own.
        let zero = colouring.springs[colouring.range(0)]
            .iter()
            .find(|s| !scene.is_pinned(s.i) && !scene.is_pinned(s.j))
            .unwrap();
        let mut x0 = x0;
        x0[zero.j] = x0[zero.i];
        for (alpha, s) in [(None, 0.9), (Some(1e-3), 1.0)] {
            let alpha_tilde: Vec<f64> =
                (0..m).map(|k| alpha.map_or(0.0, |a| a * (1.0 + k as f64 / m as f64))).collect();
            let table = ColouredSprings::new(&scene, &colouring, alpha.map(|_| alpha_tilde.as_slice()), s);
            let (mut fast, mut plain, mut unmeasured) = (x0.clone(), x0.clone(), x0.clone());
            let (mut lf, mut lp, mut lu) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
            for sweep in 0..2 {
                let rf = table.sweep(&mut fast, &mut lf, true);
                // Unmeasured but the last: the same positions and multipliers to the bit,
                // and the last sweep's residual.
                let ru = table.sweep(&mut unmeasured, &mut lu, sweep == 1);
                assert_eq!(ru.to_bits(), if sweep == 1 { rf.to_bits() } else { 0 }, "sweep {sweep}");
                assert!(unmeasured == fast && lu == lf, "sweep {sweep}");
                let mut rp = 0.0f64;
                for (k, sp) in colouring.springs.iter().enumerate() {
                    let (wi, wj) = (scene.inverse_mass(sp.i), scene.inverse_mass(sp.j));
                    let r =
                        project_distance(&mut plain, sp.i, sp.j, wi, wj, sp.rest_length, alpha_tilde[k], &mut lp[k], s);
                    rp = rp.max(r.abs());
                }
                assert!((rf - rp).abs() <= 1e-14 * rp.max(1e-3), "residual {rf} against {rp}");
            }
            assert_ne!(fast, x0);
            for (a, b) in fast.iter().zip(&plain) {
                assert!((a - b).norm() <= 1e-14, "{a} against {b}");
            }
            if alpha.is_some() {
                assert!(lf.iter().zip(&lp).all(|(a, b)| (a - b).abs() <= 1e-12 * b.abs().max(1e-9)));
            }
        }
    }
}
