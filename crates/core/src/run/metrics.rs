//! Metrics: pure functions of recorded runs. They never know which method ran.

use serde::{Deserialize, Serialize};

use crate::model::scene::Vector;
use crate::run::{Divergence, OutcomeKind, RunResult};

/// Max and RMS over nodes of the distance between two shapes (m).
pub fn shape_error<const D: usize>(a: &[Vector<D>], b: &[Vector<D>]) -> (f64, f64) {
    assert_eq!(a.len(), b.len());
    let (mut max, mut sum) = (0.0f64, 0.0);
    for (p, q) in a.iter().zip(b) {
        let d = (p - q).norm();
        max = max.max(d);
        sum += d * d;
    }
    (max, (sum / a.len().max(1) as f64).sqrt())
}

/// The summary of one run: what `springbench run --json` prints and what every sweep
/// row starts from. Units are in the field names.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// Registry name of the method.
    pub method: String,
    /// Time step (s).
    pub time_step_s: f64,
    /// The configured iteration count, if the method has one.
    pub iterations: Option<usize>,
    /// Steps taken.
    pub steps: usize,
    /// Simulated time (s).
    pub simulated_s: f64,
    /// `rest`, `horizon` or `diverged`.
    pub outcome: OutcomeKind,
    /// When the run diverged (s), if it did.
    pub diverged_at_s: Option<f64>,
    /// Why the run diverged, if it did.
    pub divergence: Option<Divergence>,
    /// Start of the final below-threshold window (s), if at rest.
    pub time_to_rest_s: Option<f64>,
    /// The rest threshold the run used (J): the absolute one given, or the scene's own
    /// ([`crate::run::scene_rest_threshold`]).
    pub rest_threshold_j: f64,
    /// Final kinetic energy (J).
    pub kinetic_energy_j: f64,
    /// Final node positions (m).
    pub positions_m: Vec<Vec<f64>>,
    /// Max distance of the final shape from the exact equilibrium over nodes (m).
    pub error_max_m: Option<f64>,
    /// RMS distance of the final shape from the exact equilibrium over nodes (m).
    pub error_rms_m: Option<f64>,
    /// Why the exact equilibrium (and so the error columns) is missing, if it is.
    pub equilibrium_error: Option<String>,
    /// Mean iterations per step.
    pub mean_iterations: f64,
    /// Largest per-step residual (method-specific measure); `None` for methods without one.
    pub max_residual: Option<f64>,
    /// Largest spring stretch |l − l₀| during the run (m).
    pub max_violation_m: f64,
    /// Wall time of the step loop (s).
    pub wall_s: f64,
    /// Wall time per step (s).
    pub wall_per_step_s: f64,
}

impl RunSummary {
    /// Summarises `run`; `exact` is the exact equilibrium of the scene, if known.
    pub fn new<const D: usize>(run: &RunResult<D>, iterations: Option<usize>, exact: Option<&[Vector<D>]>) -> Self {
        let last = &run.final_state.positions;
        let (error_max_m, error_rms_m) = match exact {
            Some(e) => {
                let (m, r) = shape_error(last, e);
                (Some(m), Some(r))
            }
            None => (None, None),
        };
        let (diverged_at_s, divergence) = run.outcome.divergence();
        Self {
            method: run.method.clone(),
            time_step_s: run.time_step,
            iterations,
            steps: run.steps,
            simulated_s: run.simulated,
            outcome: run.outcome.kind(),
            diverged_at_s,
            divergence,
            time_to_rest_s: run.time_to_rest,
            rest_threshold_j: run.rest_threshold_j,
            kinetic_energy_j: run.energies.last().map_or(0.0, |e| e.kinetic),
            positions_m: last.iter().map(|p| p.iter().copied().collect()).collect(),
            error_max_m,
            error_rms_m,
            equilibrium_error: None,
            mean_iterations: run.total_iterations as f64 / run.steps.max(1) as f64,
            max_residual: run.max_residual,
            max_violation_m: run.max_violation_m,
            wall_s: run.wall_s,
            wall_per_step_s: run.wall_s / run.steps.max(1) as f64,
        }
    }
}

/// A local maximum of a sampled signal, refined by parabolic interpolation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Peak {
    /// Time of the maximum (s).
    pub time: f64,
    /// Value at the maximum (the signal's unit).
    pub value: f64,
}

/// Local maxima of `values` (sampled at `time`) whose prominence is at least
/// `min_prominence_fraction` of the largest value; times and values refined by the
/// parabola through the sample and its neighbours.
pub fn peaks(time: &[f64], values: &[f64], min_prominence_fraction: f64) -> Vec<Peak> {
    let n = values.len();
    let largest = values.iter().copied().fold(0.0, f64::max);
    let threshold = min_prominence_fraction * largest;
    let mut out = Vec::new();
    if n < 3 || largest <= 0.0 {
        return out;
    }
    for i in 1..n - 1 {
        let v = values[i];
        // Plateaus count once, at their first sample.
        if !(v > values[i - 1] && v >= values[i + 1]) {
            continue;
        }
        // Prominence: height above the higher of the two minima reached before a higher value.
        let mut left_min = v;
        let mut j = i;
        while j > 0 {
            j -= 1;
            if values[j] > v {
                break;
            }
            left_min = left_min.min(values[j]);
        }
        let mut right_min = v;
        let mut j = i;
        while j + 1 < n {
            j += 1;
            if values[j] > v {
                break;
            }
            right_min = right_min.min(values[j]);
        }
        if v - left_min.max(right_min) < threshold {
            continue;
        }
        let (a, b, c) = (values[i - 1], v, values[i + 1]);
        let denominator = a - 2.0 * b + c;
        let offset = if denominator < 0.0 { (0.5 * (a - c) / denominator).clamp(-0.5, 0.5) } else { 0.0 };
        let h = 0.5 * (time[i + 1] - time[i - 1]);
        out.push(Peak { time: time[i] + offset * h, value: b - 0.25 * (a - c) * offset });
    }
    out
}

/// Mean spacing of consecutive peaks (s), if there are at least two.
pub fn mean_period(peaks: &[Peak]) -> Option<f64> {
    (peaks.len() >= 2).then(|| (peaks[peaks.len() - 1].time - peaks[0].time) / (peaks.len() - 1) as f64)
}

/// Fraction of the mechanical energy above the equilibrium lost per Ek period, measured
/// peak to peak so both ends have the same phase: `1 − (E_excess(t_p)/E_excess(t_1))^(1/(p−1))`,
/// with t_1 and t_p the first and p-th Ek peaks (p = min(peaks, `max_periods` + 1), at
/// least 2) and E_excess = Ek + E_elastic + E_gravity − V(x_eq). Zero for an
/// energy-conserving integrator, positive for a damped one; `None` with fewer than 2 peaks.
pub fn energy_loss_per_oscillation(
    time: &[f64],
    total_energy: &[f64],
    equilibrium_potential: f64,
    peaks: &[Peak],
    max_periods: usize,
) -> Option<f64> {
    let p = peaks.len().min(max_periods + 1);
    if p < 2 || time.is_empty() {
        return None;
    }
    let at = |t: f64| total_energy[time.partition_point(|&s| s < t).min(time.len() - 1)] - equilibrium_potential;
    let (start, end) = (at(peaks[0].time), at(peaks[p - 1].time));
    if start <= 0.0 {
        return None;
    }
    let ratio = (end / start).max(0.0);
    Some(1.0 - ratio.powf(1.0 / (p - 1) as f64))
}

/// `Some(v)` if `v` is finite: tables never hold NaN or infinities.
pub fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// Which cycles of a modal coordinate [`modal_decay`] fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DecayWindow {
    /// The half-cycles whose amplitude is at most [`LINEAR_AMPLITUDE_FRACTION`] of the
    /// first: the motion about the equilibrium is small (linear modal theory applies).
    Linear,
    /// Every half-cycle from the first: the motion never became that small in the run
    /// (an undamped or weakly damped run, or one that stopped early), so the fit includes
    /// the large-amplitude motion, whose period and decay are not the linear modes'.
    Full,
}

impl DecayWindow {
    /// `linear` or `full`.
    pub fn label(self) -> &'static str {
        match self {
            DecayWindow::Linear => "linear",
            DecayWindow::Full => "full",
        }
    }
}

/// Half-cycle amplitudes at most this fraction of the first count as small motion
/// ([`DecayWindow::Linear`]): the amplitude-dependent (nonlinear) period shift of a
/// hanging rope scales as the amplitude squared, so it is 1 % of its first-swing size there.
pub const LINEAR_AMPLITUDE_FRACTION: f64 = 0.1;
/// Half-cycle amplitudes below this fraction of the first are left out of every fit: at
/// that size the coordinate is round-off of the positions, not motion.
pub const NOISE_AMPLITUDE_FRACTION: f64 = 1e-9;

/// A damped-oscillation fit of one modal coordinate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModalDecay {
    /// Damping ratio ζ = σ/√(σ² + ω_d²) (1), from the decay rate σ and ω_d = 2π/period.
    pub damping_ratio: f64,
    /// Damped period (s): twice the mean spacing of the extrema in the window.
    pub period: f64,
    /// Envelope decay rate σ (1/s): minus the least-squares slope of ln(amplitude) over time.
    pub decay_rate: f64,
    /// Half-cycle amplitudes fitted.
    pub half_cycles: usize,
    /// Which cycles were fitted.
    pub window: DecayWindow,
}

/// The damping ratio and period of a modal coordinate `q` sampled at `time` (a free
/// vibration q(t) ≈ A·e^{−σt}·cos(ω_d t + ϕ) + offset): from its successive extrema
/// (each refined by the parabola through it and its neighbours), the half-cycle
/// amplitudes aₖ = |q(tₖ) − q(tₖ₊₁)|/2 at the midpoints (a peak-to-trough measure, so
/// that an offset, e.g. a shifted rest shape, cancels), and the least-squares line
/// through ln aₖ against time: σ = −slope. This is the logarithmic decrement
/// δ = σ·T_d over all fitted cycles at once, less sensitive to one coarse extremum than
/// a single ratio of successive peaks; ζ = σ/√(σ² + ω_d²) is exact for a linear damped
/// oscillator. Window: [`DecayWindow::Linear`] if at least 3 half-cycles are that
/// small, else [`DecayWindow::Full`]; amplitudes below [`NOISE_AMPLITUDE_FRACTION`] of
/// the first are dropped. `None` with fewer than 3 half-cycles (an over-damped or
/// diverged run, or too short a run).
pub fn modal_decay(time: &[f64], q: &[f64]) -> Option<ModalDecay> {
    let n = q.len().min(time.len());
    if n < 3 {
        return None;
    }
    let mut extrema: Vec<(f64, f64)> = Vec::new();
    for i in 1..n - 1 {
        let (a, b, c) = (q[i - 1], q[i], q[i + 1]);
        let is_max = b > a && b >= c;
        let is_min = b < a && b <= c;
        if !(is_max || is_min) {
            continue;
        }
        let denominator = a - 2.0 * b + c;
        let offset = if denominator != 0.0 { (0.5 * (a - c) / denominator).clamp(-0.5, 0.5) } else { 0.0 };
        let h = 0.5 * (time[i + 1] - time[i - 1]);
        extrema.push((time[i] + offset * h, b - 0.25 * (a - c) * offset));
    }
    let halves: Vec<(f64, f64)> =
        extrema.windows(2).map(|w| (0.5 * (w[0].0 + w[1].0), 0.5 * (w[0].1 - w[1].1).abs())).collect();
    let first = halves.first()?.1;
    if !(first > 0.0 && first.is_finite()) {
        return None;
    }
    let usable = |k: &usize| halves[*k].1 > NOISE_AMPLITUDE_FRACTION * first;
    let linear: Vec<usize> =
        (0..halves.len()).filter(usable).filter(|&k| halves[k].1 <= LINEAR_AMPLITUDE_FRACTION * first).collect();
    let (window, chosen) = if linear.len() >= 3 {
        (DecayWindow::Linear, linear)
    } else {
        (DecayWindow::Full, (0..halves.len()).filter(usable).collect::<Vec<_>>())
    };
    if chosen.len() < 3 {
        return None;
    }
    let m = chosen.len() as f64;
    let (mt, ml) = chosen.iter().fold((0.0, 0.0), |(t, l), &k| (t + halves[k].0, l + halves[k].1.ln()));
    let (mt, ml) = (mt / m, ml / m);
    let (mut stt, mut stl) = (0.0, 0.0);
    for &k in &chosen {
        let (dt, dl) = (halves[k].0 - mt, halves[k].1.ln() - ml);
        stt += dt * dt;
        stl += dt * dl;
    }
    let decay_rate = -stl / stt;
    // Extrema k and k + 1 bound half-cycle k: the window spans extrema first..=last + 1.
    let (k0, k1) = (chosen[0], chosen[chosen.len() - 1] + 1);
    let period = 2.0 * (extrema[k1].0 - extrema[k0].0) / (k1 - k0) as f64;
    let omega_d = std::f64::consts::TAU / period;
    let damping_ratio = decay_rate / (decay_rate * decay_rate + omega_d * omega_d).sqrt();
    (damping_ratio.is_finite() && period.is_finite()).then_some(ModalDecay {
        damping_ratio,
        period,
        decay_rate,
        half_cycles: chosen.len(),
        window,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sampled linear damped oscillator with an offset: the fit recovers ζ and the damped
    /// period of the closed form.
    #[test]
    fn modal_decay_recovers_a_damped_sinusoid() {
        for (zeta, omega, dt) in [(0.01, 14.46, 1e-3), (0.1, 47.3, 1e-4), (0.0, 5.0, 1e-3)] {
            let wd: f64 = omega * (1.0f64 - zeta * zeta).sqrt();
            let time: Vec<f64> = (0..200_000).map(|k| k as f64 * dt).collect();
            let q: Vec<f64> = time.iter().map(|&t| 0.3 + (-zeta * omega * t).exp() * (wd * t + 0.4).cos()).collect();
            let fit = modal_decay(&time, &q).unwrap();
            assert!((fit.damping_ratio - zeta).abs() <= 1e-4 * zeta.max(1e-2), "{fit:?} vs {zeta}");
            let period = std::f64::consts::TAU / wd;
            assert!((fit.period - period).abs() <= 1e-5 * period, "{} vs {period}", fit.period);
            assert_eq!(fit.window, if zeta > 0.0 { DecayWindow::Linear } else { DecayWindow::Full });
        }
        // Over-damped (no oscillation): no fit.
        let time: Vec<f64> = (0..1000).map(|k| k as f64 * 1e-2).collect();
        let q: Vec<f64> = time.iter().map(|&t| (-3.0 * t).exp()).collect();
        assert_eq!(modal_decay(&time, &q), None);
    }
}

/// The trajectory error of a run against a reference trajectory, accumulated sample by
/// sample while the run steps (no trajectory of the run is kept).
///
/// The reference is its positions at the samples t_k = k·dt, k = 0..=K, flattened sample
/// by sample, node by node, coordinate by coordinate (what a sweep's context stores, see
/// `ReferenceData::positions` in the sweep module). The run's sample k (its positions after
/// step k) is compared with the reference's sample k; the run may stop before K (it
/// diverged, or reached its horizon first) and samples past K are not compared. Over the
/// compared samples k = 1..=K' (t = 0 is the shared initial state and is left out):
///
/// - `max` = max over k and every node i of |x_i(t_k) − x_ref,i(t_k)| (m);
/// - `rms` = √( Σ_k Σ_{i free} |x_i(t_k) − x_ref,i(t_k)|² / (K' · n_free) ) (m), over
///   the free nodes only (pinned nodes sit at their anchors in both and would only dilute
///   it; `error_rms_m` instead averages over all nodes);
/// - `window` = K'·dt (s), the simulated time actually compared.
#[derive(Debug, Clone)]
pub struct TrajectoryError<'a> {
    reference: &'a [f64],
    stride: usize,
    free: &'a [usize],
    samples: usize,
    /// Samples compared, and the last one's index.
    compared: usize,
    last: usize,
    max: f64,
    sum: f64,
}

impl<'a> TrajectoryError<'a> {
    /// An accumulator against `reference` (flattened positions, `nodes` × `dimension`
    /// numbers per sample), averaging the RMS over the `free` nodes.
    pub fn new(reference: &'a [f64], nodes: usize, dimension: usize, free: &'a [usize]) -> Self {
        let stride = (nodes * dimension).max(1);
        Self { reference, stride, free, samples: reference.len() / stride, compared: 0, last: 0, max: 0.0, sum: 0.0 }
    }

    /// Samples the reference holds (K + 1, the initial one included).
    pub fn reference_samples(&self) -> usize {
        self.samples
    }

    /// Takes the run's sample `k` (positions `x`); samples outside the reference are ignored.
    pub fn sample<const D: usize>(&mut self, k: usize, x: &[Vector<D>]) {
        if k == 0 || k >= self.samples {
            return;
        }
        let r = &self.reference[k * self.stride..(k + 1) * self.stride];
        let at = |n: usize| Vector::<D>::from_column_slice(&r[n * D..(n + 1) * D]);
        for (n, p) in x.iter().enumerate() {
            self.max = self.max.max((p - at(n)).norm());
        }
        for &n in self.free {
            self.sum += (x[n] - at(n)).norm_squared();
        }
        self.compared += 1;
        self.last = self.last.max(k);
    }

    /// (max, rms, window) over the samples taken at time step `dt` (s): the window ends at
    /// the last sample compared (the run's samples come in order, 1, 2, …, so they are all
    /// of 1..=last); `None` when no sample after t = 0 was compared.
    pub fn finish(&self, dt: f64) -> Option<(f64, f64, f64)> {
        if self.compared == 0 {
            return None;
        }
        let rms = (self.sum / (self.compared * self.free.len().max(1)) as f64).sqrt();
        Some((self.max, rms, self.last as f64 * dt))
    }
}
