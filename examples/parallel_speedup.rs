//! The 2-thread vs 1-thread speed-up of one step per method on a large scene, measured
//! side by side in one run: for each method, the same integrator steps from the same
//! mid-fall state inside a 1-thread and a 2-thread rayon pool, alternating rounds so a
//! change of machine load hits both alike. Prints min and median ms per step.
//!
//!     cargo run --release --example parallel_speedup -- [rope NODES | cloth N] [ROUNDS] [METHOD...]

use std::time::Instant;

use springbench::{Cloth, MethodOptions, OptionValue, Rope, Scene, State, build_integrator};

fn options(method: &str) -> MethodOptions {
    let mut o = MethodOptions::new();
    let n = match method {
        "backward-euler" => 5,
        "fast-mass-spring" => 30,
        _ => 20,
    };
    // Explicit methods (symplectic Euler, …) have no iteration count to set.
    if springbench::Methods::builtin().has_iterations(method) {
        o.insert("iterations".into(), OptionValue::Int(n));
    }
    if method == "backward-euler" {
        o.insert("tolerance".into(), OptionValue::Float(0.0));
    }
    o
}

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

fn stats(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[0], v[v.len() / 2])
}

fn measure<const D: usize>(scene: &Scene<D>, label: &str, rounds: usize, methods: &[String]) {
    let dt = 0.01;
    let state = mid_fall(scene, dt);
    let pools: Vec<_> = [1, 2].map(|t| rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap()).into();
    println!(
        "{label}: {} nodes, {} springs; ms per step, min / median of {rounds} rounds",
        scene.len(),
        scene.springs().len()
    );
    for m in methods {
        let mut integrator = build_integrator(m, scene, dt, &options(m)).unwrap();
        let mut next = state.clone();
        // One warm-up step per pool (page faults, Chebyshev estimates are in construction).
        for p in &pools {
            p.install(|| integrator.step(&state, &mut next).unwrap());
        }
        // Steps per round: about 0.2 s of work.
        let t = Instant::now();
        pools[0].install(|| integrator.step(&state, &mut next).unwrap());
        let steps = ((0.2 / t.elapsed().as_secs_f64()) as usize).clamp(1, 1000);
        let mut times = [Vec::new(), Vec::new()];
        for _ in 0..rounds {
            for (p, pool) in pools.iter().enumerate() {
                let t = Instant::now();
                pool.install(|| {
                    for _ in 0..steps {
                        integrator.step(&state, &mut next).unwrap();
                    }
                });
                times[p].push(t.elapsed().as_secs_f64() * 1e3 / steps as f64);
            }
        }
        let (min1, med1) = stats(times[0].clone());
        let (min2, med2) = stats(times[1].clone());
        println!(
            "  {m:<18} 1 thread {min1:8.3} / {med1:8.3}   2 threads {min2:8.3} / {med2:8.3}   speed-up min {:.2}x median {:.2}x",
            min1 / min2,
            med1 / med2
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let kind = args.first().map_or("rope", String::as_str).to_string();
    let size: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let rounds: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let mut methods: Vec<String> = args.iter().skip(3).cloned().collect();
    if methods.is_empty() {
        methods = ["pbd", "xpbd", "vbd", "fast-mass-spring", "admm-pd", "backward-euler"].map(String::from).into();
    }
    if kind == "cloth" {
        let cloth = Cloth { nx: size, ny: size, ..Cloth::default() }.build().unwrap();
        measure(&cloth, &format!("cloth {size}x{size}"), rounds, &methods);
    } else {
        let rope: Scene<2> = Rope::with_nodes(size).build().unwrap();
        measure(&rope, &format!("rope {size}"), rounds, &methods);
    }
}
