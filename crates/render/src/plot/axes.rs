//! Axis ticks: decades (with minor ticks) on log axes, 1–2–2.5–5 steps on linear ones.

use super::{Axis, Scale};

/// "10⁻³".
pub fn power_of_ten(k: i32) -> String {
    const SUP: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::from("10");
    if k < 0 {
        s.push('⁻');
    }
    for d in k.unsigned_abs().to_string().chars() {
        s.push(SUP[d.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

/// Major ticks (value, label) and minor ticks of an axis.
pub(super) fn ticks(axis: &Axis) -> (Vec<(f64, String)>, Vec<f64>) {
    let (lo, hi) = (axis.min.min(axis.max), axis.min.max(axis.max));
    match axis.scale {
        Scale::Log => {
            let (a, b) = (lo.log10(), hi.log10());
            let first = (a - 1e-9).ceil() as i32;
            let last = (b + 1e-9).floor() as i32;
            let decades = (last - first + 1).max(0);
            let every = ((decades as f64) / 9.0).ceil().max(1.0) as i32;
            let mut majors = Vec::new();
            let mut minors = Vec::new();
            for k in first..=last {
                if k.rem_euclid(every) == 0 {
                    majors.push((10f64.powi(k), power_of_ten(k)));
                } else {
                    minors.push(10f64.powi(k));
                }
            }
            if b - a <= 7.0 {
                for k in (a.floor() as i32)..=(b.ceil() as i32) {
                    for m in 2..10 {
                        let v = m as f64 * 10f64.powi(k);
                        if v >= lo && v <= hi {
                            minors.push(v);
                        }
                    }
                }
            }
            if majors.is_empty() {
                // Less than a decade: label 1, 2, 5 × 10ᵏ.
                for k in (a.floor() as i32)..=(b.ceil() as i32) {
                    for m in [1.0, 2.0, 5.0] {
                        let v = m * 10f64.powi(k);
                        if v >= lo && v <= hi {
                            majors.push((v, format!("{v:e}")));
                        }
                    }
                }
            }
            (majors, minors)
        }
        Scale::Linear => {
            let span = (hi - lo).max(1e-300);
            let raw = span / 6.0;
            let mag = 10f64.powf(raw.log10().floor());
            let step = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
            let decimals =
                if step >= 1.0 { 0 } else { (-step.log10()).ceil() as usize + usize::from(step / mag == 2.5) };
            let sci = hi.abs().max(lo.abs()) >= 1e5 || (step < 1e-3);
            let mut v = (lo / step).ceil() * step;
            let mut majors = Vec::new();
            while v <= hi + step * 1e-9 {
                let x = if v.abs() < step * 1e-9 { 0.0 } else { v };
                let label = if sci { format!("{x:.1e}") } else { format!("{x:.decimals$}") };
                majors.push((x, label));
                v += step;
            }
            (majors, Vec::new())
        }
    }
}
