//! The highest angular frequency of a scene, ω_max = √λ_max(M⁻¹K), which bounds the
//! explicit time step (dt < 2/ω_max for symplectic Euler) and sets the reference
//! integrator's internal step.

use crate::model::scene::{Scene, Vector};
use crate::physics::energy::spring_hessian;

/// ω_max (rad/s) of the linearisation about positions `x`, by power iteration on the
/// symmetric M^{-1/2}·K·M^{-1/2} over the free coordinates (K: the spring Hessian,
/// PSD-projected). Deterministic start vector; stops when the Rayleigh quotient changes
/// by less than 1e-13 relative, or after 100 000 iterations.
pub fn max_angular_frequency<const D: usize>(scene: &Scene<D>, x: &[Vector<D>]) -> f64 {
    let n = scene.len();
    let blocks: Vec<_> = scene.springs().iter().map(|s| spring_hessian(s, &x[s.i], &x[s.j], true)).collect();
    let inv_sqrt_m: Vec<f64> =
        (0..n).map(|i| if scene.is_pinned(i) { 0.0 } else { 1.0 / scene.mass(i).sqrt() }).collect();
    // Alternating, slowly varying start: overlaps every mode of a chain.
    let mut u: Vec<Vector<D>> = (0..n)
        .map(|i| {
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            Vector::<D>::from_fn(
                |a, _| if scene.is_pinned(i) { 0.0 } else { sign * (1.0 + 0.1 * ((i * D + a) as f64).sin()) },
            )
        })
        .collect();
    let mut w = vec![Vector::<D>::zeros(); n];
    let mut lambda = 0.0;
    for _ in 0..100_000 {
        let norm = u.iter().map(|v| v.norm_squared()).sum::<f64>().sqrt();
        if norm == 0.0 {
            return 0.0;
        }
        u.iter_mut().for_each(|v| *v /= norm);
        w.fill(Vector::<D>::zeros());
        for (s, h) in scene.springs().iter().zip(&blocks) {
            let d = u[s.i] * inv_sqrt_m[s.i] - u[s.j] * inv_sqrt_m[s.j];
            let f = h * d;
            w[s.i] += f * inv_sqrt_m[s.i];
            w[s.j] -= f * inv_sqrt_m[s.j];
        }
        let next: f64 = u.iter().zip(&w).map(|(a, b)| a.dot(b)).sum();
        std::mem::swap(&mut u, &mut w);
        if (next - lambda).abs() <= 1e-13 * next.abs() {
            lambda = next;
            break;
        }
        lambda = next;
    }
    lambda.max(0.0).sqrt()
}
