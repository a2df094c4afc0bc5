//! A run's CPU time (`RunResult::cpu_s`) counts its own work on every thread and only its
//! own: checked against the process's CPU time from the kernel (`/proc/self/stat`, all
//! threads), which springbench's per-thread clocks do not produce. A large rope (parallel
//! steps on a 2-thread pool) run beside eight small serial runs on the same pool, as a
//! sweep runs cells: the thread waiting for the large run's tasks may run a small run
//! meanwhile, and that run must be charged to itself, not to the large one too (their sum
//! may not exceed what the process spent).
#![cfg(target_os = "linux")]

use springbench::parallel::PARALLEL_MIN_ITEMS;
use springbench::{MethodOptions, Rope, RunOptions, Scene, build_integrator, run};

/// CPU time of the whole process (s): utime + stime of /proc/self/stat, in clock ticks.
fn process_cpu_s() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap();
    // Fields after the command name (which is in parentheses and may contain spaces).
    let rest = &stat[stat.rfind(')').unwrap() + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime are fields 14 and 15 of the whole line, 12 and 13 after the name.
    let ticks: f64 = fields[11].parse::<f64>().unwrap() + fields[12].parse::<f64>().unwrap();
    // Linux reports them in USER_HZ, 100 on every architecture it supports.
    ticks / 100.0
}

/// The CPU time of one run of `method` on `scene` for `horizon` s at `dt`, no early stop.
fn cpu_of<const D: usize>(scene: &Scene<D>, method: &str, dt: f64, horizon: f64) -> f64 {
    let mut integrator = build_integrator(method, scene, dt, &MethodOptions::new()).unwrap();
    let options = RunOptions { horizon, stop_at_rest: false, ..RunOptions::default() };
    let r = run(scene, integrator.as_mut(), None, &options).unwrap();
    assert_eq!(r.steps, (horizon / dt).round() as usize);
    r.cpu_s
}

#[test]
fn a_runs_cpu_time_is_its_own_work_on_every_thread() {
    let large: Scene<2> = Rope::with_nodes(2 * PARALLEL_MIN_ITEMS + 1).build().unwrap();
    let small: Scene<2> = Rope::with_nodes(10).build().unwrap();
    let big = || cpu_of(&large, "xpbd", 0.01, 0.3);
    let little = || cpu_of(&small, "xpbd", 0.001, 40.0);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();

    // Alone: never more than the process spent (one clock tick of slack each side).
    let before = process_cpu_s();
    let alone = pool.install(big);
    let process_alone = process_cpu_s() - before;
    eprintln!("large rope alone: cpu_s {alone:.3} s, process {process_alone:.2} s");
    assert!(alone <= process_alone + 0.02, "cpu_s {alone} > the process's {process_alone}");
    // No lower bound against the process here: the process also spends the run's setup
    // (the 20 001-node equilibrium of the divergence bound, before the meter starts) and
    // rayon's idle spinning, which a run's time leaves out — a bound of half the process
    // failed at 0.219 s of 0.49 s. That tasks on other threads are counted is the cpu
    // module's unit test (work on both threads of a pool, 80 ms expected).
    assert!(alone > 0.0);

    // Beside eight small runs on the same pool.
    let before = process_cpu_s();
    let (together, smalls) = pool.install(|| {
        let mut smalls = vec![0.0; 8];
        let mut together = 0.0;
        rayon::scope(|s| {
            s.spawn(|_| together = big());
            for c in smalls.iter_mut() {
                s.spawn(move |_| *c = little());
            }
        });
        (together, smalls)
    });
    let process_together = process_cpu_s() - before;
    let small_sum: f64 = smalls.iter().sum();
    eprintln!(
        "large rope beside 8 small runs: cpu_s {together:.3} s, small runs {small_sum:.3} s in all, process \
         {process_together:.2} s"
    );
    // Nothing counted twice: the runs' sum is at most what the process spent.
    assert!(
        together + small_sum <= process_together + 0.03,
        "large {together} + small {small_sum} > the process's {process_together}: a run was charged another's work"
    );
    // The large run's cost did not absorb the small runs: it may vary by cache and
    // scheduling effects (measured 1.5× at load 9), not by the small runs' seconds, which
    // are several times the large run's whole cost.
    assert!(small_sum > 3.0 * alone, "the small runs ({small_sum} s) are too short to tell");
    assert!(together < alone * 2.0 + 0.05, "large run {together} s beside small runs, {alone} s alone");
}

/// About `us` microseconds of this thread's time (a busy loop on the wall clock).
fn burn(us: f64) {
    let until = std::time::Instant::now() + std::time::Duration::from_secs_f64(us * 1e-6);
    let mut x = 1u64;
    while std::time::Instant::now() < until {
        for _ in 0..10 {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
    }
}

/// A probe's time (what a sweep spends comparing each state with the reference) is left
/// out of the run's CPU time (as out of its wall time, not checked here: wall times
/// under load are noise): on a small scene, where it is taken
/// off as its share of the wall time rather than paused out with two clock reads a step,
/// and on a large one, where it is paused out. The probe costs several times the step, so
/// a run that charged it would show it. Each time is the least of five runs (interference
/// only adds time; on a small scene a preemption between two probes is charged in full to
/// the steps, one inside a probe not at all: zero on average, not on every run).
#[test]
fn a_probes_time_is_not_the_runs() {
    fn check<const D: usize>(scene: &Scene<D>, method: &str, dt: f64, steps: usize, probe_us: f64) {
        let options = RunOptions { horizon: steps as f64 * dt, stop_at_rest: false, ..RunOptions::default() };
        let least = |probe: bool| {
            (0..5)
                .map(|_| {
                    let mut integrator = build_integrator(method, scene, dt, &MethodOptions::new()).unwrap();
                    let r = if probe {
                        springbench::run::run_probed(scene, integrator.as_mut(), None, &options, &mut |_| {
                            burn(probe_us)
                        })
                    } else {
                        run(scene, integrator.as_mut(), None, &options)
                    };
                    r.unwrap()
                })
                .map(|r| r.cpu_s)
                .fold(f64::INFINITY, f64::min)
        };
        let (alone, cpu) = (least(false), least(true));
        let probe_s = (steps + 1) as f64 * probe_us * 1e-6;
        assert!(probe_s > 4.0 * alone, "the probe ({probe_s:.3e} s) must dwarf the run ({alone:.3e} s)");
        // A charged probe adds its whole time; what is left out of it may still add a few
        // ms of the run's own noise (the 10 001-node case: 3.3 ms alone, 6.7-6.9 ms with the
        // probe in 1 run in 3 of the full suite on 18 Dec 2026, against the probe's 42 ms),
        // so the bound is on the extra as a share of the probe, not as a multiple of the run.
        assert!(
            cpu - alone < 0.25 * probe_s,
            "{} nodes: cpu_s {cpu:.3e} s with a probe of {probe_s:.3e} s in all, {alone:.3e} s without it",
            scene.len()
        );
    }
    // 60 µs a probe: 0.12 s in all against the run's ~0.01 s (its start-up included); at
    // 20 µs the run's 0.0105 s under load failed the probe-dwarfs-the-run precondition.
    check(&Rope::with_nodes(10).build::<2>().unwrap(), "xpbd", 1e-3, 2000, 60.0);
    check(&Rope::with_nodes(PARALLEL_MIN_ITEMS + 1).build::<2>().unwrap(), "symplectic-euler", 1e-4, 20, 2_000.0);
}
