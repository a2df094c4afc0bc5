//! `springbench`: simulate mass-spring scenes with the integrators of physics-based
//! animation and compare them against exact references.

/// `println!` that never panics: [`output::print`] of the formatted line, returning its
/// error from the enclosing function (a closed pipe ends quietly).
macro_rules! outln {
    ($($arg:tt)*) => {
        crate::output::print(&format!("{}\n", format_args!($($arg)*)))?
    };
}

mod cell_log;
mod charts;
mod commands;
mod estimate;
mod html;
mod output;
mod player;
mod scene_args;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Mass-spring integrators for physics-based animation, compared honestly.
///
/// Units are SI (m, kg, s, N, J); y is up. The default scene is the study's rope: 10
/// nodes, 1 m, 0.1 kg per node, both ends pinned, starting straight and horizontal.
#[derive(Parser)]
#[command(name = "springbench", version, propagate_version = true)]
#[command(after_help = "Examples:\n  \
    springbench advise --scene cloth:nx=15,ny=15 --dt 1/60 --stiffness 1e4   # which method for my scene\n  \
    springbench run --method backward-euler --iterations 5 --dt 0.001 --stiffness 1e6 --json\n  \
    springbench equilibrium --stiffness 1e3 --json\n  \
    springbench scene > rope.toml && springbench run --scene rope.toml --out out/run\n  \
    springbench methods\n  \
    springbench animate --out out                      # out/dynamics.gif, the study's dynamics")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate one scene with one method and time step.
    Run(commands::run::Args),
    /// Exact static rest shape of a scene (energy minimum, no integrator involved).
    Equilibrium(commands::equilibrium::Args),
    /// Write a scene file (the default rope unless flags change it), to edit.
    Scene(commands::scene::Args),
    /// List the registered methods with their options, defaults and units.
    Methods(commands::methods::Args),
    /// Which method for my scene? Every method at a ladder of iterations, ranked per accuracy measure.
    Advise(commands::advise::Args),
    /// Run a grid of methods, iterations, time steps and stiffnesses (the study by default).
    Sweep(commands::sweep::Args),
    /// Map where every method is stable and accurate, and where and how it fails.
    Stability(commands::stability::Args),
    /// Draw the charts of a sweep table (PNG and SVG).
    Chart(commands::chart::Args),
    /// Write report.html and report.md: charts, the study's conclusions checked, the table.
    Report(commands::report::Args),
    /// Convergence within one step: error against the backward-Euler step vs iterations and wall time.
    Convergence(commands::convergence::Args),
    /// Animate runs side by side beside the reference motion (animated GIF or PNG).
    Animate(commands::animate::Args),
    /// The canonical suite: fixed scenes x methods x budgets; suite.json and leaderboard.html.
    Suite(commands::suite::Args),
}

/// An error with its exit code: 2 for bad input (bad output paths and failed writes
/// included: they name the path), 1 for other failures of the machine, 130 for Ctrl-C,
/// 0 with no message for a closed stdout pipe.
#[derive(Debug)]
pub struct Failure {
    code: u8,
    message: String,
}

impl Failure {
    /// Bad input: exit code 2.
    pub fn input(message: impl ToString) -> Self {
        Self { code: 2, message: message.to_string() }
    }
    /// Stopped by Ctrl-C: exit code 130, the shell's for SIGINT.
    pub fn interrupted(message: impl ToString) -> Self {
        Self { code: 130, message: message.to_string() }
    }
    /// An output path that cannot be written (`what` says why, e.g. the OS error):
    /// exit code 2, the message naming the path.
    pub fn output(path: &std::path::Path, what: impl std::fmt::Display) -> Self {
        Self { code: 2, message: format!("cannot write {}: {what}", path.display()) }
    }
    /// Standard output was closed by its reader (`| head -1`): stop quietly, exit code 0.
    pub fn quiet() -> Self {
        Self { code: 0, message: String::new() }
    }
    /// An I/O failure: exit code 1.
    pub fn io(context: &str, e: impl std::fmt::Display) -> Self {
        Self { code: 1, message: format!("{context}: {e}") }
    }
}

impl From<springbench_core::Error> for Failure {
    fn from(e: springbench_core::Error) -> Self {
        Failure::input(e)
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => commands::run::main(args),
        Command::Equilibrium(args) => commands::equilibrium::main(args),
        Command::Scene(args) => commands::scene::main(args),
        Command::Methods(args) => commands::methods::main(args),
        Command::Sweep(args) => commands::sweep::main(args),
        Command::Advise(args) => commands::advise::main(args),
        Command::Chart(args) => commands::chart::main(args),
        Command::Report(args) => commands::report::main(args),
        Command::Stability(args) => commands::stability::main(args),
        Command::Animate(args) => commands::animate::main(args),
        Command::Convergence(args) => commands::convergence::main(args),
        Command::Suite(args) => commands::suite::main(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) if f.message.is_empty() => ExitCode::from(f.code),
        Err(f) => {
            eprintln!("springbench: error: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}
