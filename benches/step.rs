//! One step of every method on ropes of 10, 1 000 and 100 000 nodes at the study's
//! iteration counts (backward Euler 5, PBD 20, XPBD 20, fast mass-spring 30, ADMM 20),
//! k = 1e3 N/m, dt = 0.01 s, from a mid-fall state; and on the default 10 × 10 cloth
//! (id method/cloth-10x10). Construction (including symbolic analysis and prefactoring)
//! is outside the timed loop. Bench ids are method/nodes. The accelerated variants
//! (`fast-mass-spring+chebyshev`, `+anderson`, `admm-pd+…`, `vbd+chebyshev`) run at their
//! plain method's count, so their ids compare the cost of an iteration side by side.
//!
//! Group `large`: one step of each prefactored method (fast mass-spring, ADMM, backward
//! Euler, quasi-Newton) on a rope of 1 000 000 nodes (ids method/1000000), and the
//! rope's global solve alone at 1 000 and 1 000 000 nodes: `global-solve/faer` is the
//! prefactored sparse Cholesky solve fast mass-spring and ADMM run every iteration (the
//! same matrix M + dt²·Σ k AAᵀ, both coordinates), `global-solve/thomas` a hand-written
//! prefactored tridiagonal (Thomas) solve of the same system, the physical limit of that
//! solve. Few samples and a short measurement there, so a default `cargo bench` stays
//! reasonable.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use springbench::blocks::BlockSlots;
use springbench::linsys::SparseCholesky;
use springbench::method::catalogue::accelerated_labels;
use springbench::{Cloth, MethodOptions, OptionValue, Rope, Scene, State, build_integrator, method_info, methods};

/// The methods with a prefactored (or refactored sparse) global solve, benched at 1e6 nodes.
const PREFACTORED: [&str; 4] = ["fast-mass-spring", "admm-pd", "backward-euler", "quasi-newton"];

/// The rope size of the `large` group.
const HUGE: usize = 1_000_000;

/// Every benched label: the registry's methods, then the catalogue's accelerated variants.
fn labels() -> Vec<String> {
    methods().iter().map(|m| m.name.to_string()).chain(accelerated_labels().map(|l| l.to_string())).collect()
}

/// The study's middle iteration count of a label's method (variants run their plain
/// method's), `None` for methods outside the study or without iterations.
fn iterations(label: &str) -> Option<i64> {
    let info = method_info(label).ok()?;
    info.study?;
    info.study_middle_iterations().and_then(|n| i64::try_from(n).ok())
}

/// The scene after 0.05 s of falling, so every spring is stretched and moving.
fn mid_fall<const D: usize>(scene: &Scene<D>, dt: f64) -> State<D> {
    let mut be = build_integrator("backward-euler", scene, dt, &MethodOptions::new()).unwrap();
    let mut state = State::initial(scene);
    let mut next = state.clone();
    for _ in 0..5 {
        be.step(&state, &mut next).unwrap();
        std::mem::swap(&mut state, &mut next);
    }
    state
}

/// The study's options of `method`: its iteration count, and backward Euler's full 5
/// Newton iterations (not an early exit).
fn study_options(method: &str) -> MethodOptions {
    let mut options = MethodOptions::new();
    if let Some(n) = iterations(method) {
        options.insert("iterations".into(), OptionValue::Int(n));
    }
    if method == "backward-euler" {
        options.insert("tolerance".into(), OptionValue::Float(0.0));
    }
    options
}

fn step(c: &mut Criterion) {
    let dt = 0.01;
    let mut group = c.benchmark_group("step");
    group.sample_size(10);
    for nodes in [10usize, 1_000, 100_000] {
        let scene: Scene<2> = Rope::with_nodes(nodes).build().unwrap();
        let state = mid_fall(&scene, dt);
        for m in labels() {
            let mut integrator = build_integrator(&m, &scene, dt, &study_options(&m)).unwrap();
            let mut next = state.clone();
            group.bench_with_input(BenchmarkId::new(&m, nodes), &nodes, |b, _| {
                b.iter(|| integrator.step(&state, &mut next).unwrap())
            });
        }
    }
    let cloth = Cloth::default().build().unwrap();
    let state = mid_fall(&cloth, dt);
    for m in labels() {
        let mut integrator = build_integrator(&m, &cloth, dt, &study_options(&m)).unwrap();
        let mut next = state.clone();
        group.bench_function(BenchmarkId::new(&m, "cloth-10x10"), |b| {
            b.iter(|| integrator.step(&state, &mut next).unwrap())
        });
    }
    group.finish();
}

/// The global matrix of fast mass-spring (M + dt²·Σ k AAᵀ over the free nodes, pinned
/// columns eliminated), assembled and factored as `GlobalStep` does, with its tridiagonal
/// (sub-diagonal, diagonal) for the Thomas solve. Only for a rope (a path graph).
fn rope_global(scene: &Scene<2>, dt: f64) -> (SparseCholesky, Vec<f64>, Vec<f64>) {
    let (mut system, slots) = BlockSlots::build(scene, 1, 2);
    let nf = scene.free_nodes().len();
    let dt2 = dt * dt;
    let mut diag = vec![0.0; nf];
    let mut sub = vec![0.0; nf];
    let values = system.values_mut();
    for (f, &n) in scene.free_nodes().iter().enumerate() {
        slots.add_diagonal(values, f, |_, _| scene.mass(n));
        diag[f] += scene.mass(n);
    }
    for (k, s) in scene.springs().iter().enumerate() {
        let w = dt2 * s.stiffness;
        let (fi, fj) = (scene.free_index(s.i), scene.free_index(s.j));
        for f in [fi, fj].into_iter().flatten() {
            slots.add_diagonal(values, f, |_, _| w);
            diag[f] += w;
        }
        slots.add_off_diagonal(values, k, |_, _| -w);
        if let (Some(a), Some(b)) = (fi, fj) {
            assert_eq!(a.abs_diff(b), 1, "not a rope");
            sub[a.max(b)] = -w;
        }
    }
    system.factorize("bench").unwrap();
    (system, diag, sub)
}

/// A prefactored symmetric tridiagonal solve (Thomas): `inv[i]` = 1 / pivot and
/// `upper[i]` = c'ᵢ from one elimination, then each solve is one forward and one back
/// substitution per column.
struct Thomas {
    sub: Vec<f64>,
    inv: Vec<f64>,
    upper: Vec<f64>,
}

impl Thomas {
    fn new(diag: &[f64], sub: &[f64]) -> Self {
        let n = diag.len();
        let (mut inv, mut upper) = (vec![0.0; n], vec![0.0; n]);
        let mut prev_upper = 0.0;
        for i in 0..n {
            let pivot = diag[i] - sub[i] * prev_upper;
            inv[i] = 1.0 / pivot;
            // Superdiagonal entry (i, i+1) equals the subdiagonal entry (i+1, i).
            upper[i] = if i + 1 < n { sub[i + 1] * inv[i] } else { 0.0 };
            prev_upper = upper[i];
        }
        Self { sub: sub.to_vec(), inv, upper }
    }

    /// Solves in place; `rhs` holds `ncols` columns of length n, column-major.
    fn solve_in_place(&self, rhs: &mut [f64], ncols: usize) {
        let n = self.inv.len();
        for col in rhs.chunks_exact_mut(n).take(ncols) {
            let mut prev = 0.0;
            for ((c, &l), &inv) in col.iter_mut().zip(&self.sub).zip(&self.inv) {
                prev = (*c - l * prev) * inv;
                *c = prev;
            }
            for i in (0..n - 1).rev() {
                col[i] -= self.upper[i] * col[i + 1];
            }
        }
    }
}

fn large(c: &mut Criterion) {
    let dt = 0.01;
    let mut group = c.benchmark_group("large");
    group.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(4));
    let scene: Scene<2> = Rope::with_nodes(HUGE).build().unwrap();
    let state = mid_fall(&scene, dt);
    for m in PREFACTORED {
        let mut integrator = build_integrator(m, &scene, dt, &study_options(m)).unwrap();
        let mut next = state.clone();
        group.bench_function(BenchmarkId::new(m, HUGE), |b| b.iter(|| integrator.step(&state, &mut next).unwrap()));
    }
    for nodes in [1_000usize, HUGE] {
        let scene: Scene<2> = Rope::with_nodes(nodes).build().unwrap();
        let (mut system, diag, sub) = rope_global(&scene, dt);
        let thomas = Thomas::new(&diag, &sub);
        let nf = diag.len();
        // A right-hand side like an iteration's: M y + dt²·Σ k A d at mid-fall.
        let rhs: Vec<f64> = (0..2 * nf).map(|i| ((i % 97) as f64 * 0.01).sin()).collect();
        let mut x = rhs.clone();
        let mut t = rhs.clone();
        system.solve_in_place(&mut x, 2);
        thomas.solve_in_place(&mut t, 2);
        let diff = x.iter().zip(&t).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(diff <= 1e-9 * x.iter().fold(1.0, |m: f64, v| m.max(v.abs())), "Thomas disagrees: {diff}");
        let mut buf = rhs.clone();
        group.bench_function(BenchmarkId::new("global-solve/faer", nodes), |b| {
            b.iter(|| {
                buf.copy_from_slice(&rhs);
                system.solve_in_place(black_box(&mut buf), 2);
            })
        });
        group.bench_function(BenchmarkId::new("global-solve/thomas", nodes), |b| {
            b.iter(|| {
                buf.copy_from_slice(&rhs);
                thomas.solve_in_place(black_box(&mut buf), 2);
            })
        });
    }
    group.finish();
}

/// The methods that run in parallel on large scenes (docs/performance.md, "Both cores").
const PARALLEL: [&str; 6] = ["pbd", "xpbd", "vbd", "fast-mass-spring", "admm-pd", "backward-euler"];

/// One step at 100 000 rope nodes inside a 1-thread and a 2-thread rayon pool, ids
/// `parallel/<method>/threads=<n>`: the same integrator and state, so the ratio of the
/// two is the speed-up from the second core (results are bit-identical, tests/parallel.rs).
/// `SPRINGBENCH_PARALLEL_CLOTH=1` adds a 300 × 300 cloth (`parallel-cloth/...`).
fn parallel(c: &mut Criterion) {
    let dt = 0.01;
    let pools: Vec<_> =
        [1, 2].iter().map(|&t| rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap()).collect();
    let rope: Scene<2> = Rope::with_nodes(100_000).build().unwrap();
    parallel_group(c, "parallel", &rope, dt, &pools);
    if std::env::var_os("SPRINGBENCH_PARALLEL_CLOTH").is_some() {
        let cloth = Cloth { nx: 300, ny: 300, ..Cloth::default() }.build().unwrap();
        parallel_group(c, "parallel-cloth", &cloth, dt, &pools);
    }
}

fn parallel_group<const D: usize>(
    c: &mut Criterion,
    name: &str,
    scene: &Scene<D>,
    dt: f64,
    pools: &[rayon::ThreadPool],
) {
    let state = mid_fall(scene, dt);
    let mut group = c.benchmark_group(name);
    group.sample_size(10);
    for m in PARALLEL {
        let mut integrator = build_integrator(m, scene, dt, &study_options(m)).unwrap();
        let mut next = state.clone();
        for (threads, pool) in [1, 2].iter().zip(pools) {
            group.bench_function(BenchmarkId::new(m, format!("threads={threads}")), |b| {
                pool.install(|| b.iter(|| integrator.step(&state, &mut next).unwrap()))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, step, large, parallel);
criterion_main!(benches);
