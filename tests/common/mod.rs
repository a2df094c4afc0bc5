//! Fixtures shared by the integration tests.
#![allow(dead_code)]

use springbench::{Integrator, MethodOptions, OptionValue, Rope, Scene, State, Vector, build_integrator};

/// Options from (name, value) pairs.
pub fn options(pairs: &[(&str, OptionValue)]) -> MethodOptions {
    pairs.iter().map(|(k, v)| (k.to_string(), v.clone())).collect()
}

/// `iterations = n` plus extra pairs.
pub fn iterations(n: i64, extra: &[(&str, OptionValue)]) -> MethodOptions {
    let mut o = options(extra);
    o.insert("iterations".into(), OptionValue::Int(n));
    o
}

/// An integrator, unwrapped.
pub fn integrator<const D: usize>(
    method: &str,
    scene: &Scene<D>,
    dt: f64,
    o: &MethodOptions,
) -> Box<dyn Integrator<D>> {
    build_integrator(method, scene, dt, o).unwrap_or_else(|e| panic!("{method}: {e}"))
}

/// Runs `steps` steps from `state`.
pub fn advance<const D: usize>(integrator: &mut dyn Integrator<D>, state: &State<D>, steps: usize) -> State<D> {
    let mut current = state.clone();
    let mut next = state.clone();
    for _ in 0..steps {
        integrator.step(&current, &mut next).unwrap();
        std::mem::swap(&mut current, &mut next);
    }
    current
}

/// Max distance between two shapes (m).
pub fn max_distance<const D: usize>(a: &[Vector<D>], b: &[Vector<D>]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max)
}

/// Largest relative stretch max (l − l₀)/l₀ over the springs.
pub fn max_strain<const D: usize>(scene: &Scene<D>, x: &[Vector<D>]) -> f64 {
    scene.springs().iter().map(|s| ((x[s.i] - x[s.j]).norm() - s.rest_length) / s.rest_length).fold(0.0, f64::max)
}

/// The study's rope with stiffness `k` (N/m).
pub fn rope(k: f64) -> Scene<2> {
    Rope { stiffness: k, ..Rope::default() }.build().unwrap()
}

/// The scene's initial state and a mid-fall one (30 steps of converged backward Euler at `dt`).
pub fn initial_and_mid_fall(scene: &Scene<2>, dt: f64) -> [State<2>; 2] {
    let initial = State::initial(scene);
    let mut be = integrator("backward-euler", scene, dt, &iterations(50, &[("tolerance", OptionValue::Float(0.0))]));
    let mid = advance(be.as_mut(), &initial, 30);
    [initial, mid]
}

/// One step of a fresh `method` integrator from `state`.
pub fn one_step(method: &str, scene: &Scene<2>, dt: f64, state: &State<2>, o: &MethodOptions) -> State<2> {
    let mut it = integrator(method, scene, dt, o);
    let mut next = state.clone();
    it.step(state, &mut next).unwrap();
    next
}

/// The converged backward-Euler step from `state` (100 Newton iterations, tolerance 0): what
/// iterative methods are measured against.
pub fn implicit_step(scene: &Scene<2>, dt: f64, state: &State<2>) -> State<2> {
    one_step("backward-euler", scene, dt, state, &iterations(100, &[("tolerance", OptionValue::Float(0.0))]))
}
