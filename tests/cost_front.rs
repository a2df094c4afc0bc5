//! The cost–accuracy Pareto front (error_max_m against a cost per simulated second, rows
//! at rest, per stiffness, as the cost chart draws it) ranked by CPU time
//! (`cpu_per_simulated_s`, the default cost) is the same on a machine made busy by four
//! spinning threads (load ≈ 4 on top of whatever runs) as without them, on cells whose
//! costs are well apart (near-tied cells may swap by noise, on CPU time too).
//!
//! The default sweep's front was ranked by wall time before, and failed once under load:
//! two methods doing nearly the same work in ~20 steps (PBD and XPBD at one iteration,
//! 11 % apart) swapped places by timing luck. CPU time counts only the threads that ran a
//! run ([`springbench::cpu`]), and short runs are still timed again after every cell has
//! run, serially and interleaved, their minimum kept (`springbench::sweep::TIMING_BUDGET_S`,
//! `TIMING_ROUNDS`).
//!
//! The `reference` rows never come to rest (undamped), so they are never on the front;
//! these tests leave them and the reference window out to save their ~30 s per sweep.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use springbench::analysis::pareto_front;
use springbench::sweep::{SweepGrid, SweepRow, sweep};
use springbench::{MethodOptions, OutcomeKind, Rope, RunOptions, Scene, build_integrator, run};

/// The front's rows as (stiffness, method, iterations, dt), cheapest first, per stiffness,
/// ranked by `cost` (s per simulated s).
fn front(rows: &[SweepRow], cost: impl Fn(&SweepRow) -> f64) -> Vec<String> {
    let mut stiffnesses: Vec<f64> = rows.iter().map(|r| r.stiffness_n_per_m).collect();
    stiffnesses.sort_by(f64::total_cmp);
    stiffnesses.dedup();
    let mut out = Vec::new();
    for k in stiffnesses {
        let candidates: Vec<&SweepRow> = rows
            .iter()
            .filter(|r| r.stiffness_n_per_m == k && r.outcome == OutcomeKind::Rest && cost(r) > 0.0)
            .filter(|r| r.error_max_m.is_some_and(f64::is_finite))
            .collect();
        let points: Vec<(f64, f64)> = candidates.iter().map(|r| (cost(r), r.error_max_m.unwrap())).collect();
        for i in pareto_front(&points) {
            let r = candidates[i];
            out.push(format!("k={k:e} {} {:?} dt={}", r.method, r.iterations, r.time_step_s));
        }
    }
    out
}

fn cpu(r: &SweepRow) -> f64 {
    r.cpu_per_simulated_s.expect("every fresh row has its CPU time")
}

fn wall(r: &SweepRow) -> f64 {
    r.wall_per_simulated_s
}

/// The rows as "method iterations: cpu, wall (s per simulated s), error (m)", for the log.
fn costs(rows: &[SweepRow]) -> Vec<String> {
    rows.iter()
        .map(|r| {
            format!(
                "{} {:?}: cpu {:.3e} wall {:.3e} error {:.4e} {}",
                r.method,
                r.iterations,
                cpu(r),
                wall(r),
                r.error_max_m.unwrap_or(f64::NAN),
                r.outcome
            )
        })
        .collect()
}

/// `n` threads spinning until dropped: a busy-loop load generator (load ≈ n).
struct Load {
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Load {
    fn start(n: usize) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let threads = (0..n)
            .map(|_| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = 1u64;
                    while !stop.load(Ordering::Relaxed) {
                        for _ in 0..10_000 {
                            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                        }
                    }
                })
            })
            .collect();
        Self { stop, threads }
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

// No test that the default sweep's whole front is the same twice: it holds near-tied
// cells (PBD at 1 and 20 iterations, dt 0.1 s, k 1e6: both about 1e-4 CPU s per simulated
// s) whose order timing noise flips, so it failed on CPU time as it did on wall time
// (a local run in stop 26 by wall, one in stop 27 by CPU). Which cells the front keeps is tested where the
// costs are well apart, below, under load.

/// The cells of the load test, on the study's rope at k = 1e3, dt = 0.01 (CPU s per
/// simulated s and final error measured at load 5–6 while this test was written): PBD at 1
/// iteration (4.4e-5, 9.4e-3 m), XPBD at 10 (2.5e-4, 1.51e-3 m) and 100 (2.3e-3,
/// 1.53e-3 m), VBD at 100 (8.0e-3, 1.45e-3 m). The front is PBD 1 → XPBD 10 → VBD 100;
/// XPBD 100 is beaten by XPBD 10 (less error, 9× cheaper). Every comparison the front
/// hangs on is between costs at least 5.6× apart (PBD 1 vs XPBD 10; XPBD 10 vs XPBD 100
/// 9×; vs VBD 100 32×): errors are deterministic, so only a cost that moved by more than
/// that factor could change the front. Load moves a thread's CPU time only through its
/// side effects (context switches, caches, the host's scheduling: at most 1.5× measured,
/// see `fixed_work`), not by the other threads' work; wall time under load 4 on 2 cores
/// grows about 3× for whichever run happens to share a core, which is what could reorder
/// a wall-time front.
fn load_grid() -> SweepGrid {
    SweepGrid {
        methods: vec!["pbd".into(), "xpbd".into(), "vbd".into()],
        iterations: [("pbd".to_string(), vec![1]), ("xpbd".to_string(), vec![10, 100]), ("vbd".to_string(), vec![100])]
            .into(),
        time_steps: vec![0.01],
        stiffnesses: vec![1e3],
        reference_window: 0.0,
        static_bias: false,
        study_base: false,
        ..SweepGrid::default()
    }
}

/// (CPU, wall) time (s) of VBD (its default iterations) on the study's rope for 10 s at
/// dt 0.01, no early stop (~14 ms of CPU), the least of three runs: one fixed piece of
/// work, timed once per run.
fn fixed_work() -> (f64, f64) {
    let scene: Scene<2> = Rope::with_nodes(10).build().unwrap();
    let options = RunOptions { horizon: 10.0, stop_at_rest: false, ..RunOptions::default() };
    let mut best = (f64::INFINITY, f64::INFINITY);
    for _ in 0..3 {
        let mut vbd = build_integrator("vbd", &scene, 0.01, &MethodOptions::new()).unwrap();
        let r = run(&scene, vbd.as_mut(), None, &options).unwrap();
        best = (best.0.min(r.cpu_s), best.1.min(r.wall_s));
    }
    best
}

#[test]
fn the_cpu_time_front_is_the_same_under_load() {
    let grid = load_grid();
    let quiet = sweep(&grid, None, None, &|_, _| {}, &springbench::Methods::builtin()).unwrap();
    let (cpu_quiet, wall_quiet) = fixed_work();
    let (busy, (cpu_loaded, wall_loaded)) = {
        let _load = Load::start(4);
        (sweep(&grid, None, None, &|_, _| {}, &springbench::Methods::builtin()).unwrap(), fixed_work())
    };
    eprintln!(
        "fixed work (vbd, 1000 steps): cpu {cpu_quiet:.4} s -> {cpu_loaded:.4} s under load, wall \
         {wall_quiet:.4} s -> {wall_loaded:.4} s"
    );
    // What makes the front load-proof: the CPU time of one piece of work moves only by the
    // load's side effects (context switches, caches refilled, on a virtual machine the
    // host's scheduling: measured 0.99× and 1.49× in two runs at load 8–10), well inside
    // the front's 5.6× margins, while its wall time grows with the spinning threads that
    // share its cores (1.55× and 2.7× in the same runs).
    assert!(cpu_loaded < 2.5 * cpu_quiet, "CPU time {cpu_quiet} s grew to {cpu_loaded} s under load");
    eprintln!("without load:\n  {}", costs(&quiet).join("\n  "));
    eprintln!("with 4 spinning threads:\n  {}", costs(&busy).join("\n  "));
    let (cpu_quiet, cpu_busy) = (front(&quiet, cpu), front(&busy, cpu));
    eprintln!("front by CPU time: without load {cpu_quiet:?}; under load {cpu_busy:?}");
    eprintln!("front by wall time: without load {:?}; under load {:?}", front(&quiet, wall), front(&busy, wall));
    let expected = ["k=1e3 pbd Some(1) dt=0.01", "k=1e3 xpbd Some(10) dt=0.01", "k=1e3 vbd Some(100) dt=0.01"];
    assert_eq!(cpu_quiet, expected, "the front by CPU time without load");
    assert_eq!(cpu_busy, cpu_quiet, "the front by CPU time changed under load");
}
