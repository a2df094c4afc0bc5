//! Vertex Block Descent converges to the backward-Euler step, never raises the incremental
//! potential per sweep, gives bit-identical results with 1 and 2 threads (graph colouring),
//! and keeps the exact equilibrium as its rest shape.

mod common;

use common::{iterations, max_distance, rope};
use springbench::energy::elastic_energy;
use springbench::method::vbd::colour_vertices;
use springbench::run::{RunOptions, run};
use springbench::{OptionValue, Rope, Scene, State, build_integrator, equilibrium};

const DT: f64 = 0.01;

#[test]
fn vbd_converges_to_the_backward_euler_step() {
    for k in [1e3, 1e6] {
        let scene = rope(k);
        for (name, state) in ["initial", "mid-fall"].iter().zip(common::initial_and_mid_fall(&scene, DT)) {
            let exact = common::implicit_step(&scene, DT, &state);
            let errors: Vec<(i64, f64)> = [1, 10, 100, 1000, 20000]
                .iter()
                .map(|&n| {
                    (
                        n,
                        max_distance(
                            &common::one_step("vbd", &scene, DT, &state, &iterations(n, &[])).positions,
                            &exact.positions,
                        ),
                    )
                })
                .collect();
            eprintln!("k = {k:e}, {name}: error against the backward-Euler step by sweeps {errors:?}");
            assert!(errors.last().unwrap().1 <= 1e-9, "k = {k:e}, {name}: {errors:?}");
            assert!(errors[2].1 < errors[0].1, "k = {k:e}, {name}: {errors:?}");
        }
    }
}

#[test]
fn every_vertex_step_lowers_the_incremental_potential() {
    // G(x) = ½‖x − y‖²_M/dt² + E(x); each sweep is a sequence of exact minimisations of a
    // convex upper model restricted to one vertex, so G never rises from sweep to sweep.
    let scene = rope(1e3);
    let [_, state] = common::initial_and_mid_fall(&scene, DT);
    let g = |x: &[springbench::Vector<2>]| {
        let y: Vec<_> = (0..scene.len())
            .map(|n| {
                if scene.is_pinned(n) {
                    state.positions[n]
                } else {
                    state.positions[n] + state.velocities[n] * DT + scene.gravity() * (DT * DT)
                }
            })
            .collect();
        let inertia: f64 = scene.free_nodes().iter().map(|&n| 0.5 * scene.mass(n) * (x[n] - y[n]).norm_squared()).sum();
        inertia / (DT * DT) + elastic_energy(&scene, x)
    };
    let values: Vec<f64> =
        (1..=40).map(|n| g(&common::one_step("vbd", &scene, DT, &state, &iterations(n, &[])).positions)).collect();
    for w in values.windows(2) {
        assert!(w[1] <= w[0] * (1.0 + 1e-14), "G rose: {values:?}");
    }
}

#[test]
fn colouring_is_proper_and_results_do_not_depend_on_the_thread_count() {
    let scene: Scene<3> = Rope { nodes: 5000, ..Rope::default() }.build().unwrap();
    let colours = colour_vertices(&scene);
    assert_eq!(colours.len(), 2, "a chain needs two colours");
    for s in scene.springs() {
        let of = |v: usize| colours.iter().position(|c| c.contains(&v));
        if !scene.is_pinned(s.i) && !scene.is_pinned(s.j) {
            assert_ne!(of(s.i), of(s.j), "spring {s:?} inside one colour");
        }
    }
    // parallel_threshold 1: every colour is updated in parallel.
    let o = iterations(5, &[("parallel_threshold", OptionValue::Int(1))]);
    let run_with = |threads: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            let mut it = build_integrator("vbd", &scene, DT, &o).unwrap();
            common::advance(it.as_mut(), &State::initial(&scene), 20)
        })
    };
    assert_eq!(run_with(1), run_with(2));
}

#[test]
fn rest_shape_is_the_exact_equilibrium_at_k_1e6() {
    let scene = rope(1e6);
    let exact = equilibrium(&scene).unwrap().positions;
    let mut it = build_integrator("vbd", &scene, DT, &Default::default()).unwrap();
    let bias = springbench::fixed_point::static_fixed_point(&scene, it.as_mut(), &exact, 1e-14, 1000).unwrap().0;
    let bias = max_distance(&bias, &exact);
    let mut it = build_integrator("vbd", &scene, DT, &Default::default()).unwrap();
    let r = run(&scene, it.as_mut(), None, &RunOptions::default()).unwrap();
    let error = max_distance(&r.final_state.positions, &exact);
    eprintln!(
        "vbd default (20 sweeps), k = 1e6, dt = 0.01: static bias {bias:e} m, {:?} at {:?} s, final error {error:e} m",
        r.outcome, r.time_to_rest
    );
    assert!(bias <= 1e-12, "{bias}");
    assert!(error <= 1e-3, "{error}");
}

/// The converged backward-Euler step of a 3-D scene (100 Newton iterations, tolerance 0).
fn implicit_step_3d(scene: &Scene<3>, dt: f64, state: &State<3>) -> State<3> {
    let o = iterations(100, &[("tolerance", OptionValue::Float(0.0))]);
    let mut it = build_integrator("backward-euler", scene, dt, &o).unwrap();
    let mut next = state.clone();
    it.step(state, &mut next).unwrap();
    next
}

/// VBD's Chebyshev acceleration is the shared one, with Wang's delayed start S =
/// `chebyshev_delay` (10): before S its sweeps are the plain ones (an extrapolation from the
/// second sweep put 2 iterations on the cloth 7.4e-4 m off the converged step against
/// 1.8e-6 m for plain VBD), after S it converges faster than plain VBD. `chebyshev_delay = 1`
/// is the paper's Alg. 1 start and shows that overshoot.
#[test]
fn vbd_chebyshev_has_the_delayed_start_of_the_shared_acceleration() {
    let scene = springbench::Cloth::default().build().unwrap();
    let state = State::initial(&scene);
    let exact = implicit_step_3d(&scene, DT, &state).positions;
    let error = |label: &str, n: i64, extra: &[(&str, OptionValue)]| {
        let mut it = build_integrator(label, &scene, DT, &iterations(n, extra)).unwrap();
        let mut next = state.clone();
        it.step(&state, &mut next).unwrap();
        max_distance(&next.positions, &exact)
    };
    let mut rows = Vec::new();
    for n in [1, 2, 3, 5, 10, 15, 20, 30, 50] {
        let (plain, chebyshev) = (error("vbd", n, &[]), error("vbd+chebyshev", n, &[]));
        rows.push((n, plain, chebyshev));
        if n <= 10 {
            assert_eq!(plain, chebyshev, "{n} sweeps: before S the sweeps are the plain ones");
        } else {
            assert!(chebyshev < plain, "{n} sweeps: chebyshev {chebyshev:e} m, plain {plain:e} m");
        }
    }
    eprintln!("cloth, k = 1e3, dt = 0.01, initial: (sweeps, vbd, vbd+chebyshev) error (m) {rows:?}");
    let (last_plain, last_chebyshev) = (rows.last().unwrap().1, rows.last().unwrap().2);
    assert!(last_chebyshev < 1e-2 * last_plain, "{rows:?}");
    let paper = error("vbd+chebyshev", 2, &[("chebyshev_delay", OptionValue::Int(1))]);
    eprintln!("chebyshev_delay = 1, 2 sweeps: {paper:e} m");
    assert!(paper > 100.0 * rows[1].1, "{paper:e}");
    let e = build_integrator("vbd", &scene, DT, &iterations(5, &[("chebyshev_gamma", OptionValue::Float(1.5))]));
    assert!(e.err().unwrap().to_string().contains("chebyshev_gamma = 1.5"));
}
