//! Issue 19, item 1: the reference's error-controlled DOP853 scheme against exact
//! solutions (a hanging spring, undamped and damped), its tolerance proportionality, its
//! dense output, the `auto` rule, and the limits and cancellation every run obeys.

use springbench::method::reference::{AUTO_RK4_LIMIT, Scheme, rk4_cost, scheme_in_effect};
use springbench::run::{RunOptions, run};
use springbench::{
    Cancel, Cloth, Error, Limits, MethodOptions, Node, OptionValue, Rayleigh, Rope, Scene, Spring, State, Vector,
    build_integrator,
};

/// Node 0 pinned at the origin, node 1 free at (0, −1) with m = 0.5 kg on a spring of
/// l₀ = 1 m, k = 100 N/m, under g = 10 m/s² along −y, at rest: the motion is along the
/// spring, linear, u(t) = (mg/k)(1 − cos ωt) downwards with ω = √(k/m) = √200 rad/s.
fn hanging() -> Scene<2> {
    Scene::new(
        vec![
            Node { position: Vector::<2>::new(0.0, 0.0), mass: 0.0, pinned: true },
            Node { position: Vector::<2>::new(0.0, -1.0), mass: 0.5, pinned: false },
        ],
        vec![Spring { i: 0, j: 1, rest_length: 1.0, stiffness: 100.0, damping: 0.0 }],
        Vector::<2>::new(0.0, -10.0),
    )
    .unwrap()
}

fn dop853(rtol: f64, atol: f64) -> MethodOptions {
    [
        ("scheme".to_string(), OptionValue::Text("dop853".into())),
        ("rtol".to_string(), OptionValue::Float(rtol)),
        ("atol".to_string(), OptionValue::Float(atol)),
    ]
    .into_iter()
    .collect()
}

/// The largest |y(t) − exact(t)| of node 1 over `steps` samples of `dt`.
fn worst_error(scene: &Scene<2>, options: &MethodOptions, dt: f64, steps: usize, exact: impl Fn(f64) -> f64) -> f64 {
    let mut it = build_integrator("reference", scene, dt, options).unwrap();
    let mut state = State::initial(scene);
    let mut next = state.clone();
    let mut worst = 0.0f64;
    for n in 1..=steps {
        it.step(&state, &mut next).unwrap();
        std::mem::swap(&mut state, &mut next);
        worst = worst.max((state.positions[1].y - exact(n as f64 * dt)).abs());
        assert_eq!(state.positions[1].x, 0.0, "the motion stays on the spring's line");
    }
    worst
}

#[test]
fn dop853_error_is_proportional_to_the_tolerance_on_the_hanging_spring() {
    let scene = hanging();
    let (m, k, g) = (0.5f64, 100.0f64, 10.0f64);
    let omega = (k / m).sqrt();
    let exact = |t: f64| -1.0 - m * g / k * (1.0 - (omega * t).cos());
    let mut errors = Vec::new();
    for rtol in [1e-7, 1e-9, 1e-11] {
        // 2 s (4.5 periods) sampled at 10 ms: the dense output between steps is checked too.
        let e = worst_error(&scene, &dop853(rtol, rtol * 1e-2), 0.01, 200, exact);
        eprintln!("dop853 rtol {rtol:e}: max |y − exact| over 2 s = {e:.3e} m");
        errors.push((rtol, e));
    }
    for &(rtol, e) in &errors {
        // The global error stays within a small multiple of the tolerance (m scale 1;
        // measured 3.5, 2.4 and 1.3 × rtol)…
        assert!(e <= 10.0 * rtol, "rtol {rtol:e}: error {e:e}");
    }
    // … and falls in proportion (measured slopes 1.08 and 1.04): the error is the
    // tolerance's. (Looser than 1e-7 the steps stop growing with the tolerance on this
    // 4.5-period window — 1e-5 gives 9.9e-7 m — so the proportion is checked below it.)
    for w in errors.windows(2) {
        let ((r0, e0), (r1, e1)) = (w[0], w[1]);
        let slope = (e0 / e1).log10() / (r0 / r1).log10();
        assert!((0.8..1.25).contains(&slope), "error vs rtol slope {slope} between rtol {r0:e} and {r1:e}");
    }
}

#[test]
fn dop853_honours_mass_proportional_damping_on_the_hanging_spring() {
    // Rayleigh α·M: m·ü + α·m·u̇ + k·u = m·g, from rest at u = 0; underdamped with
    // ζ = α/(2ω), ω_d = ω√(1 − ζ²): u = u∞(1 − e^{−ζωt}(cos ω_d t + ζω/ω_d sin ω_d t)).
    let alpha = 3.0;
    let scene = hanging().with_rayleigh(Rayleigh { mass: alpha, stiffness: 0.0 }).unwrap();
    let (m, k, g) = (0.5f64, 100.0f64, 10.0f64);
    let omega = (k / m).sqrt();
    let zeta = alpha / (2.0 * omega);
    let wd = omega * (1.0 - zeta * zeta).sqrt();
    let u_inf = m * g / k;
    let exact = |t: f64| {
        -1.0 - u_inf * (1.0 - (-zeta * omega * t).exp() * ((wd * t).cos() + zeta * omega / wd * (wd * t).sin()))
    };
    let e = worst_error(&scene, &dop853(1e-10, 1e-12), 0.01, 200, exact);
    let undamped = worst_error(&hanging(), &dop853(1e-10, 1e-12), 0.01, 200, exact);
    eprintln!("damped dop853: max error {e:.3e} m (the undamped motion is {undamped:.3e} m away)");
    assert!(e <= 1e-8, "{e}");
    assert!(undamped > 1e-3, "the damping must matter");
}

#[test]
fn the_sampling_does_not_shorten_the_steps() {
    // The internal steps follow the error control alone, so the state at t = 1 s read at
    // dt = 0.01 and at dt = 0.1 is the same continuous solution (to its dense output's
    // accuracy), and both are within the tolerance's reach of the exact value.
    let scene: Scene<2> = Rope { stiffness: 1e4, ..Rope::default() }.build().unwrap();
    let options = dop853(1e-10, 1e-12);
    let at_one_second = |dt: f64, steps: usize| {
        let mut it = build_integrator("reference", &scene, dt, &options).unwrap();
        let mut state = State::initial(&scene);
        let mut next = state.clone();
        let mut tried = 0;
        for _ in 0..steps {
            tried += it.step(&state, &mut next).unwrap().iterations;
            std::mem::swap(&mut state, &mut next);
        }
        (state, tried)
    };
    let (fine, fine_steps) = at_one_second(0.01, 100);
    let (coarse, coarse_steps) = at_one_second(0.1, 10);
    let d = fine.positions.iter().zip(&coarse.positions).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
    eprintln!(
        "dop853 on the rope at k = 1e4: t = 1 s at dt 0.01 vs 0.1 differ by {d:.3e} m ({fine_steps} vs {coarse_steps} steps)"
    );
    assert_eq!(fine_steps, coarse_steps, "the same internal steps whatever the sampling");
    assert!(d <= 1e-10, "{d}");
}

#[test]
fn auto_keeps_rk4_on_the_study_rope_and_takes_dop853_on_the_large_cloth() {
    for k in [1e3, 1e6] {
        let rope: Scene<2> = Rope { stiffness: k, ..Rope::default() }.build().unwrap();
        for dt in [0.1, 0.01, 0.001] {
            let cost = rk4_cost(&rope, dt, 0.02);
            assert!(cost <= AUTO_RK4_LIMIT, "rope k {k} dt {dt}: {cost:e}");
            assert_eq!(scheme_in_effect(&rope, dt, &MethodOptions::new()).unwrap(), Scheme::Rk4);
        }
    }
    let cloth = Cloth { nx: 30, ny: 30, stiffness: 1e4, ..Cloth::default() }.build().unwrap();
    let cost = rk4_cost(&cloth, 1.0 / 60.0, 0.02);
    eprintln!("30 x 30 cloth at k = 1e4: RK4 would cost {cost:.3e} spring evaluations per simulated second");
    assert!(cost > 10.0 * AUTO_RK4_LIMIT);
    assert_eq!(scheme_in_effect(&cloth, 1.0 / 60.0, &MethodOptions::new()).unwrap(), Scheme::Dop853);
    // An explicit scheme wins over the rule.
    let rk4: MethodOptions = [("scheme".to_string(), OptionValue::Text("rk4".into()))].into_iter().collect();
    assert_eq!(scheme_in_effect(&cloth, 1.0 / 60.0, &rk4).unwrap(), Scheme::Rk4);
}

#[test]
fn options_of_the_other_scheme_are_refused_by_name() {
    let scene = hanging();
    let mut o = dop853(1e-8, 1e-10);
    o.insert("accuracy".into(), OptionValue::Float(0.01));
    let e = build_integrator("reference", &scene, 0.01, &o).err().expect("refused").to_string();
    assert!(e.contains("accuracy") && e.contains("dop853"), "{e}");
    for (name, value) in [("rtol", 0.0), ("atol", -1.0), ("rtol", f64::NAN)] {
        let mut o = dop853(1e-8, 1e-10);
        o.insert(name.into(), OptionValue::Float(value));
        let e = build_integrator("reference", &scene, 0.01, &o).err().expect("refused").to_string();
        assert!(e.contains(name) && e.contains(&format!("{value}")), "{e}");
    }
    let bad: MethodOptions = [("scheme".to_string(), OptionValue::Text("radau".into()))].into_iter().collect();
    let e = build_integrator("reference", &scene, 0.01, &bad).err().expect("refused").to_string();
    assert!(e.contains("radau"), "{e}");
}

#[test]
fn dop853_respects_the_work_limit_and_cancellation() {
    let cloth = Cloth { nx: 12, ny: 12, stiffness: 1e4, ..Cloth::default() }.build().unwrap();
    let options = dop853(1e-10, 1e-12);
    // Refused before it starts: the estimate (dt·ω̂ steps per sample) over the limit.
    let tight = RunOptions {
        horizon: 1.0,
        limits: Limits { max_work: 1e3, ..Limits::default() },
        stop_at_rest: false,
        ..RunOptions::default()
    };
    let e = tight.check_method(&cloth, "reference", 0.01, &options).expect_err("refused").to_string();
    assert!(e.contains("work of reference"), "{e}");
    // Counted while it runs: a limit above the estimate's first samples stops the run
    // once the steps actually tried pass it.
    let counted = RunOptions { limits: Limits { max_work: 500.0, ..Limits::default() }, ..tight.clone() };
    let mut it = build_integrator("reference", &cloth, 0.01, &options).unwrap();
    match run(&cloth, it.as_mut(), None, &counted) {
        Err(Error::Limit { what, .. }) => assert!(what.contains("work of reference"), "{what}"),
        other => panic!("expected the work limit, got {:?}", other.map(|r| r.steps)),
    }
    // Cancelled: the run loop polls the flag and stops.
    let cancel = Cancel::new();
    cancel.cancel();
    let cancelled = RunOptions { cancel, ..tight.clone() };
    let cancelled = RunOptions { limits: Limits::default(), ..cancelled };
    let mut it = build_integrator("reference", &cloth, 0.01, &options).unwrap();
    assert!(matches!(run(&cloth, it.as_mut(), None, &cancelled), Err(Error::Cancelled { .. })));
    // Its memory is counted: 40 vectors of the scene's coordinates.
    let footprint = springbench::method::Footprint::new(&cloth);
    let r = springbench::method::resources("reference", &footprint, 0.01, &options).unwrap();
    assert_eq!(r.bytes, 40.0 * (cloth.len() * 3 * 8) as f64);
}

#[test]
fn dop853_gives_up_on_motion_it_cannot_resolve_instead_of_hanging() {
    // The fuzz case of tests/fuzz_regressions.rs: a spring through zero length.
    let text = include_str!("fuzz_reference_zero_length_spring.toml");
    let springbench::AnyScene::Spatial(scene) = springbench::AnyScene::from_toml_str(text).unwrap() else {
        panic!("a 3-D scene")
    };
    let mut it = build_integrator("reference", &scene, 0.001, &dop853(1e-10, 1e-12)).unwrap();
    let options = RunOptions { horizon: 0.01, ..RunOptions::default() };
    let start = std::time::Instant::now();
    let r = run(&scene, it.as_mut(), None, &options).unwrap();
    let seconds = start.elapsed().as_secs_f64();
    eprintln!("{:?} after {} steps in {seconds:.2} s", r.outcome, r.steps);
    // Either resolved (the run reaches its horizon) or ended as unresolvable at once.
    if let springbench::Outcome::Diverged { reason, .. } = &r.outcome {
        assert!(reason.to_string().contains("not resolvable"), "{reason}");
    }
    assert!(seconds < 5.0, "{seconds} s");
}
