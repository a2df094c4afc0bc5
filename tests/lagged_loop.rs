//! The run loop reuses what symplectic Euler computes anyway: its force pass gives V(xₙ)
//! and the stretch of xₙ (`Integrator::measure_input`, so xₙ is judged one step late) and
//! its node update sums Ek, gravity and the box of xₙ₊₁ as it writes them
//! (`Integrator::measure_output`). Every field of the result but the wall and CPU times
//! must be the bits of the plain loop, which judges each step at once and passes over the
//! springs and the nodes itself. The plain loop, and each half of the reuse alone, are
//! forced by hiding the method behind a wrapper that forwards only some of the trait's
//! methods (the others keep the trait's defaults: nothing measured).

mod common;
use common::*;
use springbench::{
    Cloth, Divergence, Error, Integrator, Outcome, Rayleigh, Rope, RunOptions, RunResult, Scene, State, StepReport,
    energy::{NodeSums, SpringSums},
    run,
};

/// Which of the method's measurements the wrapper lets the run loop see.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Reuse {
    /// Neither: the plain loop, its own passes over the springs and the nodes.
    Nothing,
    /// The force pass's spring sums only: the lagged loop, its own pass over the nodes.
    Input,
    /// The node update's sums only: the plain loop, its own pass over the springs.
    Output,
}

struct Hidden<const D: usize>(Box<dyn Integrator<D>>, Reuse);

impl<const D: usize> Integrator<D> for Hidden<D> {
    fn name(&self) -> &str {
        self.0.name()
    }
    fn time_step(&self) -> f64 {
        self.0.time_step()
    }
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        self.0.step(current, next)
    }
    fn measure_input(&mut self, on: bool) -> bool {
        self.1 == Reuse::Input && self.0.measure_input(on)
    }
    fn input_sums(&self) -> Option<SpringSums> {
        if self.1 == Reuse::Input { self.0.input_sums() } else { None }
    }
    fn measure_output(&mut self, on: bool) -> bool {
        self.1 == Reuse::Output && self.0.measure_output(on)
    }
    fn output_sums(&self) -> Option<NodeSums<D>> {
        if self.1 == Reuse::Output { self.0.output_sums() } else { None }
    }
}

/// The run of symplectic Euler as it is (both reuses) in a pool of `threads`.
fn full<const D: usize>(scene: &Scene<D>, dt: f64, o: &RunOptions, threads: usize) -> RunResult<D> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let mut integrator = integrator("symplectic-euler", scene, dt, &options(&[]));
    assert!(integrator.measure_input(false) && integrator.measure_output(false), "symplectic Euler measures both");
    pool.install(|| run(scene, integrator.as_mut(), None, o).unwrap())
}

/// The run of symplectic Euler with only `reuse` visible to the loop.
fn hidden<const D: usize>(scene: &Scene<D>, dt: f64, o: &RunOptions, reuse: Reuse) -> RunResult<D> {
    let mut integrator = Hidden(integrator("symplectic-euler", scene, dt, &options(&[])), reuse);
    run(scene, &mut integrator, None, o).unwrap()
}

/// Every number of a run's result as bits, each list prefixed by its length: what must
/// not change (the timings, the only fields allowed to differ, left out).
fn bits<const D: usize>(r: &RunResult<D>) -> Vec<u64> {
    let mut v = Vec::new();
    let list = |v: &mut Vec<u64>, xs: &mut dyn Iterator<Item = f64>| {
        let xs: Vec<u64> = xs.map(f64::to_bits).collect();
        v.push(xs.len() as u64);
        v.extend(xs);
    };
    let points = |ps: &[springbench::Vector<D>]| ps.iter().flat_map(|p| p.iter().copied()).collect::<Vec<f64>>();
    v.extend([r.time_step.to_bits(), r.rest_threshold_j.to_bits(), r.steps as u64, r.simulated.to_bits()]);
    let (diverged_at, reason) = r.outcome.divergence();
    v.push(r.outcome.kind() as u64);
    list(&mut v, &mut diverged_at.into_iter());
    list(&mut v, &mut r.time_to_rest.into_iter());
    list(&mut v, &mut points(&r.final_state.positions).into_iter());
    list(&mut v, &mut points(&r.final_state.velocities).into_iter());
    list(&mut v, &mut r.time.iter().copied());
    list(&mut v, &mut r.energies.iter().flat_map(|e| [e.kinetic, e.elastic, e.gravity]));
    list(&mut v, &mut r.frame_time.iter().copied());
    for frame in &r.frames {
        list(&mut v, &mut points(frame).into_iter());
    }
    v.extend([r.frames.len() as u64, r.total_iterations as u64]);
    list(&mut v, &mut r.max_residual.into_iter());
    v.push(r.max_violation_m.to_bits());
    v.extend(reason.map(|d| d.to_string()).unwrap_or_default().bytes().map(u64::from));
    v
}

/// Asserts that symplectic Euler's run of `scene` has the plain loop's bits with either
/// reuse alone, with both, and with both on 2 threads; returns the plain run.
fn assert_same_bits<const D: usize>(what: &str, scene: &Scene<D>, dt: f64, o: &RunOptions) -> RunResult<D> {
    let mut plain = hidden(scene, dt, o, Reuse::Nothing);
    (plain.wall_s, plain.cpu_s) = (0.0, 0.0);
    let runs = [
        ("the spring sums alone", hidden(scene, dt, o, Reuse::Input)),
        ("the node sums alone", hidden(scene, dt, o, Reuse::Output)),
        ("both, 1 thread", full(scene, dt, o, 1)),
        ("both, 2 threads", full(scene, dt, o, 2)),
    ];
    for (how, mut r) in runs {
        (r.wall_s, r.cpu_s) = (0.0, 0.0);
        assert_eq!(r, plain, "{what}, {how}");
        assert!(bits(&r) == bits(&plain), "{what}, {how}: some field's bits differ");
    }
    assert!(plain.steps > 0, "{what}");
    plain
}

#[test]
fn symplectic_euler_runs_have_the_plain_loops_bits_at_rest_at_the_horizon_and_diverged() {
    let opts = |horizon: f64, frames: bool| RunOptions { horizon, record_frames: frames, ..RunOptions::default() };
    let cases: Vec<(&str, Scene<2>, f64, RunOptions)> = vec![
        // Undamped symplectic Euler never rests; with mass damping (α 2/s) it does; the
        // study's rope diverges at dt 0.01 s, k 1e6.
        (
            "damped rope k 1e3 dt 1e-3",
            rope(1e3).with_rayleigh(Rayleigh { mass: 2.0, stiffness: 0.0 }).unwrap(),
            1e-3,
            opts(60.0, true),
        ),
        ("rope k 1e6 dt 1e-2", rope(1e6), 1e-2, opts(60.0, true)),
        ("rope k 1e3 dt 1e-3 to the horizon", rope(1e3), 1e-3, RunOptions { stop_at_rest: false, ..opts(2.0, false) }),
        // 12 001 nodes and 12 000 springs: the parallel force pass, the node update in its
        // fixed chunks and the chunked sums.
        ("rope of 12 001 nodes", Rope::with_nodes(12_001).build().unwrap(), 1e-4, opts(0.02, true)),
        // The same rope past its stability limit: diverges on the parallel path.
        ("rope of 12 001 nodes, dt 2e-2", Rope::with_nodes(12_001).build().unwrap(), 2e-2, opts(60.0, false)),
    ];
    let mut outcomes = Vec::new();
    for (what, scene, dt, o) in cases {
        outcomes.push(assert_same_bits(what, &scene, dt, &o).outcome);
    }
    // A 3-D scene (the default cloth, which symplectic Euler blows up at 0.01 s).
    let cloth: Scene<3> = Cloth::default().build().unwrap();
    outcomes.push(assert_same_bits("cloth dt 1e-2", &cloth, 1e-2, &opts(5.0, true)).outcome);
    // The cases cover the three endings (a test of only one ending could not fail on the
    // others), and the last diverges on the parallel path.
    let kinds: Vec<_> = outcomes.iter().map(Outcome::kind).collect();
    for kind in [springbench::OutcomeKind::Rest, springbench::OutcomeKind::Horizon, springbench::OutcomeKind::Diverged]
    {
        assert!(kinds.contains(&kind), "no {kind} among {outcomes:?}");
    }
    assert_eq!(kinds[4], springbench::OutcomeKind::Diverged, "{:?}", outcomes[4]);
}

#[test]
fn the_diverged_run_keeps_the_last_finite_state_and_its_frame() {
    let scene = rope(1e6);
    let lagged = full(&scene, 1e-2, &RunOptions::default(), 1);
    let Outcome::Diverged { time, .. } = lagged.outcome else { panic!("{:?}", lagged.outcome) };
    assert!(lagged.final_state.is_finite());
    // The last accepted step is the one before the divergence.
    assert!((lagged.simulated - (time - 1e-2)).abs() < 1e-12, "{} {time}", lagged.simulated);
    assert_eq!(lagged.frames.last().unwrap(), &lagged.final_state.positions);
}

/// The node update's sums are those of `node_sums` of what it wrote, every field, on a
/// small and a large (chunked, parallel) rope, from a mid-fall state with pinned nodes.
#[test]
fn the_node_updates_sums_are_node_sums_of_its_output() {
    for nodes in [10usize, 12_001] {
        let scene: Scene<2> = Rope::with_nodes(nodes).build().unwrap();
        let mut se = integrator("symplectic-euler", &scene, 1e-4, &options(&[]));
        let mut state = advance(se.as_mut(), &State::initial(&scene), 3);
        let mut next = state.clone();
        assert!(se.measure_output(true));
        for _ in 0..3 {
            se.step(&state, &mut next).unwrap();
            let sums = se.output_sums().expect("measuring");
            let direct = springbench::energy::node_sums(&scene, &next.positions, &next.velocities);
            assert!(sums.finite && direct.finite);
            assert_eq!(sums.kinetic.to_bits(), direct.kinetic.to_bits(), "{nodes}");
            assert_eq!(sums.gravity.to_bits(), direct.gravity.to_bits(), "{nodes}");
            assert_eq!(sums.extent().to_bits(), springbench::run::extent(&next.positions).to_bits(), "{nodes}");
            assert!(sums.lo == direct.lo && sums.hi == direct.hi, "{nodes}");
            std::mem::swap(&mut state, &mut next);
        }
        assert!(se.measure_output(false));
        se.step(&state, &mut next).unwrap();
        assert_eq!(se.output_sums(), None, "off again");
    }
}

/// A blow-up is judged by the same rule either way: non-finite first (a NaN or an
/// infinity in the state), an energy that overflows with finite coordinates is an
/// energy divergence, not a non-finite one.
#[test]
fn finiteness_is_decided_exactly_when_the_energies_are_not_finite() {
    let scene: Scene<2> = Rope::with_nodes(12_001).build().unwrap();
    let base = State::initial(&scene);
    let sums = |x: &[springbench::Vector<2>], v: &[springbench::Vector<2>]| {
        springbench::energy::node_sums(&scene, x, v).finite
    };
    assert!(sums(&base.positions, &base.velocities));
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for coordinate in 0..2 {
            let mut x = base.positions.clone();
            x[6000][coordinate] = bad;
            assert!(!sums(&x, &base.velocities), "position {bad} at {coordinate}");
            let mut v = base.velocities.clone();
            v[6000][coordinate] = bad;
            assert!(!sums(&base.positions, &v), "velocity {bad} at {coordinate}");
        }
    }
    // Finite, but |v|² overflows: finite, and the check calls it an energy divergence.
    let mut v = base.velocities.clone();
    v[6000].x = 1e200;
    let s = springbench::energy::node_sums(&scene, &base.positions, &v);
    assert!(s.finite && s.kinetic == f64::INFINITY);
    let check = springbench::StepCheck::new(&scene, &RunOptions::default(), "symplectic-euler");
    let state = State { positions: base.positions.clone(), velocities: v };
    assert_eq!(check.judge(&scene, &state, None), Err(Divergence::Energy));
}

/// Every method whose step report measures its output's stretch measures the output's
/// elastic energy in the same pass (`Integrator::output_elastic`): the bits of
/// `elastic_energy` of the output, with the report's stretch the bits of `max_stretch`;
/// those whose step ends with the shared velocity update also sum its nodes
/// (`Integrator::measure_output`) with the bits of `node_sums`; on a small and a large
/// rope and on a damped cloth.
#[test]
fn each_methods_stretch_pass_measures_its_outputs_elastic_energy() {
    let methods = [
        "pbd",
        "xpbd",
        "fast-mass-spring",
        "admm-pd",
        "vbd",
        "backward-euler",
        "implicit-midpoint",
        "bdf2",
        "newmark",
        "quasi-newton",
    ];
    let substeps = [("substeps", springbench::OptionValue::Int(3))];
    let variants: [(&str, &[(&str, springbench::OptionValue)]); 4] =
        [("xpbd", &substeps), ("fast-mass-spring+chebyshev", &[]), ("admm-pd+anderson", &[]), ("vbd+chebyshev", &[])];
    let cases = methods.iter().map(|&name| (name, &[][..])).chain(variants);
    for (name, extra) in cases {
        let ropes: [Scene<2>; 2] = [Rope::with_nodes(10).build().unwrap(), Rope::with_nodes(12_001).build().unwrap()];
        for scene in &ropes {
            assert_measures(name, extra, scene, 1e-3);
        }
        let cloth: Scene<3> = Cloth { nx: 6, ny: 5, ..Default::default() }
            .build()
            .unwrap()
            .with_rayleigh(Rayleigh { mass: 0.5, stiffness: 0.0 })
            .unwrap();
        assert_measures(name, extra, &cloth, 1e-3);
    }
}

/// [`each_methods_stretch_pass_measures_its_outputs_elastic_energy`] on one scene.
fn assert_measures<const D: usize>(name: &str, extra: &[(&str, springbench::OptionValue)], scene: &Scene<D>, dt: f64) {
    let mut method = integrator(name, scene, dt, &options(extra));
    assert_eq!(method.output_elastic(), None, "{name}: nothing measured before a step");
    // Every one of them but the three whose step ends otherwise sums its output's nodes too.
    let sums_nodes = !matches!(name, "implicit-midpoint" | "bdf2" | "newmark");
    let name = &format!("{name} {extra:?}");
    assert_eq!(method.measure_output(true), sums_nodes, "{name}");
    let mut state = State::initial(scene);
    let mut next = state.clone();
    for _ in 0..3 {
        let report = method.step(&state, &mut next).unwrap();
        let elastic = method.output_elastic().unwrap_or_else(|| panic!("{name} measures"));
        let direct = springbench::energy::elastic_energy(scene, &next.positions);
        let what = format!("{name}, {} nodes", scene.len());
        assert_eq!(elastic.to_bits(), direct.to_bits(), "{what}: {elastic} against {direct}");
        let stretch = springbench::energy::max_stretch(scene, &next.positions);
        assert_eq!(report.max_violation_m.to_bits(), stretch.to_bits(), "{what}");
        assert!(direct > 0.0, "{what}: the springs are stretched");
        if sums_nodes {
            let sums = method.output_sums().expect("measuring");
            let direct = springbench::energy::node_sums(scene, &next.positions, &next.velocities);
            assert!(sums.finite && direct.finite, "{what}");
            assert_eq!(sums.kinetic.to_bits(), direct.kinetic.to_bits(), "{what}");
            assert_eq!(sums.gravity.to_bits(), direct.gravity.to_bits(), "{what}");
            assert!(sums.lo == direct.lo && sums.hi == direct.hi, "{what}");
            assert!(direct.kinetic > 0.0, "{what}: the nodes move");
        }
        std::mem::swap(&mut state, &mut next);
    }
}

/// The run loop's reuse of a method's measured elastic energy and node sums changes no
/// bit of the run: PBD, XPBD, fast mass-spring, VBD and backward Euler through `run` as
/// they are, and behind a wrapper that hides both measurements (the loop then passes over
/// the springs and the nodes itself), on the study's rope at rest and at the horizon, and
/// on a large rope.
#[test]
fn the_reused_elastic_energy_changes_no_bit_of_a_run() {
    for name in ["pbd", "xpbd", "fast-mass-spring", "vbd", "backward-euler"] {
        for (nodes, horizon) in [(10, 20.0), (10, 0.5), (12_001, 0.01)] {
            let scene: Scene<2> = Rope::with_nodes(nodes).build().unwrap();
            let o = RunOptions { horizon, ..RunOptions::default() };
            let mut seen = integrator(name, &scene, 1e-3, &options(&[]));
            let mut plain = run(&scene, seen.as_mut(), None, &o).unwrap();
            let mut hidden = Hidden(integrator(name, &scene, 1e-3, &options(&[])), Reuse::Nothing);
            let mut reference = run(&scene, &mut hidden, None, &o).unwrap();
            (plain.wall_s, plain.cpu_s, reference.wall_s, reference.cpu_s) = (0.0, 0.0, 0.0, 0.0);
            assert!(bits(&plain) == bits(&reference), "{name}, {nodes} nodes, {horizon} s");
            assert!(plain.steps > 0);
        }
    }
}
