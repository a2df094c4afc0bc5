//! PBD's stiffness depends on the iteration count: the rope's rest stretch falls as the
//! iterations rise (1, 20, 160 — the study's picture), at any fixed dt; the
//! iteration-corrected stiffness s' removes most of that dependence for s < 1.

mod common;
use common::*;
use springbench::fixed_point::static_fixed_point;
use springbench::{OptionValue, Rope, Scene, equilibrium};

fn rest_strain(scene: &Scene<2>, dt: f64, n: i64, extra: &[(&str, OptionValue)]) -> f64 {
    let exact = equilibrium(scene).unwrap().positions;
    let mut pbd = integrator("pbd", scene, dt, &iterations(n, extra));
    let (rest, _) = static_fixed_point(scene, pbd.as_mut(), &exact, 1e-15, 1_000_000).unwrap();
    max_strain(scene, &rest)
}

#[test]
fn rest_stretch_falls_as_iterations_rise() {
    // PBD ignores k: the scene's stiffness does not matter.
    let scene: Scene<2> = Rope::default().build().unwrap();
    for dt in [0.01, 0.001] {
        let strain: Vec<f64> = [1, 20, 160].iter().map(|&n| rest_strain(&scene, dt, n, &[])).collect();
        eprintln!("PBD rest strain at dt = {dt}, 1/20/160 iterations: {strain:?}");
        assert!(strain[0] > strain[1] && strain[1] > strain[2], "dt = {dt}: {strain:?}");
        assert!(strain[0] > 2.0 * strain[2], "dt = {dt}: {strain:?}");
    }
}

#[test]
fn iteration_corrected_stiffness_reduces_the_dependence() {
    let scene: Scene<2> = Rope::default().build().unwrap();
    let extra = |c: bool| [("stiffness", OptionValue::Float(0.5)), ("iteration_corrected", OptionValue::Bool(c))];
    let plain = rest_strain(&scene, 0.01, 5, &extra(false)) / rest_strain(&scene, 0.01, 50, &extra(false));
    let corrected = rest_strain(&scene, 0.01, 5, &extra(true)) / rest_strain(&scene, 0.01, 50, &extra(true));
    eprintln!("PBD s = 0.5, strain ratio 5 vs 50 iterations: plain {plain:.3}, corrected {corrected:.3}");
    assert!((corrected - 1.0).abs() < (plain - 1.0).abs(), "plain {plain} corrected {corrected}");
}
