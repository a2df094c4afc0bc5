//! L-BFGS with the Projective-Dynamics initial Hessian converges to the backward-Euler
//! step, and its line search never lets the incremental potential rise.

mod common;

use common::{iterations, max_distance, rope};
use springbench::energy::elastic_energy;
use springbench::{OptionValue, Scene, State, build_integrator, equilibrium};

const DT: f64 = 0.01;
/// A longer history than the default 5: at k = 1e6 the straight start is far from H₀.
const HISTORY: i64 = 20;

/// dt²·G(x) for the step from `state`.
fn potential(scene: &Scene<2>, state: &State<2>, x: &[springbench::Vector<2>]) -> f64 {
    let inertia: f64 = scene
        .free_nodes()
        .iter()
        .map(|&n| {
            let y = state.positions[n] + state.velocities[n] * DT + scene.gravity() * (DT * DT);
            0.5 * scene.mass(n) * (x[n] - y).norm_squared()
        })
        .sum();
    inertia + DT * DT * elastic_energy(scene, x)
}

#[test]
fn quasi_newton_converges_to_the_backward_euler_step() {
    for k in [1e3, 1e6] {
        let scene = rope(k);
        for (name, state) in ["initial", "mid-fall"].iter().zip(common::initial_and_mid_fall(&scene, DT)) {
            let exact = common::implicit_step(&scene, DT, &state);
            let errors: Vec<(i64, f64)> = [1, 10, 100, 1000, 3000]
                .iter()
                .map(|&n| {
                    let o = iterations(n, &[("history", OptionValue::Int(HISTORY))]);
                    let x = common::one_step("quasi-newton", &scene, DT, &state, &o).positions;
                    (n, max_distance(&x, &exact.positions))
                })
                .collect();
            eprintln!("k = {k:e}, {name}: L-BFGS error against the backward-Euler step {errors:?}");
            assert!(errors.last().unwrap().1 <= 1e-9, "k = {k:e}, {name}: {errors:?}");
        }
    }
}

/// What rounding alone can change in dt²·G near `x`: every term is computed from coordinates
/// rounded to ε|x|, so it moves by ε|x| times its derivative (m|x − y| for the inertia, dt²|T|
/// for a spring), whatever their sum; 4ε times those plus |dt²G|.
fn potential_round_off(scene: &Scene<2>, state: &State<2>, x: &[springbench::Vector<2>]) -> f64 {
    let mut sum = potential(scene, state, x).abs();
    for &n in scene.free_nodes() {
        let y = state.positions[n] + state.velocities[n] * DT + scene.gravity() * (DT * DT);
        sum += x[n].amax() * scene.mass(n) * (x[n] - y).norm();
    }
    for s in scene.springs() {
        let tension = s.stiffness * ((x[s.i] - x[s.j]).norm() - s.rest_length).abs();
        sum += DT * DT * tension * (x[s.i].amax() + x[s.j].amax());
    }
    4.0 * f64::EPSILON * sum
}

/// Φ never rises across iterations beyond what rounding alone can change in it (near the
/// solution the line search decides by the directional derivative, see its docs).
#[test]
fn the_incremental_potential_never_rises_across_iterations() {
    for k in [1e3, 1e6] {
        let scene = rope(k);
        for state in common::initial_and_mid_fall(&scene, DT) {
            let shapes: Vec<Vec<springbench::Vector<2>>> = (1..=30)
                .map(|n| common::one_step("quasi-newton", &scene, DT, &state, &iterations(n, &[])).positions)
                .collect();
            let values: Vec<f64> = shapes.iter().map(|x| potential(&scene, &state, x)).collect();
            for (w, x) in values.windows(2).zip(&shapes) {
                let bound = potential_round_off(&scene, &state, x);
                assert!(w[1] <= w[0] + bound, "k = {k:e}: Φ rose by {:e} > {bound:e}: {values:?}", w[1] - w[0]);
            }
        }
    }
}

#[test]
fn the_exact_equilibrium_is_a_fixed_point_with_the_previous_guess() {
    let scene = rope(1e6);
    let exact = equilibrium(&scene).unwrap().positions;
    let o = iterations(10, &[("initial_guess", OptionValue::Text("previous".into()))]);
    let mut it = build_integrator("quasi-newton", &scene, DT, &o).unwrap();
    let (x, _) = springbench::fixed_point::static_fixed_point(&scene, it.as_mut(), &exact, 1e-14, 1000).unwrap();
    assert!(max_distance(&x, &exact) <= 1e-10, "{}", max_distance(&x, &exact));
}

/// At k = 1e6, dt = 0.1 Φ's differences fall to its round-off long before x is converged
/// (dt²Φ ≈ 1e0 J·s², so 4ε|Φ| allows x errors of ~1e-9 m): a line search that only compares
/// Φ stalled there (2.3e-9 m from the backward-Euler step). Deciding by the directional
/// derivative once Φ's decrease is below its round-off takes it to the round-off floor, as
/// Newton's (1e-16 m scale).
#[test]
fn the_line_search_reaches_the_round_off_floor_at_k_1e6_dt_0_1() {
    let dt = 0.1;
    let scene = rope(1e6);
    for (name, state) in ["initial", "mid-fall"].iter().zip(common::initial_and_mid_fall(&scene, dt)) {
        let exact = common::implicit_step(&scene, dt, &state);
        let mut it = common::integrator("quasi-newton", &scene, dt, &iterations(3000, &[]));
        let mut next = state.clone();
        it.step(&state, &mut next).unwrap();
        let error = max_distance(&next.positions, &exact.positions);
        eprintln!("k = 1e6, dt = 0.1, {name}: L-BFGS error {error:e} m against the backward-Euler step");
        assert!(error <= 1e-13, "{name}: {error:e} m");
    }
}

/// A step that converges before its iteration budget reports the iterations it ran, not the
/// budget (the sweep's `mean_iterations` is the method's cost).
#[test]
fn the_reported_iterations_are_those_used() {
    let scene = rope(1e3);
    for state in common::initial_and_mid_fall(&scene, DT) {
        let mut it = common::integrator("quasi-newton", &scene, DT, &iterations(5000, &[]));
        let mut next = state.clone();
        let report = it.step(&state, &mut next).unwrap();
        eprintln!("k = 1e3, dt = 0.01: {} of 5000 iterations used", report.iterations);
        assert!(report.iterations < 5000, "reported {} of 5000", report.iterations);
        assert!(report.iterations >= 1);
        // Re-running with exactly the reported count gives the same step: the count is the
        // iterations that did the work.
        let mut again = common::integrator("quasi-newton", &scene, DT, &iterations(report.iterations as i64, &[]));
        let mut x = state.clone();
        let second = again.step(&state, &mut x).unwrap();
        assert_eq!(second.iterations, report.iterations);
        assert!(max_distance(&x.positions, &next.positions) == 0.0);
        // And a smaller budget is used in full.
        let mut short = common::integrator("quasi-newton", &scene, DT, &iterations(2, &[]));
        assert_eq!(short.step(&state, &mut x).unwrap().iterations, 2);
    }
}
