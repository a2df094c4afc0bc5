//! The first iterate of fast mass-spring and ADMM: from the inertial prediction y (which
//! carries gravity, dt²g) a truncated step from the exact equilibrium moves, so the static
//! bias of these methods is their first iterate's; from Liu et al. 2013's x⁰ = xₙ + dt·vₙ
//! (`warm_start = extrapolated`) the exact equilibrium is a fixed point at any iteration count
//! (to 1e-12 m, the tolerance of `equilibrium` itself, as tests/statics.rs).

mod common;

use common::{iterations, max_distance, rope};
use springbench::{OptionValue, State, equilibrium};

#[test]
fn from_the_extrapolated_first_iterate_the_exact_equilibrium_does_not_move() {
    for k in [1e3, 1e6] {
        let scene = rope(k);
        let exact = equilibrium(&scene).unwrap().positions;
        let at_rest = State { positions: exact.clone(), velocities: vec![Default::default(); scene.len()] };
        for method in ["fast-mass-spring", "admm-pd"] {
            for dt in [0.1, 0.01, 0.001] {
                for n in [1, 30] {
                    let moved = |warm: &str| {
                        let o = iterations(n, &[("warm_start", OptionValue::Text(warm.into()))]);
                        max_distance(&common::one_step(method, &scene, dt, &at_rest, &o).positions, &exact)
                    };
                    let (inertial, extrapolated) = (moved("inertial"), moved("extrapolated"));
                    eprintln!(
                        "{method}, k = {k:e}, dt = {dt}, {n} iterations: one step from the exact equilibrium moves \
                         {inertial:e} m from y, {extrapolated:e} m from x_n + dt v_n"
                    );
                    assert!(extrapolated <= 1e-12, "{method}, k = {k:e}, dt = {dt}, {n}: {extrapolated:e} m");
                    if n == 1 {
                        assert!(
                            inertial > 1e-8 && inertial > 1e6 * extrapolated,
                            "{method}, k = {k:e}, dt = {dt}: {inertial:e} m"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn the_extrapolated_first_iterate_is_x_n_plus_dt_v_n() {
    // With a moving state, one iteration from x⁰ differs from one from y: the option is used.
    let scene = rope(1e3);
    let [_, mid] = common::initial_and_mid_fall(&scene, 0.01);
    let step = |warm: &str| {
        let o = iterations(1, &[("warm_start", OptionValue::Text(warm.into()))]);
        common::one_step("fast-mass-spring", &scene, 0.01, &mid, &o).positions
    };
    assert!(max_distance(&step("extrapolated"), &step("inertial")) > 1e-9);
    let e = springbench::build_integrator(
        "admm-pd",
        &scene,
        0.01,
        &common::options(&[("warm_start", OptionValue::Text("gravity-free".into()))]),
    );
    let message = e.err().unwrap().to_string();
    assert!(message.contains("extrapolated"), "{message}");
}

/// The sweep's static bias (`static_bias_max_m`: the quasi-static fixed point against the exact
/// equilibrium, as crates/core/src/study/sweep/ computes it) of the study's fast mass-spring and
/// ADMM rows with each first iterate: from y it is the study's table, from xₙ + dt·vₙ it is
/// round-off at every row, so the bias is the first iterate's, not the methods'.
#[test]
fn the_static_bias_of_the_study_rows_is_the_first_iterates() {
    for k in [1e3, 1e6] {
        let scene = rope(k);
        let exact = equilibrium(&scene).unwrap().positions;
        for (method, counts) in [("fast-mass-spring", [1, 30, 70]), ("admm-pd", [1, 20, 50])] {
            for n in counts {
                for dt in [0.1, 0.01, 0.001] {
                    let bias = |warm: &str| {
                        let o = iterations(n, &[("warm_start", OptionValue::Text(warm.into()))]);
                        let mut it = common::integrator(method, &scene, dt, &o);
                        springbench::fixed_point::static_fixed_point(&scene, it.as_mut(), &exact, 1e-14, 100_000)
                            .map(|(x, _)| max_distance(&x, &exact))
                            .unwrap_or(f64::NAN)
                    };
                    let (inertial, extrapolated) = (bias("inertial"), bias("extrapolated"));
                    eprintln!(
                        "static bias {method},{n},{dt},{k:e}: inertial {inertial:.3e} m, extrapolated {extrapolated:.3e} m"
                    );
                    assert!(extrapolated <= 1e-12, "{method} {n} {dt} {k:e}: {extrapolated:e}");
                }
            }
        }
    }
}
