//! The rest rule relative to the scene (docs/rest-rule.md): threshold = min(1e-3 J × S/S_rope,
//! η·A), S = Σ m·|g|·(extent + 1 m), A = the energy released between the start and the exact
//! equilibrium, η = 2 %. The study's rope keeps exactly 1e-3 J; the block and the cloth come
//! to rest when they stop moving, under every method that converges; the energy-conserving
//! methods (no numerical damping, no physical damping) never do.

use springbench::run::scene_rest_threshold;
use springbench::run::{REST_FRACTION, RunOptions, STUDY_ENERGY_SCALE, STUDY_REST_THRESHOLD, energy_scale, run};
use springbench::{Block, Cloth, Node, OutcomeKind, Rope, Scene, Spring, Vector, build_integrator, set_iterations};

#[test]
fn the_study_rope_keeps_exactly_the_studys_threshold() {
    for k in [1e3, 1e6] {
        let planar: Scene<2> = Rope { stiffness: k, ..Rope::default() }.build().unwrap();
        let spatial: Scene<3> = Rope { stiffness: k, ..Rope::default() }.build().unwrap();
        assert_eq!(energy_scale(&planar).to_bits(), STUDY_ENERGY_SCALE.to_bits());
        assert_eq!(energy_scale(&spatial).to_bits(), STUDY_ENERGY_SCALE.to_bits());
        // Bit for bit: the baseline's rest times and step counts depend on it.
        assert_eq!(scene_rest_threshold(&planar, None).to_bits(), 1e-3f64.to_bits(), "k = {k:e}");
        assert_eq!(scene_rest_threshold(&spatial, None).to_bits(), 1e-3f64.to_bits(), "k = {k:e}");
        let be = &mut *build_integrator("backward-euler", &planar, 0.01, &Default::default()).unwrap();
        let r = run(&planar, be, None, &RunOptions::default()).unwrap();
        assert_eq!(r.rest_threshold_j, STUDY_REST_THRESHOLD);
    }
}

/// One free mass m under one vertical spring k from a pinned node, starting at rest
/// length: equilibrium stretch δ = mg/k, released energy A = mgδ − ½kδ² = (mg)²/(2k) (by hand).
fn hanging_mass(k: f64) -> Scene<2> {
    let nodes = vec![
        Node { position: Vector::<2>::new(0.0, 0.0), mass: 0.0, pinned: true },
        Node { position: Vector::<2>::new(0.0, -0.5), mass: 0.2, pinned: false },
    ];
    let springs = vec![Spring { i: 0, j: 1, rest_length: 0.5, stiffness: k, damping: 0.0 }];
    Scene::new(nodes, springs, Vector::<2>::new(0.0, -9.81)).unwrap()
}

#[test]
fn the_threshold_is_the_smaller_of_the_weight_term_and_two_percent_of_the_energy_released() {
    let (m, g) = (0.2f64, 9.81f64);
    // S = 0.2 kg × 9.81 m/s² × (0.5 m + 1 m); the weight term 1e-3 J × S / S_rope.
    let weight_term = 1e-3 * (m * g * 1.5 / 19.62);
    for k in [10.0, 1e3, 1e5] {
        let scene = hanging_mass(k);
        let released = (m * g).powi(2) / (2.0 * k);
        let expected = weight_term.min(0.02 * released);
        let got = scene_rest_threshold(&scene, None);
        assert!((got - expected).abs() <= 1e-9 * expected, "k = {k}: {got:e} J, by hand {expected:e} J");
    }
    // k = 10 releases 0.19 J (weight term governs), k = 1e5 releases 1.9e-5 J (2 % of it).
    assert!((scene_rest_threshold(&hanging_mass(10.0), None) - weight_term).abs() < 1e-15);
    assert!(scene_rest_threshold(&hanging_mass(1e5), None) < 1e-6);
    assert_eq!(REST_FRACTION, 0.02);
}

/// Every method that converges to a rest shape, and the count that makes it converge here.
/// Left out, and checked to stay `horizon`: `implicit-midpoint` and `newmark` (β = ¼, γ = ½)
/// conserve energy — no numerical damping, the scenes are undamped — so they never stop
/// moving; `reference` (the true motion) and `symplectic-euler` (symplectic, and unstable at
/// these steps on the block) likewise.
const CONVERGING: &[(&str, Option<usize>)] = &[
    ("backward-euler", None),
    ("bdf2", None),
    ("vbd", None),
    ("vbd+chebyshev", None),
    ("xpbd", Some(20)),
    ("xpbd", Some(50)),
    ("pbd", None),
    ("fast-mass-spring", None),
    ("fast-mass-spring+chebyshev", None),
    ("fast-mass-spring+anderson", None),
    ("admm-pd", None),
    ("admm-pd+chebyshev", None),
    ("admm-pd+anderson", None),
    ("quasi-newton", None),
];

fn outcome<const D: usize>(
    scene: &Scene<D>,
    method: &str,
    iterations: Option<usize>,
    dt: f64,
    options: &RunOptions,
) -> (OutcomeKind, Option<f64>, f64) {
    let mut o = Default::default();
    if let Some(n) = iterations {
        set_iterations(method, n, &mut o).unwrap();
    }
    let mut it = build_integrator(method, scene, dt, &o).unwrap();
    let r = run(scene, it.as_mut(), None, options).unwrap();
    (r.outcome.kind(), r.time_to_rest, r.energies.last().unwrap().kinetic)
}

#[test]
fn the_default_block_comes_to_rest_under_every_converging_method() {
    let block = Block::default().build().unwrap();
    // 2 % of the 8.7e-4 J the block releases (its weight term is 9.3e-4 J).
    let threshold = scene_rest_threshold(&block, None);
    assert!((1.7e-5..1.8e-5).contains(&threshold), "{threshold:e}");
    let options = RunOptions { record_frames: false, ..RunOptions::default() };
    for dt in [0.01, 0.1] {
        for &(method, n) in CONVERGING {
            let (kind, rest, _) = outcome(&block, method, n, dt, &options);
            assert_eq!(kind, OutcomeKind::Rest, "{method} {n:?} dt {dt}");
            // It stops within a few steps (ω·dt of the block is ≳ 2): rest is declared then.
            let t = rest.unwrap();
            assert!(t > 0.0 && t <= 10.0 * dt, "{method} {n:?} dt {dt}: rest from {t} s");
        }
    }
    // The study's absolute 1e-3 J is above anything the block's Ek reaches (≤ 1.5e-4 J):
    // the old verdict, `horizon` at Ek 1e-30 J.
    let absolute = RunOptions { rest_threshold: Some(1e-3), horizon: 5.0, ..options.clone() };
    let (kind, _, ek) = outcome(&block, "vbd", None, 0.01, &absolute);
    assert_eq!(kind, OutcomeKind::Horizon);
    assert!(ek < 1e-20, "{ek:e}");
    // Energy-conserving methods keep swinging with the energy the fall released.
    let short = RunOptions { horizon: 10.0, ..options };
    for method in ["implicit-midpoint", "newmark"] {
        let (kind, _, _) = outcome(&block, method, None, 0.01, &short);
        assert_eq!(kind, OutcomeKind::Horizon, "{method}");
    }
}

#[test]
fn the_cloth_comes_to_rest_under_every_converging_method() {
    // 10 × 10, corners pinned, k = 1e3 N/m (every method converges there), dt = 1/60 s.
    let cloth = Cloth::default().build().unwrap();
    let threshold = scene_rest_threshold(&cloth, None);
    // The weight term governs: 1e-3 J × 9.81 × (1.414 + 1) / 19.62; 2 % of 0.487 J is larger.
    assert!((threshold - 1e-3 * 9.81 * (2f64.sqrt() + 1.0) / 19.62).abs() < 1e-12, "{threshold:e}");
    let options = RunOptions { record_frames: false, ..RunOptions::default() };
    for &(method, n) in CONVERGING {
        let (kind, rest, ek) = outcome(&cloth, method, n, 1.0 / 60.0, &options);
        assert_eq!(kind, OutcomeKind::Rest, "{method} {n:?}");
        // The fall lasts ~1 s; BDF2 damps the slow sag mode least and settles by ~20 s.
        let t = rest.unwrap();
        assert!((0.5..=25.0).contains(&t), "{method} {n:?}: rest from {t} s");
        assert!(ek < threshold, "{method} {n:?}: Ek {ek:e} J");
    }
}

#[test]
fn a_static_start_is_at_rest_from_zero_and_a_faint_swing_is_not() {
    // No gravity: in static equilibrium, at rest from t = 0 (the weight term, g floored at 1).
    let still = Rope { gravity: 0.0, ..Rope::default() }.build::<2>().unwrap();
    let mut be = build_integrator("backward-euler", &still, 0.01, &Default::default()).unwrap();
    let r = run(&still, be.as_mut(), None, &RunOptions::default()).unwrap();
    assert_eq!((r.outcome.kind(), r.time_to_rest), (OutcomeKind::Rest, Some(0.0)));
    assert!(r.rest_threshold_j > 0.0);
    // Faint gravity: the threshold follows the faint motion (2 % of what it releases), so
    // a rope still swinging is not at rest (the old absolute rule called it at rest at t = 0;
    // an absolute threshold above its Ek still would not arm).
    let faint = Rope { gravity: 1e-3, ..Rope::default() }.build::<2>().unwrap();
    let threshold = scene_rest_threshold(&faint, None);
    assert!(threshold < 1e-7, "{threshold:e}");
    let options = RunOptions { horizon: 30.0, record_frames: false, ..RunOptions::default() };
    for method in ["implicit-midpoint", "backward-euler"] {
        let (kind, _, ek) = outcome(&faint, method, None, 0.01, &options);
        assert_eq!(kind, OutcomeKind::Horizon, "{method}");
        assert!(ek > threshold, "{method}: Ek {ek:e} J, still swinging");
    }
    let absolute = RunOptions { rest_threshold: Some(1e-3), horizon: 3.0, ..options };
    let (kind, _, _) = outcome(&faint, "backward-euler", None, 0.01, &absolute);
    assert_eq!(kind, OutcomeKind::Horizon);
}
