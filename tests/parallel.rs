//! Parallel steps on large scenes are deterministic: the same bits in a 1-thread and a
//! 2-thread rayon pool for every method that parallelises (graph-coloured Gauss–Seidel
//! for PBD, XPBD and VBD, chunked local steps and energies for the others). The coloured
//! PBD/XPBD order converges to the serial order's fixed point, and small scenes (the
//! study's rope) keep the serial spring order by default.

use springbench::method::Order;
use springbench::parallel::PARALLEL_MIN_ITEMS;
use springbench::{Cloth, MethodOptions, OptionValue, Rope, Scene, State, StepReport, build_integrator};

const DT: f64 = 0.01;

fn options(pairs: &[(&str, OptionValue)]) -> MethodOptions {
    pairs.iter().map(|(k, v)| (k.to_string(), v.clone())).collect()
}

/// `steps` steps of `method` from the scene's initial state inside a pool of `threads`.
fn run_in_pool<const D: usize>(
    threads: usize,
    method: &str,
    scene: &Scene<D>,
    opts: &MethodOptions,
    steps: usize,
) -> (State<D>, Vec<StepReport>) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut integrator = build_integrator(method, scene, DT, opts).unwrap();
        let mut state = State::initial(scene);
        let mut next = state.clone();
        let mut reports = Vec::new();
        for _ in 0..steps {
            reports.push(integrator.step(&state, &mut next).unwrap());
            std::mem::swap(&mut state, &mut next);
        }
        (state, reports)
    })
}

fn bits<const D: usize>(state: &State<D>) -> Vec<u64> {
    state.positions.iter().chain(&state.velocities).flat_map(|v| v.iter().map(|c| c.to_bits())).collect()
}

fn report_bits(reports: &[StepReport]) -> Vec<(usize, u64, u64)> {
    reports.iter().map(|r| (r.iterations, r.residual.to_bits(), r.max_violation_m.to_bits())).collect()
}

fn assert_thread_count_independent<const D: usize>(method: &str, scene: &Scene<D>, opts: &MethodOptions) {
    let (one, r1) = run_in_pool(1, method, scene, opts, 3);
    let (two, r2) = run_in_pool(2, method, scene, opts, 3);
    assert!(one.is_finite(), "{method}: non-finite state");
    assert!(bits(&one) == bits(&two), "{method}: 1 and 2 threads differ");
    assert_eq!(report_bits(&r1), report_bits(&r2), "{method}: step reports differ");
}

fn large_rope() -> Scene<2> {
    let scene: Scene<2> = Rope::with_nodes(2 * PARALLEL_MIN_ITEMS + 1).build().unwrap();
    assert!(scene.springs().len() >= PARALLEL_MIN_ITEMS);
    scene
}

#[test]
fn every_parallel_method_gives_the_same_bits_on_one_and_two_threads_on_a_large_rope() {
    let scene = large_rope();
    let it = |n| options(&[("iterations", OptionValue::Int(n))]);
    for (method, opts) in [
        ("pbd", it(10)),
        ("xpbd", it(10)),
        ("vbd", it(10)),
        ("fast-mass-spring", it(10)),
        ("admm-pd", it(10)),
        ("backward-euler", options(&[("tolerance", OptionValue::Float(0.0)), ("iterations", OptionValue::Int(3))])),
        ("backward-euler", options(&[("line_search", OptionValue::Bool(true))])),
    ] {
        assert_thread_count_independent(method, &scene, &opts);
    }
}

/// A damped large rope: backward Euler's parallel assembly with the damping matrix added
/// after it, with and without the damped line search.
#[test]
fn damped_backward_euler_gives_the_same_bits_on_one_and_two_threads_on_a_large_rope() {
    let scene = large_rope().with_rayleigh(springbench::Rayleigh { mass: 0.2, stiffness: 1e-3 }).unwrap();
    for opts in [
        options(&[("tolerance", OptionValue::Float(0.0)), ("iterations", OptionValue::Int(2))]),
        options(&[("line_search", OptionValue::Bool(true))]),
    ] {
        assert_thread_count_independent("backward-euler", &scene, &opts);
    }
}

#[test]
fn coloured_pbd_xpbd_and_vbd_give_the_same_bits_on_one_and_two_threads_on_a_large_cloth() {
    let cloth = Cloth { nx: 100, ny: 100, ..Cloth::default() }.build().unwrap();
    let opts = options(&[("iterations", OptionValue::Int(5))]);
    for method in ["pbd", "xpbd", "vbd", "fast-mass-spring", "admm-pd"] {
        assert_thread_count_independent(method, &cloth, &opts);
    }
}

#[test]
fn auto_order_is_coloured_on_a_large_scene_and_serial_on_the_study_rope() {
    let text = |o: &str| OptionValue::Text(o.into());
    for method in ["pbd", "xpbd"] {
        // Large: auto (the default) is the coloured order, bit for bit.
        let scene = large_rope();
        let (auto, _) = run_in_pool(2, method, &scene, &MethodOptions::new(), 2);
        let (coloured, _) = run_in_pool(2, method, &scene, &options(&[("order", text("coloured"))]), 2);
        let (serial, _) = run_in_pool(2, method, &scene, &options(&[("order", text("serial"))]), 2);
        assert!(bits(&auto) == bits(&coloured), "{method}: auto is not coloured on a large scene");
        assert!(bits(&auto) != bits(&serial), "{method}: the orders should differ");
        // The study's rope: the default is the serial order, bit for bit.
        let rope: Scene<2> = Rope::default().build().unwrap();
        let (auto, _) = run_in_pool(2, method, &rope, &MethodOptions::new(), 20);
        let (serial, _) = run_in_pool(2, method, &rope, &options(&[("order", text("serial"))]), 20);
        let (coloured, _) = run_in_pool(2, method, &rope, &options(&[("order", text("coloured"))]), 20);
        assert!(bits(&auto) == bits(&serial), "{method}: the default changed the study rope's order");
        assert!(bits(&auto) != bits(&coloured), "{method}: the coloured order should differ");
    }
    assert!(serde_json::from_str::<Order>("\"auto\"").is_ok());
}

/// One step of 5000 sweeps in both orders: the largest position gap (m).
fn order_gap(method: &str, scene: &Scene<2>) -> f64 {
    let step = |order: &str| {
        let opts = options(&[("order", OptionValue::Text(order.into())), ("iterations", OptionValue::Int(5000))]);
        run_in_pool(1, method, scene, &opts, 1).0
    };
    let (serial, coloured) = (step("serial"), step("coloured"));
    serial.positions.iter().zip(&coloured.positions).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max)
}

#[test]
fn coloured_order_converges_to_the_serial_fixed_point() {
    // The study's rope (straight and taut): XPBD's sweeps converge fast to one fixed point.
    let rope: Scene<2> = Rope::default().build().unwrap();
    let gap = order_gap("xpbd", &rope);
    assert!(gap > 0.0 && gap < 1e-12, "xpbd: coloured and serial differ by {gap} m");
    // PBD's hard constraints on a taut chain make the sweeps converge slowly (the
    // straight chain is a singular configuration): 1e-6 m after 5000 sweeps.
    let gap = order_gap("pbd", &rope);
    assert!(gap > 0.0 && gap < 2e-6, "pbd: coloured and serial differ by {gap} m");
    // A stretched rope: XPBD's update drops the residual term (module docs), so its
    // fixed point depends slightly on the path the iterates took, i.e. on the order.
    let stretched: Scene<2> = Rope { span: Some(1.1), ..Rope::default() }.build().unwrap();
    let gap = order_gap("xpbd", &stretched);
    assert!(gap < 1e-5, "xpbd on a stretched rope: coloured and serial differ by {gap} m");
}

#[test]
fn an_unknown_order_is_refused() {
    let rope: Scene<2> = Rope::default().build().unwrap();
    let opts = options(&[("order", OptionValue::Text("random".into()))]);
    for method in ["pbd", "xpbd"] {
        assert!(build_integrator(method, &rope, DT, &opts).is_err());
    }
}
