//! Modal analysis and the modal damping measure (docs/modal-damping.md): the sparse
//! solver against the dense one on a cloth, the `damping_ratio` builder parameter against
//! the damping ratio it asks for, and the measured damping of backward Euler against the
//! closed form of its numerical damping. The frequencies themselves are checked against an
//! independent numpy eigen-solve in tests/python/test_modal_independent.py.

use springbench::metrics::{DecayWindow, modal_decay};
use springbench::modal::{Solver, modal_analysis, target_damping_ratio};
use springbench::run::run_probed;
use springbench::sweep::SweepGrid;
use springbench::{AnyScene, Cloth, Limits, MethodOptions, Rope, RunOptions, Scene, build_integrator, equilibrium};

#[test]
fn lanczos_matches_the_dense_solve_on_a_cloth() {
    let cloth: Scene<3> = Cloth { nx: 12, ny: 12, ..Cloth::default() }.build().unwrap();
    let x = equilibrium(&cloth).unwrap().positions;
    let dense = modal_analysis(&cloth, &x, 8, Solver::Dense).unwrap();
    let sparse = modal_analysis(&cloth, &x, 8, Solver::Lanczos).unwrap();
    assert_eq!(sparse.solver, Solver::Lanczos);
    let mut worst = 0.0f64;
    for (d, s) in dense.modes.iter().zip(&sparse.modes) {
        worst = worst.max((d.omega - s.omega).abs() / d.omega);
    }
    eprintln!(
        "cloth 12x12: omega 1..8 = {:?} rad/s, Lanczos vs dense max rel diff {worst:.2e}",
        dense.modes.iter().map(|m| m.omega).collect::<Vec<_>>()
    );
    assert!(worst <= 1e-9, "{worst}");
}

/// ω₁ of the study's rope from the independent numpy solve (test_modal_independent.py).
const NUMPY_OMEGA1: [(f64, f64); 2] = [(1e3, 14.4617346687), (1e6, 47.2667183547)];

#[test]
fn damping_ratio_parameter_gives_the_lowest_mode_that_ratio() {
    for (k, omega1) in NUMPY_OMEGA1 {
        for zeta in [0.01, 0.1] {
            let AnyScene::Planar(scene) =
                springbench::spec::build_spec(&format!("rope:damping_ratio={zeta}"), Some(k), &Limits::default())
                    .unwrap()
            else {
                panic!("a planar rope")
            };
            let alpha = scene.rayleigh().mass;
            // α = 2 ζ₁ ω₁ with the independent ω₁ (11 digits printed).
            assert!((alpha - 2.0 * zeta * omega1).abs() <= 1e-10 * alpha, "k={k}: alpha {alpha}");
            let x = equilibrium(&scene).unwrap().positions;
            let modes = modal_analysis(&scene, &x, 3, Solver::Auto).unwrap();
            let target = target_damping_ratio(&scene, &modes.modes[0], &x);
            assert!((target - zeta).abs() <= 1e-12, "k={k}: target {target} for {zeta}");
            // Mass-proportional: higher modes get less, ζᵢ = ζ₁ ω₁/ωᵢ.
            let second = target_damping_ratio(&scene, &modes.modes[1], &x);
            assert!((second - zeta * modes.modes[0].omega / modes.modes[1].omega).abs() < 1e-12);
        }
    }
    let e = springbench::spec::build_spec("rope:damping_ratio=-0.1", None, &Limits::default()).unwrap_err();
    assert!(e.to_string().contains("rope.damping_ratio"), "{e}");
}

#[test]
fn the_damping_preset_has_the_three_ropes_every_method_and_the_study_axes() {
    let grid = SweepGrid::preset("damping").unwrap();
    assert_eq!(
        grid.scenes.iter().map(|s| s.as_str()).collect::<Vec<_>>(),
        ["rope", "rope:damping_ratio=0.01", "rope:damping_ratio=0.1"]
    );
    assert_eq!(grid.time_steps, [0.1, 0.01, 0.001]);
    assert_eq!(grid.stiffnesses, [1e3, 1e6]);
    for m in springbench::methods() {
        assert!(grid.methods.iter().any(|n| n == m.name), "{} missing", m.name);
    }
    grid.validate(&springbench::Methods::builtin()).unwrap();
}

/// Backward Euler on ẍ = −ω²x has the step map eigenvalues 1/(1 ± iωdt): per step the
/// amplitude shrinks by 1/√(1 + ω²dt²) and the phase advances by atan(ωdt), so its
/// damping ratio is ζ = σ/√(σ² + ω_d²) with σ = ln(1 + ω²dt²)/(2dt), ω_d = atan(ωdt)/dt
/// (a hand derivation, not springbench's). The measured ζ₁ of the rope's fall, in the
/// small-motion window, must match it within 1 %.
#[test]
fn backward_euler_measured_damping_matches_its_closed_form() {
    let scene: Scene<2> = Rope::default().build().unwrap();
    let x_eq = equilibrium(&scene).unwrap().positions;
    let mode = modal_analysis(&scene, &x_eq, 1, Solver::Dense).unwrap().modes.remove(0);
    let omega = mode.omega;
    for dt in [0.01, 0.001] {
        let mut options = MethodOptions::new();
        springbench::set_iterations("backward-euler", 5, &mut options).unwrap();
        let mut be = build_integrator("backward-euler", &scene, dt, &options).unwrap();
        let mut q = Vec::new();
        let run_options = RunOptions { record_frames: false, ..RunOptions::default() };
        let r = run_probed(&scene, be.as_mut(), None, &run_options, &mut |x| q.push(mode.coordinate(&scene, x, &x_eq)))
            .unwrap();
        let fit = modal_decay(&r.time, &q).unwrap();
        let wdt: f64 = omega * dt;
        let sigma = (1.0 + wdt * wdt).ln() / (2.0 * dt);
        let omega_d = wdt.atan() / dt;
        let want = sigma / (sigma * sigma + omega_d * omega_d).sqrt();
        eprintln!(
            "dt={dt}: measured zeta1 {:.6} ({:?}, {} half-cycles), closed form {want:.6}",
            fit.damping_ratio, fit.window, fit.half_cycles
        );
        assert_eq!(fit.window, DecayWindow::Linear);
        assert!((fit.damping_ratio - want).abs() <= 0.01 * want, "dt={dt}: {} vs {want}", fit.damping_ratio);
        let period = std::f64::consts::TAU / omega_d;
        assert!((fit.period - period).abs() <= 0.01 * period, "dt={dt}: {} vs {period}", fit.period);
    }
}
