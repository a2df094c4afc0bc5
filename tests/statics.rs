//! Started at the exact equilibrium with zero velocity, backward Euler, fast mass-spring
//! and ADMM stay there when their iteration starts from the previous positions; with the
//! papers' inertial warm start (x⁰ = y) a truncated local/global step has a static bias,
//! which vanishes as its iterations converge. PBD and XPBD drift to their own rest shape.

mod common;
use common::*;
use springbench::fixed_point::static_fixed_point;
use springbench::{OptionValue, Rope, Scene, State, equilibrium};

fn rope(k: f64) -> Scene<2> {
    Rope { stiffness: k, ..Rope::default() }.build().unwrap()
}

fn drift(scene: &Scene<2>, method: &str, dt: f64, n: i64, extra: &[(&str, OptionValue)]) -> f64 {
    let exact = equilibrium(scene).unwrap().positions;
    let mut it = integrator(method, scene, dt, &iterations(n, extra));
    let end = advance(it.as_mut(), &State::at_rest(exact.clone()), 100);
    max_distance(&end.positions, &exact)
}

#[test]
fn implicit_methods_stay_at_the_exact_equilibrium() {
    let previous = [("warm_start", OptionValue::Text("previous".into()))];
    for k in [1e3, 1e6] {
        let scene = rope(k);
        for dt in [0.1, 0.01, 0.001] {
            for n in [1, 5, 30] {
                let cases = [
                    ("backward-euler", drift(&scene, "backward-euler", dt, n, &[])),
                    ("fast-mass-spring", drift(&scene, "fast-mass-spring", dt, n, &previous)),
                    ("admm-pd", drift(&scene, "admm-pd", dt, n, &previous)),
                ];
                for (method, d) in cases {
                    assert!(d <= 1e-12, "{method} k={k} dt={dt} iterations={n}: drifted {d:.3e} m in 100 steps");
                }
            }
        }
    }
}

#[test]
fn inertial_warm_start_has_a_static_bias_that_converges_away() {
    let scene = rope(1e3);
    let exact = equilibrium(&scene).unwrap().positions;
    for method in ["fast-mass-spring", "admm-pd"] {
        let bias = |n: i64| {
            let mut it = integrator(method, &scene, 0.01, &iterations(n, &[]));
            max_distance(&static_fixed_point(&scene, it.as_mut(), &exact, 1e-15, 100_000).unwrap().0, &exact)
        };
        let (one, many) = (bias(1), bias(500));
        eprintln!(
            "{method}, inertial warm start, k = 1e3, dt = 0.01: static bias {one:.3e} m (1 iteration), {many:.3e} m (500)"
        );
        assert!(one > 1e-9, "{method}: a truncated step from y is not expected to be exact: {one}");
        assert!(many <= 1e-10, "{method}: converged iterations must reach the exact equilibrium: {many}");
    }
}

#[test]
fn position_based_methods_drift_to_their_own_rest_shape() {
    let scene = rope(1e3);
    for method in ["pbd", "xpbd"] {
        let d = drift(&scene, method, 0.01, 20, &[]);
        eprintln!(
            "{method} (20 iterations, dt = 0.01, k = 1e3): moved {d:.3e} m from the exact equilibrium in 100 steps"
        );
        assert!(d > 1e-6, "{method}: {d}");
    }
}
