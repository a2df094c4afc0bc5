//! What `springbench run` does in one call: build, run, summarise against the exact
//! equilibrium. Separate from [`crate::run`](mod@crate::run) (the loop) and [`crate::metrics`] (the
//! summary), which it joins.

use crate::error::Error;
// Moved to the physics layer (the equilibrium solver checks it); the old path still resolves.
use crate::model::scene::Scene;
pub use crate::physics::equilibrium::check_equilibrium_memory;
use crate::run::custom::Methods;
use crate::run::metrics::RunSummary;
use crate::run::{RunOptions, RunResult, run_observed};

/// Build `method` (a built-in or added method of `methods`) for `scene` and `dt`, run it
/// from the initial state (calling `progress(steps, max steps)` now and then), and, if
/// `compare` is set, summarise it against the exact equilibrium. A scene whose
/// equilibrium cannot be found (none exists when nothing is pinned) still runs: its error
/// columns are empty and `equilibrium_error` says why; without `compare` it says the
/// comparison was skipped.
#[allow(clippy::too_many_arguments)] // a run's independent inputs
pub fn simulate<const D: usize>(
    scene: &Scene<D>,
    method: &str,
    time_step: f64,
    options: &crate::MethodOptions,
    run_options: &RunOptions,
    compare: bool,
    progress: &mut dyn FnMut(usize, usize),
    methods: &Methods,
) -> Result<(RunResult<D>, RunSummary), Error> {
    let footprint = crate::method::Footprint::new(scene);
    methods.check_run(run_options, &footprint, method, time_step, options)?;
    if compare {
        check_equilibrium_memory(&footprint, &run_options.limits)?;
    }
    let mut integrator = methods.build(method, scene, time_step, options)?;
    let iterations = methods.iterations_in_effect(method, options);
    run_integrator(scene, integrator.as_mut(), iterations, run_options, compare, progress)
}

/// [`simulate`] with an integrator already built (e.g. a [`crate::run::custom::CustomMethod`]'s),
/// `iterations` the count it was configured with (`None` for methods without).
pub fn simulate_integrator<const D: usize>(
    scene: &Scene<D>,
    integrator: &mut dyn crate::Integrator<D>,
    iterations: Option<usize>,
    run_options: &RunOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(RunResult<D>, RunSummary), Error> {
    run_integrator(scene, integrator, iterations, run_options, true, progress)
}

fn run_integrator<const D: usize>(
    scene: &Scene<D>,
    integrator: &mut dyn crate::Integrator<D>,
    iterations: Option<usize>,
    run_options: &RunOptions,
    compare: bool,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(RunResult<D>, RunSummary), Error> {
    let result = run_observed(scene, integrator, None, run_options, progress)?;
    if !compare {
        let skipped = Some("not computed: skipped on request".to_string());
        let summary = RunSummary { equilibrium_error: skipped, ..RunSummary::new(&result, iterations, None) };
        return Ok((result, summary));
    }
    let within = crate::EquilibriumOptions { limits: run_options.limits, ..Default::default() };
    let summary = match crate::physics::equilibrium::equilibrium_cancellable(scene, &within, &run_options.cancel) {
        Err(e @ Error::Cancelled { .. }) => return Err(e),
        Ok(exact) => RunSummary::new(&result, iterations, Some(&exact.positions)),
        Err(e) => RunSummary { equilibrium_error: Some(e.to_string()), ..RunSummary::new(&result, iterations, None) },
    };
    Ok((result, summary))
}
