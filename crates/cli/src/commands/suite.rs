//! `springbench suite`: the canonical suite (core's [`springbench_core::suite`]) and its
//! leaderboard, written through the output folder's lock and manifest.

use std::path::PathBuf;

use clap::Args as ClapArgs;
use springbench_core::Methods;
use springbench_core::suite::{Machine, SuiteSettings, leaderboard_html, run_suite, suite_methods, suite_scenes};

use crate::Failure;
use crate::output::{OutputDir, json_bytes};

/// Run the canonical suite (version 1): the study's rope at k = 1e3 and 1e6, a physical
/// rope of 100 nodes, a 30 × 30 cloth at dt = 1/60 s, the default block and the bundled
/// mesh (a geodesic ball), each method at a fixed set of iteration budgets. Per scene,
/// method and budget: the static error (the method's quasi-static fixed point against the
/// exact equilibrium), the numerical damping of the lowest mode (scenes of ≤ 400 free
/// coordinates), the critical time step (bisection from the initial state), the wall time
/// per simulated second, and per method the cheapest budget reaching 1 mm and 0.1 mm of the
/// exact shape. Writes suite.json (schema: docs/suite.md) and leaderboard.html, with the
/// machine (CPU, cores, load at start, OS, springbench version and commit) in their header.
/// No reference trajectory is needed. --quick: the ropes, the block and the mesh, fewer
/// methods and budgets, a coarser critical-dt search (about 30 s on 2 cores).
#[derive(ClapArgs, Debug)]
#[command(after_help = "Examples:\n  \
    springbench suite --quick                 # out/suite/suite.json and leaderboard.html, about 30 s\n  \
    springbench suite --out out/suite-full    # the full suite (minutes; see docs/suite.md)")]
pub struct Args {
    /// The quick suite (fewer scenes, methods and budgets; coarser critical-dt search).
    #[arg(long)]
    quick: bool,
    /// Output folder.
    #[arg(long, default_value = "out/suite")]
    out: PathBuf,
    /// Worker threads of the accuracy part, at most 256 [default: all cores]. The timed runs
    /// run one at a time; results other than wall times do not depend on it.
    #[arg(long)]
    jobs: Option<usize>,
}

/// The load averages of /proc/loadavg (empty where there is none).
fn load_average() -> Vec<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .map(|t| t.split_whitespace().take(3).filter_map(|v| v.parse().ok()).collect())
        .unwrap_or_default()
}

/// The machine header: CPU model, cores, load now, OS, version and commit.
fn machine() -> Machine {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    let distro = std::fs::read_to_string("/etc/os-release")
        .ok()
        .and_then(|t| t.lines().find_map(|l| l.strip_prefix("PRETTY_NAME=").map(|v| v.trim_matches('"').to_string())));
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease").ok().map(|s| s.trim().to_string());
    let os = [Some(format!("{} {}", std::env::consts::OS, std::env::consts::ARCH)), kernel, distro]
        .into_iter()
        .flatten()
        .collect::<Vec<_>>()
        .join(", ");
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    Machine {
        cpu,
        cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
        load_at_start: load_average(),
        os,
        springbench_version: env!("CARGO_PKG_VERSION").into(),
        springbench_commit: env!("SPRINGBENCH_COMMIT").into(),
        runner: "springbench CLI".into(),
        peers: Vec::new(),
        started_utc: crate::player::utc(now),
    }
}

/// Runs the subcommand.
pub fn main(args: Args) -> Result<(), Failure> {
    springbench_core::Limits::check_jobs(args.jobs)?;
    let out = OutputDir::open(&args.out, "suite")?;
    let settings = SuiteSettings {
        cancel: springbench_core::Cancel::new(),
        ..if args.quick { SuiteSettings::quick() } else { SuiteSettings::full() }
    };
    let cancel = settings.cancel.clone();
    ctrlc::set_handler(move || {
        if cancel.is_cancelled() {
            std::process::exit(130);
        }
        cancel.cancel();
        eprintln!("\nspringbench: interrupted: stopping the suite (Ctrl-C again to stop now); nothing is written");
    })
    .map_err(|e| Failure::io("cannot install the Ctrl-C handler", e))?;
    let bar = crate::output::progress_bar("suite {bar:40} {pos}/{len} measurements, {elapsed} elapsed");
    let progress = |done: usize, total: usize| {
        if let Some(bar) = &bar {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        }
    };
    let scenes = suite_scenes(args.quick);
    let methods = suite_methods(args.quick);
    let result = match run_suite(&scenes, &methods, &Methods::builtin(), &settings, machine(), args.jobs, &progress) {
        Err(springbench_core::Error::Cancelled { .. }) => {
            return Err(Failure::interrupted("interrupted: the suite stopped; nothing was written"));
        }
        other => other?,
    };
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    out.write("suite.json", &json_bytes(&result))?;
    out.write("leaderboard.html", leaderboard_html(&result).as_bytes())?;
    out.remove_stale()?;
    eprintln!(
        "springbench: suite {} ({}) in {:.1} s; wrote {} and {}",
        result.suite_version,
        if args.quick { "quick" } else { "full" },
        result.wall_s,
        args.out.join("suite.json").display(),
        args.out.join("leaderboard.html").display()
    );
    Ok(())
}
