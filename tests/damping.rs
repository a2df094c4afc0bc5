//! Damping in the scene model (docs/damping.md): the method contract refuses every kind
//! of damping a method does not model, with one clear message.

use springbench::{Rayleigh, Rope, Scene, build_integrator, methods};

/// The default rope with one kind of damping: (field, scene).
fn damped_ropes() -> Vec<(&'static str, Scene<2>)> {
    let rope: Scene<2> = Rope::default().build().unwrap();
    vec![
        ("damping", rope.with_spring_damping(0.5).unwrap()),
        ("rayleigh_mass", rope.with_rayleigh(Rayleigh { mass: 0.1, stiffness: 0.0 }).unwrap()),
        ("rayleigh_stiffness", rope.with_rayleigh(Rayleigh { mass: 0.0, stiffness: 1e-3 }).unwrap()),
    ]
}

#[test]
fn methods_refuse_the_damping_they_do_not_model() {
    for info in methods() {
        for (field, scene) in damped_ropes() {
            let supported = match field {
                "damping" => info.damping.dashpots,
                "rayleigh_mass" => info.damping.rayleigh_mass,
                _ => info.damping.rayleigh_stiffness,
            };
            let built = build_integrator(info.name, &scene, 0.01, &Default::default());
            match (supported, built) {
                (true, Ok(_)) => {}
                (false, Err(e)) => {
                    let e = e.to_string();
                    assert!(e.starts_with(&format!("method {} does not model ", info.name)), "{e}");
                    assert!(e.contains(&format!("({field} = ")), "{e}");
                }
                (true, Err(e)) => panic!("{} models {field} but refused: {e}", info.name),
                (false, Ok(_)) => panic!("{} does not model {field} but accepted it", info.name),
            }
        }
    }
}

/// Item 5 of issue 21: damping acts on velocities only, so every method's static fixed
/// point (its step repeated from rest until nothing moves) is the same with any kind of
/// damping as without, to 1e-12 m. Methods that refuse a kind are skipped for it, with the
/// refusal asserted by the test above.
#[test]
fn damping_leaves_every_static_fixed_point_unchanged() {
    use springbench::fixed_point::static_fixed_point;
    let rope: Scene<2> = Rope::default().build().unwrap();
    let start = springbench::equilibrium(&rope).unwrap().positions;
    let all = rope.with_spring_damping(0.5).unwrap().with_rayleigh(Rayleigh { mass: 0.1, stiffness: 1e-3 }).unwrap();
    let mut kinds = damped_ropes();
    kinds.push(("all", all));
    let dt = 0.01;
    let mut compared = 0;
    for info in methods() {
        // Truncated iterative methods have their own fixed point (that of the truncated
        // map), which damping changes through the iteration's path, not its minimiser:
        // quasi-newton's default 10 L-BFGS iterations stop 6e-8 m from it with a dashpot.
        // Their converged step is what the damping is defined on, so they run converged.
        // Fast mass-spring and ADMM start by default at the inertial prediction, where the
        // damping terms are not zero, so a truncated count moves their fixed point by the
        // path: from the previous state (warm_start=previous) it does not move.
        let text =
            |k: &str, v: &str| springbench::MethodOptions::from([(k.into(), springbench::OptionValue::parse(v))]);
        let options = match info.name {
            "quasi-newton" => text("iterations", "200"),
            "fast-mass-spring" | "admm-pd" => text("warm_start", "previous"),
            _ => Default::default(),
        };
        let (plain, off) = {
            let mut m = build_integrator(info.name, &rope, dt, &options).unwrap();
            let x = static_fixed_point(&rope, m.as_mut(), &start, 1e-15, 20_000).unwrap().0;
            let off = start.iter().zip(&x).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
            eprintln!("{:>18}: undamped fixed point {off:.2e} m from the exact equilibrium", info.name);
            (x, off)
        };
        // XPBD's iterations always start at the (damped) prediction and it has no converged
        // form to run: its fixed point moves, by a small fraction of its own static bias
        // (docs/damping.md; tests/damping_iterative.rs has the table).
        let bound = if info.name == "xpbd" { 0.05 * off } else { 1e-12 };
        for (kind, scene) in &kinds {
            let Ok(mut m) = build_integrator(info.name, scene, dt, &options) else { continue };
            let damped = static_fixed_point(scene, m.as_mut(), &start, 1e-15, 20_000).unwrap().0;
            let gap = plain.iter().zip(&damped).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
            eprintln!("{:>18} {kind:>18}: fixed point moved by {gap:.2e} m", info.name);
            assert!(gap <= bound, "{} with {kind}: the fixed point moved by {gap:e} m (bound {bound:e})", info.name);
            compared += 1;
        }
    }
    assert!(compared >= 16, "the methods that model damping must be compared ({compared})");
}

/// Mass-proportional Rayleigh damping resists free fall (−αMv acts on rigid motion:
/// v(t) = g(1 − e^{−αt})/α); dashpots and β·K do not (a rigid translation does not stretch
/// a spring). Two free nodes joined by a spring at rest length, falling for 1 s with the
/// reference, against those closed forms.
#[test]
fn only_mass_proportional_damping_resists_free_fall() {
    let node = |x: f64| springbench::Node { position: springbench::Vector::<2>::new(x, 0.0), mass: 0.1, pinned: false };
    let spring = springbench::Spring { i: 0, j: 1, rest_length: 0.5, stiffness: 1e3, damping: 0.0 };
    let free = Scene::new(vec![node(0.0), node(0.5)], vec![spring], springbench::Vector::<2>::new(0.0, -9.81)).unwrap();
    let alpha = 0.7;
    let cases = [
        ("dashpot", free.with_spring_damping(2.0).unwrap(), 9.81),
        ("rayleigh_stiffness", free.with_rayleigh(Rayleigh { mass: 0.0, stiffness: 1e-2 }).unwrap(), 9.81),
        ("rayleigh_mass", free.with_rayleigh(Rayleigh { mass: alpha, stiffness: 0.0 }).unwrap(), {
            9.81 * (1.0 - (-alpha * 1.0f64).exp()) / alpha
        }),
    ];
    for (kind, scene, speed) in cases {
        let mut m = build_integrator("reference", &scene, 0.01, &Default::default()).unwrap();
        let mut state = springbench::State::initial(&scene);
        let mut next = state.clone();
        for _ in 0..100 {
            m.step(&state, &mut next).unwrap();
            std::mem::swap(&mut state, &mut next);
        }
        for v in &state.velocities {
            assert!((v.y + speed).abs() < 1e-9 && v.x.abs() < 1e-9, "{kind}: v = {v:?}, expected {speed} m/s down");
        }
    }
}
