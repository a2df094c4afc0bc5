//! The reference integrator conserves the total energy of the undamped rope and is
//! converged in its internal step.

mod common;
use common::*;
use springbench::energy::Energies;
use springbench::{Rope, Scene, State};

#[test]
fn conserves_energy_over_five_seconds() {
    for k in [1e3, 1e6] {
        let scene: Scene<2> = Rope { stiffness: k, ..Rope::default() }.build().unwrap();
        let dt = 0.01;
        let mut it = integrator("reference", &scene, dt, &options(&[]));
        let mut state = State::initial(&scene);
        let e0 = Energies::of(&scene, &state.positions, &state.velocities).total();
        let (mut worst, mut max_kinetic) = (0.0f64, 0.0f64);
        for _ in 0..500 {
            state = advance(it.as_mut(), &state, 1);
            let e = Energies::of(&scene, &state.positions, &state.velocities);
            worst = worst.max((e.total() - e0).abs());
            max_kinetic = max_kinetic.max(e.kinetic);
        }
        let relative = worst / max_kinetic;
        eprintln!(
            "reference, k = {k:e}: max |E(t) − E(0)| over 5 s = {worst:.3e} J, relative to max Ek {relative:.3e}"
        );
        assert!(relative <= 1e-8, "k = {k}: relative energy drift {relative}");
    }
}

#[test]
fn halving_the_internal_step_changes_nothing_that_matters() {
    let scene: Scene<2> = Rope::default().build().unwrap();
    let at_one_second = |accuracy: f64| {
        let mut it =
            integrator("reference", &scene, 0.01, &options(&[("accuracy", springbench::OptionValue::Float(accuracy))]));
        advance(it.as_mut(), &State::initial(&scene), 100)
    };
    let d = max_distance(&at_one_second(0.02).positions, &at_one_second(0.01).positions);
    eprintln!("reference: halving the internal step moves the t = 1 s position by {d:.3e} m");
    assert!(d <= 1e-9, "{d}");
}

/// The sweep's reference metrics at each time step come from one trajectory per
/// (scene, k), computed at the smallest time step and sampled at the others
/// (`springbench::sweep::compute_context`). Each is checked here against a run of its
/// own at that time step with half the internal step (accuracy 0.01 instead of 0.02):
/// an independent trajectory, whose internal step divides only its own dt. Their
/// agreement is the accuracy the README states for the reference columns.
#[test]
fn the_sweeps_shared_reference_agrees_with_independent_finer_runs() {
    use springbench::metrics::{energy_loss_per_oscillation, mean_period, peaks};
    use springbench::sweep::{LOSS_PERIODS, PEAK_PROMINENCE, SweepGrid, SweepPlan, compute_context};
    use springbench::{AnyScene, OptionValue, RunOptions, run};
    let plan = SweepPlan::new(&SweepGrid::default(), None, &springbench::Methods::builtin()).unwrap();
    let (mut worst_period, mut worst_peak, mut worst_loss) = (0.0f64, 0.0f64, 0.0f64);
    for spec in &plan.contexts {
        let context = compute_context(spec).unwrap();
        let AnyScene::Planar(scene) = AnyScene::from_toml_str(&spec.scene).unwrap() else { panic!("a rope") };
        assert_eq!(context.references.len(), 3);
        for reference in &context.references {
            let dt = reference.time_step;
            let mut it = integrator("reference", &scene, dt, &options(&[("accuracy", OptionValue::Float(0.01))]));
            let opts = RunOptions { horizon: 10.0, stop_at_rest: false, ..RunOptions::default() };
            let r = run(&scene, it.as_mut(), None, &opts).unwrap();
            let ek: Vec<f64> = r.energies.iter().map(|e| e.kinetic).collect();
            let p = peaks(&r.time, &ek, PEAK_PROMINENCE);
            let total: Vec<f64> = r.energies.iter().map(|e| e.total()).collect();
            let loss = energy_loss_per_oscillation(&r.time, &total, context.exact_potential, &p, LOSS_PERIODS).unwrap();
            let period = mean_period(&p).unwrap();
            let d_period = (reference.period.unwrap() - period).abs() / period;
            let d_peak = (reference.first_peak.unwrap().value - p[0].value).abs() / p[0].value;
            let d_loss = (reference.loss.unwrap() - loss).abs();
            eprintln!(
                "k = {:e}, dt = {dt}: period {period:.12} s (rel. diff {d_period:.1e}), first Ek peak {:.12} J \
                 ({d_peak:.1e}), loss per oscillation {loss:.1e} (diff {d_loss:.1e})",
                spec.stiffness, p[0].value
            );
            worst_period = worst_period.max(d_period);
            worst_peak = worst_peak.max(d_peak);
            worst_loss = worst_loss.max(d_loss);
        }
    }
    eprintln!("worst: period {worst_period:.1e}, first peak {worst_peak:.1e}, loss {worst_loss:.1e}");
    assert!(worst_period <= REFERENCE_PERIOD_ACCURACY, "period: {worst_period:e}");
    assert!(worst_peak <= REFERENCE_PEAK_ACCURACY, "first peak: {worst_peak:e}");
    assert!(worst_loss <= REFERENCE_LOSS_ACCURACY, "loss per oscillation: {worst_loss:e}");
}

/// The accuracy the README states for the reference's Ek period (relative).
const REFERENCE_PERIOD_ACCURACY: f64 = 1e-6;
/// … for its first Ek peak (relative).
const REFERENCE_PEAK_ACCURACY: f64 = 1e-9;
/// … for its energy loss per oscillation (absolute; the exact value is 0).
const REFERENCE_LOSS_ACCURACY: f64 = 1e-10;
