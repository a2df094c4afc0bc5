//! The run loop judges a method that measures its own input (symplectic Euler's force pass
//! gives V(xₙ) and the stretch of xₙ, `Integrator::measure_input`) one step late; every
//! field of the result but the wall and CPU times must be the bits of the plain loop, which judges
//! each step at once and measures the springs itself. The plain loop is forced by hiding
//! the method behind a wrapper that does not measure (the trait's default).

mod common;
use common::*;
use springbench::{Error, Integrator, Outcome, Rayleigh, Rope, RunOptions, RunResult, Scene, State, StepReport, run};

/// `inner` without `measure_input`: the run loop takes the plain path.
struct Plain<const D: usize>(Box<dyn Integrator<D>>);

impl<const D: usize> Integrator<D> for Plain<D> {
    fn name(&self) -> &str {
        self.0.name()
    }
    fn time_step(&self) -> f64 {
        self.0.time_step()
    }
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        self.0.step(current, next)
    }
}

fn both<const D: usize>(scene: &Scene<D>, dt: f64, o: &RunOptions) -> (RunResult<D>, RunResult<D>) {
    let mut lagged = integrator("symplectic-euler", scene, dt, &options(&[]));
    let mut plain = Plain(integrator("symplectic-euler", scene, dt, &options(&[])));
    let mut a = run(scene, lagged.as_mut(), None, o).unwrap();
    let mut b = run(scene, &mut plain, None, o).unwrap();
    // Timings are the only fields allowed to differ.
    (a.wall_s, a.cpu_s, b.wall_s, b.cpu_s) = (0.0, 0.0, 0.0, 0.0);
    (a, b)
}

fn bits<const D: usize>(r: &RunResult<D>) -> Vec<u64> {
    let mut v: Vec<u64> = r.energies.iter().flat_map(|e| [e.kinetic, e.elastic, e.gravity]).map(f64::to_bits).collect();
    v.push(r.max_violation_m.to_bits());
    v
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
        // 12 000 springs: the parallel force pass and chunked sums.
        ("rope of 12 001 nodes", Rope::with_nodes(12_001).build().unwrap(), 1e-4, opts(0.02, true)),
    ];
    let mut outcomes = Vec::new();
    for (what, scene, dt, o) in cases {
        let (lagged, plain) = both(&scene, dt, &o);
        assert_eq!(lagged, plain, "{what}");
        assert_eq!(bits(&lagged), bits(&plain), "{what}: energies' or stretch's bits");
        assert!(lagged.steps > 0, "{what}");
        outcomes.push(std::mem::discriminant(&lagged.outcome));
    }
    // The cases cover the three endings (a test of only one ending could not fail on the others).
    assert!(outcomes.contains(&std::mem::discriminant(&Outcome::Rest)));
    assert!(outcomes.contains(&std::mem::discriminant(&Outcome::Horizon)));
    assert!(
        outcomes.iter().any(|d| *d
            == std::mem::discriminant(&Outcome::Diverged { time: 0.0, reason: springbench::Divergence::NonFinite }))
    );
}

#[test]
fn the_diverged_run_keeps_the_last_finite_state_and_its_frame() {
    let scene = rope(1e6);
    let (lagged, _) = both(&scene, 1e-2, &RunOptions::default());
    let Outcome::Diverged { time, .. } = lagged.outcome else { panic!("{:?}", lagged.outcome) };
    assert!(lagged.final_state.is_finite());
    // The last accepted step is the one before the divergence.
    assert!((lagged.simulated - (time - 1e-2)).abs() < 1e-12, "{} {time}", lagged.simulated);
    assert_eq!(lagged.frames.last().unwrap(), &lagged.final_state.positions);
}
