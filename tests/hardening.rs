//! The misleading results of the hardening issue, fixed at their cause: a divergence
//! verdict that does not depend on what a method ignores, stability classes that read the
//! rest shape, the rest rule without gravity, and one checked step for every caller.

mod common;

use common::iterations;
use springbench::run::{RunOptions, run};
use springbench::stability::{Class, StabilityGrid, classify, stability_map};
use springbench::sweep::SweepRow;
use springbench::{Divergence, Outcome, OutcomeKind, Rope, Scene, State, StepCheck, Vector, build_integrator};

fn rope(k: f64) -> Scene<2> {
    Rope { stiffness: k, ..Rope::default() }.build().unwrap()
}

#[test]
fn pbd_verdict_does_not_depend_on_the_stiffness_it_ignores() {
    // PBD's motion is the same at every k; the old bound (Ek + elastic energy at k) called
    // it diverged at k = 1e6 and 1e7 but not at 1e2.
    let runs: Vec<_> = [1e2, 1e3, 1e6, 1e7]
        .iter()
        .map(|&k| {
            let scene = rope(k);
            let mut pbd = build_integrator("pbd", &scene, 0.1, &iterations(1, &[])).unwrap();
            run(&scene, pbd.as_mut(), None, &RunOptions::default()).unwrap()
        })
        .collect();
    for r in &runs[1..] {
        assert_eq!(r.outcome, runs[0].outcome);
        assert_eq!(r.final_state, runs[0].final_state, "same motion at every k");
    }
    assert!(!matches!(runs[0].outcome, Outcome::Diverged { .. }), "{:?}", runs[0].outcome);
}

#[test]
fn an_explicit_blow_up_is_still_caught_by_kinetic_energy() {
    let scene = rope(1e6);
    let mut se = build_integrator("symplectic-euler", &scene, 0.01, &Default::default()).unwrap();
    let r = run(&scene, se.as_mut(), None, &RunOptions::default()).unwrap();
    match &r.outcome {
        Outcome::Diverged { time, reason } => {
            assert!(*time < 0.1, "{time}");
            assert!(matches!(reason, Divergence::Energy | Divergence::NonFinite | Divergence::Extent));
        }
        o => panic!("symplectic Euler at 0.01 s, k = 1e6 must diverge: {o:?}"),
    }
    assert!(r.final_state.is_finite());
}

#[test]
fn a_free_falling_scene_is_not_diverged() {
    // Nothing pinned: kinetic energy grows without bound in free fall, but it is the centre
    // of mass's; in its frame the scene is still.
    let scene = Rope { pinned: vec![], ..Rope::default() }.build::<2>().unwrap();
    let mut be = build_integrator("symplectic-euler", &scene, 0.001, &Default::default()).unwrap();
    let options = RunOptions { horizon: 100.0, stop_at_rest: false, ..RunOptions::default() };
    let r = run(&scene, be.as_mut(), None, &options).unwrap();
    assert_eq!(r.outcome.kind(), OutcomeKind::Horizon, "{:?}", r.outcome);
    assert!(r.energies.last().unwrap().kinetic > 1e5, "it did fall far");
}

#[test]
fn rest_needs_motion_or_a_static_start() {
    // No gravity: the straight rope is a static equilibrium, at rest from t = 0.
    let still = Rope { gravity: 0.0, ..Rope::default() }.build::<2>().unwrap();
    let mut be = build_integrator("backward-euler", &still, 0.01, &Default::default()).unwrap();
    let r = run(&still, be.as_mut(), None, &RunOptions::default()).unwrap();
    assert_eq!((r.outcome.kind(), r.time_to_rest), (OutcomeKind::Rest, Some(0.0)));
    // Faint gravity: the rope moves but Ek never reaches 1e-3 J. The old rule called it
    // at rest at t = 0 after one second; it is still moving.
    let faint = Rope { gravity: 1e-3, ..Rope::default() }.build::<2>().unwrap();
    let mut be = build_integrator("backward-euler", &faint, 0.01, &Default::default()).unwrap();
    let r = run(&faint, be.as_mut(), None, &RunOptions { horizon: 3.0, ..RunOptions::default() }).unwrap();
    assert!(r.energies.iter().all(|e| e.kinetic < 1e-3) && r.energies.iter().any(|e| e.kinetic > 0.0));
    assert_eq!(r.outcome.kind(), OutcomeKind::Horizon, "{:?} at {:?}", r.outcome, r.time_to_rest);
}

#[test]
fn stability_classes_read_the_rest_shape_not_the_leftover_swing() {
    // Converged backward Euler at k = 1e8, dt = 1e-4 rests with 0.27 mm of swing that the
    // Ek < 1e-3 J rule allows; its rest shape is exact. It used to be `inaccurate`.
    let grid = StabilityGrid {
        methods: vec!["backward-euler".into()],
        iterations: vec![100],
        time_steps: vec![1e-4],
        stiffnesses: vec![1e8],
        ..StabilityGrid::default()
    };
    let rows = stability_map(&grid, Some(1), &|_, _| {}, &springbench::Methods::builtin()).unwrap();
    let r = &rows[0];
    assert_eq!(r.class, Class::Ok, "{r:?}");
    assert!(r.static_bias_max_m.unwrap() < 1e-9, "{:?}", r.static_bias_max_m);
    // A synthetic row: large final error (swing), tiny rest-shape bias → ok; and the other way.
    let row = |bias: Option<f64>, error: f64| SweepRow {
        static_bias_max_m: bias,
        error_max_m: Some(error),
        outcome: OutcomeKind::Rest,
        ..serde_json::from_value(serde_json::json!({
            "method": "fast-mass-spring", "iterations": 20, "time_step_s": 0.01, "stiffness_n_per_m": 1e3,
            "nodes": 10, "outcome": "rest", "diverged_at_s": null, "divergence": null, "time_to_rest_s": 1.0,
            "simulated_s": 2.0, "steps": 200, "error_max_m": 0.0, "error_rms_m": 0.0,
            "error_vs_study_base_max_m": null, "error_vs_study_base_rms_m": null, "static_bias_max_m": null,
            "ek_first_peak_j": null, "ek_first_peak_time_s": null, "ek_peak_2_j": null, "ek_peak_2_time_s": null,
            "ek_peak_3_j": null, "ek_peak_3_time_s": null, "ek_peak_count": 0, "ek_period_s": null,
            "ek_period_window_s": null, "ek_period_reference_s": null, "period_error": null,
            "ek_first_peak_reference_j": null, "ek_first_peak_error": null, "energy_loss_per_oscillation": null,
            "energy_loss_per_oscillation_reference": null, "mean_iterations": 20.0, "wall_s": 0.0,
            "wall_per_step_s": 0.0, "wall_per_simulated_s": 0.0
        }))
        .unwrap()
    };
    assert_eq!(classify(&row(Some(1e-6), 0.05), 0.158, 0.05), Class::Ok);
    assert_eq!(classify(&row(Some(0.05), 1e-6), 0.158, 0.05), Class::Inaccurate);
    assert_eq!(classify(&row(None, 0.05), 0.158, 0.05), Class::Inaccurate, "no fixed point: the final error");
}

#[test]
fn the_checked_step_refuses_states_run_refuses() {
    let scene = rope(1e3);
    let mut moved = State::initial(&scene);
    moved.positions[0] = Vector::<2>::new(0.0, 0.5);
    let e = StepCheck::validate(&scene, &moved, "state").unwrap_err().to_string();
    assert!(e.contains("state of pinned node 0") && e.contains("[0.0, 0.5]"), "{e}");
    let mut be = build_integrator("backward-euler", &scene, 0.01, &Default::default()).unwrap();
    let r = run(&scene, be.as_mut(), Some(&moved), &RunOptions::default()).unwrap_err().to_string();
    assert!(r.contains("initial state of pinned node 0"), "{r}");
    let mut nan = State::initial(&scene);
    nan.velocities[3] = Vector::<2>::new(f64::NAN, 0.0);
    let e = StepCheck::validate(&scene, &nan, "state").unwrap_err().to_string();
    assert!(e.contains("state velocities[3]") && e.contains("finite"), "{e}");
}

#[test]
fn pbd_critical_time_step_does_not_fall_with_the_stiffness_it_ignores() {
    // The old bound made PBD's critical dt fall with k (critical_dt.csv).
    let found: Vec<_> = [1e2, 1e5, 1e8]
        .iter()
        .map(|&k| {
            springbench::stability::critical_time_step(
                &rope(k),
                "pbd",
                &iterations(1, &[]),
                (1e-3, 10.0),
                500,
                1e-3,
                &springbench::Methods::builtin(),
            )
            .unwrap()
        })
        .collect();
    for c in &found[1..] {
        assert_eq!((c.stable_s, c.diverged_s), (found[0].stable_s, found[0].diverged_s), "{found:?}");
    }
}
