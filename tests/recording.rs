//! What a sweep's rows record for the charts (`springbench::recording`) is what the charts
//! used to compute again: each recorded motion equals a fresh run that does not stop at
//! rest (energies and frames, bit for bit), each recorded rest shape the static fixed point
//! solved anew, the context's reference the reference run anew; and recording changes no
//! row.

use springbench::energy::{elastic_energy, gravity_energy};
use springbench::fixed_point::{FixedPointOptions, solve};
use springbench::recording::{RecordingSpec, flatten};
use springbench::sweep::{LocalRun, SweepGrid, SweepPlan, SweepRow, run_plan};
use springbench::{MethodOptions, OptionValue, Rope, RunOptions, Scene, build_integrator, equilibrium, run};

const K: f64 = 1e3;
const DT: f64 = 0.01;
const SECONDS: f64 = 3.0;

fn grid() -> SweepGrid {
    let mut g = SweepGrid {
        // Backward Euler and XPBD come to rest within the window (the continuation past
        // rest is recorded); symplectic Euler keeps swinging; the reference is the ghost.
        methods: vec!["backward-euler".into(), "xpbd".into(), "symplectic-euler".into()],
        time_steps: vec![DT, 0.1],
        stiffnesses: vec![K, 1e4],
        horizon: 20.0,
        reference_window: SECONDS,
        ..SweepGrid::default()
    };
    g.iterations.retain(|m, _| g.methods.contains(m));
    g.iterations.insert("xpbd".into(), vec![2, 20]);
    g.iterations.insert("backward-euler".into(), vec![1, 5]);
    g
}

fn rows(record: bool) -> Vec<SweepRow> {
    let mut plan = SweepPlan::new(&grid(), None, &springbench::Methods::builtin()).unwrap();
    if record {
        let shown = plan.shown_counts();
        plan.record(RecordingSpec { stiffness: K, time_step: DT, seconds: SECONDS, shown, frames: true }).unwrap();
    }
    let local = LocalRun {
        jobs: Some(2),
        done: &[],
        cancel: None,
        abort: springbench::Cancel::never(),
        on_row: &|_, _| {},
        progress: &|_, _| {},
    };
    run_plan(&plan, &local, &springbench::Methods::builtin()).unwrap().into_iter().map(Option::unwrap).collect()
}

fn options(iterations: Option<usize>) -> MethodOptions {
    let mut o = MethodOptions::new();
    if let Some(n) = iterations {
        o.insert("iterations".into(), OptionValue::Int(n as i64));
    }
    o
}

/// A row's numbers without its timing (the only columns that differ between two runs).
fn untimed(r: &SweepRow) -> String {
    let mut r = r.clone();
    (r.wall_s, r.wall_per_step_s, r.wall_per_simulated_s, r.cpu_s, r.cpu_per_simulated_s) = (0.0, 0.0, 0.0, None, None);
    serde_json::to_string(&r).unwrap()
}

#[test]
fn recorded_motions_shapes_and_reference_are_the_runs_made_anew() {
    let rows = rows(true);
    let scene: Scene<2> = Rope { stiffness: K, ..Rope::default() }.build().unwrap();
    let exact = equilibrium(&scene).unwrap().positions;
    let rest = elastic_energy(&scene, &exact) + gravity_energy(&scene, &exact);
    let fresh = RunOptions { horizon: SECONDS, stop_at_rest: false, record_frames: true, ..RunOptions::default() };
    let mut motions = 0;
    // The shown rows (each method's middle count) keep their motion; the others none.
    let shown = [("backward-euler", Some(5)), ("xpbd", Some(20)), ("symplectic-euler", None)];
    for r in rows.iter().filter(|r| r.stiffness_n_per_m == K && r.time_step_s == DT) {
        if !shown.contains(&(r.method.as_str(), r.iterations)) {
            assert!(r.recorded.motion().is_none(), "{} {:?}: not shown, no motion", r.method, r.iterations);
            continue;
        }
        let t = r.recorded.motion().unwrap_or_else(|| panic!("{} {:?}: no motion recorded", r.method, r.iterations));
        let mut it = build_integrator(&r.method, &scene, DT, &options(r.iterations)).unwrap();
        let f = run(&scene, it.as_mut(), None, &fresh).unwrap();
        let what = format!("{} {:?}", r.method, r.iterations);
        assert_eq!(t.time_s, f.time, "{what}: times");
        assert_eq!(t.kinetic_j, f.energies.iter().map(|e| e.kinetic).collect::<Vec<_>>(), "{what}: kinetic energy");
        let excess: Vec<f64> = f.energies.iter().map(|e| e.total() - rest).collect();
        assert_eq!(t.excess_j, excess, "{what}: energy above the rest state");
        assert_eq!(t.frame_time_s, f.frame_time, "{what}: frame times");
        let frames: Vec<Vec<f64>> = f.frames.iter().map(|x| flatten(x)).collect();
        assert_eq!(t.frames, frames, "{what}: frames");
        motions += 1;
        // The continuation past rest is in the recording: rows that rested early still
        // cover the whole window.
        assert!((t.end_s() - SECONDS).abs() < 1e-9, "{what}: ends at {}", t.end_s());
        let reference = r.recorded.reference().expect("the context's reference");
        let mut it = build_integrator("reference", &scene, DT, &MethodOptions::new()).unwrap();
        let f = run(&scene, it.as_mut(), None, &fresh).unwrap();
        assert_eq!(reference.kinetic_j.len(), f.energies.len());
        for (a, b) in reference.kinetic_j.iter().zip(&f.energies) {
            assert!((a - b.kinetic).abs() <= 1e-12 * (1.0 + b.kinetic.abs()), "reference Ek {a} vs {}", b.kinetic);
        }
    }
    assert_eq!(motions, 3);
    // Rest shapes at the recorded time step, any stiffness: the fixed point solved anew.
    let mut shapes = 0;
    for r in rows.iter().filter(|r| r.time_step_s == DT && r.static_status.is_some_and(|s| s.converged())) {
        let scene: Scene<2> = Rope { stiffness: r.stiffness_n_per_m, ..Rope::default() }.build().unwrap();
        let exact = equilibrium(&scene).unwrap().positions;
        let mut it = build_integrator(&r.method, &scene, DT, &options(r.iterations)).unwrap();
        let fp = solve(&scene, it.as_mut(), &exact, &FixedPointOptions::default()).unwrap();
        assert_eq!(r.recorded.rest_shape(), Some(&flatten(&fp.positions)[..]), "{} {:?}", r.method, r.iterations);
        shapes += 1;
    }
    assert!(shapes >= 8, "{shapes} rest shapes");
    // Nothing at the other time step.
    assert!(rows.iter().filter(|r| r.time_step_s != DT).all(|r| r.recorded.get().is_none()));
}

#[test]
fn recording_changes_no_row() {
    let (with, without) = (rows(true), rows(false));
    assert_eq!(with.len(), without.len());
    for (a, b) in with.iter().zip(&without) {
        assert_eq!(untimed(a), untimed(b));
    }
    assert!(without.iter().all(|r| r.recorded.get().is_none()));
}

#[test]
fn a_recording_spec_is_validated() {
    let mut plan = SweepPlan::new(&grid(), None, &springbench::Methods::builtin()).unwrap();
    let e = plan
        .record(RecordingSpec { stiffness: K, time_step: DT, seconds: 0.0, shown: vec![], frames: true })
        .unwrap_err();
    assert!(e.to_string().contains("recording.seconds"), "{e}");
}

#[test]
fn positions_are_kept_only_where_they_fit_in_a_quarter_of_the_memory_limit() {
    let spec = |plan: &SweepPlan| RecordingSpec {
        stiffness: K,
        time_step: DT,
        seconds: SECONDS,
        shown: plan.shown_counts(),
        frames: true,
    };
    // 3 shown rows × 302 frames × 10 nodes × 3 coordinates × 8 B ≈ 217 kB.
    let mut plan = SweepPlan::new(&grid(), None, &springbench::Methods::builtin()).unwrap();
    plan.record(spec(&plan)).unwrap();
    assert!(plan.contexts.iter().all(|c| c.settings.recording.as_ref().is_some_and(|r| r.frames)));
    let mut small = grid();
    small.limits.max_memory = 800e3;
    let mut plan = SweepPlan::new(&small, None, &springbench::Methods::builtin()).unwrap();
    plan.record(spec(&plan)).unwrap();
    assert!(plan.contexts.iter().all(|c| c.settings.recording.as_ref().is_some_and(|r| !r.frames)));
}
