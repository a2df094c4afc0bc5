//! The `trajectory_error_*` columns against what the code did not produce: a hand-computed
//! oscillator (a single undamped spring, x(t) a cosine) whose method trajectories are
//! computed here from their two-term recurrences, and the convergence orders theory gives
//! on the study's rope. docs/accuracy.md defines the columns.

use springbench::sweep::{SweepGrid, SweepRow, sweep};
use springbench::{AnyScene, Node, Scene, Spring, Vector};

/// Node 0 pinned at the origin, node 1 free at (0, −1), m = 0.5 kg, one spring l₀ = 1 m,
/// k = 100 N/m, g = 10 m/s² along −y, at rest at the rest length: the motion is vertical
/// and linear, u(t) = (mg/k)(1 − cos ωt) downward, ω = √(k/m) = √200 rad/s.
fn oscillator() -> Scene<2> {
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

const M: f64 = 0.5;
const K: f64 = 100.0;
const G: f64 = 10.0;

/// The exact downward displacement (m).
fn exact(t: f64) -> f64 {
    let omega = (K / M).sqrt();
    M * G / K * (1.0 - (omega * t).cos())
}

/// Max over t_k = k·dt, 0 < t_k ≤ window, of |u_k − u(t_k)| for the recurrence `step`
/// (u, v) → (u, v) — the trajectory error of a method whose step on this linear problem
/// is that recurrence, computed without the library.
fn hand_error(dt: f64, window: f64, step: impl Fn(f64, f64) -> (f64, f64)) -> f64 {
    let steps = (window / dt).round() as usize;
    let (mut u, mut v, mut max) = (0.0f64, 0.0f64, 0.0f64);
    for k in 1..=steps {
        (u, v) = step(u, v);
        max = max.max((u - exact(k as f64 * dt)).abs());
    }
    max
}

fn oscillator_rows(dt: f64, window: f64) -> Vec<SweepRow> {
    let mut grid = SweepGrid {
        methods: vec!["symplectic-euler".into(), "backward-euler".into(), "reference".into()],
        time_steps: vec![dt],
        stiffnesses: vec![K],
        horizon: 30.0,
        reference_window: window,
        study_base: false,
        static_bias: false,
        ..SweepGrid::default()
    };
    grid.iterations.retain(|m, _| m == "backward-euler");
    grid.iterations.insert("backward-euler".into(), vec![1]);
    sweep(&grid, Some(&AnyScene::Planar(oscillator())), Some(2), &|_, _| {}, &springbench::Methods::builtin())
        .expect("sweep")
}

fn row<'a>(rows: &'a [SweepRow], method: &str) -> &'a SweepRow {
    rows.iter().find(|r| r.method == method).unwrap_or_else(|| panic!("no {method} row"))
}

#[test]
fn the_oscillator_s_trajectory_error_is_the_hand_computed_one() {
    // dt = 0.05 s: backward Euler damps the oscillation (ζ ≈ ω·dt/2 ≈ 0.35) and comes to
    // rest well before the 8 s window, so its error over the window's end is that of the
    // run continued past rest (against the reference still swinging at 0.05 m).
    let (dt, window) = (0.05, 8.0);
    let rows = oscillator_rows(dt, window);
    let dt2w2 = dt * dt * K / M;
    // Symplectic Euler: v ← v + dt(g − ω²u), u ← u + dt·v.
    let symplectic = hand_error(dt, window, |u, v| {
        let v = v + dt * (G - K / M * u);
        (u + dt * v, v)
    });
    // Backward Euler (one Newton iteration solves this linear problem exactly):
    // u' (1 + dt²ω²) = u + dt·v + dt²g, v' = (u' − u)/dt.
    let backward = hand_error(dt, window, |u, v| {
        let next = (u + dt * v + dt * dt * G) / (1.0 + dt2w2);
        (next, (next - u) / dt)
    });
    let be = row(&rows, "backward-euler");
    assert_eq!(be.outcome, springbench::OutcomeKind::Rest, "{be:?}");
    assert!(be.simulated_s < window / 2.0, "backward Euler at rest at {} s: not continued", be.simulated_s);
    for (r, hand) in [(row(&rows, "symplectic-euler"), symplectic), (be, backward)] {
        let got = r.trajectory_error_max_m.expect("trajectory error");
        // The sweep compares with its RK4 reference, the hand error with the cosine: they
        // agree to the reference's own error.
        assert!((got - hand).abs() < 1e-7, "{}: trajectory error {got:e} m, by hand {hand:e} m", r.method);
        assert_eq!(r.trajectory_error_window_s, Some(window), "{}", r.method);
        let rms = r.trajectory_error_rms_m.expect("rms");
        assert!(rms > 0.0 && rms <= got, "{}: rms {rms:e} vs max {got:e}", r.method);
    }
    // Backward Euler damps the swing away: its error tends to the amplitude mg/k = 0.05 m
    // that the reference keeps; symplectic Euler keeps it, with a phase error.
    assert!(backward > 0.04 && backward < 0.1, "{backward}");
    let reference = row(&rows, "reference");
    assert_eq!(
        (reference.trajectory_error_max_m, reference.trajectory_error_rms_m, reference.trajectory_error_window_s),
        (Some(0.0), Some(0.0), Some(window))
    );
}

#[test]
fn the_rms_is_over_samples_and_free_nodes() {
    // One free node: the RMS over samples, by hand, for symplectic Euler.
    let (dt, window) = (0.01, 1.0);
    let rows = oscillator_rows(dt, window);
    let steps = (window / dt).round() as usize;
    let (mut u, mut v, mut sum) = (0.0f64, 0.0f64, 0.0);
    for k in 1..=steps {
        v += dt * (G - K / M * u);
        u += dt * v;
        sum += (u - exact(k as f64 * dt)).powi(2);
    }
    let hand = (sum / steps as f64).sqrt();
    let got = row(&rows, "symplectic-euler").trajectory_error_rms_m.unwrap();
    assert!((got - hand).abs() < 1e-8, "rms {got:e}, by hand {hand:e}");
}

/// The rope's trajectory errors of `method` over a short window at each of `dts`.
fn rope_errors(method: &str, iterations: Option<usize>, dts: &[f64], window: f64) -> Vec<f64> {
    let mut grid = SweepGrid {
        methods: vec![method.into()],
        time_steps: dts.to_vec(),
        stiffnesses: vec![1e3],
        reference_window: window,
        study_base: false,
        static_bias: false,
        ..SweepGrid::default()
    };
    grid.iterations.clear();
    if let Some(n) = iterations {
        grid.iterations.insert(method.into(), vec![n]);
    }
    let rows = sweep(&grid, None, Some(2), &|_, _| {}, &springbench::Methods::builtin()).expect("sweep");
    rows.iter().map(|r| r.trajectory_error_max_m.expect("trajectory error")).collect()
}

/// Observed orders log2(e(2dt)/e(dt)) of successive halvings.
fn orders(errors: &[f64]) -> Vec<f64> {
    errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

#[test]
fn backward_euler_and_symplectic_euler_converge_at_first_order_on_the_rope() {
    // The first 0.5 s (the fall and first swing), where the error has not yet saturated
    // at the swing's amplitude: global error O(dt) for both. Symplectic Euler's positions
    // satisfy Störmer–Verlet's second-order recurrence, but its first step
    // x₁ = x₀ + dt·v₀ + dt²·a₀ has twice Verlet's dt²a₀/2: an O(dt) velocity offset
    // (dt·g/2 from rest) that the motion carries, so its positions are first order too.
    let dts = [0.002, 0.001, 0.0005, 0.00025];
    for (method, iterations) in [("backward-euler", Some(10)), ("symplectic-euler", None)] {
        let e = rope_errors(method, iterations, &dts, 0.5);
        let p = orders(&e);
        eprintln!("{method}: errors {e:?} orders {p:?}");
        for &q in &p {
            assert!((0.85..1.15).contains(&q), "{method}: observed order {q} (errors {e:?})");
        }
    }
}
