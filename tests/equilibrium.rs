//! The exact static equilibrium is the rope's true rest shape: it agrees with force
//! balances solved independently in this file, balances every node, is mirror-symmetric,
//! and is where a (numerically damped) backward-Euler run comes to rest.

use nalgebra::{DMatrix, Matrix2};
use springbench::{
    MethodOptions, Node, OptionValue, Rope, RunOptions, Scene, Spring, Vector, build_integrator, equilibrium, run,
};

const G: f64 = 9.81;

/// Root of an increasing `f` on [lo, hi] by bisection, carried to full precision (until
/// the midpoint equals an end). Returns the bracket.
fn bisect(mut lo: f64, mut hi: f64, f: impl Fn(f64) -> f64) -> (f64, f64) {
    assert!(f(lo) < 0.0 && f(hi) > 0.0, "no sign change: f({lo}) = {}, f({hi}) = {}", f(lo), f(hi));
    for _ in 0..10_000 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) > 0.0 { hi = mid } else { lo = mid }
    }
    (lo, hi)
}

/// Net force on every free node (spring forces + weight), computed here from Hooke's law.
fn net_forces<const D: usize>(scene: &Scene<D>, x: &[Vector<D>]) -> Vec<(usize, Vector<D>)> {
    let mut f: Vec<Vector<D>> = scene.nodes().iter().map(|n| scene.gravity() * n.mass).collect();
    for s in scene.springs() {
        let d = x[s.j] - x[s.i];
        let l = d.norm();
        let pull = d * (s.stiffness * (l - s.rest_length) / l); // force on i, towards j when stretched
        f[s.i] += pull;
        f[s.j] -= pull;
    }
    (0..scene.len()).filter(|&n| !scene.is_pinned(n)).map(|n| (n, f[n])).collect()
}

fn three_node_rope(l0: f64, m: f64, k: f64) -> Scene<2> {
    let node = |x: f64, pinned: bool| Node { position: Vector::<2>::new(x, 0.0), mass: m, pinned };
    let nodes = vec![node(0.0, true), node(l0, false), node(2.0 * l0, true)];
    let springs = vec![
        Spring { i: 0, j: 1, rest_length: l0, stiffness: k, damping: 0.0 },
        Spring { i: 1, j: 2, rest_length: l0, stiffness: k, damping: 0.0 },
    ];
    Scene::new(nodes, springs, Vector::<2>::new(0.0, -G)).unwrap()
}

/// 3 nodes, the ends pinned at (0, 0) and (2 l0, 0), the free middle node of mass m at
/// (l0, 0): by symmetry it sags straight down by s with
/// 2k(√(l0² + s²) − l0)·s/√(l0² + s²) = m g.
#[test]
fn three_node_sag_matches_the_scalar_force_balance() {
    let (l0, m) = (0.5, 0.2);
    for k in [1e3, 1e6] {
        // √(l0² + s²) − l0 is written as s²/(√(l0² + s²) + l0) to avoid cancellation.
        let balance = |s: f64| {
            let l = (l0 * l0 + s * s).sqrt();
            2.0 * k * (s * s / (l + l0)) * s / l - m * G
        };
        let (lo, hi) = bisect(0.0, l0, balance);
        assert!(hi - lo <= 1e-14, "bisection bracket [{lo}, {hi}] wider than 1e-14");
        let sag = 0.5 * (lo + hi);

        let scene = three_node_rope(l0, m, k);
        let eq = equilibrium(&scene).unwrap();
        let p = eq.positions[1];
        assert!((-p[1] - sag).abs() <= 1e-9, "k = {k:e}: solver sag {} m, force balance {sag} m", -p[1]);
        assert!((p[0] - l0).abs() <= 1e-12, "k = {k:e}: middle node x = {} m, expected {l0} m", p[0]);
        assert_eq!(eq.positions[0], scene.nodes()[0].position, "k = {k:e}: pinned node 0 moved");
        assert_eq!(eq.positions[2], scene.nodes()[2].position, "k = {k:e}: pinned node 2 moved");
    }
}

/// The default rope's rest shape by shooting. By symmetry the middle spring (nodes 4–5)
/// is horizontal with tension H; the spring q places outward from it carries the force
/// (H, m·g·q), q = 1..4, and has length l0 + |f|/k along f/|f|. H is found by bisection so
/// that the horizontal extents of all 9 springs sum to the 1 m span. Returns the lowest
/// y (minus the vertical extents of the 4 outer springs of one side) and every node's
/// position (walking from node 0 at the origin).
fn shooting_rope(k: f64) -> (f64, Vec<Vector<2>>) {
    let (l0, m, span) = (1.0 / 9.0, 0.1, 1.0);
    // (horizontal, vertical) extent of the spring carrying (h, m g q).
    let extent = |h: f64, q: usize| {
        let fy = m * G * q as f64;
        let f = h.hypot(fy);
        let l = l0 + f / k;
        (l * h / f, l * fy / f)
    };
    let width = |h: f64| extent(h, 0).0 + 2.0 * (1..=4).map(|q| extent(h, q).0).sum::<f64>() - span;
    let (lo, hi) = bisect(1e-9, 1e9, width);
    let h = 0.5 * (lo + hi);
    let lowest = -(1..=4).map(|q| extent(h, q).1).sum::<f64>();
    // Spring n–(n+1) is |4 − n| places from the middle; it descends left of the middle.
    let mut x = vec![Vector::<2>::zeros(); 10];
    for n in 0..9 {
        let q = 4 - n as i64;
        let (dx, dy) = extent(h, q.unsigned_abs() as usize);
        x[n + 1] = x[n] + Vector::<2>::new(dx, -dy * q.signum() as f64);
    }
    (lowest, x)
}

#[test]
fn default_rope_matches_an_independent_shooting_solution() {
    for k in [1e3, 1e6] {
        let (lowest, reference) = shooting_rope(k);
        // H was chosen so that the walk closes on the right anchor.
        let end = reference[9] - Vector::<2>::new(1.0, 0.0);
        assert!(end.norm() < 1e-14, "k = {k:e}: shooting ends {end:?} from the anchor");
        assert!((reference[4][1] - lowest).abs() < 1e-15, "k = {k:e}: walk and extents disagree");

        let scene: Scene<2> = Rope { stiffness: k, ..Rope::default() }.build().unwrap();
        let eq = equilibrium(&scene).unwrap();
        assert!((eq.lowest_y() - lowest).abs() <= 1e-9, "k = {k:e}: lowest_y {} m, shooting {lowest} m", eq.lowest_y());
        for (n, (p, q)) in eq.positions.iter().zip(&reference).enumerate() {
            assert!((p - q).norm() <= 1e-9, "k = {k:e}: node {n} at {p:?}, shooting {q:?}");
        }

        // Force balance at every free node, with Hooke's law written here. The solver stops
        // at ‖∇V‖₂ ≤ 1e-10·‖Σ m g‖₂ or at its round-off floor 64 ε Σ k l0 (module docs);
        // here ‖Σ m g‖₂ = √8·0.1·g and Σ k l0 = k. The factor 2 covers this file's round-off.
        let weight = 8.0f64.sqrt() * 0.1 * G;
        let tol = 2.0 * (1e-10 * weight).max(64.0 * f64::EPSILON * k);
        for (n, f) in net_forces(&scene, &eq.positions) {
            assert!(f.norm() <= tol, "k = {k:e}: node {n} net force {f:?} N (tolerance {tol:e} N)");
        }
    }
}

#[test]
fn default_rope_rest_shape_is_mirror_symmetric() {
    for k in [1e3, 1e6] {
        let scene: Scene<2> = Rope { stiffness: k, ..Rope::default() }.build().unwrap();
        let x = equilibrium(&scene).unwrap().positions;
        for i in 0..10 {
            let (a, b) = (x[i], x[9 - i]);
            assert!((a[0] + b[0] - 1.0).abs() <= 1e-12, "k = {k:e}: x[{i}] + x[{}] = {} ≠ 1", 9 - i, a[0] + b[0]);
            assert!((a[1] - b[1]).abs() <= 1e-12, "k = {k:e}: y[{i}] = {} ≠ y[{}] = {}", a[1], 9 - i, b[1]);
        }
    }
}

/// Stiffness matrix K = ∂²V/∂x² over the free coordinates, from the spring Hessian
/// k[n nᵀ + (1 − l0/l)(I − n nᵀ)] written here.
fn stiffness_matrix(scene: &Scene<2>, x: &[Vector<2>]) -> DMatrix<f64> {
    let free = scene.free_nodes();
    let idx = |n: usize| free.iter().position(|&f| f == n);
    let mut k = DMatrix::zeros(2 * free.len(), 2 * free.len());
    for s in scene.springs() {
        let d = x[s.i] - x[s.j];
        let l = d.norm();
        let n = d / l;
        let nnt = n * n.transpose();
        let h = (nnt + (Matrix2::identity() - nnt) * (1.0 - s.rest_length / l)) * s.stiffness;
        for (a, b, sign) in [(s.i, s.i, 1.0), (s.j, s.j, 1.0), (s.i, s.j, -1.0), (s.j, s.i, -1.0)] {
            if let (Some(fa), Some(fb)) = (idx(a), idx(b)) {
                let mut block = k.view_mut((2 * fa, 2 * fb), (2, 2));
                block += h * sign;
            }
        }
    }
    k
}

fn max_distance(a: &[Vector<2>], b: &[Vector<2>]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max)
}

fn backward_euler_5(scene: &Scene<2>, dt: f64, tolerance: f64) -> Box<dyn springbench::Integrator<2>> {
    let mut options = MethodOptions::new();
    options.insert("iterations".into(), OptionValue::Int(5));
    options.insert("tolerance".into(), OptionValue::Float(tolerance));
    build_integrator("backward-euler", scene, dt, &options).unwrap()
}

/// Backward Euler's only state with v = 0 that maps to itself has F(x) = 0: the exact
/// equilibrium. Its numerical damping makes every mode decay, so a long run must end there.
///
/// Tolerances: (a) stopped at rest with threshold E (Ek < E for the 1 s settle window,
/// which spans > 2 periods of the slowest mode, so the oscillation energy is ≲ 2E), the
/// energy bound ½ δxᵀKδx ≤ 2E gives |δx| ≤ √(4E/λ_min(K)), λ_min from the Hessian written
/// here; (b) kept running long after rest, Newton stops once max|force imbalance| ≤ tol,
/// so |δx| ≤ √(#dof)·tol/λ_min(K); with tol = 0 only round-off remains (1e-12 m, well
/// above the ~5e-14 m agreement of the solver with the independent solutions above).
#[test]
fn long_backward_euler_run_settles_on_the_exact_equilibrium() {
    let scene: Scene<2> = Rope::default().build().unwrap();
    let exact = equilibrium(&scene).unwrap().positions;
    let lmin = stiffness_matrix(&scene, &exact).symmetric_eigen().eigenvalues.min();
    let slowest_period = 2.0 * std::f64::consts::PI / (lmin / 0.1).sqrt();
    let settle = RunOptions::default().settle;
    assert!(2.0 * slowest_period <= settle, "slowest period {slowest_period} s: the settle window is too short");
    let dt = 0.01;

    // (a) Stopped at rest, ever lower thresholds: the error shrinks within its bound.
    let mut previous = f64::INFINITY;
    for threshold in [1e-6, 1e-9, 1e-12] {
        let mut be = backward_euler_5(&scene, dt, 1e-9);
        let ro = RunOptions { horizon: 100.0, rest_threshold: Some(threshold), ..RunOptions::default() };
        let result = run(&scene, be.as_mut(), None, &ro).unwrap();
        assert_eq!(
            result.outcome,
            springbench::Outcome::Rest,
            "threshold {threshold:e} J: no rest by {} s",
            result.simulated
        );
        let error = max_distance(&result.final_state.positions, &exact);
        let bound = (4.0 * threshold / lmin).sqrt();
        assert!(error <= bound, "threshold {threshold:e} J: error {error:e} m above the energy bound {bound:e} m");
        assert!(error < previous, "threshold {threshold:e} J: error {error:e} m did not shrink from {previous:e} m");
        previous = error;
    }

    // (b) Kept running 60 s: the error decays until Newton's stopping rule (or round-off) holds it.
    let ndof = 2.0 * scene.free_nodes().len() as f64;
    for (tolerance, floor) in [(1e-9, ndof.sqrt() * 1e-9 / lmin), (0.0, 1e-12)] {
        let mut be = backward_euler_5(&scene, dt, tolerance);
        let ro = RunOptions { horizon: 60.0, stop_at_rest: false, record_every: Some(500), ..RunOptions::default() };
        let result = run(&scene, be.as_mut(), None, &ro).unwrap();
        let errors: Vec<(f64, f64)> =
            result.frame_time.iter().zip(&result.frames).map(|(&t, x)| (t, max_distance(x, &exact))).collect();
        let at = |t: f64| errors.iter().find(|(s, _)| (s - t).abs() < 1e-9).unwrap().1;
        assert!(
            at(5.0) > at(10.0) && at(10.0) > at(15.0) && at(15.0) > at(20.0),
            "tolerance {tolerance:e} N: error not shrinking: {errors:?}"
        );
        let last = errors.last().unwrap().1;
        assert!(last <= floor, "tolerance {tolerance:e} N: final error {last:e} m above {floor:e} m; {errors:?}");
    }
}

/// Known rest shapes that must not move (to 1e-12 relative) when the solver changes: the
/// default rope at k = 1e3 and 1e6 (by the independent shooting solution above, and the
/// baseline sweep's error columns), the default cloth at both stiffnesses and the default
/// block, as computed before the round-off floor scaled with the coordinates.
#[test]
fn known_rest_shapes_do_not_move() {
    use springbench::{Block, Cloth};
    let close = |got: f64, want: f64, what: &str| {
        assert!((got - want).abs() <= 1e-12 * want.abs(), "{what}: lowest y {got:e} m, known {want:e} m");
    };
    let cloth = |k: f64| equilibrium(&Cloth { stiffness: k, ..Cloth::default() }.build().unwrap()).unwrap();
    close(cloth(1e3).lowest_y(), -0.09589498386196793, "cloth k = 1e3");
    close(cloth(1e6).lowest_y(), -0.009526977439072803, "cloth k = 1e6");
    close(equilibrium(&Block::default().build().unwrap()).unwrap().lowest_y(), -0.0003151101076127401, "block");
}

/// Newton iterations (accepted and rejected) allowed for the large scenes below. From a
/// flat start Levenberg–Marquardt needs a handful of rejected steps to find the damping,
/// then ~20 steps to go from the flat start to the deep sag (measured: 22 for the
/// 10 000-node rope, 19 for the 50×50 cloth; 28 for a 100 000-node rope and 44 for a
/// 100×100 cloth with `springbench equilibrium`).
const LARGE_SCENE_ITERATIONS: usize = 60;

/// A 10 000-node rope (1000 kg on springs of EA = k·l0 = 0.1 N) sags thousands of metres:
/// its gradient stalls at its round-off level near 1e-9·‖Σ m g‖, above the 1e-10 tolerance;
/// the solver must stop there in few iterations, with every node's net force (Hooke's law
/// written in this file) within the reported tolerance.
#[test]
fn a_10000_node_rope_converges_in_few_iterations() {
    let scene: Scene<2> = Rope::with_nodes(10_000).build().unwrap();
    let start = std::time::Instant::now();
    let eq = equilibrium(&scene).unwrap();
    eprintln!(
        "10 000-node rope: {} iterations, relative gradient {:.3e} (tolerance {:.3e}), lowest y {:.6e} m, {:.2} s",
        eq.iterations,
        eq.relative_gradient,
        eq.relative_tolerance,
        eq.lowest_y(),
        start.elapsed().as_secs_f64()
    );
    assert!(eq.iterations <= LARGE_SCENE_ITERATIONS, "{} iterations", eq.iterations);
    assert!(eq.relative_gradient <= eq.relative_tolerance);
    assert!(eq.relative_tolerance <= 1e-7, "tolerance {:e} too loose", eq.relative_tolerance);
    let weight = (scene.free_nodes().len() as f64).sqrt() * 0.1 * G;
    let net: f64 = net_forces(&scene, &eq.positions).iter().map(|(_, f)| f.norm_squared()).sum::<f64>().sqrt();
    assert!(net <= 2.0 * eq.relative_tolerance * weight, "net force {net:e} N");
}

/// A 50×50 cloth pinned at its corners from its flat start, where no spring has
/// transverse stiffness.
#[test]
fn a_50_by_50_cloth_converges_in_few_iterations() {
    use springbench::Cloth;
    let scene: Scene<3> = Cloth { nx: 50, ny: 50, ..Cloth::default() }.build().unwrap();
    let start = std::time::Instant::now();
    let eq = equilibrium(&scene).unwrap();
    eprintln!(
        "50×50 cloth: {} iterations, relative gradient {:.3e} (tolerance {:.3e}), lowest y {:.6e} m, {:.2} s",
        eq.iterations,
        eq.relative_gradient,
        eq.relative_tolerance,
        eq.lowest_y(),
        start.elapsed().as_secs_f64()
    );
    assert!(eq.iterations <= LARGE_SCENE_ITERATIONS, "{} iterations", eq.iterations);
    assert!(eq.relative_gradient <= eq.relative_tolerance && eq.relative_tolerance <= 1e-7);
    assert!(eq.lowest_y() < 0.0);
}

/// A rope with nothing pinned falls freely under gravity: no equilibrium exists, and the
/// solver says so at once (naming a node to pin) instead of iterating.
#[test]
fn a_pinless_rope_under_gravity_is_refused_at_once() {
    let scene: Scene<2> = Rope { pinned: vec![], ..Rope::with_nodes(1000) }.build().unwrap();
    let start = std::time::Instant::now();
    let e = equilibrium(&scene).unwrap_err();
    let took = start.elapsed().as_secs_f64();
    eprintln!("pinless rope: refused in {took:.2e} s: {e}");
    assert!(e.to_string().contains("nodes[0].pinned") && e.to_string().contains("no static equilibrium"), "{e}");
    assert!(took < 0.5, "took {took} s");
    // Half pinned: the rope cut in two by a missing spring leaves its right half unanchored.
    let mut nodes = scene.nodes().to_vec();
    nodes[0].pinned = true;
    let springs: Vec<Spring> = scene.springs().iter().copied().filter(|s| s.i != 499).collect();
    let cut = Scene::new(nodes, springs, scene.gravity()).unwrap();
    let e = equilibrium(&cut).unwrap_err();
    assert!(e.to_string().contains("nodes[500].pinned"), "{e}");
}
