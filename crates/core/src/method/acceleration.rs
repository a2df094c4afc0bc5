//! Acceleration of the fixed-point iterations of the local/global methods (fast
//! mass-spring, ADMM ⊇ PD) and of vertex block descent.
//!
//! Both accelerators work on a packed state vector `q` (the free nodes' coordinates, and for
//! ADMM the scaled duals ū too) that a method copies in and out around its plain iteration
//! `q̂ = F(q)`; they allocate only when built.
//!
//! - Chebyshev semi-iteration (Wang 2015, "A Chebyshev Semi-Iterative Approach for
//!   Accelerating Projective and Position-based Dynamics", Alg. 1):
//!   `q⁽ᵏ⁺¹⁾ = ωₖ₊₁(γ(q̂⁽ᵏ⁺¹⁾ − q⁽ᵏ⁾) + q⁽ᵏ⁾ − q⁽ᵏ⁻¹⁾) + q⁽ᵏ⁻¹⁾` with `ωₖ₊₁ = 1` for `k < S`
//!   (the delayed start), `ω_{S+1} = 2/(2 − ρ²)`, `ωₖ₊₁ = 4/(4 − ρ²ωₖ)` after. ρ is the
//!   spectral radius of the plain iteration, estimated from the scene by
//!   [`estimate_spectral_radius`] when not given.
//! - Anderson acceleration (Peng, Deng, Zhang, Liu 2018, "Anderson Acceleration for Geometry
//!   Optimization and Physics Simulation", eq. 3–4, type II): with fₖ = F(qₖ) − qₖ and the
//!   last m differences ΔF, ΔG of fₖ and gₖ = F(qₖ), `θ = argmin ‖fₖ − ΔF θ‖` and
//!   `qₖ₊₁ = gₖ − ΔG θ`; each method guards the candidate (energy for fast mass-spring,
//!   residual for ADMM, see their docs) and falls back to gₖ.

use serde::{Deserialize, Serialize};

use super::options::method_config;
use crate::error::Error;
use crate::model::scene::{Scene, Vector};

/// Which acceleration a method applies to its iterations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Acceleration {
    /// The plain iteration (the papers' and the study's).
    #[default]
    None,
    /// Chebyshev semi-iterative extrapolation (Wang 2015).
    Chebyshev,
    /// Anderson acceleration with a safeguard (Peng et al. 2018).
    Anderson,
}

/// Iterations of the plain method used to estimate ρ.
const ESTIMATE_ITERATIONS: usize = 200;

/// Estimates the spectral radius ρ of a plain fixed-point iteration from its increments
/// Δₖ = qᵏ⁺¹ − qᵏ (a power iteration on the error; Wang 2015 tunes ρ the same way, from the
/// observed convergence): up to 200 iterations of `iterate` from `q`, stopped once ‖Δ‖ has
/// fallen 7 decades below the first increment or to round-off (1e-14 ‖q‖), ρ is the
/// geometric mean of the last (up to 10) ratios, (‖Δₖ‖/‖Δₖ₋w‖)^(1/w), which smooths the
/// oscillation of single ratios (ADMM's iteration matrix is not symmetric). Clamped to
/// [0, 0.9999] (ρ ≥ 1 would make ω diverge). Depends only on norms, so zero coordinates
/// (a planar scene in 3-D) do not change it.
pub fn estimate_spectral_radius(q: &mut [f64], mut iterate: impl FnMut(&mut [f64])) -> f64 {
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut previous = q.to_vec();
    let floor = 1e-14 * norm(q);
    let mut increments: Vec<f64> = Vec::new();
    for _ in 0..ESTIMATE_ITERATIONS {
        iterate(q);
        let increment = q.iter().zip(&previous).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
        previous.copy_from_slice(q);
        let first = increments.first().copied().unwrap_or(increment);
        if !increment.is_finite() || increment <= floor || increment <= 1e-7 * first {
            break;
        }
        increments.push(increment);
    }
    let n = increments.len();
    if n < 2 {
        return 0.0;
    }
    let w = (n - 1).min(10);
    let rho = (increments[n - 1] / increments[n - 1 - w]).powf(1.0 / w as f64);
    if rho.is_finite() { rho.clamp(0.0, 0.9999) } else { 0.0 }
}

method_config! {
    /// Chebyshev's tuning (Wang 2015), shared by every method with `acceleration =
    /// chebyshev` (fast mass-spring, ADMM-PD, VBD).
    pub struct ChebyshevConfig {
        chebyshev_rho: f64 = "0", "1",
            "Chebyshev spectral radius in [0, 1); 0 estimates it from the scene's first step";
        /// Values below 1 under-relax the extrapolation (Wang 2015 §4).
        chebyshev_gamma: f64 = "1", "1", "Chebyshev under-relaxation in (0, 1]";
        /// Wang 2015's S; the VBD paper's Alg. 1 starts at the second sweep (1).
        chebyshev_delay: usize = "10", "1", "plain iterations before Chebyshev starts (Wang's S)";
    }
}

impl ChebyshevConfig {
    /// Checks ρ ∈ [0, 1) (given only with `acceleration = chebyshev`) and γ ∈ (0, 1].
    pub(crate) fn check(&self, method: &str, acceleration: Acceleration) -> Result<(), Error> {
        check_rho(method, self.chebyshev_rho)?;
        check_rho_needs_chebyshev(method, acceleration, self.chebyshev_rho)?;
        check_gamma(method, self.chebyshev_gamma)?;
        Ok(())
    }
}

method_config! {
    /// Anderson's window (Peng et al. 2018), shared by the methods with `acceleration =
    /// anderson` (fast mass-spring, ADMM-PD).
    pub struct AndersonConfig {
        anderson_window: usize = "5", "1", "Anderson history m (differences kept)";
    }
}

impl AndersonConfig {
    /// Checks a window of at least one difference.
    pub(crate) fn check(&self, method: &str) -> Result<(), Error> {
        super::at_least_one(method, "anderson_window", self.anderson_window).map(|_| ())
    }
}

/// Checks a Chebyshev ρ option: 0 (estimate) or in (0, 1).
pub(crate) fn check_rho(method: &str, rho: f64) -> Result<f64, Error> {
    if rho.is_finite() && (0.0..1.0).contains(&rho) {
        Ok(rho)
    } else {
        Err(Error::MethodOption {
            method: method.to_string(),
            message: format!("chebyshev_rho = {rho}: must be in [0, 1) (0: estimated from the scene)"),
        })
    }
}

/// Refuses a ρ given without `acceleration = chebyshev` (it would be silently ignored).
pub(crate) fn check_rho_needs_chebyshev(method: &str, acceleration: Acceleration, rho: f64) -> Result<(), Error> {
    if acceleration != Acceleration::Chebyshev && rho > 0.0 {
        return Err(Error::MethodOption {
            method: method.to_string(),
            message: format!("chebyshev_rho = {rho} needs acceleration = chebyshev"),
        });
    }
    Ok(())
}

/// Checks a Chebyshev under-relaxation γ option: in (0, 1].
pub(crate) fn check_gamma(method: &str, gamma: f64) -> Result<f64, Error> {
    if gamma.is_finite() && gamma > 0.0 && gamma <= 1.0 {
        Ok(gamma)
    } else {
        Err(Error::MethodOption {
            method: method.to_string(),
            message: format!("chebyshev_gamma = {gamma}: must be in (0, 1]"),
        })
    }
}

/// Copies the free nodes' coordinates of `x` into `q[offset..]` (node by node).
pub(crate) fn pack_free<const D: usize>(scene: &Scene<D>, x: &[Vector<D>], q: &mut [f64], offset: usize) {
    for (f, &n) in scene.free_nodes().iter().enumerate() {
        q[offset + f * D..offset + (f + 1) * D].copy_from_slice(x[n].as_slice());
    }
}

/// The inverse of [`pack_free`]; pinned entries of `x` are left untouched.
pub(crate) fn unpack_free<const D: usize>(scene: &Scene<D>, q: &[f64], offset: usize, x: &mut [Vector<D>]) {
    for (f, &n) in scene.free_nodes().iter().enumerate() {
        x[n].as_mut_slice().copy_from_slice(&q[offset + f * D..offset + (f + 1) * D]);
    }
}

/// Copies per-spring vectors into `q[offset..]`.
pub(crate) fn pack_all<const D: usize>(v: &[Vector<D>], q: &mut [f64], offset: usize) {
    for (k, x) in v.iter().enumerate() {
        q[offset + k * D..offset + (k + 1) * D].copy_from_slice(x.as_slice());
    }
}

/// The inverse of [`pack_all`].
pub(crate) fn unpack_all<const D: usize>(q: &[f64], offset: usize, v: &mut [Vector<D>]) {
    for (k, x) in v.iter_mut().enumerate() {
        x.as_mut_slice().copy_from_slice(&q[offset + k * D..offset + (k + 1) * D]);
    }
}

/// The accelerator a method (fast mass-spring, ADMM, VBD) holds for its configured [`Acceleration`].
pub(crate) enum Accelerator {
    /// Plain iterations.
    None,
    /// Chebyshev extrapolation.
    Chebyshev(Chebyshev),
    /// Anderson acceleration.
    Anderson(Anderson),
}

impl Accelerator {
    /// Bytes [`Accelerator::new`] allocates for states of `len` numbers: Chebyshev's two
    /// iterates; Anderson's `window` differences of g and f, its normal equations and
    /// their solution (doubles), as a method's resource estimate (see
    /// [`super::Resources`]).
    pub(crate) fn buffer_bytes(acceleration: Acceleration, window: usize, len: usize) -> f64 {
        let (m, len) = (window as f64, len as f64);
        8.0 * match acceleration {
            Acceleration::None => 0.0,
            Acceleration::Chebyshev => 2.0 * len,
            Acceleration::Anderson => 2.0 * m * len + m * m + 3.0 * m + 4.0 * len,
        }
    }

    /// The accelerator for states of `len` numbers: Chebyshev with `chebyshev`'s ρ (or,
    /// when 0, the value `estimate` returns), under-relaxation and delay; Anderson with
    /// `window` differences.
    pub(crate) fn new(
        acceleration: Acceleration,
        chebyshev: &ChebyshevConfig,
        window: usize,
        len: usize,
        estimate: impl FnOnce() -> f64,
    ) -> Self {
        match acceleration {
            Acceleration::None => Accelerator::None,
            Acceleration::Anderson => Accelerator::Anderson(Anderson::new(window, len)),
            Acceleration::Chebyshev => {
                let c = chebyshev;
                let rho = if c.chebyshev_rho > 0.0 { c.chebyshev_rho } else { estimate() };
                Accelerator::Chebyshev(Chebyshev::new(rho, c.chebyshev_gamma, c.chebyshev_delay, len))
            }
        }
    }

    /// The Chebyshev ρ in use (None without Chebyshev acceleration).
    pub(crate) fn chebyshev_rho(&self) -> Option<f64> {
        match self {
            Accelerator::Chebyshev(c) => Some(c.rho()),
            _ => None,
        }
    }
}

/// Wang 2015's Chebyshev extrapolation over whole iterations.
pub(crate) struct Chebyshev {
    rho2: f64,
    gamma: f64,
    delay: usize,
    omega: f64,
    /// q⁽ᵏ⁻¹⁾.
    older: Vec<f64>,
    /// q⁽ᵏ⁾.
    old: Vec<f64>,
}

impl Chebyshev {
    /// An extrapolation with spectral radius `rho`, under-relaxation `gamma` and delayed
    /// start `delay` iterations, for states of `len` numbers.
    pub(crate) fn new(rho: f64, gamma: f64, delay: usize, len: usize) -> Self {
        Self { rho2: rho * rho, gamma, delay, omega: 1.0, older: vec![0.0; len], old: vec![0.0; len] }
    }

    /// The spectral radius ρ in use.
    pub(crate) fn rho(&self) -> f64 {
        self.rho2.sqrt()
    }

    /// Starts a time step at q⁽⁰⁾.
    pub(crate) fn start(&mut self, q0: &[f64]) {
        self.old.copy_from_slice(q0);
        self.older.copy_from_slice(q0);
        self.omega = 1.0;
    }

    /// Turns the plain iterate q̂⁽ᵏ⁺¹⁾ (in `q`) of iteration `k` (from 0) into q⁽ᵏ⁺¹⁾.
    pub(crate) fn apply(&mut self, k: usize, q: &mut [f64]) {
        self.omega = match k.cmp(&self.delay) {
            std::cmp::Ordering::Less => 1.0,
            std::cmp::Ordering::Equal => 2.0 / (2.0 - self.rho2),
            std::cmp::Ordering::Greater => 4.0 / (4.0 - self.rho2 * self.omega),
        };
        for ((qi, old), older) in q.iter_mut().zip(self.old.iter_mut()).zip(self.older.iter_mut()) {
            let next = self.omega * (self.gamma * (*qi - *old) + *old - *older) + *older;
            *older = *old;
            *old = next;
            *qi = next;
        }
    }
}

/// Type-II Anderson acceleration with a window of m past differences.
pub(crate) struct Anderson {
    window: usize,
    len: usize,
    /// ΔG columns, `window` × `len` (a ring).
    dg: Vec<f64>,
    /// ΔF columns.
    df: Vec<f64>,
    /// g and f of the previous call.
    g_last: Vec<f64>,
    f_last: Vec<f64>,
    has_last: bool,
    columns: usize,
    next_column: usize,
    /// The m × m normal equations and their right-hand side / solution.
    normal: Vec<f64>,
    theta: Vec<f64>,
}

impl Anderson {
    /// An accelerator keeping `window` ≥ 1 differences of states of `len` numbers.
    pub(crate) fn new(window: usize, len: usize) -> Self {
        Self {
            window,
            len,
            dg: vec![0.0; window * len],
            df: vec![0.0; window * len],
            g_last: vec![0.0; len],
            f_last: vec![0.0; len],
            has_last: false,
            columns: 0,
            next_column: 0,
            normal: vec![0.0; window * window],
            theta: vec![0.0; window],
        }
    }

    /// Forgets the history (at the start of a step, or after a rejected candidate).
    pub(crate) fn reset(&mut self) {
        self.has_last = false;
        self.columns = 0;
        self.next_column = 0;
    }

    /// Records the pair (q, g = F(q)) and writes the Anderson candidate into `out`.
    /// Returns false, with `out` = g, while there is no history or when the least-squares
    /// problem is numerically singular.
    pub(crate) fn candidate(&mut self, q: &[f64], g: &[f64], out: &mut [f64]) -> bool {
        let len = self.len;
        if self.has_last {
            let c = self.next_column * len;
            for i in 0..len {
                let f = g[i] - q[i];
                self.dg[c + i] = g[i] - self.g_last[i];
                self.df[c + i] = f - self.f_last[i];
            }
            self.next_column = (self.next_column + 1) % self.window;
            self.columns = (self.columns + 1).min(self.window);
        }
        for i in 0..len {
            self.f_last[i] = g[i] - q[i];
        }
        self.g_last.copy_from_slice(g);
        self.has_last = true;
        out.copy_from_slice(g);
        let m = self.columns;
        if m == 0 {
            return false;
        }
        // Normal equations ΔFᵀΔF θ = ΔFᵀ f, with a relative Tikhonov term against
        // (near-)collinear columns.
        let mut trace = 0.0;
        for a in 0..m {
            for b in 0..=a {
                let (ca, cb) = (&self.df[a * len..(a + 1) * len], &self.df[b * len..(b + 1) * len]);
                let v: f64 = ca.iter().zip(cb).map(|(x, y)| x * y).sum();
                self.normal[a * m + b] = v;
                self.normal[b * m + a] = v;
            }
            trace += self.normal[a * m + a];
            self.theta[a] = self.df[a * len..(a + 1) * len].iter().zip(&self.f_last).map(|(x, y)| x * y).sum();
        }
        if !(trace.is_finite() && trace > 0.0) {
            return false;
        }
        for a in 0..m {
            self.normal[a * m + a] += 1e-10 * trace / m as f64;
        }
        if !solve_in_place(&mut self.normal[..m * m], &mut self.theta[..m], m) {
            return false;
        }
        for a in 0..m {
            let t = self.theta[a];
            for (o, d) in out.iter_mut().zip(&self.dg[a * len..(a + 1) * len]) {
                *o -= t * d;
            }
        }
        out.iter().all(|x| x.is_finite()) || {
            out.copy_from_slice(g);
            false
        }
    }
}

/// Gaussian elimination with partial pivoting of the m × m row-major `a` against `b`
/// (the solution is left in `b`); false if a pivot vanishes.
fn solve_in_place(a: &mut [f64], b: &mut [f64], m: usize) -> bool {
    for col in 0..m {
        let pivot = (col..m).max_by(|&r, &s| a[r * m + col].abs().total_cmp(&a[s * m + col].abs())).unwrap_or(col);
        let p = a[pivot * m + col].abs();
        if p.is_nan() || p == 0.0 {
            return false;
        }
        if pivot != col {
            for c in 0..m {
                a.swap(pivot * m + c, col * m + c);
            }
            b.swap(pivot, col);
        }
        for r in col + 1..m {
            let factor = a[r * m + col] / a[col * m + col];
            for c in col..m {
                a[r * m + c] -= factor * a[col * m + c];
            }
            b[r] -= factor * b[col];
        }
    }
    for col in (0..m).rev() {
        let mut v = b[col];
        for c in col + 1..m {
            v -= a[col * m + c] * b[c];
        }
        b[col] = v / a[col * m + col];
    }
    b.iter().all(|x| x.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear contraction q ← A q + b with known spectral radius 0.9 (diagonal A).
    fn linear(q: &mut [f64]) {
        let diag = [0.9, 0.5, -0.3];
        for (x, d) in q.iter_mut().zip(diag) {
            *x = d * *x + 1.0;
        }
    }

    #[test]
    fn estimate_finds_the_dominant_ratio_of_a_linear_iteration() {
        let mut q = vec![0.0; 3];
        let rho = estimate_spectral_radius(&mut q, linear);
        assert!((rho - 0.9).abs() < 1e-3, "rho = {rho}");
    }

    #[test]
    fn chebyshev_and_anderson_beat_the_plain_iteration_on_a_linear_contraction() {
        let exact = [10.0, 2.0, 1.0 / 1.3];
        let error = |q: &[f64]| q.iter().zip(exact).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let (mut plain, mut cheb, mut anderson) = (vec![0.0; 3], vec![0.0; 3], vec![0.0; 3]);
        let mut c = Chebyshev::new(0.9, 1.0, 0, 3);
        c.start(&cheb);
        let mut a = Anderson::new(3, 3);
        let mut g = vec![0.0; 3];
        for k in 0..30 {
            linear(&mut plain);
            linear(&mut cheb);
            c.apply(k, &mut cheb);
            g.copy_from_slice(&anderson);
            linear(&mut g);
            let q = anderson.clone();
            a.candidate(&q, &g, &mut anderson);
        }
        assert!(error(&plain) > 1e-2, "plain {}", error(&plain));
        assert!(error(&cheb) < 1e-4, "chebyshev {}", error(&cheb));
        assert!(error(&anderson) < 1e-10, "anderson {}", error(&anderson));
    }

    #[test]
    fn singular_normal_equations_fall_back_to_the_plain_iterate() {
        let mut a = Anderson::new(2, 2);
        let mut out = vec![0.0; 2];
        assert!(!a.candidate(&[1.0, 1.0], &[1.0, 1.0], &mut out));
        // Same pair again: ΔF = 0, the system is singular.
        assert!(!a.candidate(&[1.0, 1.0], &[1.0, 1.0], &mut out));
        assert_eq!(out, vec![1.0, 1.0]);
    }
}
