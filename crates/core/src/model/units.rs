//! Numbers as people write them: a time step as seconds, a fraction (`1/60`) or a frame
//! rate (`60fps`), and numbers printed short in titles, file names and messages (`1/60`,
//! `0.0167`, `1e4`). One parser and one formatter, used by the CLI, the charts, the report
//! and Python. CSV and JSON cells keep full precision (round-trip); these are for people.

use crate::error::Error;

/// Parses a time step (s): seconds (`0.01`, `1e-3`), a fraction of seconds (`1/60`) or a
/// frame rate (`60fps`, `60 fps`, `60FPS`: dt = 1/rate). The value must be finite and
/// positive: `0`, `-1/60`, `1/0`, `0fps` and `1/-60` are refused with an error naming the
/// field (`field`, e.g. `--dt`) and the text. `1/60` is computed as 1.0/60.0, the f64
/// nearest to 1/60 (what `1.0 / 60.0` gives in any language).
pub fn parse_time_step(field: &str, text: &str) -> Result<f64, Error> {
    let t = text.trim();
    let bad = |why: &str| Error::parameter(field, t, why);
    let number = |s: &str| -> Result<f64, Error> {
        s.trim().parse::<f64>().map_err(|_| bad("expected seconds (0.01), a fraction (1/60) or a frame rate (60fps)"))
    };
    let lower = t.to_ascii_lowercase();
    let dt = if let Some(rate) = lower.strip_suffix("fps") {
        let rate = number(rate)?;
        if !(rate.is_finite() && rate > 0.0) {
            return Err(bad("the frame rate must be finite and > 0 (dt = 1/rate)"));
        }
        1.0 / rate
    } else if let Some((num, den)) = t.split_once('/') {
        let (num, den) = (number(num)?, number(den)?);
        if !(den.is_finite() && den > 0.0) {
            return Err(bad("the denominator must be finite and > 0"));
        }
        num / den
    } else {
        number(t)?
    };
    if !(dt.is_finite() && dt > 0.0) {
        // A NaN is named as the value it parsed to (`nan`, `NaN` are one value).
        let shown = if dt.is_nan() { dt.to_string() } else { t.to_string() };
        return Err(Error::parameter(field, shown, "must be a finite time step > 0 (s)"));
    }
    Ok(dt)
}

/// Parses a comma-separated list of time steps ([`parse_time_step`] each): `1/60,1/120`.
pub fn parse_time_steps(field: &str, text: &str) -> Result<Vec<f64>, Error> {
    text.split(',').filter(|s| !s.trim().is_empty()).map(|s| parse_time_step(field, s)).collect()
}

/// Significant digits of a number printed short when its shortest round-trip form is longer.
pub const SHORT_DIGITS: usize = 4;

/// A number written short, for titles and messages (stiffnesses, time steps, lengths):
/// - its shortest round-trip form if that has at most [`SHORT_DIGITS`] significant digits
///   (`0.1`, `0.01`, `0.001`, `0.5`; exponent form from 1000 up and below 1e-4: `1e3`,
///   `1e6`, `2.5e-5`), so the study's values print as they always did;
/// - else `1/n` when the value is 1/n for a whole n ≥ 2 to round-off (relative 1e-12):
///   `1/60`, `1/120`;
/// - else rounded to [`SHORT_DIGITS`] significant digits in the same style (`0.0167`,
///   `1.235e4`).
pub fn fmt_short(v: f64) -> String {
    let exact = fmt_plain(v);
    if significant_digits(&exact) <= SHORT_DIGITS || !v.is_finite() {
        return exact;
    }
    if let Some(n) = reciprocal_integer(v) {
        return format!("1/{n}");
    }
    let rounded: f64 = format!("{v:.*e}", SHORT_DIGITS - 1).parse().unwrap_or(v);
    fmt_plain(rounded)
}

/// A number in a file name, short and never shared by two values (a chart written under
/// one value's name must not overwrite another's): the shortest round-trip form when it
/// has at most [`SHORT_DIGITS`] significant digits (`0.01`, `1e6`, as before), `1-n` when
/// the value is exactly 1.0/n (`1/60` → `1-60`), else the full shortest round-trip form
/// (rounding could make two time steps one file).
pub fn fmt_file(v: f64) -> String {
    let exact = fmt_plain(v);
    if significant_digits(&exact) <= SHORT_DIGITS || !v.is_finite() {
        return exact;
    }
    match reciprocal_integer(v) {
        Some(n) if 1.0 / n as f64 == v => format!("1-{n}"),
        _ => exact,
    }
}

/// A time step as a command-line argument that [`parse_time_step`] reads back to the same
/// f64: `1/n` when the value is exactly 1.0/n and its decimal form is long (`1/60`, not
/// `0.016666666666666666`), else the shortest round-trip decimal (`0.01`). For commands
/// printed to be run again (advise's equivalent sweep), where rounding would change rows.
pub fn fmt_time_step_arg(v: f64) -> String {
    let exact = format!("{v}");
    match reciprocal_integer(v) {
        Some(n) if significant_digits(&fmt_plain(v)) > SHORT_DIGITS && 1.0 / n as f64 == v => format!("1/{n}"),
        _ => exact,
    }
}

/// The shortest round-trip form, in exponent form from 1000 up and below 1e-4.
fn fmt_plain(v: f64) -> String {
    if v.abs() >= 1000.0 || (v != 0.0 && v.abs() < 1e-4) { format!("{v:e}") } else { format!("{v}") }
}

/// Significant digits of a decimal written by [`fmt_plain`].
fn significant_digits(text: &str) -> usize {
    let mantissa = text.split('e').next().unwrap_or(text);
    let digits: String = mantissa.chars().filter(|c| c.is_ascii_digit()).collect();
    let trimmed = digits.trim_start_matches('0').trim_end_matches('0');
    trimmed.len().max(1)
}

/// n if `v` is 1/n for a whole n in 2..=1e9 to a relative 1e-12.
fn reciprocal_integer(v: f64) -> Option<u64> {
    if !(v > 0.0 && v < 1.0) {
        return None;
    }
    let n = (1.0 / v).round();
    ((2.0..=1e9).contains(&n) && ((1.0 / n) - v).abs() <= 1e-12 * v).then_some(n as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_steps_as_seconds_fractions_and_frame_rates() {
        assert_eq!(parse_time_step("--dt", "0.01").unwrap(), 0.01);
        assert_eq!(parse_time_step("--dt", "1e-3").unwrap(), 1e-3);
        assert_eq!(parse_time_step("--dt", "1/60").unwrap(), 1.0 / 60.0);
        assert_eq!(parse_time_step("--dt", " 1 / 120 ").unwrap(), 1.0 / 120.0);
        assert_eq!(parse_time_step("--dt", "60fps").unwrap(), 1.0 / 60.0);
        assert_eq!(parse_time_step("--dt", "60 FPS").unwrap(), 1.0 / 60.0);
        assert_eq!(parse_time_step("--dt", "2/3").unwrap(), 2.0 / 3.0);
        assert_eq!(parse_time_steps("--dt", "1/60,1/120,0.001").unwrap(), vec![1.0 / 60.0, 1.0 / 120.0, 0.001]);
    }

    #[test]
    fn bad_time_steps_name_the_field_and_the_text() {
        for bad in ["0fps", "1/0", "-1/60", "1/-60", "0", "-0.01", "abc", "fps", "1/", "inf", "NaN", "1e400", "-60fps"]
        {
            let e = parse_time_step("--dt", bad).unwrap_err().to_string();
            assert!(e.contains("--dt") && e.contains(bad.trim()), "{bad}: {e}");
        }
    }

    #[test]
    fn short_numbers_keep_the_study_values_and_shorten_the_rest() {
        // The study's values print as before (file names and report text are baselined).
        for (v, s) in [(0.1, "0.1"), (0.01, "0.01"), (0.001, "0.001"), (1e3, "1e3"), (1e6, "1e6"), (1e-6, "1e-6")] {
            assert_eq!(fmt_short(v), s);
            assert_eq!(fmt_file(v), s);
        }
        assert_eq!(fmt_short(1.0 / 60.0), "1/60");
        assert_eq!(fmt_file(1.0 / 60.0), "1-60");
        // File names never round: two time steps must not share a chart file.
        assert_eq!(fmt_file(0.016_666), "0.016666");
        let next = f64::from_bits((1.0f64 / 60.0).to_bits() + 1);
        assert_eq!(fmt_short(next), "1/60");
        assert_eq!(fmt_file(next), format!("{next}"));
        assert_eq!(fmt_short(1.0 / 120.0), "1/120");
        // Not a reciprocal: four significant digits.
        assert_eq!(fmt_short(2.0 / 60.0), "1/30");
        assert_eq!(fmt_short(0.016_7), "0.0167");
        assert_eq!(fmt_short(0.016_666), "0.01667");
        assert_eq!(fmt_short(2.0 / 3.0), "0.6667");
        assert_eq!(fmt_short(12_345.678), "1.235e4");
        assert_eq!(fmt_short(1e4), "1e4");
        assert_eq!(fmt_short(0.25), "0.25");
    }

    #[test]
    fn time_step_arguments_read_back_to_the_same_bits() {
        let next = f64::from_bits((1.0f64 / 60.0).to_bits() + 1);
        for (v, s) in [
            (1.0 / 60.0, "1/60".to_string()),
            (1.0 / 120.0, "1/120".to_string()),
            (1.0 / 3.0, "1/3".to_string()),
            (0.01, "0.01".to_string()),
            (0.1, "0.1".to_string()),
            (1e-3, "0.001".to_string()),
            (0.5, "0.5".to_string()),
            (2.0 / 3.0, format!("{}", 2.0 / 3.0)),
            (next, format!("{next}")),
        ] {
            assert_eq!(fmt_time_step_arg(v), s);
            assert_eq!(parse_time_step("--dt", &fmt_time_step_arg(v)).unwrap().to_bits(), v.to_bits(), "{s}");
        }
    }
}
