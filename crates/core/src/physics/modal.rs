//! Linear modal analysis at the exact static equilibrium: the generalised symmetric
//! eigenproblem `K φ = ω² M φ` over the free coordinates (pinned nodes eliminated, as in
//! docs/STUDY.md §3), with K the exact Hessian of the elastic energy at the equilibrium
//! x_eq (gravity is linear in x and adds nothing to it) and M the diagonal lumped masses.
//! See docs/modal-damping.md for how the sweep uses the modes.
//!
//! Two solvers, which agree to round-off (tests below and tests/modal.rs):
//! - **dense** (small scenes, up to [`DENSE_MAX_DOFS`] free coordinates): M is diagonal,
//!   so its Cholesky factor is M^{1/2} and the problem reduces to the standard symmetric
//!   `A u = ω² u`, `A = M^{-1/2} K M^{-1/2}`, `φ = M^{-1/2} u`, solved by nalgebra's
//!   symmetric QR eigen-solver;
//! - **shift-invert Lanczos** (large scenes, the lowest modes only): the Lanczos
//!   iteration with full re-orthogonalisation on `B = M^{1/2} K^{-1} M^{1/2} = A^{-1}`,
//!   whose largest eigenvalues 1/ω² are the lowest modes' and converge first (Parlett,
//!   *The Symmetric Eigenvalue Problem*, 1998, ch. 13; Ericsson & Ruhe 1980 for shift-invert
//!   in structural dynamics), K⁻¹ applied by faer's sparse Cholesky of K (symbolic analysis
//!   and factorisation once). With pins, K is positive definite at a stable equilibrium.
//!
//! Modes are mass-normalised (φᵀMφ = 1), ω ascending, and each sign fixed so that its
//! largest-magnitude coordinate (the first within 1e-6 of the largest) is positive: deterministic.
//!
//! Without pins K has rigid-body modes (ω = 0) and shift-invert cannot factor K: the
//! analysis refuses such scenes, and any scene whose K is not positive definite at the
//! equilibrium (an unstable or neutrally stable one), with an error naming the cause.

use nalgebra::{DMatrix, SymmetricEigen};

use crate::error::Error;
use crate::model::scene::{Scene, Vector};
use crate::physics::blocks::BlockSlots;
use crate::physics::energy::spring_hessian;

/// Scenes with at most this many free coordinates are solved densely by [`Solver::Auto`].
pub const DENSE_MAX_DOFS: usize = 400;

/// Which eigen-solver [`modal_analysis`] uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Solver {
    /// Dense for at most [`DENSE_MAX_DOFS`] free coordinates, Lanczos above.
    #[default]
    Auto,
    /// Dense symmetric eigen-solve of M^{-1/2} K M^{-1/2} (every mode).
    Dense,
    /// Shift-invert Lanczos with a sparse Cholesky of K (the lowest modes).
    Lanczos,
}

/// One mode of vibration about the equilibrium.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode<const D: usize> {
    /// Angular frequency ω (rad/s).
    pub omega: f64,
    /// Mass-normalised shape φ (φᵀMφ = 1, unit m/√kg), one vector per node, zero at pins.
    pub shape: Vec<Vector<D>>,
}

impl<const D: usize> Mode<D> {
    /// The linear modal period 2π/ω (s).
    pub fn period(&self) -> f64 {
        std::f64::consts::TAU / self.omega
    }

    /// The modal coordinate q = φᵀ M (x − x_eq) (m·√kg) of positions `x`: the amplitude of
    /// this mode in the displacement from the equilibrium `x_eq`.
    pub fn coordinate(&self, scene: &Scene<D>, x: &[Vector<D>], x_eq: &[Vector<D>]) -> f64 {
        scene.free_nodes().iter().map(|&n| scene.mass(n) * self.shape[n].dot(&(x[n] - x_eq[n]))).sum()
    }
}

/// The lowest modes of a scene at an equilibrium.
#[derive(Debug, Clone, PartialEq)]
pub struct Modes<const D: usize> {
    /// The equilibrium the scene was linearised about (m).
    pub equilibrium: Vec<Vector<D>>,
    /// The modes, ω ascending.
    pub modes: Vec<Mode<D>>,
    /// The solver used (never [`Solver::Auto`]).
    pub solver: Solver,
}

/// The `count` lowest modes of `scene` linearised about `equilibrium` (its exact static
/// equilibrium, [`crate::physics::equilibrium::equilibrium`]); fewer if the scene has fewer free coordinates.
pub fn modal_analysis<const D: usize>(
    scene: &Scene<D>,
    equilibrium: &[Vector<D>],
    count: usize,
    solver: Solver,
) -> Result<Modes<D>, Error> {
    if equilibrium.len() != scene.len() {
        return Err(Error::parameter(
            "modal analysis equilibrium",
            format!("{} positions", equilibrium.len()),
            format!("expected one per node ({})", scene.len()),
        ));
    }
    if count == 0 {
        return Err(Error::parameter("modal analysis count", 0, "at least one mode is needed"));
    }
    let free = scene.free_nodes();
    if free.len() == scene.len() {
        return Err(Error::parameter(
            "modal analysis",
            "no pinned node",
            "a scene without pins has rigid-body modes (omega = 0) and no stiffness to factor: pin a node",
        ));
    }
    let n = free.len() * D;
    if n == 0 {
        return Err(Error::parameter("modal analysis", "no free node", "there is nothing to vibrate"));
    }
    let count = count.min(n);
    let solver = match solver {
        Solver::Auto if n <= DENSE_MAX_DOFS => Solver::Dense,
        Solver::Auto => Solver::Lanczos,
        s => s,
    };
    let inv_sqrt_m: Vec<f64> = (0..n).map(|r| 1.0 / scene.mass(free[r / D]).sqrt()).collect();
    let (lambdas, vectors) = match solver {
        Solver::Dense => dense(scene, equilibrium, &inv_sqrt_m, count)?,
        _ => lanczos(scene, equilibrium, &inv_sqrt_m, count)?,
    };
    let modes = lambdas
        .iter()
        .zip(vectors)
        .map(|(&lambda, u)| {
            // φ = M^{-1/2} u with ‖u‖ = 1, so φᵀMφ = 1.
            let mut phi: Vec<f64> = u.iter().zip(&inv_sqrt_m).map(|(a, b)| a * b).collect();
            // Symmetric scenes have modes with several equal largest coordinates: the first
            // within 1e-6 of the largest, so that round-off does not pick between them.
            let largest = phi.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let lead = phi.iter().position(|v| v.abs() >= (1.0 - 1e-6) * largest).unwrap_or(0);
            if phi[lead] < 0.0 {
                phi.iter_mut().for_each(|v| *v = -*v);
            }
            let mut shape = vec![Vector::<D>::zeros(); scene.len()];
            for (f, &node) in free.iter().enumerate() {
                shape[node] = Vector::<D>::from_column_slice(&phi[f * D..f * D + D]);
            }
            Mode { omega: lambda.sqrt(), shape }
        })
        .collect();
    Ok(Modes { equilibrium: equilibrium.to_vec(), modes, solver })
}

/// The damping ratio a linear damping C gives a mode, ζ = φᵀCφ/(2ω) for mass-normalised φ
/// (exact when C is diagonalised by the modes, as Rayleigh damping is; the diagonal,
/// "modal" projection otherwise — the usual light-damping approximation): for
/// C = α·M + β·K (Rayleigh, α in 1/s, β in s), φᵀMφ = 1 and φᵀKφ = ω² give
/// ζ = α/(2ω) + β·ω/2; `dashpots` is φᵀ C_dash φ (kg/s, [`dashpot_projection`]).
pub fn damping_ratio(omega: f64, rayleigh_mass: f64, rayleigh_stiffness: f64, dashpots: f64) -> f64 {
    rayleigh_mass / (2.0 * omega) + rayleigh_stiffness * omega / 2.0 + dashpots / (2.0 * omega)
}

/// φᵀ C_dash φ (kg/s) of axial dashpots about the equilibrium `x_eq`: the dashpot of
/// spring s (coefficient `c(s)`, N·s/m) resists the relative velocity along the spring,
/// C_s = c·[[n̂n̂ᵀ, −n̂n̂ᵀ], [−n̂n̂ᵀ, n̂n̂ᵀ]], n̂ its direction at x_eq, so it adds
/// c·((φᵢ − φⱼ)·n̂)².
pub fn dashpot_projection<const D: usize>(
    scene: &Scene<D>,
    mode: &Mode<D>,
    x_eq: &[Vector<D>],
    c: impl Fn(usize) -> f64,
) -> f64 {
    scene
        .springs()
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let d = x_eq[s.i] - x_eq[s.j];
            let l = d.norm();
            if l == 0.0 {
                return 0.0;
            }
            let along = (mode.shape[s.i] - mode.shape[s.j]).dot(&(d / l));
            c(k) * along * along
        })
        .sum()
}

/// The target damping ratio of `mode` in `scene` about `x_eq`: what the scene's own
/// (physical) damping — Rayleigh α, β ([`Scene::rayleigh`]) and every spring's axial
/// dashpot — gives it by [`damping_ratio`]; 0 for an undamped scene.
pub fn target_damping_ratio<const D: usize>(scene: &Scene<D>, mode: &Mode<D>, x_eq: &[Vector<D>]) -> f64 {
    let r = scene.rayleigh();
    let springs = scene.springs();
    damping_ratio(mode.omega, r.mass, r.stiffness, dashpot_projection(scene, mode, x_eq, |k| springs[k].damping))
}

/// The mass-proportional Rayleigh coefficient α = 2·ζ₁·ω₁ (1/s) that gives the lowest mode
/// of `scene` (about its exact equilibrium) the damping ratio `ratio` (the builder spec
/// `rope:damping_ratio=0.01`): ζᵢ = α/(2ωᵢ), so higher modes get less. ω₁ depends on the
/// stiffness, so α is computed for each scene as built.
pub fn rayleigh_mass_for_ratio<const D: usize>(scene: &Scene<D>, ratio: f64) -> Result<f64, Error> {
    if !(ratio.is_finite() && ratio >= 0.0) {
        return Err(Error::parameter("damping_ratio", ratio, "must be finite and >= 0"));
    }
    let x = crate::equilibrium(scene)?.positions;
    let omega = modal_analysis(scene, &x, 1, Solver::Auto)?.modes[0].omega;
    Ok(2.0 * ratio * omega)
}

/// The exact elastic Hessian K at `x` over the free coordinates, dense.
fn dense_stiffness<const D: usize>(scene: &Scene<D>, x: &[Vector<D>]) -> DMatrix<f64> {
    let n = scene.free_nodes().len() * D;
    let mut k = DMatrix::<f64>::zeros(n, n);
    for s in scene.springs() {
        let h = spring_hessian(s, &x[s.i], &x[s.j], false);
        let (fi, fj) = (scene.free_index(s.i), scene.free_index(s.j));
        for (p, q, sign) in [(fi, fi, 1.0), (fj, fj, 1.0), (fi, fj, -1.0), (fj, fi, -1.0)] {
            if let (Some(p), Some(q)) = (p, q) {
                for a in 0..D {
                    for b in 0..D {
                        k[(p * D + a, q * D + b)] += sign * h[(a, b)];
                    }
                }
            }
        }
    }
    k
}

/// A refusal of a K that is not positive definite at the equilibrium.
fn not_stable(detail: String) -> Error {
    Error::parameter(
        "modal analysis",
        detail,
        "the stiffness matrix at the equilibrium is not positive definite: the equilibrium is not stable (or has \
         zero-frequency modes) and has no vibration modes to measure",
    )
}

type Eigenpairs = (Vec<f64>, Vec<Vec<f64>>);

/// The `count` lowest eigenpairs (ω², unit-norm u) of A = M^{-1/2} K M^{-1/2}, dense.
fn dense<const D: usize>(
    scene: &Scene<D>,
    x: &[Vector<D>],
    inv_sqrt_m: &[f64],
    count: usize,
) -> Result<Eigenpairs, Error> {
    let n = inv_sqrt_m.len();
    let mut a = dense_stiffness(scene, x);
    for r in 0..n {
        for c in 0..n {
            a[(r, c)] *= inv_sqrt_m[r] * inv_sqrt_m[c];
        }
    }
    let eigen = SymmetricEigen::new(a);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&p, &q| eigen.eigenvalues[p].total_cmp(&eigen.eigenvalues[q]));
    let largest = eigen.eigenvalues.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let lowest = eigen.eigenvalues[order[0]];
    // Round-off of a dense solve is ~n·ε·λ_max; a smallest ω² below that is zero.
    if lowest.is_nan() || lowest <= 1e3 * n as f64 * f64::EPSILON * largest {
        return Err(not_stable(format!("lowest omega^2 = {lowest:.3e} 1/s^2 (largest {largest:.3e})")));
    }
    let lambdas = order[..count].iter().map(|&i| eigen.eigenvalues[i]).collect();
    let vectors = order[..count].iter().map(|&i| eigen.eigenvectors.column(i).iter().copied().collect()).collect();
    Ok((lambdas, vectors))
}

/// The `count` lowest eigenpairs of A by shift-invert Lanczos on B = A⁻¹ (module docs).
/// Krylov dimension m = max(2·count + 20, 40) to start, doubled (and the iteration
/// restarted) until every wanted Ritz pair has a residual ‖B u − μ u‖ ≤ 1e-11·μ₁; full
/// re-orthogonalisation (twice, classical Gram–Schmidt) keeps the basis orthonormal.
fn lanczos<const D: usize>(
    scene: &Scene<D>,
    x: &[Vector<D>],
    inv_sqrt_m: &[f64],
    count: usize,
) -> Result<Eigenpairs, Error> {
    let n = inv_sqrt_m.len();
    let free = scene.free_nodes();
    let (mut system, slots) = BlockSlots::build(scene, D, 1);
    let values = system.values_mut();
    values.fill(0.0);
    for (k, s) in scene.springs().iter().enumerate() {
        let h = spring_hessian(s, &x[s.i], &x[s.j], false);
        for end in [s.i, s.j] {
            if let Some(f) = scene.free_index(end) {
                slots.add_diagonal(values, f, |a, b| h[(a, b)]);
            }
        }
        slots.add_off_diagonal(values, k, |a, b| -h[(a, b)]);
    }
    system.factorize("modal analysis stiffness K").map_err(|_| not_stable("sparse Cholesky of K failed".into()))?;
    // B v = M^{1/2} K⁻¹ M^{1/2} v.
    let mut apply = |v: &[f64], out: &mut Vec<f64>| {
        out.clear();
        out.extend(v.iter().zip(inv_sqrt_m).map(|(a, s)| a / s));
        system.solve_in_place(out, 1);
        out.iter_mut().zip(inv_sqrt_m).for_each(|(a, s)| *a /= s);
    };
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
    let mut m = (2 * count + 20).max(40).min(n);
    loop {
        // Deterministic start overlapping every mode: slowly varying, no symmetry.
        let mut q: Vec<f64> =
            (0..n).map(|r| 1.0 + 0.5 * ((r + 1) as f64 * 0.7).sin() + (free[r / D] % 7) as f64 * 0.1).collect();
        let norm = dot(&q, &q).sqrt();
        q.iter_mut().for_each(|v| *v /= norm);
        let mut basis: Vec<Vec<f64>> = Vec::with_capacity(m + 1);
        let (mut alpha, mut beta) = (Vec::with_capacity(m), Vec::with_capacity(m));
        let mut w = Vec::with_capacity(n);
        basis.push(q);
        let mut last_beta = 0.0;
        for j in 0..m {
            apply(&basis[j], &mut w);
            let a = dot(&basis[j], &w);
            alpha.push(a);
            for _ in 0..2 {
                for b in &basis {
                    let c = dot(b, &w);
                    w.iter_mut().zip(b).for_each(|(p, q)| *p -= c * q);
                }
            }
            let b = dot(&w, &w).sqrt();
            last_beta = b;
            if j + 1 == m || b <= 1e-14 * alpha[0].abs() {
                break;
            }
            beta.push(b);
            basis.push(w.iter().map(|v| v / b).collect());
        }
        let k = alpha.len();
        let t = DMatrix::<f64>::from_fn(k, k, |r, c| match r.abs_diff(c) {
            0 => alpha[r],
            1 => beta[r.min(c)],
            _ => 0.0,
        });
        let eigen = SymmetricEigen::new(t);
        let mut order: Vec<usize> = (0..k).collect();
        order.sort_by(|&p, &q| eigen.eigenvalues[q].total_cmp(&eigen.eigenvalues[p]));
        let wanted = count.min(k);
        let mu1 = eigen.eigenvalues[order[0]];
        if mu1.is_nan() || mu1 <= 0.0 {
            return Err(not_stable(format!("largest eigenvalue of K^-1 = {mu1:.3e}")));
        }
        // Residual of Ritz pair i: |β_k · s_i[k − 1]| (zero when the space is invariant).
        let invariant = k < m || last_beta <= 1e-14 * alpha[0].abs();
        let converged = order[..wanted].iter().all(|&i| {
            let residual = if invariant { 0.0 } else { (last_beta * eigen.eigenvectors[(k - 1, i)]).abs() };
            residual <= 1e-11 * mu1
        });
        if converged && (wanted == count || k == n) {
            let mut lambdas = Vec::with_capacity(wanted);
            let mut vectors = Vec::with_capacity(wanted);
            for &i in &order[..wanted] {
                let s = eigen.eigenvectors.column(i);
                let mut u = vec![0.0; n];
                for (c, b) in basis.iter().take(k).enumerate() {
                    u.iter_mut().zip(b).for_each(|(p, q)| *p += s[c] * q);
                }
                let norm = dot(&u, &u).sqrt();
                u.iter_mut().for_each(|v| *v /= norm);
                let mu = eigen.eigenvalues[i];
                if mu.is_nan() || mu <= 0.0 {
                    return Err(not_stable(format!("eigenvalue of K^-1 = {mu:.3e}")));
                }
                lambdas.push(1.0 / mu);
                vectors.push(u);
            }
            return Ok((lambdas, vectors));
        }
        if m == n {
            return Err(Error::parameter(
                "modal analysis",
                format!("{count} modes"),
                format!("Lanczos did not converge within the full dimension {n}"),
            ));
        }
        m = (2 * m).min(n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Rope, equilibrium};

    /// Two free nodes of a 4-node rope in 1-D: a hand-derived answer. Three equal springs
    /// k along x, no gravity, nodes of mass m: K = k·[[2, −1], [−1, 2]] on the axial
    /// coordinates, so ω² = k/m and 3k/m; transverse stiffness is (1 − l₀/l)·k per spring,
    /// zero at rest length: a taut rope is stretched here so it has some.
    #[test]
    fn stretched_four_node_line_has_the_hand_derived_frequencies() {
        let rope = Rope { nodes: 4, span: Some(1.5), gravity: 0.0, ..Rope::with_nodes(4) };
        let scene: Scene<2> = rope.build().unwrap();
        let x = scene.initial_positions();
        let modes = modal_analysis(&scene, &x, 4, Solver::Dense).unwrap();
        let (k, m) = (1e3, 0.1);
        // Axial: k/m·{1, 3}; transverse: every spring l = 0.5, l₀ = 1/3, t = (1 − l₀/l)·k.
        let t = (1.0 - (1.0 / 3.0) / 0.5) * k;
        let mut want = [k / m, 3.0 * k / m, t / m, 3.0 * t / m];
        want.sort_by(f64::total_cmp);
        for (mode, w) in modes.modes.iter().zip(want) {
            assert!((mode.omega * mode.omega - w).abs() <= 1e-12 * w, "{} vs {w}", mode.omega.powi(2));
        }
    }

    #[test]
    fn lanczos_agrees_with_dense_and_modes_are_mass_normalised() {
        let scene: Scene<2> = Rope::with_nodes(40).build().unwrap();
        let x = equilibrium(&scene).unwrap().positions;
        let d = modal_analysis(&scene, &x, 6, Solver::Dense).unwrap();
        let l = modal_analysis(&scene, &x, 6, Solver::Lanczos).unwrap();
        for (a, b) in d.modes.iter().zip(&l.modes) {
            assert!((a.omega - b.omega).abs() <= 1e-10 * a.omega, "{} vs {}", a.omega, b.omega);
            let mass: f64 = (0..scene.len()).map(|n| scene.mass(n) * a.shape[n].norm_squared()).sum();
            assert!((mass - 1.0).abs() < 1e-12);
            let diff: f64 = a.shape.iter().zip(&b.shape).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max);
            assert!(diff < 1e-6, "shapes differ by {diff}");
        }
    }

    /// Rayleigh damping's modal ratio, and the dashpot projection against a hand-computed
    /// two-free-node case: on the stretched 4-node line every spring is along x, so a
    /// dashpot sees the axial part of φ only (transverse modes get nothing).
    #[test]
    fn damping_ratios_of_rayleigh_and_dashpots() {
        assert!((damping_ratio(10.0, 0.2, 0.0, 0.0) - 0.01).abs() < 1e-15);
        assert!((damping_ratio(10.0, 0.0, 0.002, 0.0) - 0.01).abs() < 1e-15);
        let rope = Rope { nodes: 4, span: Some(1.5), gravity: 0.0, ..Rope::with_nodes(4) };
        let scene: Scene<2> = rope.build().unwrap();
        let x = scene.initial_positions();
        let modes = modal_analysis(&scene, &x, 4, Solver::Dense).unwrap();
        let c = 0.5;
        for mode in &modes.modes {
            let axial = mode.shape.iter().any(|p| p[0].abs() > 1e-9);
            let got = dashpot_projection(&scene, mode, &x, |_| c);
            // Axial modes of the 2 free nodes: φ = (1, ±1)/√(2m) on x; the dashpots are
            // c·[[2, −1], [−1, 2]] there, like K/k: φᵀCφ = c·(2 ∓ 1)/m.
            let (p1, p2) = (mode.shape[1][0], mode.shape[2][0]);
            let want = c * (p1 * p1 + (p1 - p2).powi(2) + p2 * p2);
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
            if axial {
                let m = 0.1;
                let expected = if p1 * p2 > 0.0 { c / m } else { 3.0 * c / m };
                assert!((got - expected).abs() < 1e-9 * expected, "{got} vs {expected}");
            } else {
                assert!(got.abs() < 1e-20, "{got}");
            }
        }
    }

    #[test]
    fn refuses_scenes_without_pins_and_unstable_equilibria() {
        let rope = Rope { pinned: vec![], gravity: 0.0, ..Rope::default() };
        let scene: Scene<2> = rope.build().unwrap();
        let e = modal_analysis(&scene, &scene.initial_positions(), 1, Solver::Auto).unwrap_err();
        assert!(e.to_string().contains("rigid-body"), "{e}");
        // Straight at rest length without gravity: no transverse stiffness, ω = 0.
        let rope = Rope { gravity: 0.0, ..Rope::default() };
        let scene: Scene<2> = rope.build().unwrap();
        for solver in [Solver::Dense, Solver::Lanczos] {
            let e = modal_analysis(&scene, &scene.initial_positions(), 1, solver).unwrap_err();
            assert!(e.to_string().contains("not positive definite"), "{e}");
        }
    }
}
