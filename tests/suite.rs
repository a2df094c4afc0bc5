//! The canonical suite (`springbench_core::suite`) against things it did not compute:
//! its static errors against the sweep's for the same cells (the sweep's own path:
//! grid, plan, context, row), its critical dt of symplectic Euler against the hand-derived
//! explicit limit of the straight rope, backward Euler's numerical damping against its
//! closed form, the bundled mesh against the spec read from the repository's OBJ file,
//! and the cost-to-accuracy rule on hand-made budgets.

use springbench::Methods;
use springbench::run::{Limits, OutcomeKind};
use springbench::suite::{
    Budget, BudgetResult, Critical, Machine, SuiteMethod, SuiteResult, SuiteScene, SuiteSettings, cheapest_reaching,
    run_suite, suite_scenes,
};
use springbench::sweep::{SweepGrid, sweep};

fn scene(name: &str) -> SuiteScene {
    suite_scenes(false).into_iter().find(|s| s.name == name).expect("a suite scene")
}

/// A small suite: short critical probes, short timed runs (only static errors, the
/// critical dt and the damping are read here).
fn small_suite(scenes: &[SuiteScene], methods: &[SuiteMethod], critical_precision: f64) -> SuiteResult {
    let settings = SuiteSettings { critical_steps: 500, critical_precision, ..SuiteSettings::quick() };
    run_suite(scenes, methods, &Methods::builtin(), &settings, Machine::default(), None, &|_, _| {}).unwrap()
}

#[test]
fn static_errors_equal_the_sweeps_for_the_same_cells() {
    let methods = [
        SuiteMethod::registry("xpbd", &[1, 20]),
        SuiteMethod::registry("pbd", &[1]),
        SuiteMethod::registry("fast-mass-spring", &[1, 30]),
        SuiteMethod::registry("backward-euler", &[1]),
    ];
    // The study's ropes and the bundled mesh, the mesh in the sweep read from its file.
    let cases = [("rope-k1e3", "rope", 1e3), ("rope-k1e6", "rope", 1e6), ("icosphere", "", 1e3)];
    let scenes: Vec<SuiteScene> = cases.iter().map(|(n, _, _)| scene(n)).collect();
    let suite = small_suite(&scenes, &methods, 0.1);
    let mut compared = 0;
    for ((_, spec, k), s) in cases.iter().zip(&suite.scenes) {
        let spec = if spec.is_empty() { s.scene.spec.clone() } else { spec.to_string() };
        let spec = springbench_core::spec::SceneSpec::parse(&spec).unwrap();
        let grid = SweepGrid {
            methods: methods.iter().map(|m| m.label.clone()).collect(),
            iterations: methods
                .iter()
                .map(|m| (m.label.clone(), m.budgets.iter().map(|b| b.iterations.unwrap()).collect()))
                .collect(),
            time_steps: vec![s.scene.time_step_s],
            stiffnesses: vec![*k],
            nodes: Vec::new(),
            scenes: vec![spec],
            horizon: 0.5,
            reference_window: 0.0,
            study_base: false,
            static_bias: true,
            ..SweepGrid::default()
        };
        let rows = sweep(&grid, None, None, &|_, _| {}, &springbench::Methods::builtin()).unwrap();
        for m in &s.methods {
            for b in &m.budgets {
                let row = rows.iter().find(|r| r.method == m.method && r.iterations == b.iterations).unwrap();
                assert_eq!(
                    b.static_bias_max_m, row.static_bias_max_m,
                    "{} {} {:?}: suite against sweep",
                    s.scene.name, m.method, b.iterations
                );
                compared += 1;
            }
        }
    }
    assert_eq!(compared, 3 * 6);
    // Not vacuous: the iterative methods have a bias, backward Euler none.
    let rope = &suite.scenes[1];
    let bias =
        |m: &str, i: usize| rope.methods.iter().find(|r| r.method == m).unwrap().budgets[i].static_bias_max_m.unwrap();
    assert!(bias("xpbd", 0) > 0.1 && bias("pbd", 0) > 0.1, "XPBD/PBD with 1 iteration sag far too much at k = 1e6");
    assert_eq!(bias("backward-euler", 0), 0.0);
}

#[test]
fn the_bundled_mesh_is_the_repositorys_obj_file() {
    let s = scene("icosphere");
    let bundled = s.build(&Limits::default()).unwrap();
    // Root tests run in the workspace root, where the spec's relative path points.
    let from_file = springbench::spec::build_spec(&s.spec, None, &Limits::default()).unwrap();
    assert_eq!(bundled.to_toml_string(), from_file.to_toml_string());
    let springbench::AnyScene::Spatial(mesh) = bundled else { panic!("a 3-D scene") };
    assert_eq!((mesh.len(), mesh.springs().len()), (42, 120), "an icosahedron subdivided once");
    assert_eq!(mesh.nodes().iter().filter(|n| n.pinned).count(), 6, "its top cap");
}

#[test]
fn critical_dt_and_damping_against_hand_derivations() {
    let methods = [SuiteMethod::registry("symplectic-euler", &[]), SuiteMethod::registry("backward-euler", &[1])];
    let suite = small_suite(&[scene("rope-k1e3")], &methods, 0.01);
    let s = &suite.scenes[0];
    // Straight rope of 10 nodes, ends pinned, springs at rest length: 8 free masses m on
    // a fixed-fixed chain of axial springs k, ω_max = 2√(k/m)·sin(8π/18); symplectic Euler
    // is stable for dt < 2/ω_max (the tension built while falling changes it little).
    let (k, m): (f64, f64) = (1e3, 0.1);
    let limit = 2.0 / (2.0 * (k / m).sqrt() * (8.0 * std::f64::consts::PI / 18.0).sin());
    let se = s.methods[0].budgets[0].critical.critical_dt_s.unwrap();
    assert!((se / limit - 1.0).abs() < 0.02, "symplectic Euler's critical dt {se} s against 2/ω_max = {limit} s");
    // Backward Euler on a linear oscillator ω: one step multiplies by 1/(1 + iωh), so
    // |λ| = 1/√(1 + ω²h²) and the phase θ = atan(ωh); ζ = −ln|λ|/√(ln²|λ| + θ²).
    let omega = 2.0 * std::f64::consts::PI / s.mode1_period_s.unwrap();
    let h = s.scene.time_step_s;
    let (ln, theta) = (-0.5 * (1.0 + (omega * h).powi(2)).ln(), (omega * h).atan());
    let zeta = -ln / (ln * ln + theta * theta).sqrt();
    let be = s.methods[1].budgets[0].numerical_damping_mode1.unwrap();
    assert!((be / zeta - 1.0).abs() < 0.01, "backward Euler's numerical damping {be} against its closed form {zeta}");
}

fn budget(iterations: usize, bias: Option<f64>, cost: f64, outcome: OutcomeKind) -> BudgetResult {
    BudgetResult {
        iterations: Some(iterations),
        static_bias_max_m: bias,
        static_steps: Some(1),
        static_wall_s: 0.0,
        static_note: None,
        numerical_damping_mode1: None,
        damping_window_mode1: None,
        outcome: Some(outcome),
        simulated_s: 1.0,
        wall_per_simulated_s: Some(cost),
        critical: Critical { critical_dt_s: None, stable_dt_s: None, runs: 0, note: None },
        error: None,
    }
}

#[test]
fn cost_to_accuracy_is_the_cheapest_budget_within_the_target() {
    use OutcomeKind::{Diverged, Horizon};
    let budgets = [
        budget(1, Some(5e-3), 1.0, Horizon),
        budget(5, Some(5e-4), 3.0, Horizon),
        budget(10, Some(5e-5), 2.0, Diverged), // within 0.1 mm, but its run diverged
        budget(20, Some(5e-4), 2.5, Horizon),  // cheaper than 5 (a faster machine moment)
        budget(50, Some(5e-5), 9.0, Horizon),
        budget(100, None, 0.5, Horizon), // no fixed point: never counts
    ];
    let r1 = cheapest_reaching(&budgets, 1e-3).unwrap();
    assert_eq!((r1.iterations, r1.wall_per_simulated_s), (Some(20), 2.5));
    let r01 = cheapest_reaching(&budgets, 1e-4).unwrap();
    assert_eq!((r01.iterations, r01.wall_per_simulated_s), (Some(50), 9.0));
    assert!(cheapest_reaching(&budgets, 1e-6).is_none());
}

#[test]
fn bad_suites_are_errors_naming_the_field() {
    let settings = SuiteSettings::quick();
    let none = |methods: &[SuiteMethod]| {
        run_suite(&suite_scenes(true), methods, &Methods::builtin(), &settings, Machine::default(), None, &|_, _| {})
            .unwrap_err()
            .to_string()
    };
    assert!(none(&[]).contains("methods"));
    let unknown = none(&[SuiteMethod::registry("no-such-method", &[])]);
    assert!(unknown.contains("no-such-method"), "{unknown}");
    let empty = SuiteMethod { label: "xpbd".into(), budgets: Vec::new(), peer: None };
    assert!(none(&[empty]).contains("methods.xpbd"));
    let zero = SuiteMethod {
        label: "xpbd".into(),
        budgets: vec![Budget { iterations: Some(0), method: "xpbd".into() }],
        peer: None,
    };
    assert!(none(&[zero]).contains("iterations"));
}
