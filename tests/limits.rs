//! The limit kernels of `benches/limits` are the methods they claim to be: from the same
//! mid-fall state, two steps of each kernel give springbench's positions and velocities
//! to 1e-12 relative (on a rope and a cloth, with core's serial order and, from 10 000
//! springs, its coloured one), while half the iterations (or a time step 1e-5 off, for
//! symplectic Euler) is far outside that tolerance, so the check can fail.

#[path = "../benches/limits/kernels.rs"]
#[allow(dead_code)]
mod kernels;

use kernels::{Limit, P, iterations, options, pack, time_step};
use springbench::{Cloth, MethodOptions, Rope, Scene, State, build_integrator};

/// Relative agreement required of a kernel (positions; velocities scaled by dt).
const TOLERANCE: f64 = 1e-12;

fn mid_fall<const D: usize>(scene: &Scene<D>) -> State<D> {
    let mut be = build_integrator("backward-euler", scene, 0.01, &MethodOptions::new()).unwrap();
    let mut state = State::initial(scene);
    let mut next = state.clone();
    for _ in 0..5 {
        be.step(&state, &mut next).unwrap();
        std::mem::swap(&mut state, &mut next);
    }
    state
}

/// Largest difference of positions relative to the largest coordinate, and of velocities
/// times dt relative to the same.
fn distance<const D: usize>(a: &(Vec<P<D>>, Vec<P<D>>), b: &(Vec<P<D>>, Vec<P<D>>), dt: f64) -> f64 {
    let scale = a.0.iter().flatten().fold(0.0f64, |m, c| m.max(c.abs()));
    let dx = a.0.iter().flatten().zip(b.0.iter().flatten()).fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
    let dv = a.1.iter().flatten().zip(b.1.iter().flatten()).fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
    dx.max(dv * dt) / scale
}

/// Two steps of core and of the kernel `limit` from the same state; returns the larger
/// of the two distances.
fn compare<const D: usize>(label: &str, scene: &Scene<D>, limit: &mut dyn Limit<D>, dt: f64) -> f64 {
    let mut state = mid_fall(scene);
    let mut integrator = build_integrator(label, scene, dt, &options(label)).unwrap();
    let mut next = state.clone();
    let (mut x, mut v) = pack(&state);
    let mut worst = 0.0f64;
    for _ in 0..2 {
        integrator.step(&state, &mut next).unwrap();
        std::mem::swap(&mut state, &mut next);
        limit.step(&mut x, &mut v);
        worst = worst.max(distance(&pack(&state), &(x.clone(), v.clone()), dt));
    }
    worst
}

fn check<const D: usize>(scene: &Scene<D>, name: &str) {
    for label in kernels::METHODS {
        let dt = time_step(label, scene);
        let n = iterations(label);
        let same = compare(label, scene, kernels::build(label, scene, dt, n).as_mut(), dt);
        assert!(same <= TOLERANCE, "{label} on {name}: kernel differs from springbench's step by {same:e} (relative)");
        // The comparison can fail: a kernel with half the iterations (or 1e-5 off in dt) is far out.
        let off = if label == "symplectic-euler" {
            compare(label, scene, kernels::build(label, scene, dt * (1.0 + 1e-5), n).as_mut(), dt)
        } else {
            compare(label, scene, kernels::build(label, scene, dt, n / 2).as_mut(), dt)
        };
        eprintln!("{label} {name}: same {same:e} off {off:e}");
        assert!(off > 1e2 * TOLERANCE, "{label} on {name}: a perturbed kernel still agrees ({off:e}): a blind test");
    }
}

#[test]
fn kernels_match_the_rope_step() {
    check(&Rope::with_nodes(1000).build::<2>().unwrap(), "rope-1000");
}

#[test]
fn kernels_match_the_coloured_rope_step() {
    // 10 000 springs: PBD and XPBD sweep in core's colour order.
    check(&Rope::with_nodes(10_001).build::<2>().unwrap(), "rope-10001");
}

#[test]
fn kernels_match_the_cloth_step() {
    check(&Cloth::default().build().unwrap(), "cloth-10x10");
}

#[test]
fn kernels_match_the_coloured_cloth_step() {
    let cloth = Cloth { nx: 60, ny: 60, ..Cloth::default() }.build().unwrap();
    assert!(cloth.springs().len() >= springbench::parallel::PARALLEL_MIN_ITEMS);
    check(&cloth, "cloth-60x60");
}
