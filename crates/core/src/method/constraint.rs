//! The distance-constraint projection shared by PBD and XPBD.

use crate::scene::Vector;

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
