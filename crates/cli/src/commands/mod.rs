//! One module per subcommand.

pub mod advise;
pub mod animate;
pub mod chart;
pub mod convergence;
pub mod equilibrium;
pub mod methods;
pub mod report;
pub mod run;
pub mod scene;
pub mod stability;
pub mod stability_report;
pub mod suite;
pub mod sweep;

use clap::Args;
use springbench_core::{MethodOptions, OptionValue, method_info, set_iterations};

use crate::Failure;

/// The counts `N,N,…` of an `--iterations` flag (`text` is the whole flag value, for the
/// message).
pub fn parse_counts(text: &str, counts: &str) -> Result<Vec<usize>, Failure> {
    counts
        .split(',')
        .map(|c| {
            c.trim()
                .parse::<usize>()
                .map_err(|_| Failure::input(format!("--iterations {text}: `{c}` is not a whole number")))
        })
        .collect()
}

/// Method selection shared by `run` and friends.
#[derive(Args, Debug, Clone)]
pub struct MethodArgs {
    /// Integration method (see `springbench methods`).
    #[arg(long, default_value = "backward-euler")]
    pub method: String,
    /// Iterations per step (Newton, solver or local/global iterations) [default: the method's].
    #[arg(long)]
    pub iterations: Option<usize>,
    /// A method option NAME=VALUE (repeatable), e.g. `--option line_search=true`.
    #[arg(long = "option", value_name = "NAME=VALUE")]
    pub options: Vec<String>,
}

impl MethodArgs {
    /// The registry options these flags describe, checked against the method.
    pub fn options(&self) -> Result<MethodOptions, Failure> {
        let info = method_info(&self.method)?;
        let mut options = MethodOptions::new();
        for text in &self.options {
            let (name, value) =
                text.split_once('=').ok_or_else(|| Failure::input(format!("--option {text}: expected NAME=VALUE")))?;
            options.insert(name.trim().to_string(), OptionValue::parse(value));
        }
        if let Some(n) = self.iterations {
            set_iterations(info.name, n, &mut options)?;
        }
        Ok(options)
    }
}
