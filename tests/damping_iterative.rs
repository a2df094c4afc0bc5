//! Physical damping in the iterative methods (XPBD, PBD, fast mass-spring, ADMM-PD, VBD;
//! docs/damping.md): the converged iterations reproduce the damped backward-Euler step,
//! more damping removes more energy, damping never moves a rest shape, and what a method
//! cannot model is refused with the field named.

mod common;
use common::*;
use springbench::energy::{elastic_energy, gravity_energy, kinetic_energy};
use springbench::fixed_point::static_fixed_point;
use springbench::scene::Rayleigh;
use springbench::{Error, OptionValue, Scene, State, build_integrator};

/// The three kinds of damping of the scene model (docs/damping.md).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// Every spring's axial dashpot c (N·s/m).
    Dashpot,
    /// Rayleigh α (1/s).
    Mass,
    /// Rayleigh β (s).
    Stiffness,
}

const KINDS: [Kind; 3] = [Kind::Dashpot, Kind::Mass, Kind::Stiffness];

/// `scene` with damping of `kind` at `level` (its unit).
fn damped(scene: &Scene<2>, kind: Kind, level: f64) -> Scene<2> {
    match kind {
        Kind::Dashpot => scene.with_spring_damping(level),
        Kind::Mass => scene.with_rayleigh(Rayleigh { mass: level, stiffness: 0.0 }),
        Kind::Stiffness => scene.with_rayleigh(Rayleigh { mass: 0.0, stiffness: level }),
    }
    .unwrap()
}

/// A moderate level of each kind for the default rope at k = 1e3 N/m: c = 0.5 N·s/m,
/// α = 2 /s, β = 1e-3 s (β·k = 1 N·s/m); each changes one step at dt = 0.01 s by mm.
fn level(kind: Kind) -> f64 {
    match kind {
        Kind::Dashpot => 0.5,
        Kind::Mass => 2.0,
        Kind::Stiffness => 1e-3,
    }
}

/// The kinds each method accepts (the others are refused, `refused_kinds_name_the_field`).
fn accepted(method: &str) -> &'static [Kind] {
    match method {
        "pbd" => &[Kind::Mass],
        "xpbd" => &[Kind::Dashpot, Kind::Mass],
        _ => &KINDS,
    }
}

/// The damped backward-Euler step, computed here from the physics alone (no springbench
/// energy, Hessian or method code): Newton with a central-difference Jacobian on the
/// residual `r(x) = mᵢ(xᵢ − yᵢ)/dt² + Σₛ ∂Eₛ/∂xᵢ + α·mᵢ·vᵢ + Σₛ ±Bₛ(vᵢ − vⱼ)`, v = (x − xₙ)/dt,
/// y = xₙ + dt·vₙ + dt²·g, with the spring force k(l − l₀)n̂, the dashpot c·n̂n̂ᵀ and the
/// Rayleigh block β·k(n̂n̂ᵀ + max(1 − l₀/l, 0)(I − n̂n̂ᵀ)) written out (C at the step's end).
fn damped_be(scene: &Scene<2>, dt: f64, state: &State<2>) -> State<2> {
    use nalgebra::{DMatrix, DVector};
    use springbench::Vector;
    let free = scene.free_nodes().to_vec();
    let (alpha, beta) = (scene.rayleigh().mass, scene.rayleigh().stiffness);
    let g = scene.gravity();
    let xn = &state.positions;
    let unpack = |q: &DVector<f64>| -> Vec<Vector<2>> {
        let mut x = xn.clone();
        for (f, &n) in free.iter().enumerate() {
            x[n] = Vector::<2>::new(q[2 * f], q[2 * f + 1]);
        }
        x
    };
    let residual = |q: &DVector<f64>| -> DVector<f64> {
        let x = unpack(q);
        let v: Vec<Vector<2>> = x.iter().zip(xn).map(|(a, b)| (a - b) / dt).collect();
        let mut r = vec![Vector::<2>::zeros(); x.len()];
        for &n in &free {
            let m = scene.nodes()[n].mass;
            let y = xn[n] + state.velocities[n] * dt + g * (dt * dt);
            r[n] = (x[n] - y) * (m / (dt * dt)) + v[n] * (alpha * m);
        }
        for s in scene.springs() {
            let d = x[s.i] - x[s.j];
            let l = d.norm();
            let u = d / l;
            let p = u * u.transpose();
            let across = (1.0 - s.rest_length / l).max(0.0);
            let b = p * s.damping + (p + (nalgebra::Matrix2::identity() - p) * across) * (beta * s.stiffness);
            let on_i = u * (s.stiffness * (l - s.rest_length)) + b * (v[s.i] - v[s.j]);
            r[s.i] += on_i;
            r[s.j] -= on_i;
        }
        DVector::from_iterator(2 * free.len(), free.iter().flat_map(|&n| [r[n][0], r[n][1]]))
    };
    let mut q = DVector::from_iterator(2 * free.len(), free.iter().flat_map(|&n| [xn[n][0], xn[n][1]]));
    for _ in 0..60 {
        let r = residual(&q);
        let mut jacobian = DMatrix::<f64>::zeros(q.len(), q.len());
        for c in 0..q.len() {
            let eps = 1e-7 * (1.0 + q[c].abs());
            let (mut a, mut b) = (q.clone(), q.clone());
            a[c] += eps;
            b[c] -= eps;
            jacobian.set_column(c, &((residual(&a) - residual(&b)) / (2.0 * eps)));
        }
        let step = jacobian.lu().solve(&(-r)).expect("nonsingular Jacobian");
        q += &step;
        if step.amax() < 1e-15 {
            break;
        }
    }
    let positions = unpack(&q);
    let velocities = positions.iter().zip(xn).map(|(a, b)| (a - b) / dt).collect();
    State { positions, velocities }
}

/// One step from the initial (`which = 0`) or mid-fall (1) state, damped and undamped, of `method` with `n` iterations
/// and of the independent damped backward-Euler step [`damped_be`]: (method's gap to damped BE, damping's effect on BE,
/// method's damping effect minus BE's).
#[allow(clippy::too_many_arguments)]
fn one_step_gaps(
    method: &str,
    n: i64,
    extra: &[(&str, OptionValue)],
    kind: Kind,
    k: f64,
    dt: f64,
    which: usize,
) -> [f64; 3] {
    let undamped = rope(k);
    let scene = damped(&undamped, kind, level(kind) * if kind == Kind::Stiffness { 1e3 / k } else { 1.0 });
    let mid = initial_and_mid_fall(&undamped, dt)[which].clone();
    let o = iterations(n, extra);
    let step = |s: &Scene<2>| advance(integrator(method, s, dt, &o).as_mut(), &mid, 1);
    let (m_d, m_u) = (step(&scene), step(&undamped));
    let (be_d, be_u) = (damped_be(&scene, dt, &mid), damped_be(&undamped, dt, &mid));
    let effect = |a: &State<2>, b: &State<2>| -> Vec<f64> {
        a.positions.iter().zip(&b.positions).flat_map(|(p, q)| [p[0] - q[0], p[1] - q[1]]).collect()
    };
    let (em, eb) = (effect(&m_d, &m_u), effect(&be_d, &be_u));
    let effect_gap = em.iter().zip(&eb).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    [max_distance(&m_d.positions, &be_d.positions), max_distance(&be_d.positions, &be_u.positions), effect_gap]
}

/// Fast mass-spring, ADMM-PD and VBD put the damping into the same incremental problem as
/// backward Euler: with many iterations their step is the damped backward-Euler step,
/// for every kind, while the damping moves that step by millimetres.
#[test]
fn converged_iterations_reproduce_the_damped_backward_euler_step() {
    for (method, n) in [("fast-mass-spring", 4000), ("admm-pd", 4000), ("vbd", 4000)] {
        for kind in KINDS {
            for (k, dt, which) in [(1e3, 0.01, 1), (1e3, 0.1, 0)] {
                let [gap, effect, _] = one_step_gaps(method, n, &[], kind, k, dt, which);
                eprintln!(
                    "{method} {kind:?} k = {k:e} dt = {dt} state {which}: |x − x_BE| = {gap:.2e} m, damping moves BE by {effect:.2e} m"
                );
                assert!(effect > 1e-6, "{method} {kind:?}: the damping must matter ({effect:e} m)");
                assert!(gap <= 1e-9, "{method} {kind:?} k = {k} dt = {dt}: {gap:e} m from damped BE");
            }
        }
    }
}

/// XPBD drops a residual term of the Newton step (the module docs), so even converged it
/// is not the backward-Euler step; its damping changes the step as backward Euler's does,
/// to within a few per cent of the change at dt = 0.01 s.
#[test]
fn converged_xpbd_damping_changes_the_step_as_backward_euler_does() {
    for kind in accepted("xpbd") {
        for (k, dt, which, tolerance) in [(1e3, 0.01, 1, 0.15), (1e3, 0.1, 0, 0.3)] {
            let [gap, effect, effect_gap] = one_step_gaps("xpbd", 5000, &[], *kind, k, dt, which);
            let relative = effect_gap / effect;
            eprintln!(
                "xpbd {kind:?} k = {k:e} dt = {dt}: damping effect {effect:.3e} m, XPBD's differs by {effect_gap:.2e} m \
                 ({:.2} %), step vs damped BE {gap:.2e} m",
                100.0 * relative
            );
            assert!(effect > 1e-6, "{kind:?}: {effect}");
            assert!(relative < tolerance, "xpbd {kind:?} k = {k} dt = {dt}: {relative}");
        }
    }
}

/// Mechanical energy (J) of a state: kinetic + elastic + gravity.
fn energy(scene: &Scene<2>, s: &State<2>) -> f64 {
    kinetic_energy(scene, &s.velocities) + elastic_energy(scene, &s.positions) + gravity_energy(scene, &s.positions)
}

/// The rope released from straight swings for 1 s at dt = 0.005 s: with more damping it
/// keeps less energy, for every method and every kind it accepts (default options).
#[test]
fn more_damping_removes_more_energy() {
    let (k, dt, steps) = (1e3, 0.005, 200);
    let undamped = rope(k);
    let start = State::initial(&undamped);
    for method in ["pbd", "xpbd", "fast-mass-spring", "admm-pd", "vbd"] {
        for &kind in accepted(method) {
            let energies: Vec<f64> = [0.0, 1.0, 4.0]
                .iter()
                .map(|&f| {
                    let scene = if f == 0.0 { undamped.clone() } else { damped(&undamped, kind, f * level(kind)) };
                    let end = advance(integrator(method, &scene, dt, &iterations_default()).as_mut(), &start, steps);
                    energy(&undamped, &end)
                })
                .collect();
            let lost: Vec<f64> = energies.iter().map(|e| energy(&undamped, &start) - e).collect();
            eprintln!("{method} {kind:?}: energy lost in 1 s with damping 0, 1x, 4x: {lost:.4?} J");
            assert!(
                lost[0] < lost[1] && lost[1] < lost[2],
                "{method} {kind:?}: more damping must remove more energy: {lost:?}"
            );
            assert!(lost[1] - lost[0] > 1e-3 * lost[0].abs().max(1e-3), "{method} {kind:?}: {lost:?}");
        }
    }
}

fn iterations_default() -> springbench::MethodOptions {
    options(&[])
}

/// The quasi-static fixed point (velocities reset every step) from the straight rope.
fn rest(scene: &Scene<2>, method: &str, dt: f64, extra: &[(&str, OptionValue)]) -> Vec<springbench::Vector<2>> {
    let mut m = integrator(method, scene, dt, &options(extra));
    static_fixed_point(scene, m.as_mut(), &scene.initial_positions(), 1e-15, 400_000).unwrap().0
}

/// Issue item 5: damping acts on velocities only, so a method's rest shape with damping
/// is its rest shape without, to 1e-12 m — wherever the step taken at rest does not
/// depend on the damping (PBD's α damps vₙ = 0 away, VBD and warm-started local/global
/// iterations start at xₙ, where every damping force is zero).
#[test]
fn damping_does_not_move_the_rest_shape() {
    let previous = [("warm_start", OptionValue::Text("previous".into()))];
    let cases: [(&str, &[(&str, OptionValue)]); 4] =
        [("pbd", &[]), ("vbd", &[]), ("fast-mass-spring", &previous), ("admm-pd", &previous)];
    for (k, dt) in [(1e3, 0.01), (1e6, 0.01)] {
        let undamped = rope(k);
        for (method, extra) in cases {
            let base = rest(&undamped, method, dt, extra);
            for &kind in accepted(method) {
                let d = max_distance(&rest(&damped(&undamped, kind, level(kind)), method, dt, extra), &base);
                eprintln!("{method} {kind:?} k = {k:e}: rest shape moved by {d:.2e} m");
                assert!(d <= 1e-12, "{method} {kind:?} k = {k}: damping moved the rest shape by {d:e} m");
            }
        }
    }
}

/// Where the iterations of a step start away from xₙ (the inertial start of fast
/// mass-spring and ADMM, XPBD's prediction) and stop before converging, the damping
/// terms act during the iterations and the rest shape of a truncated step moves — by
/// less than that rest shape's own error against the exact equilibrium (its static
/// bias), since converged iterations have the exact equilibrium either way.
#[test]
fn truncated_iterations_from_the_prediction_move_the_rest_shape_by_less_than_their_bias() {
    for (k, dt) in [(1e3, 0.01), (1e6, 0.01)] {
        let undamped = rope(k);
        let exact = springbench::equilibrium(&undamped).unwrap().positions;
        for method in ["xpbd", "fast-mass-spring", "admm-pd"] {
            let base = rest(&undamped, method, dt, &[]);
            let bias = max_distance(&base, &exact);
            for &kind in accepted(method) {
                let d = max_distance(&rest(&damped(&undamped, kind, level(kind)), method, dt, &[]), &base);
                eprintln!(
                    "{method} {kind:?} k = {k:e} dt = {dt}: rest shape moved by {d:.2e} m (static bias {bias:.2e} m)"
                );
                assert!(d < bias, "{method} {kind:?} k = {k}: moved {d:e} m, bias {bias:e} m");
            }
        }
    }
}

/// What a method cannot model is refused, naming the scene field and its value.
#[test]
fn refused_kinds_name_the_field() {
    let undamped = rope(1e3);
    for (method, kind, field) in [
        ("pbd", Kind::Dashpot, "damping"),
        ("pbd", Kind::Stiffness, "rayleigh_stiffness"),
        ("xpbd", Kind::Stiffness, "rayleigh_stiffness"),
    ] {
        let scene = damped(&undamped, kind, level(kind));
        match build_integrator(method, &scene, 0.01, &options(&[])) {
            Err(e @ Error::DampingUnsupported { .. }) => {
                let text = e.to_string();
                eprintln!("{method} {kind:?}: {text}");
                assert!(text.contains(field) && text.contains(&format!("{}", level(kind))), "{text}");
            }
            Err(e) => panic!("{method} {kind:?}: wrong error {e}"),
            Ok(_) => panic!("{method} {kind:?} must be refused"),
        }
    }
    let scene = damped(&undamped, Kind::Mass, 1.0);
    let o = options(&[("acceleration", OptionValue::Text("anderson".into()))]);
    let e = build_integrator("fast-mass-spring", &scene, 0.01, &o).err().expect("refused");
    assert!(e.to_string().contains("anderson"), "{e}");
    // ADMM's Anderson safeguard is the fixed-point residual, which needs no potential.
    assert!(build_integrator("admm-pd", &scene, 0.01, &o).is_ok());
}

/// VBD's default damping force acts on an element's relative motion, so a spring falling
/// freely along its axis falls as without damping; the paper's own-displacement form
/// (`damping_form = paper`) damps the fall itself, towards the terminal speed m·g/(β·k).
#[test]
fn vbd_relative_damping_lets_a_spring_fall_freely_and_the_papers_form_does_not() {
    use springbench::{Node, Spring, Vector};
    let (m, k, beta) = (0.1, 1e3, 1e-3);
    let node = |y: f64| Node { position: Vector::<2>::new(0.0, y), mass: m, pinned: false };
    let spring = Spring { i: 0, j: 1, rest_length: 0.2, stiffness: k, damping: 0.0 };
    let free = Scene::new(vec![node(0.0), node(0.2)], vec![spring], Vector::<2>::new(0.0, -9.81)).unwrap();
    let scene = free.with_rayleigh(Rayleigh { mass: 0.0, stiffness: beta }).unwrap();
    let (dt, steps) = (0.01, 100);
    let fall = |s: &Scene<2>, form: &str| {
        let o = options(&[("damping_form", OptionValue::Text(form.into())), ("iterations", OptionValue::Int(50))]);
        advance(integrator("vbd", s, dt, &o).as_mut(), &State::initial(s), steps)
    };
    let undamped = fall(&free, "relative");
    let relative = fall(&scene, "relative");
    let paper = fall(&scene, "paper");
    let d_relative = max_distance(&relative.positions, &undamped.positions);
    let d_paper = max_distance(&paper.positions, &undamped.positions);
    let terminal = m * 9.81 / (beta * k);
    eprintln!(
        "falling spring after 1 s: relative form {d_relative:.2e} m from undamped, paper form {d_paper:.3} m, \
         its speed {:.3} m/s (terminal m·g/(β·k) = {terminal:.3} m/s, free fall {:.3} m/s)",
        paper.velocities[0].norm(),
        undamped.velocities[0].norm()
    );
    assert!(d_relative <= 1e-12, "{d_relative}");
    assert!(d_paper > 1.0, "{d_paper}");
    assert!((paper.velocities[0].norm() - terminal).abs() < 0.05 * terminal);
}
