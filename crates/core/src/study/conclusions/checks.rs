//! The five conclusions of docs/STUDY.md §6, each checked against the rows
//! ([`more_work_less_error`], [`xpbd_less_precise`], [`projective_more_precise`],
//! [`fast_mass_spring_damping`], [`combined_sides`]), and all of them ([`check_all`]).

use crate::run::custom::Methods;
use crate::study::sweep::SweepRow;

use super::cells::{Compare, best, cells, compare, dynamic_error, fmt_axis, fmt_m, fmt_rel, row_label, worst_methods};
use super::{
    CLEAR_RATIO, Check, Conclusion, DAMPING_MARGIN, DYNAMICS_MARGIN, Evidence, IMPLICIT, LITTLE_ERROR_M,
    POSITION_BASED, PROJECTIVE, RESOLUTION_M, STUDY_CONCLUSIONS, StaticMeasure, Verdict, default_measure, diverged,
};

/// One "more work" pair: `less` and `more` are the errors with less and more work.
fn work_pair(less: Option<f64>, more: Option<f64>) -> (Option<bool>, &'static str) {
    match (less, more) {
        (Some(a), Some(b)) => {
            if a.is_infinite() && b.is_infinite() {
                (None, "both diverged")
            } else if a <= RESOLUTION_M && b <= RESOLUTION_M {
                (None, "both below the resolution")
            } else {
                match compare(b, a, RESOLUTION_M) {
                    Compare::Less => (Some(true), "less error"),
                    Compare::Greater => (Some(false), "more error"),
                    Compare::Similar => (Some(false), "no clear change"),
                }
            }
        }
        _ => (None, "not defined"),
    }
}

/// Conclusion 1: more iterations (same dt) and a smaller dt (same iterations) give
/// clearly less error, pair by pair of neighbouring values. Pairs where both errors are
/// below [`RESOLUTION_M`] are not counted (nothing left to improve); pairs with no clear
/// change count against. The `reference` is left out (its dt only samples the output).
pub fn more_work_less_error(rows: &[SweepRow], measure: StaticMeasure) -> Conclusion {
    let mut by_iter: Vec<(Option<bool>, String, String)> = Vec::new();
    let mut by_dt: Vec<(Option<bool>, String, String)> = Vec::new();
    let mut seen_methods: Vec<&str> = Vec::new();
    for r in rows {
        if r.method != "reference" && !seen_methods.contains(&r.method.as_str()) {
            seen_methods.push(&r.method);
        }
    }
    for cell in cells(rows) {
        for m in &seen_methods {
            let list: Vec<&SweepRow> = cell.method(m).into_iter().filter(|r| r.iterations.is_some()).collect();
            for w in list.windows(2) {
                let (a, b) = (measure.value(w[0]), measure.value(w[1]));
                let (agrees, what) = work_pair(a, b);
                let text = format!(
                    "{m} {}: {} → {} it: {} → {} ({what})",
                    cell.label(),
                    w[0].iterations.unwrap_or(0),
                    w[1].iterations.unwrap_or(0),
                    a.map_or("-".into(), fmt_m),
                    b.map_or("-".into(), fmt_m),
                );
                by_iter.push((agrees, m.to_string(), text));
            }
        }
    }
    // Same scene, method, iterations, stiffness and size; decreasing dt.
    let mut groups: Vec<Vec<&SweepRow>> = Vec::new();
    for r in rows.iter().filter(|r| r.method != "reference") {
        match groups.iter_mut().find(|g| {
            g[0].scene == r.scene
                && g[0].method == r.method
                && g[0].iterations == r.iterations
                && g[0].stiffness_n_per_m == r.stiffness_n_per_m
                && g[0].nodes == r.nodes
        }) {
            Some(g) => g.push(r),
            None => groups.push(vec![r]),
        }
    }
    let several_scenes = rows.iter().any(|r| r.scene != rows[0].scene);
    for g in &mut groups {
        g.sort_by(|a, b| b.time_step_s.total_cmp(&a.time_step_s));
        for w in g.windows(2) {
            let (a, b) = (measure.value(w[0]), measure.value(w[1]));
            let (agrees, what) = work_pair(a, b);
            let text = format!(
                "{} k={}{}: dt {} → {}: {} → {} ({what})",
                row_label(w[0]),
                fmt_axis(w[0].stiffness_n_per_m),
                if several_scenes { format!(" {}", w[0].scene) } else { String::new() },
                fmt_axis(w[0].time_step_s),
                fmt_axis(w[1].time_step_s),
                a.map_or("-".into(), fmt_m),
                b.map_or("-".into(), fmt_m),
            );
            by_dt.push((agrees, w[0].method.clone(), text));
        }
    }
    let rule = format!(
        "neighbouring pairs; agrees when {} falls clearly (×{CLEAR_RATIO} and > {RESOLUTION_M:e} m); \
         no clear change counts against; both below {RESOLUTION_M:e} m not counted",
        measure.column()
    );
    let check = |claim: &str, v: &[(Option<bool>, String, String)]| {
        Check::new(claim, rule.clone(), v.iter().map(|(a, _, t)| Evidence { agrees: *a, text: t.clone() }).collect())
    };
    let a = check("more iterations (same dt) → less error", &by_iter);
    let b = check("smaller dt (same iterations) → less error", &by_dt);
    let all: Vec<(Option<bool>, String)> = by_iter.iter().chain(&by_dt).map(|(a, m, _)| (*a, m.clone())).collect();
    let worst = worst_methods(&all);
    let why = if a.verdict == Verdict::Untested && b.verdict == Verdict::Untested {
        "The sweep has no pair of rows that differ only in iterations or time step.".to_string()
    } else {
        format!(
            "On the {}, more iterations clearly lowered the error in {} pairs and a smaller dt in {}{}.",
            measure.describe(),
            a.tally(),
            b.tally(),
            if worst.is_empty() { String::new() } else { format!("; the exceptions are mostly {worst}") }
        )
    };
    Conclusion::new(1, STUDY_CONCLUSIONS[0], Some(measure), vec![a, b], why)
}

/// Every conclusion, with the [`default_measure`]; the families ([`IMPLICIT`], …) are
/// those `methods` declare, so a method registered from outside core is compared with
/// the built-in methods of its family.
pub fn check_all(rows: &[SweepRow], methods: &Methods) -> Vec<Conclusion> {
    check_all_with(rows, default_measure(rows), methods)
}

/// Every conclusion, static accuracy read from `measure`, the families from `methods`.
pub fn check_all_with(rows: &[SweepRow], measure: StaticMeasure, methods: &Methods) -> Vec<Conclusion> {
    vec![
        more_work_less_error(rows, measure),
        xpbd_less_precise(rows, measure, methods),
        projective_more_precise(rows, measure, methods),
        fast_mass_spring_damping(rows),
        combined_sides(rows, measure, methods),
    ]
}

// ---------------------------------------------------------------------------------------
// 2. XPBD is not as precise; more iterations may not make it converge.

/// Conclusion 2: in each cell, XPBD's best error is clearly above the best of the
/// implicit methods ([`IMPLICIT`]); and at its highest iteration count XPBD is still
/// clearly above it (more iterations did not reach the implicit precision).
pub fn xpbd_less_precise(rows: &[SweepRow], measure: StaticMeasure, methods: &Methods) -> Conclusion {
    let a = xpbd_vs_implicit(rows, measure, methods);
    let mut ev = Vec::new();
    let mut example: Option<(f64, String)> = None;
    for cell in cells(rows) {
        let x = cell.method("xpbd");
        if x.len() < 2 {
            continue;
        }
        let Some((i, ir)) = best(&cell.family(IMPLICIT, methods), |r| measure.value(r)) else { continue };
        let top = x[x.len() - 1];
        let Some(t) = measure.value(top) else { continue };
        let series: Vec<String> = x
            .iter()
            .map(|r| format!("{}: {}", r.iterations.unwrap_or(0), measure.value(r).map_or("-".into(), fmt_m)))
            .collect();
        let c = compare(t, i, RESOLUTION_M);
        let agrees = c == Compare::Greater;
        if agrees && t.is_finite() && i > 0.0 {
            let ratio = t / i;
            if example.as_ref().is_none_or(|(r, _)| ratio > *r) {
                example = Some((
                    ratio,
                    format!("{}: {} at {} it vs {}", cell.label(), fmt_m(t), top.iterations.unwrap_or(0), fmt_m(i)),
                ));
            }
        }
        ev.push(Evidence {
            agrees: Some(agrees),
            text: format!(
                "{}: xpbd {} vs implicit best {} ({}){}",
                cell.label(),
                series.join(", "),
                fmt_m(i),
                row_label(ir),
                if agrees { "" } else { " — reached it" }
            ),
        });
    }
    let b = Check::new(
        "at its highest iteration count XPBD is still clearly less precise",
        format!("per cell with ≥ 2 XPBD counts: {} of XPBD's highest count vs the implicit best", measure.column()),
        ev,
    );
    let why = if a.verdict == Verdict::Untested {
        "The sweep has no cell with both XPBD and an implicit method.".to_string()
    } else {
        format!(
            "XPBD's best {} was clearly above the implicit methods' best in {} cells, and at its highest \
             iteration count still above it in {}{}.",
            measure.describe(),
            a.tally(),
            b.tally(),
            example.map_or(String::new(), |(_, e)| format!(" (largest gap {e})"))
        )
    };
    Conclusion::new(2, STUDY_CONCLUSIONS[1], Some(measure), vec![a, b], why)
}

fn xpbd_vs_implicit(rows: &[SweepRow], measure: StaticMeasure, methods: &Methods) -> Check {
    let mut ev = Vec::new();
    for cell in cells(rows) {
        let (Some((x, xr)), Some((i, ir))) = (
            best(&cell.method("xpbd"), |r| measure.value(r)),
            best(&cell.family(IMPLICIT, methods), |r| measure.value(r)),
        ) else {
            continue;
        };
        let c = compare(x, i, RESOLUTION_M);
        ev.push(Evidence {
            agrees: Some(c == Compare::Greater),
            text: format!(
                "{}: xpbd best {} ({}) vs implicit best {} ({}){}",
                cell.label(),
                fmt_m(x),
                row_label(xr),
                fmt_m(i),
                row_label(ir),
                match c {
                    Compare::Greater => "",
                    Compare::Similar => " — as precise",
                    Compare::Less => " — more precise",
                }
            ),
        });
    }
    Check::new(
        "XPBD is less precise than the implicit methods",
        format!(
            "per cell: smallest {} over XPBD's counts vs over backward Euler, fast mass-spring and ADMM; \
             agrees when clearly larger",
            measure.column()
        ),
        ev,
    )
}

// ---------------------------------------------------------------------------------------
// 3. Projective Dynamics reaches higher precision; fast mass-spring limited, ADMM good.

/// Log-log interpolation of `(iterations, error)` points at `n`; `None` outside their
/// range or if a bracketing error is infinite. Errors are floored at 1e-300 for the log.
pub fn interpolate_iterations(points: &[(usize, f64)], n: usize) -> Option<f64> {
    let mut p: Vec<(usize, f64)> = points.to_vec();
    p.sort_by_key(|x| x.0);
    if let Some(&(_, e)) = p.iter().find(|x| x.0 == n) {
        return Some(e);
    }
    let w = p.windows(2).find(|w| w[0].0 < n && n < w[1].0)?;
    let ((n0, e0), (n1, e1)) = (w[0], w[1]);
    if !(e0.is_finite() && e1.is_finite()) {
        return None;
    }
    let (l0, l1) = ((e0.max(1e-300)).ln(), (e1.max(1e-300)).ln());
    let t = ((n as f64).ln() - (n0 as f64).ln()) / ((n1 as f64).ln() - (n0 as f64).ln());
    Some((l0 + t * (l1 - l0)).exp())
}

/// Conclusion 3: in each cell the best of the Projective Dynamics family ([`PROJECTIVE`])
/// is clearly more precise than the best position-based row ([`POSITION_BASED`]); and
/// ADMM is clearly more precise than fast mass-spring at the same iteration count (fast
/// mass-spring's error interpolated log-log between its counts).
pub fn projective_more_precise(rows: &[SweepRow], measure: StaticMeasure, methods: &Methods) -> Conclusion {
    let mut ev_a = Vec::new();
    let mut ev_b = Vec::new();
    for cell in cells(rows) {
        if let (Some((p, pr)), Some((q, qr))) = (
            best(&cell.family(PROJECTIVE, methods), |r| measure.value(r)),
            best(&cell.family(POSITION_BASED, methods), |r| measure.value(r)),
        ) {
            let c = compare(p, q, RESOLUTION_M);
            ev_a.push(Evidence {
                agrees: Some(c == Compare::Less),
                text: format!(
                    "{}: projective best {} ({}) vs position-based best {} ({}){}",
                    cell.label(),
                    fmt_m(p),
                    row_label(pr),
                    fmt_m(q),
                    row_label(qr),
                    match c {
                        Compare::Less => "",
                        Compare::Similar => " — no more precise",
                        Compare::Greater => " — less precise",
                    }
                ),
            });
        }
        let fms: Vec<(usize, f64)> =
            cell.method("fast-mass-spring").iter().filter_map(|r| Some((r.iterations?, measure.value(r)?))).collect();
        if fms.is_empty() {
            continue;
        }
        for admm in cell.method("admm-pd") {
            let (Some(n), Some(a)) = (admm.iterations, measure.value(admm)) else { continue };
            let Some(f) = interpolate_iterations(&fms, n) else {
                ev_b.push(Evidence {
                    agrees: None,
                    text: format!("{}: admm-pd {n} it outside fast mass-spring's counts", cell.label()),
                });
                continue;
            };
            let c = compare(a, f, RESOLUTION_M);
            ev_b.push(Evidence {
                agrees: Some(c == Compare::Less),
                text: format!(
                    "{}, {n} it: admm-pd {} vs fast-mass-spring {}{}",
                    cell.label(),
                    fmt_m(a),
                    fmt_m(f),
                    match c {
                        Compare::Less => "",
                        Compare::Similar => " — no better",
                        Compare::Greater => " — worse",
                    }
                ),
            });
        }
    }
    let a = Check::new(
        "Projective Dynamics is more precise than position-based methods",
        format!("per cell: smallest {} over fast mass-spring and ADMM vs over XPBD and PBD", measure.column()),
        ev_a,
    );
    let b = Check::new(
        "ADMM is more precise than fast mass-spring at the same iteration count",
        format!(
            "per ADMM row: its {} vs fast mass-spring's in the same cell, interpolated log-log to the same count",
            measure.column()
        ),
        ev_b,
    );
    let why = if a.verdict == Verdict::Untested && b.verdict == Verdict::Untested {
        "The sweep lacks the Projective Dynamics methods or the methods they are compared with.".to_string()
    } else {
        format!(
            "By the {}, the Projective Dynamics family was clearly more precise than the position-based methods \
             in {} cells; ADMM beat fast mass-spring at equal iterations in {} comparisons{}.",
            measure.describe(),
            a.tally(),
            b.tally(),
            if b.verdict == Verdict::NotSupported {
                " — per iteration they reach the same precision, so fast mass-spring is not the limited one here"
            } else {
                ""
            }
        ) + if measure == StaticMeasure::StaticBias && b.verdict != Verdict::Untested {
            // tests/warm_start.rs: from xₙ + dt·vₙ every study row's bias is ≤ 3e-14 m.
            " Their static bias is their first iterate's, not the methods': the sweep starts them at the \
             inertial prediction y, which carries dt²·g; from x_n + dt·v_n (warm_start=extrapolated, Liu et \
             al. 2013) both keep the exact equilibrium at any iteration count."
        } else {
            ""
        }
    };
    Conclusion::new(3, STUDY_CONCLUSIONS[2], Some(measure), vec![a, b], why)
}

// ---------------------------------------------------------------------------------------
// 4. Fast mass-spring: fewer iterations → more damping.

/// Conclusion 4: for fast mass-spring in each cell, neighbouring iteration counts (fewer,
/// more): `energy_loss_per_oscillation` is larger by more than [`DAMPING_MARGIN`] with
/// fewer iterations. Only rows that oscillated (an Ek period is defined) and did not
/// diverge are compared; no clear change counts against.
pub fn fast_mass_spring_damping(rows: &[SweepRow]) -> Conclusion {
    let mut ev = Vec::new();
    for cell in cells(rows) {
        let list = cell.method("fast-mass-spring");
        for w in list.windows(2) {
            let (few, many) = (w[0], w[1]);
            let loss = |r: &SweepRow| {
                if diverged(r) || r.ek_period_s.is_none() { None } else { r.energy_loss_per_oscillation }
            };
            let label =
                format!("{}: {} → {} it", cell.label(), few.iterations.unwrap_or(0), many.iterations.unwrap_or(0));
            let (Some(a), Some(b)) = (loss(few), loss(many)) else {
                ev.push(Evidence { agrees: None, text: format!("{label}: no oscillation to measure") });
                continue;
            };
            let agrees = a > b + DAMPING_MARGIN;
            let what = if agrees {
                "fewer damp more"
            } else if a < b - DAMPING_MARGIN {
                "fewer damp less"
            } else {
                "no clear change"
            };
            ev.push(Evidence {
                agrees: Some(agrees),
                text: format!("{label}: energy lost per oscillation {a:.3} → {b:.3} ({what})"),
            });
        }
    }
    let check = Check::new(
        "fewer iterations → more energy lost per oscillation",
        format!(
            "neighbouring fast mass-spring counts per cell, rows that oscillated; agrees when the loss with fewer \
             iterations is > {DAMPING_MARGIN} larger"
        ),
        ev,
    );
    let why = if check.verdict == Verdict::Untested {
        "The sweep has no cell with two fast mass-spring iteration counts that both oscillated.".to_string()
    } else {
        let less = check.evidence.iter().filter(|e| e.text.ends_with("(fewer damp less)")).count();
        let same = check.evidence.iter().filter(|e| e.text.ends_with("(no clear change)")).count();
        format!(
            "Fewer iterations lost clearly more energy per oscillation in {} pairs, clearly less in {less} and about \
             the same in {same}.",
            check.tally()
        )
    };
    Conclusion::new(4, STUDY_CONCLUSIONS[3], None, vec![check], why)
}

// ---------------------------------------------------------------------------------------
// 5. XPBD good dynamics, more error; fast mass-spring reaches the implicit solution;
//    ADMM combines both.

/// Conclusion 5, in four checks per cell: (a) XPBD's best [`dynamic_error`] is not
/// clearly worse than the implicit methods' best; (b) XPBD's static error is clearly
/// larger (as in conclusion 2); (c) fast mass-spring at its highest count is within
/// [`LITTLE_ERROR_M`] of backward Euler's best error; (d) ADMM does both: within
/// [`LITTLE_ERROR_M`] of backward Euler at its highest count and its best dynamic error
/// not clearly worse than XPBD's.
pub fn combined_sides(rows: &[SweepRow], measure: StaticMeasure, methods: &Methods) -> Conclusion {
    let mut ev_a = Vec::new();
    let mut ev_c = Vec::new();
    let mut ev_d = Vec::new();
    for cell in cells(rows) {
        let xpbd = cell.method("xpbd");
        let xd = best(&xpbd, dynamic_error);
        if let (Some((x, xr)), Some((i, ir))) = (xd, best(&cell.family(IMPLICIT, methods), dynamic_error)) {
            let c = compare(x, i, DYNAMICS_MARGIN);
            ev_a.push(Evidence {
                agrees: Some(c != Compare::Greater),
                text: format!(
                    "{}: dynamic error xpbd {} ({}) vs implicit best {} ({})",
                    cell.label(),
                    fmt_rel(x),
                    row_label(xr),
                    fmt_rel(i),
                    row_label(ir)
                ),
            });
        }
        let be = best(&cell.method("backward-euler"), |r| measure.value(r));
        let within = |r: &SweepRow, be: f64| measure.value(r).map(|e| e.is_finite() && e <= be + LITTLE_ERROR_M);
        if let (Some(fms), Some((b, _))) = (cell.method("fast-mass-spring").last().copied(), be)
            && b.is_finite()
            && let Some(ok) = within(fms, b)
        {
            ev_c.push(Evidence {
                agrees: Some(ok),
                text: format!(
                    "{}: {} {} vs backward Euler best {}",
                    cell.label(),
                    row_label(fms),
                    measure.value(fms).map_or("-".into(), fmt_m),
                    fmt_m(b)
                ),
            });
        }
        let admm = cell.method("admm-pd");
        if let (Some(top), Some((b, _))) = (admm.last().copied(), be)
            && b.is_finite()
            && let Some(static_ok) = within(top, b)
        {
            let ad = best(&admm, dynamic_error);
            let (agrees, dyn_text) = match (ad, xd) {
                (Some((a, _)), Some((x, _))) => {
                    let dyn_ok = compare(a, x, DYNAMICS_MARGIN) != Compare::Greater;
                    (Some(static_ok && dyn_ok), format!("dynamic error {} vs xpbd {}", fmt_rel(a), fmt_rel(x)))
                }
                _ => (None, "dynamic error not defined".to_string()),
            };
            ev_d.push(Evidence {
                agrees,
                text: format!(
                    "{}: {} {} vs backward Euler {}; {dyn_text}",
                    cell.label(),
                    row_label(top),
                    measure.value(top).map_or("-".into(), fmt_m),
                    fmt_m(b)
                ),
            });
        }
    }
    let a = Check::new(
        "XPBD's dynamics are as good as the implicit methods'",
        format!(
            "per cell: smallest dynamic error (max of |period error|, |first Ek peak error|, |loss − reference loss|) \
             of XPBD vs the implicit methods; agrees unless clearly larger (×{CLEAR_RATIO} and > {DYNAMICS_MARGIN})"
        ),
        ev_a,
    );
    let b = xpbd_vs_implicit(rows, measure, methods);
    let c = Check::new(
        "fast mass-spring reaches the implicit solution with little error",
        format!(
            "per cell: {} of fast mass-spring's highest count ≤ backward Euler's best + {LITTLE_ERROR_M:e} m",
            measure.column()
        ),
        ev_c,
    );
    let d = Check::new(
        format!("ADMM combines both: little {} and XPBD-like dynamics", measure.describe()),
        format!(
            "per cell: ADMM's highest count within {LITTLE_ERROR_M:e} m of backward Euler and its best dynamic error \
             not clearly above XPBD's"
        ),
        ev_d,
    );
    let why = format!(
        "XPBD's dynamic error (period, first Ek peak, energy loss) matched the implicit methods' in {} cells and its \
         {} was clearly larger in {}; fast mass-spring came within {} mm of backward Euler's {} in {} cells, ADMM \
         did that with XPBD-like dynamics in {}.",
        a.tally(),
        measure.describe(),
        b.tally(),
        LITTLE_ERROR_M * 1e3,
        measure.describe(),
        c.tally(),
        d.tally()
    );
    Conclusion::new(5, STUDY_CONCLUSIONS[4], Some(measure), vec![a, b, c, d], why)
}
