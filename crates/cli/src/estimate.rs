//! Printing a job's estimate ([`springbench_core::estimate`]) before it starts, `--budget`,
//! and the live progress of its stages (docs/estimate.md).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use springbench_core::estimate::{Estimate, StageKind};

use crate::Failure;

/// What a user can drop or lower to save a stage's time (the flags of `sweep`/`advise`).
fn remedy(kind: StageKind) -> &'static str {
    match kind {
        StageKind::Equilibrium => "a smaller scene",
        StageKind::Reference => "lower --reference-window or drop the reference (--reference-window 0)",
        StageKind::StudyBase => "drop it (--no-study-base)",
        StageKind::FixedPoints => "drop the static bias (--no-static-bias)",
        StageKind::Cells => "fewer --methods, --iterations or --dt, a larger --dt, or a shorter --horizon",
        StageKind::Charts => "skip the charts (--no-charts) or shorten --dynamics-seconds",
        StageKind::Convergence => "lower --max-iterations, or fewer --methods, --dt or --state",
        StageKind::CriticalDt => "drop --critical-dt or lower --critical-steps",
        StageKind::Panels => "fewer --methods, --iterations or --dt, or a shorter --duration or lower --speed",
        StageKind::Frames => "a lower --fps, a shorter --duration or a smaller --size",
    }
}

/// Seconds, short: `0.03 s`, `4.2 s`, `540 s`.
pub fn seconds(s: f64) -> String {
    if s < 0.1 {
        format!("{s:.2} s")
    } else if s < 10.0 {
        format!("{s:.1} s")
    } else {
        format!("{s:.0} s")
    }
}

/// A budget as given when it is below what [`seconds`] shows (`1e-6 s`, not `0.00 s`).
fn budget_text(budget: f64) -> String {
    if budget < 0.01 { format!("{budget:e} s") } else { seconds(budget) }
}

/// The estimate as lines (stage, jobs, steps, CPU seconds), the wall time last.
pub fn lines(command: &str, e: &Estimate) -> Vec<String> {
    let mut out = vec![format!(
        "springbench: {command}: estimate (probe {}, {} thread{}):",
        seconds(e.probe_s),
        e.threads,
        if e.threads == 1 { "" } else { "s" }
    )];
    for s in &e.stages {
        out.push(format!(
            "  {:<13} {:>5} job{} {:>12.0} steps  ~{} CPU (longest job {})",
            s.kind.name(),
            s.jobs,
            if s.jobs == 1 { " " } else { "s" },
            s.steps,
            seconds(s.seconds),
            seconds(s.longest_s)
        ));
    }
    out.push(format!("  total         ~{} wall ({} CPU)", seconds(e.wall_s()), seconds(e.cpu_s())));
    out
}

/// Prints the estimate on stderr.
pub fn print(command: &str, e: &Estimate) {
    for l in lines(command, e) {
        eprintln!("{l}");
    }
}

/// `--budget SECONDS`: an error (exit code 2) naming the costliest stages and what to drop
/// when the estimate's wall time exceeds it.
pub fn check_budget(command: &str, e: &Estimate, budget: Option<f64>) -> Result<(), Failure> {
    check_budget_with(command, e, budget, &|k| remedy(k).to_string())
}

/// [`check_budget`] with a command's own remedies: `remedy(stage)` names the flags of that
/// command that drop or shorten the stage.
pub fn check_budget_with(
    command: &str,
    e: &Estimate,
    budget: Option<f64>,
    remedy: &dyn Fn(StageKind) -> String,
) -> Result<(), Failure> {
    let Some(budget) = budget else { return Ok(()) };
    if !(budget.is_finite() && budget > 0.0) {
        return Err(Failure::input(format!("--budget {budget}: must be finite and > 0 (seconds)")));
    }
    if !e.exceeds(budget) {
        return Ok(());
    }
    let mut stages: Vec<_> = e.stages.iter().collect();
    stages.sort_by(|a, b| b.seconds.total_cmp(&a.seconds));
    let drops: Vec<String> =
        stages.iter().map(|s| format!("{} {}: {}", s.kind.name(), seconds(s.seconds), remedy(s.kind))).collect();
    Err(Failure::input(format!(
        "{command}: estimated {} wall exceeds --budget {}; not started. To fit: {}",
        seconds(e.wall_s()),
        budget_text(budget),
        drops.join("; ")
    )))
}

/// The remedy of a stage as [`check_budget`] words it (sweep's flags), for commands that
/// share some of them.
pub fn default_remedy(kind: StageKind) -> String {
    remedy(kind).to_string()
}

/// Prints the estimate of `command` on stderr, then applies `--budget` with its remedies:
/// what every command does before its work.
pub fn preflight(
    command: &str,
    e: &Estimate,
    budget: Option<f64>,
    remedy: &dyn Fn(StageKind) -> String,
) -> Result<(), Failure> {
    print(command, e);
    check_budget_with(command, e, budget, remedy)
}

/// The live line of one stage on a terminal (nothing otherwise, so pipes and CI get no
/// progress noise): a spinner, the stage, its estimate, the elapsed time and, if a step
/// counter is given ([`springbench_core::Cancel::counting`]), the steps done so far
/// against the expected ones — redrawn every 200 ms, so a stage whose work reports
/// nothing else (a reference trajectory) is seen moving. Cleared when dropped.
pub struct StageLine {
    bar: Option<indicatif::ProgressBar>,
    follower: Option<Follower>,
}

impl StageLine {
    /// Starts the line of `stage` of `command`, with its estimated seconds and the step
    /// counter it reads (with the steps expected).
    pub fn start(command: &str, stage: &str, estimate_s: Option<f64>, steps: Option<(Arc<AtomicU64>, f64)>) -> Self {
        let est = estimate_s.map_or(String::new(), |s| format!(" (est. {})", seconds(s)));
        let bar =
            crate::output::progress_bar(&format!("{{spinner}} {command}: {stage}{est}, {{elapsed}} elapsed{{msg}}"));
        if let Some(bar) = &bar {
            bar.enable_steady_tick(Duration::from_millis(200));
        }
        let follower = steps.map(|(counter, expected)| follow_steps(bar.as_ref(), counter, Some(expected)));
        Self { bar, follower }
    }
}

impl Drop for StageLine {
    fn drop(&mut self) {
        // The follower first: it must not redraw a cleared line.
        drop(self.follower.take());
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// A thread writing a step counter into a bar's `{msg}` every 200 ms (none without a bar);
/// stopped when dropped.
pub struct Follower {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// Follows `counter` into `bar`'s message: `, N steps` or `, N of ~M steps`.
pub fn follow_steps(bar: Option<&indicatif::ProgressBar>, counter: Arc<AtomicU64>, expected: Option<f64>) -> Follower {
    let stop = Arc::new(AtomicBool::new(false));
    let thread = bar.map(|bar| {
        let (bar, stop) = (bar.clone(), stop.clone());
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                let done = counter.load(Ordering::Relaxed);
                bar.set_message(match expected {
                    Some(m) => format!(", {done} of ~{m:.0} steps"),
                    None => format!(", {done} steps"),
                });
                std::thread::sleep(Duration::from_millis(200));
            }
        })
    });
    Follower { stop, thread }
}

impl Drop for Follower {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The estimated seconds of the stage of `kind`, if the estimate has it.
pub fn stage_s(e: &Estimate, kind: StageKind) -> Option<f64> {
    e.stage(kind).map(|s| s.seconds)
}

/// The expected steps of the stage of `kind` (0 if it has none).
pub fn stage_steps(e: &Estimate, kind: StageKind) -> f64 {
    e.stage(kind).map_or(0.0, |s| s.steps)
}

/// A spinner for one stage on a terminal (none otherwise): the stage, its estimate and
/// the elapsed time, redrawn every 200 ms so a long stage never looks frozen.
pub fn spinner(stage: &str, estimate_s: Option<f64>) -> Option<indicatif::ProgressBar> {
    let template = match estimate_s {
        Some(s) => format!("{{spinner}} {stage} (est. {}), {{elapsed}} elapsed", seconds(s)),
        None => format!("{{spinner}} {stage}, {{elapsed}} elapsed"),
    };
    let bar = crate::output::progress_bar(&template)?;
    bar.enable_steady_tick(Duration::from_millis(200));
    Some(bar)
}
