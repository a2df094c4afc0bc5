//! The rules that check the study's conclusions (docs/STUDY.md §6), on synthetic tables built
//! to support and to contradict each one, plus the shared helpers (verdict thresholds,
//! clear differences, interpolation) and a real small sweep.

use springbench::Methods;
use springbench::conclusions::{
    Compare, StaticMeasure, Verdict, check_all, check_all_with, combined_sides, compare, default_measure,
    fast_mass_spring_damping, interpolate_iterations, more_work_less_error, projective_more_precise, xpbd_less_precise,
};
use springbench::sweep::{SweepGrid, SweepRow, sweep};

/// A row at rest with every measured column empty.
fn row(method: &str, iterations: Option<usize>, dt: f64, k: f64) -> SweepRow {
    SweepRow {
        method: method.into(),
        iterations,
        time_step_s: dt,
        stiffness_n_per_m: k,
        nodes: 10,
        scene: "rope".into(),
        outcome: springbench::OutcomeKind::Rest,
        diverged_at_s: None,
        divergence: None,
        time_to_rest_s: Some(1.0),
        simulated_s: 2.0,
        steps: (2.0 / dt) as usize,
        error_max_m: None,
        error_rms_m: None,
        error_vs_study_base_max_m: None,
        error_vs_study_base_rms_m: None,
        static_bias_max_m: None,
        static_status: None,
        static_residual_m: None,
        static_applications: None,
        ek_first_peak_j: None,
        ek_first_peak_time_s: None,
        ek_peak_2_j: None,
        ek_peak_2_time_s: None,
        ek_peak_3_j: None,
        ek_peak_3_time_s: None,
        ek_peak_count: 0,
        ek_period_s: None,
        ek_period_window_s: None,
        ek_period_reference_s: None,
        period_error: None,
        ek_first_peak_reference_j: None,
        ek_first_peak_error: None,
        energy_loss_per_oscillation: None,
        energy_loss_per_oscillation_reference: None,
        mean_iterations: iterations.unwrap_or(1) as f64,
        wall_s: 1e-3,
        wall_per_step_s: 1e-6,
        wall_per_simulated_s: 1e-3,
        cpu_s: Some(1e-3),
        cpu_per_simulated_s: Some(1e-3),
        damping_ratio_mode1: None,
        damping_ratio_target_mode1: None,
        numerical_damping_mode1: None,
        period_mode1_s: None,
        period_error_mode1: None,
        damping_window_mode1: None,
        trajectory_error_max_m: None,
        trajectory_error_rms_m: None,
        trajectory_error_window_s: None,
        recorded: Default::default(),
    }
}

/// A row with its static bias and its error against the exact equilibrium set to `bias`.
fn biased(method: &str, iterations: Option<usize>, dt: f64, k: f64, bias: f64) -> SweepRow {
    SweepRow { static_bias_max_m: Some(bias), error_max_m: Some(bias), ..row(method, iterations, dt, k) }
}

fn diverged(mut r: SweepRow) -> SweepRow {
    r.outcome = springbench::OutcomeKind::Diverged;
    r.diverged_at_s = Some(0.5);
    r.divergence = Some(springbench::Divergence::Energy);
    r
}

/// A row that oscillated, with dynamic errors and damping.
fn dynamic(mut r: SweepRow, period_error: f64, peak_error: f64, loss: f64) -> SweepRow {
    r.ek_period_s = Some(0.3);
    r.period_error = Some(period_error);
    r.ek_first_peak_error = Some(peak_error);
    r.energy_loss_per_oscillation = Some(loss);
    r.energy_loss_per_oscillation_reference = Some(0.0);
    r
}

const DTS: [f64; 3] = [0.1, 0.01, 0.001];

#[test]
fn verdict_thresholds_and_combination() {
    assert_eq!(Verdict::from_counts(0, 0), Verdict::Untested);
    assert_eq!(Verdict::from_counts(3, 1), Verdict::Supported);
    assert_eq!(Verdict::from_counts(2, 1), Verdict::Mixed);
    assert_eq!(Verdict::from_counts(1, 3), Verdict::NotSupported);
    assert_eq!(Verdict::from_counts(0, 5), Verdict::NotSupported);
    use Verdict::*;
    assert_eq!(Verdict::combine([Supported, Supported, Untested]), Supported);
    assert_eq!(Verdict::combine([NotSupported, Untested]), NotSupported);
    assert_eq!(Verdict::combine([Supported, NotSupported]), Mixed);
    assert_eq!(Verdict::combine([Untested, Untested]), Untested);
    assert_eq!(Verdict::combine([]), Untested);
}

#[test]
fn clear_differences_need_a_ratio_and_an_absolute_gap() {
    assert_eq!(compare(1e-3, 2e-3, 1e-6), Compare::Less);
    assert_eq!(compare(2e-3, 1e-3, 1e-6), Compare::Greater);
    assert_eq!(compare(1e-3, 1.2e-3, 1e-6), Compare::Similar, "20 % is not clear");
    assert_eq!(compare(1e-9, 1e-7, 1e-6), Compare::Similar, "100× but below a micrometre");
    assert_eq!(compare(0.5, f64::INFINITY, 1e-6), Compare::Less, "diverged is worse than anything");
    assert_eq!(compare(f64::INFINITY, f64::INFINITY, 1e-6), Compare::Similar);
}

#[test]
fn iteration_interpolation_is_log_log() {
    let p = [(1, 1e-1), (100, 1e-3)];
    assert!((interpolate_iterations(&p, 10).unwrap() - 1e-2).abs() < 1e-12);
    assert_eq!(interpolate_iterations(&p, 1), Some(1e-1));
    assert_eq!(interpolate_iterations(&p, 200), None, "outside the counts");
    assert_eq!(interpolate_iterations(&[(1, f64::INFINITY), (100, 1e-3)], 10), None);
}

#[test]
fn default_measure_is_the_static_bias_when_present() {
    let with = vec![biased("xpbd", Some(20), 0.01, 1e3, 1e-3)];
    assert_eq!(default_measure(&with), StaticMeasure::StaticBias);
    let without = vec![SweepRow { error_max_m: Some(1e-3), ..row("xpbd", Some(20), 0.01, 1e3) }];
    assert_eq!(default_measure(&without), StaticMeasure::ErrorVsExact);
}

// 1. More work → less error -------------------------------------------------------------

/// xpbd at 1/20/50 iterations and three dts; error = base × factor^(rank).
fn work_table(iteration_factor: f64, dt_factor: f64) -> Vec<SweepRow> {
    let mut rows = Vec::new();
    for (i, n) in [1, 20, 50].into_iter().enumerate() {
        for (j, dt) in DTS.into_iter().enumerate() {
            let e = 1e-2 * iteration_factor.powi(i as i32) * dt_factor.powi(j as i32);
            rows.push(biased("xpbd", Some(n), dt, 1e3, e));
        }
    }
    rows
}

#[test]
fn more_work_less_error_supported_when_error_falls_with_iterations_and_dt() {
    let c = more_work_less_error(&work_table(0.1, 0.2), StaticMeasure::StaticBias);
    assert_eq!(c.checks[0].verdict, Verdict::Supported, "{:#?}", c.checks[0]);
    assert_eq!(c.checks[0].agree, 6, "2 neighbouring pairs × 3 dts");
    assert_eq!(c.checks[1].verdict, Verdict::Supported);
    assert_eq!(c.checks[1].agree, 6, "2 neighbouring pairs × 3 counts");
    assert_eq!(c.verdict, Verdict::Supported);
    assert!(c.why.contains("6 of 6"), "{}", c.why);
}

#[test]
fn more_work_less_error_not_supported_when_error_grows_or_stalls() {
    // Error grows with iterations and does not change with dt.
    let c = more_work_less_error(&work_table(3.0, 1.0), StaticMeasure::StaticBias);
    assert_eq!(c.checks[0].verdict, Verdict::NotSupported);
    assert_eq!(c.checks[1].verdict, Verdict::NotSupported, "no clear change counts against");
    assert_eq!(c.verdict, Verdict::NotSupported);
    // Iterations help but dt does not: mixed.
    let c = more_work_less_error(&work_table(0.1, 1.0), StaticMeasure::StaticBias);
    assert_eq!(
        (c.checks[0].verdict, c.checks[1].verdict, c.verdict),
        (Verdict::Supported, Verdict::NotSupported, Verdict::Mixed)
    );
}

#[test]
fn rows_of_two_scenes_of_the_same_size_are_never_compared() {
    // Each scene alone supports the claim (6 of 6 pairs); interleaved in one table, a pair
    // across the scenes would compare a cloth's error with another cloth's.
    let scene = |name: &str, rows: Vec<SweepRow>| -> Vec<SweepRow> {
        rows.into_iter().map(|r| SweepRow { scene: name.into(), ..r }).collect()
    };
    let a = scene("cloth", work_table(0.1, 0.2));
    let b = scene(
        "cloth:shear=0.5",
        work_table(0.1, 0.2)
            .into_iter()
            .map(|r| SweepRow {
                static_bias_max_m: r.static_bias_max_m.map(|e| e * 1e3),
                error_max_m: r.error_max_m.map(|e| e * 1e3),
                ..r
            })
            .collect(),
    );
    let mixed: Vec<SweepRow> = a.iter().zip(&b).flat_map(|(x, y)| [x.clone(), y.clone()]).collect();
    let c = more_work_less_error(&mixed, StaticMeasure::StaticBias);
    assert_eq!((c.checks[0].agree, c.checks[0].evidence.len()), (12, 12), "{:#?}", c.checks[0]);
    assert_eq!((c.checks[1].agree, c.checks[1].evidence.len()), (12, 12), "{:#?}", c.checks[1]);
    assert!(c.checks[0].evidence.iter().all(|e| e.text.contains(" cloth")), "cells name their scene");
    assert!(c.checks[1].evidence.iter().any(|e| e.text.contains("cloth:shear=0.5")));
}

#[test]
fn more_work_pairs_at_the_resolution_or_diverged_are_handled() {
    // Exact everywhere: nothing to improve, nothing counted.
    let exact: Vec<SweepRow> =
        work_table(1.0, 1.0).into_iter().map(|r| biased(&r.method, r.iterations, r.time_step_s, 1e3, 0.0)).collect();
    let c = more_work_less_error(&exact, StaticMeasure::StaticBias);
    assert_eq!(c.verdict, Verdict::Untested);
    assert!(c.checks.iter().all(|k| k.excluded > 0 && k.agree + k.disagree == 0));
    // Diverging with less work, converging with more: agrees.
    let rows = vec![diverged(biased("xpbd", Some(1), 0.01, 1e6, 0.5)), biased("xpbd", Some(20), 0.01, 1e6, 1e-3)];
    let c = more_work_less_error(&rows, StaticMeasure::StaticBias);
    assert_eq!((c.checks[0].agree, c.checks[0].disagree), (1, 0));
    // The reference is not a "work" knob and is left out.
    let rows = vec![biased("reference", None, 0.1, 1e3, 1e-2), biased("reference", None, 0.01, 1e3, 1e-1)];
    assert_eq!(more_work_less_error(&rows, StaticMeasure::StaticBias).verdict, Verdict::Untested);
}

// 2. XPBD is not as precise -------------------------------------------------------------

fn precision_table(xpbd: [f64; 3], implicit: f64) -> Vec<SweepRow> {
    let mut rows = Vec::new();
    for dt in DTS {
        for (n, e) in [1, 20, 50].into_iter().zip(xpbd) {
            rows.push(biased("xpbd", Some(n), dt, 1e3, e));
        }
        rows.push(biased("backward-euler", Some(5), dt, 1e3, implicit));
        rows.push(biased("fast-mass-spring", Some(30), dt, 1e3, implicit * 2.0));
    }
    rows
}

#[test]
fn xpbd_less_precise_supported_when_it_stays_above_the_implicit_methods() {
    let c =
        xpbd_less_precise(&precision_table([1e-1, 1e-2, 1e-2], 1e-5), StaticMeasure::StaticBias, &Methods::builtin());
    assert_eq!(c.checks[0].verdict, Verdict::Supported);
    assert_eq!(c.checks[1].verdict, Verdict::Supported, "50 iterations still 1e-2");
    assert_eq!(c.verdict, Verdict::Supported);
}

#[test]
fn xpbd_less_precise_not_supported_when_it_matches_them() {
    let c =
        xpbd_less_precise(&precision_table([1e-1, 1e-3, 1.1e-5], 1e-5), StaticMeasure::StaticBias, &Methods::builtin());
    assert_eq!(c.checks[0].verdict, Verdict::NotSupported, "{:#?}", c.checks[0]);
    assert_eq!(c.checks[1].verdict, Verdict::NotSupported, "more iterations reached the implicit precision");
    assert_eq!(c.verdict, Verdict::NotSupported);
    // XPBD's best count matches the implicit methods but its highest does not (its error rises
    // again at 50 iterations): the two claims disagree.
    let c =
        xpbd_less_precise(&precision_table([1e-1, 1e-5, 1e-2], 1e-5), StaticMeasure::StaticBias, &Methods::builtin());
    assert_eq!((c.checks[0].verdict, c.checks[1].verdict), (Verdict::NotSupported, Verdict::Supported));
    assert_eq!(c.verdict, Verdict::Mixed);
}

// 3. Projective Dynamics reaches higher precision; ADMM better than fast mass-spring ----

fn projective_table(admm: [f64; 3], fms: [f64; 3], position_based: f64) -> Vec<SweepRow> {
    let mut rows = Vec::new();
    for dt in DTS {
        for (n, e) in [1, 20, 50].into_iter().zip(admm) {
            rows.push(biased("admm-pd", Some(n), dt, 1e6, e));
        }
        for (n, e) in [1, 20, 50].into_iter().zip(fms) {
            rows.push(biased("fast-mass-spring", Some(n), dt, 1e6, e));
        }
        rows.push(biased("xpbd", Some(20), dt, 1e6, position_based));
        rows.push(biased("pbd", Some(20), dt, 1e6, position_based * 3.0));
    }
    rows
}

#[test]
fn projective_supported_when_admm_beats_fast_mass_spring_and_both_beat_xpbd() {
    let c = projective_more_precise(
        &projective_table([1e-2, 1e-4, 1e-6], [1e-2, 1e-3, 1e-4], 1e-1),
        StaticMeasure::StaticBias,
        &Methods::builtin(),
    );
    assert_eq!(c.checks[0].verdict, Verdict::Supported);
    // At 1 iteration they tie (counts against), at 20 and 50 ADMM is clearly better: 6 of 9.
    assert_eq!((c.checks[1].agree, c.checks[1].disagree), (6, 3));
    assert_eq!(c.checks[1].verdict, Verdict::Mixed);
    let c = projective_more_precise(
        &projective_table([1e-3, 1e-4, 1e-6], [1e-2, 1e-3, 1e-4], 1e-1),
        StaticMeasure::StaticBias,
        &Methods::builtin(),
    );
    assert_eq!(c.verdict, Verdict::Supported);
}

#[test]
fn projective_not_supported_when_admm_equals_fast_mass_spring_and_xpbd_is_as_precise() {
    let same = [1e-2, 1e-3, 1e-4];
    let c =
        projective_more_precise(&projective_table(same, same, 1e-4), StaticMeasure::StaticBias, &Methods::builtin());
    assert_eq!(c.checks[0].verdict, Verdict::NotSupported, "XPBD as precise as the best PD row");
    assert_eq!(c.checks[1].verdict, Verdict::NotSupported);
    assert_eq!(c.verdict, Verdict::NotSupported);
    assert!(c.why.contains("same precision"), "{}", c.why);
    // ADMM at counts fast mass-spring never ran: interpolated between them.
    let mut rows = projective_table(same, same, 1e-1);
    rows.retain(|r| !(r.method == "admm-pd" && r.iterations != Some(1)));
    rows.push(biased("admm-pd", Some(10), 0.01, 1e6, 1e-5));
    let c = projective_more_precise(&rows, StaticMeasure::StaticBias, &Methods::builtin());
    let ev = c.checks[1].evidence.iter().find(|e| e.text.contains("10 it")).expect("interpolated comparison");
    assert_eq!(ev.agrees, Some(true), "{}", ev.text);
}

// 4. Fast mass-spring: fewer iterations → more damping -------------------------------------

fn damping_table(losses: [f64; 3]) -> Vec<SweepRow> {
    let mut rows = Vec::new();
    for dt in [0.01, 0.001] {
        for (n, l) in [1, 30, 70].into_iter().zip(losses) {
            rows.push(dynamic(biased("fast-mass-spring", Some(n), dt, 1e3, 1e-4), 0.1, -0.1, l));
        }
    }
    rows
}

#[test]
fn damping_supported_when_fewer_iterations_lose_more_energy() {
    let c = fast_mass_spring_damping(&damping_table([0.6, 0.3, 0.1]));
    assert_eq!(c.verdict, Verdict::Supported);
    assert_eq!(c.checks[0].agree, 4);
}

#[test]
fn damping_not_supported_when_fewer_iterations_lose_less_or_the_same() {
    assert_eq!(fast_mass_spring_damping(&damping_table([0.1, 0.3, 0.6])).verdict, Verdict::NotSupported);
    let c = fast_mass_spring_damping(&damping_table([0.35, 0.35, 0.349]));
    assert_eq!(c.verdict, Verdict::NotSupported, "no clear change is no support");
    assert!(c.why.contains("about the same in 4"), "{}", c.why);
    // Rows that never oscillated (no Ek period) and diverged rows are not compared.
    let mut rows = damping_table([0.6, 0.3, 0.1]);
    for r in &mut rows {
        r.ek_period_s = None;
    }
    assert_eq!(fast_mass_spring_damping(&rows).verdict, Verdict::Untested);
    let rows: Vec<SweepRow> = damping_table([0.6, 0.3, 0.1]).into_iter().map(diverged).collect();
    assert_eq!(fast_mass_spring_damping(&rows).verdict, Verdict::Untested);
}

// 5. XPBD good dynamics but more error; fast mass-spring reaches the implicit solution;
//    ADMM combines both ------------------------------------------------------------------

/// One cell per dt: backward Euler exact, XPBD with `xpbd_dyn` dynamic error and 1e-2 m
/// bias, fast mass-spring and ADMM with `fms_bias` / `admm_bias` and their dynamics.
fn sides_table(xpbd_dyn: f64, be_dyn: f64, fms_bias: f64, admm_bias: f64, admm_dyn: f64) -> Vec<SweepRow> {
    let mut rows = Vec::new();
    for dt in [0.01, 0.001] {
        rows.push(dynamic(biased("backward-euler", Some(5), dt, 1e3, 0.0), be_dyn, be_dyn, 0.0));
        rows.push(dynamic(biased("xpbd", Some(20), dt, 1e3, 1e-2), xpbd_dyn, xpbd_dyn, 0.0));
        rows.push(dynamic(biased("fast-mass-spring", Some(30), dt, 1e3, fms_bias), be_dyn, be_dyn, 0.0));
        rows.push(dynamic(biased("admm-pd", Some(20), dt, 1e3, admm_bias), admm_dyn, admm_dyn, 0.0));
    }
    rows
}

#[test]
fn combined_sides_supported_when_each_method_shows_its_side() {
    let c = combined_sides(&sides_table(0.1, 0.12, 1e-5, 1e-5, 0.1), StaticMeasure::StaticBias, &Methods::builtin());
    for k in &c.checks {
        assert_eq!(k.verdict, Verdict::Supported, "{:#?}", k);
    }
    assert_eq!(c.verdict, Verdict::Supported);
}

#[test]
fn combined_sides_not_supported_when_each_side_fails() {
    // XPBD's dynamics clearly worse; fast mass-spring and ADMM far from backward Euler.
    let rows = sides_table(0.5, 0.1, 5e-2, 5e-2, 0.1);
    let c = combined_sides(&rows, StaticMeasure::StaticBias, &Methods::builtin());
    assert_eq!(c.checks[0].verdict, Verdict::NotSupported, "XPBD dynamics");
    assert_eq!(c.checks[1].verdict, Verdict::Supported, "XPBD's static error is still larger");
    assert_eq!(c.checks[2].verdict, Verdict::NotSupported, "fast mass-spring 5 cm off");
    assert_eq!(c.checks[3].verdict, Verdict::NotSupported, "ADMM 5 cm off");
    assert_eq!(c.verdict, Verdict::Mixed);
    // ADMM accurate but with clearly worse dynamics than XPBD: its check fails.
    let c = combined_sides(&sides_table(0.1, 0.12, 1e-5, 1e-5, 0.4), StaticMeasure::StaticBias, &Methods::builtin());
    assert_eq!(c.checks[3].verdict, Verdict::NotSupported);
}

// Whole tables ----------------------------------------------------------------------------

#[test]
fn a_one_row_table_tests_nothing_and_says_so() {
    let rows = vec![biased("xpbd", Some(20), 0.01, 1e3, 1e-3)];
    for c in check_all(&rows, &Methods::builtin()) {
        assert_eq!(c.verdict, Verdict::Untested, "{}: {:#?}", c.number, c);
        assert!(!c.why.is_empty());
    }
}

#[test]
fn every_conclusion_is_checked_on_a_real_small_sweep() {
    let grid = SweepGrid {
        methods: ["backward-euler", "xpbd", "fast-mass-spring", "admm-pd"].map(String::from).to_vec(),
        iterations: [("xpbd", vec![1, 20]), ("fast-mass-spring", vec![1, 30]), ("admm-pd", vec![1, 20])]
            .into_iter()
            .map(|(m, v)| (m.to_string(), v))
            .collect(),
        time_steps: vec![0.01, 0.005],
        stiffnesses: vec![1e3],
        horizon: 8.0,
        reference_window: 2.0,
        ..SweepGrid::default()
    };
    let rows = sweep(&grid, None, Some(2), &|_, _| {}, &Methods::builtin()).unwrap();
    let all = check_all(&rows, &Methods::builtin());
    assert_eq!(all.iter().map(|c| c.number).collect::<Vec<_>>(), vec![1, 2, 3, 4, 5]);
    // This grid has every method the rules compare: none is left untested.
    for c in &all {
        assert_ne!(c.verdict, Verdict::Untested, "{}: {}", c.number, c.why);
        for k in &c.checks {
            assert_eq!(k.evidence.len(), k.agree + k.disagree + k.excluded);
        }
    }
    // XPBD's bias at k = 1e3, dt = 0.01 is 0.4 mm against an exact backward Euler.
    assert_eq!(all[1].checks[0].verdict, Verdict::Supported, "{:#?}", all[1].checks[0]);
    // Every measure gives a verdict for every conclusion.
    for m in StaticMeasure::ALL {
        assert_eq!(check_all_with(&rows, m, &Methods::builtin()).len(), 5);
    }
}
