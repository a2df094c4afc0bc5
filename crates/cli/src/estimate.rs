//! Printing a job's estimate ([`springbench_core::estimate`]) before it starts, `--budget`,
//! and the live progress of its stages (docs/estimate.md).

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
        seconds(budget),
        drops.join("; ")
    )))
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
