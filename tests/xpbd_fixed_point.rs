//! XPBD's converged step differs from the backward-Euler step by the residual term it
//! drops, a gap that shrinks with dt; and its rest shape does not depend on the
//! iteration count once converged (the regression test for resetting the multipliers
//! inside the iteration loop).

mod common;
use common::*;
use springbench::fixed_point::static_fixed_point;
use springbench::{OptionValue, Rope, Scene, State, equilibrium};

fn mid_fall(scene: &Scene<2>, dt: f64) -> State<2> {
    let mut be = integrator("backward-euler", scene, dt, &iterations(50, &[("tolerance", OptionValue::Float(0.0))]));
    advance(be.as_mut(), &State::initial(scene), (0.2 / dt).round() as usize)
}

#[test]
fn converged_xpbd_step_approaches_backward_euler_as_dt_shrinks() {
    let scene: Scene<2> = Rope::default().build().unwrap();
    let mut gaps = Vec::new();
    for dt in [0.1, 0.01, 0.001] {
        let state = mid_fall(&scene, dt);
        let x = advance(integrator("xpbd", &scene, dt, &iterations(5000, &[])).as_mut(), &state, 1);
        let be = advance(
            integrator("backward-euler", &scene, dt, &iterations(100, &[("tolerance", OptionValue::Float(0.0))]))
                .as_mut(),
            &state,
            1,
        );
        gaps.push(max_distance(&x.positions, &be.positions));
    }
    eprintln!("converged XPBD vs backward-Euler step, dt = 0.1, 0.01, 0.001: {gaps:?} m");
    assert!(gaps[0] > 1e-9, "XPBD is not expected to equal the implicit step at dt = 0.1: {gaps:?}");
    assert!(gaps[0] > gaps[1] && gaps[1] > gaps[2], "gap must shrink with dt: {gaps:?}");
}

#[test]
fn converged_rest_shape_does_not_depend_on_iterations() {
    // Where 20 Gauss-Seidel sweeps converge (α̃ = 1/(k dt²) not small against the inverse
    // masses, 10 kg⁻¹). At k = 1e4, dt = 0.01 20 sweeps already differ from 200 by 3 mm,
    // and at k = 1e6, dt = 0.01 even 500 sweeps are not converged (see the README): XPBD
    // is then softer than its converged self.
    for (k, dt, few, many) in [(1e2, 0.01, 20, 200), (1e3, 0.01, 20, 200), (1e3, 0.001, 20, 200)] {
        let scene: Scene<2> = Rope { stiffness: k, ..Rope::default() }.build().unwrap();
        let exact = equilibrium(&scene).unwrap().positions;
        let rest = |n: i64| {
            let mut xpbd = integrator("xpbd", &scene, dt, &iterations(n, &[]));
            static_fixed_point(&scene, xpbd.as_mut(), &exact, 1e-15, 200_000).unwrap().0
        };
        let (a, b) = (rest(few), rest(many));
        let d = max_distance(&a, &b);
        eprintln!(
            "k = {k:e}, dt = {dt}: XPBD rest shape, {few} vs {many} iterations: {d:.3e} m; bias vs exact {:.3e} m",
            max_distance(&b, &exact)
        );
        assert!(d <= 1e-6, "k = {k}: {few} vs {many} iterations differ by {d} m");
    }
}

#[test]
fn xpbd_static_bias_grows_with_dt() {
    let scene: Scene<2> = Rope::default().build().unwrap();
    let exact = equilibrium(&scene).unwrap().positions;
    let bias: Vec<f64> = [0.001, 0.01, 0.1]
        .iter()
        .map(|&dt| {
            let mut xpbd = integrator("xpbd", &scene, dt, &iterations(200, &[]));
            max_distance(&static_fixed_point(&scene, xpbd.as_mut(), &exact, 1e-15, 200_000).unwrap().0, &exact)
        })
        .collect();
    eprintln!("XPBD static bias at dt = 0.001, 0.01, 0.1 (200 iterations): {bias:?} m");
    assert!(bias[0] < bias[1] && bias[1] < bias[2], "{bias:?}");
}
