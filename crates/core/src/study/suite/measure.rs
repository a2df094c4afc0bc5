//! Running the suite: each scene built and analysed once, then every (method, budget)
//! measured on it ([`run_suite`]), and the cost of reaching an accuracy target
//! ([`cheapest_reaching`]).

use std::time::Instant;

use rayon::prelude::*;

use crate::error::Error;
use crate::method::MethodOptions;
use crate::model::scene::{AnyScene, Scene};
use crate::physics::modal::{Solver, modal_analysis};
use crate::physics::spectrum::max_angular_frequency;
use crate::run::custom::Methods;
use crate::run::fixed_point::static_fixed_point;
use crate::run::metrics::{modal_decay, shape_error};
use crate::run::{Limits, OutcomeKind, RunOptions, run, run_probed};
use crate::study::stability::critical_time_step;

use super::{
    ACCURACY_TARGETS_M, Budget, BudgetResult, Critical, Machine, MethodResult, Reach, SCHEMA, SUITE_VERSION,
    SceneResult, SuiteMethod, SuiteResult, SuiteScene, SuiteSettings,
};

/// A scene built and analysed once: what every (method, budget) on it reads.
struct Setup<const D: usize> {
    scene: Scene<D>,
    exact: Vec<crate::model::scene::Vector<D>>,
    mode1: Option<crate::physics::modal::Mode<D>>,
    explicit_limit: f64,
    timed_s: f64,
}

enum AnySetup {
    Planar(Setup<2>),
    Spatial(Setup<3>),
}

fn setup<const D: usize>(
    scene: Scene<D>,
    s: &SuiteScene,
    settings: &SuiteSettings,
) -> Result<(Setup<D>, SceneResult), Error> {
    let start = Instant::now();
    let exact = crate::equilibrium(&scene)?.positions;
    let free_dofs = scene.free_nodes().len() * D;
    let (mode1, damping_note) = if free_dofs > settings.modal_max_dofs {
        (
            None,
            Some(format!(
                "not measured: {free_dofs} free coordinates, above the suite's {} (its damping runs would dominate the \
                 suite's time)",
                settings.modal_max_dofs
            )),
        )
    } else {
        match modal_analysis(&scene, &exact, 1, Solver::Auto) {
            Ok(m) => (m.modes.into_iter().next(), None),
            Err(e) => (None, Some(format!("not measured: modal analysis refused the scene: {e}"))),
        }
    };
    let explicit_limit = 2.0 / max_angular_frequency(&scene, &exact);
    let dt = s.time_step_s;
    let timed = match &mode1 {
        Some(m) => (settings.damping_periods * m.period()).clamp(settings.damping_min_s, settings.damping_max_s),
        None => settings.timed_s,
    };
    // A whole number of steps (at least one), so that the run's length is exactly known.
    let timed_s = (timed / dt).round().max(1.0) * dt;
    let lowest = exact.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
    let result = SceneResult {
        scene: s.clone(),
        dimension: D,
        nodes: scene.len(),
        springs: scene.springs().len(),
        free_dofs,
        exact_lowest_y_m: lowest,
        explicit_limit_dt_s: explicit_limit,
        mode1_period_s: mode1.as_ref().map(|m| m.period()),
        timed_run_s: timed_s,
        damping_note,
        setup_wall_s: start.elapsed().as_secs_f64(),
        methods: Vec::new(),
    };
    Ok((Setup { scene, exact, mode1, explicit_limit, timed_s }, result))
}

fn options_of(methods: &Methods, b: &Budget) -> Result<MethodOptions, Error> {
    let mut o = MethodOptions::new();
    // Through the methods: a registered method with an `iterations` option takes the
    // budget's count as a built-in does (one with a name only has no count to take).
    let name_only = methods.custom(&b.method).is_some_and(|m| m.info().is_none());
    if let Some(n) = b.iterations.filter(|_| !name_only) {
        methods.set_iterations(&b.method, n, &mut o)?;
    }
    Ok(o)
}

/// The accuracy part of one budget: static error and critical time step.
fn accuracy<const D: usize>(
    st: &Setup<D>,
    b: &Budget,
    dt: f64,
    methods: &Methods,
    settings: &SuiteSettings,
) -> BudgetResult {
    let mut r = BudgetResult {
        iterations: b.iterations,
        static_bias_max_m: None,
        static_steps: None,
        static_wall_s: 0.0,
        static_note: None,
        numerical_damping_mode1: None,
        damping_window_mode1: None,
        outcome: None,
        simulated_s: 0.0,
        wall_per_simulated_s: None,
        critical: Critical { critical_dt_s: None, stable_dt_s: None, runs: 0, note: None },
        error: None,
    };
    let options = match options_of(methods, b) {
        Ok(o) => o,
        Err(e) => {
            r.error = Some(e.to_string());
            return r;
        }
    };
    let start = Instant::now();
    match methods.build(&b.method, &st.scene, dt, &options) {
        Err(e) => {
            r.error = Some(e.to_string());
            return r;
        }
        Ok(mut integrator) => {
            match static_fixed_point(
                &st.scene,
                integrator.as_mut(),
                &st.exact,
                settings.static_tolerance,
                settings.static_max_steps,
            ) {
                Ok((x, steps)) => {
                    r.static_bias_max_m = crate::run::metrics::finite(shape_error(&x, &st.exact).0);
                    r.static_steps = Some(steps);
                }
                Err(e) => r.static_note = Some(e.to_string()),
            }
        }
    }
    r.static_wall_s = start.elapsed().as_secs_f64();
    let range = (settings.critical_min_fraction * st.explicit_limit, settings.critical_max_dt);
    r.critical = match critical_time_step(
        &st.scene,
        &b.method,
        &options,
        range,
        settings.critical_steps,
        settings.critical_precision,
        methods,
    ) {
        Ok(c) => Critical {
            critical_dt_s: c.diverged_s.map(|d| (d * c.stable_s).sqrt()),
            stable_dt_s: Some(c.stable_s),
            runs: c.runs,
            note: c.diverged_s.is_none().then(|| format!("stable up to {} s", settings.critical_max_dt)),
        },
        Err(e) => Critical { critical_dt_s: None, stable_dt_s: None, runs: 0, note: Some(e.to_string()) },
    };
    r
}

/// The timed part of one budget: one run of `timed_s` from the initial state, recording
/// the lowest mode's coordinate; its damping fit and its wall time per simulated second.
fn timed<const D: usize>(
    st: &Setup<D>,
    b: &Budget,
    dt: f64,
    methods: &Methods,
    settings: &SuiteSettings,
    r: &mut BudgetResult,
) -> Result<(), Error> {
    if r.error.is_some() {
        return Ok(());
    }
    let options = options_of(methods, b)?;
    let run_options = RunOptions {
        horizon: st.timed_s,
        stop_at_rest: false,
        record_frames: false,
        limits: settings.limits,
        cancel: settings.cancel.clone(),
        ..RunOptions::default()
    };
    // Through the methods: a built-in's check is `RunOptions::check_method`'s, an added
    // method's uses its own estimate.
    methods.check_run(&run_options, &crate::method::Footprint::new(&st.scene), &b.method, dt, &options)?;
    let mut integrator = methods.build(&b.method, &st.scene, dt, &options)?;
    let mut q = Vec::new();
    let result = match &st.mode1 {
        Some(mode) => run_probed(&st.scene, integrator.as_mut(), None, &run_options, &mut |x| {
            q.push(mode.coordinate(&st.scene, x, &st.exact))
        })?,
        None => run(&st.scene, integrator.as_mut(), None, &run_options)?,
    };
    // Short runs are repeated (fresh integrator, same work: runs are deterministic) and
    // the minimum taken: interference only ever adds time.
    let mut wall = result.wall_s;
    let (mut total, mut runs) = (result.wall_s, 1);
    while total < settings.timing_budget_s && runs < 100 {
        let mut again = methods.build(&b.method, &st.scene, dt, &options)?;
        let w = run(&st.scene, again.as_mut(), None, &run_options)?.wall_s;
        wall = wall.min(w);
        total += w;
        runs += 1;
    }
    r.outcome = Some(result.outcome.kind());
    r.simulated_s = result.simulated;
    r.wall_per_simulated_s = (result.simulated > 0.0).then(|| wall / result.simulated);
    if let (true, Some(mode)) = (result.outcome.kind() != OutcomeKind::Diverged, &st.mode1) {
        // The scenes are undamped: the target ζ₁ is 0, so the measured ζ₁ is all numerical.
        let target = crate::physics::modal::target_damping_ratio(&st.scene, mode, &st.exact);
        if let Some(d) = modal_decay(&result.time, &q) {
            r.numerical_damping_mode1 = crate::run::metrics::finite(d.damping_ratio - target);
            r.damping_window_mode1 = Some(d.window);
        }
    }
    Ok(())
}

/// The cheapest budget whose static error is within `target` (m) and whose timed run did
/// not diverge.
pub fn cheapest_reaching(budgets: &[BudgetResult], target: f64) -> Option<Reach> {
    budgets
        .iter()
        .filter(|b| b.outcome.is_some_and(|o| o != OutcomeKind::Diverged))
        .filter_map(|b| {
            let e = b.static_bias_max_m.filter(|&e| e <= target)?;
            Some(Reach {
                iterations: b.iterations,
                wall_per_simulated_s: b.wall_per_simulated_s?,
                static_bias_max_m: e,
            })
        })
        .min_by(|a, b| a.wall_per_simulated_s.total_cmp(&b.wall_per_simulated_s))
}

/// Runs the suite: `scenes` × `methods` (their budgets), measured with `settings`, on
/// `jobs` threads (default all cores) for the accuracy work; `progress(done, total)` after
/// each (scene, method, budget) of each phase. `machine` is recorded as given.
pub fn run_suite(
    scenes: &[SuiteScene],
    suite_methods: &[SuiteMethod],
    method_set: &Methods,
    settings: &SuiteSettings,
    machine: Machine,
    jobs: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SuiteResult, Error> {
    Limits::check_jobs(jobs)?;
    if scenes.is_empty() {
        return Err(Error::parameter("scenes", "[]", "the suite needs at least one scene"));
    }
    if suite_methods.is_empty() {
        return Err(Error::parameter("methods", "[]", "the suite needs at least one method"));
    }
    for m in suite_methods {
        if m.budgets.is_empty() {
            return Err(Error::parameter(&format!("methods.{}", m.label), "[]", "at least one budget is needed"));
        }
        for b in &m.budgets {
            method_set.check(&b.method)?;
            if b.iterations == Some(0) {
                return Err(Error::parameter(&format!("methods.{}.iterations", m.label), 0, "must be >= 1"));
            }
        }
    }
    let start = Instant::now();
    let mut setups = Vec::new();
    let mut results = Vec::new();
    for s in scenes {
        settings.cancel.check("the suite")?;
        let (st, r) = match s.build(&settings.limits)? {
            AnyScene::Planar(sc) => {
                let (st, r) = setup(sc, s, settings)?;
                (AnySetup::Planar(st), r)
            }
            AnyScene::Spatial(sc) => {
                let (st, r) = setup(sc, s, settings)?;
                (AnySetup::Spatial(st), r)
            }
        };
        setups.push(st);
        results.push(r);
    }
    let tasks: Vec<(usize, usize, usize)> = (0..scenes.len())
        .flat_map(|s| {
            suite_methods
                .iter()
                .enumerate()
                .flat_map(move |(m, method)| (0..method.budgets.len()).map(move |b| (s, m, b)))
        })
        .collect();
    let total = 2 * tasks.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        builder = builder.num_threads(j);
    }
    let pool = builder.build().map_err(|e| Error::parameter("jobs", jobs.unwrap_or(0), e.to_string()))?;
    let mut budgets: Vec<BudgetResult> = pool.install(|| {
        tasks
            .par_iter()
            .map(|&(s, m, b)| {
                settings.cancel.check("the suite")?;
                let budget = &suite_methods[m].budgets[b];
                let dt = scenes[s].time_step_s;
                let r = match &setups[s] {
                    AnySetup::Planar(st) => accuracy(st, budget, dt, method_set, settings),
                    AnySetup::Spatial(st) => accuracy(st, budget, dt, method_set, settings),
                };
                progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1, total);
                Ok(r)
            })
            .collect::<Result<Vec<_>, Error>>()
    })?;
    // The timed runs, one at a time.
    for (&(s, m, b), r) in tasks.iter().zip(budgets.iter_mut()) {
        let budget = &suite_methods[m].budgets[b];
        let dt = scenes[s].time_step_s;
        let outcome = match &setups[s] {
            AnySetup::Planar(st) => timed(st, budget, dt, method_set, settings, r),
            AnySetup::Spatial(st) => timed(st, budget, dt, method_set, settings, r),
        };
        match outcome {
            Err(e @ Error::Cancelled { .. }) => return Err(e),
            Err(e) => r.error = Some(e.to_string()),
            Ok(()) => {}
        }
        progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1, total);
    }
    let mut budgets = budgets.into_iter();
    for r in &mut results {
        for m in suite_methods {
            let bs: Vec<BudgetResult> = budgets.by_ref().take(m.budgets.len()).collect();
            r.methods.push(MethodResult {
                method: m.label.clone(),
                peer: m.peer.clone(),
                reach_1mm: cheapest_reaching(&bs, ACCURACY_TARGETS_M[0]),
                reach_0_1mm: cheapest_reaching(&bs, ACCURACY_TARGETS_M[1]),
                budgets: bs,
            });
        }
    }
    Ok(SuiteResult {
        schema: SCHEMA.into(),
        suite_version: SUITE_VERSION.into(),
        settings: settings.clone(),
        machine,
        wall_s: start.elapsed().as_secs_f64(),
        scenes: results,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::suite::suite_scenes;
    use std::sync::Arc;

    use crate::run::custom::{CustomMethod, Method};

    /// XPBD under another name, registered as an outside method with its `iterations` option.
    static REGISTERED: crate::MethodInfo = crate::MethodInfo { name: "registered-xpbd", ..crate::method::xpbd::INFO };

    fn build<const D: usize>(
        scene: &crate::Scene<D>,
        dt: f64,
        options: &MethodOptions,
    ) -> Result<Box<dyn crate::Integrator<D>>, Error> {
        crate::build_integrator("xpbd", scene, dt, options)
    }

    /// A budget's count is set as the option of a built-in and of a registered method, and
    /// left out for a custom method with a name only (it labels what that method does).
    #[test]
    fn a_budgets_count_reaches_built_in_and_registered_methods() {
        let methods = Methods::builtin()
            .register(Method { info: &REGISTERED, build_2d: build::<2>, build_3d: build::<3>, resources: None })
            .unwrap();
        let budget = |method: &str| Budget { iterations: Some(7), method: method.into() };
        let count = |o: MethodOptions| o.get("iterations").cloned();
        let seven = Some(crate::OptionValue::Int(7));
        assert_eq!(count(options_of(&methods, &budget("xpbd")).unwrap()), seven);
        assert_eq!(count(options_of(&methods, &budget("registered-xpbd")).unwrap()), seven);
        let factory2: Arc<crate::run::custom::Factory<2>> =
            Arc::new(|s: &crate::Scene<2>, dt| crate::build_integrator("xpbd", s, dt, &MethodOptions::new()));
        let factory3: Arc<crate::run::custom::Factory<3>> =
            Arc::new(|s: &crate::Scene<3>, dt| crate::build_integrator("xpbd", s, dt, &MethodOptions::new()));
        let named = methods.with(CustomMethod::new("named-only", true, factory2, factory3)).unwrap();
        assert_eq!(count(options_of(&named, &budget("named-only")).unwrap()), None);
    }

    /// The whole suite runs a registered method at each budget's count, as the built-in it
    /// wraps: the same static errors and timed-run outcomes, budget by budget, and the
    /// counts make a difference (they reached the method).
    #[test]
    fn a_registered_method_runs_at_its_budgets_counts() {
        let methods = Methods::builtin()
            .register(Method { info: &REGISTERED, build_2d: build::<2>, build_3d: build::<3>, resources: None })
            .unwrap();
        let scenes: Vec<SuiteScene> = suite_scenes(true).into_iter().filter(|s| s.name == "rope-k1e3").collect();
        let list = [SuiteMethod::registry("xpbd", &[1, 20]), SuiteMethod::registry("registered-xpbd", &[1, 20])];
        let settings = SuiteSettings { timing_budget_s: 0.0, ..SuiteSettings::quick() };
        let r = run_suite(&scenes, &list, &methods, &settings, Machine::default(), Some(2), &|_, _| {}).unwrap();
        let [builtin, registered] = &r.scenes[0].methods[..] else { panic!("two methods: {:?}", r.scenes[0].methods) };
        let bias = |m: &MethodResult| m.budgets.iter().map(|b| b.static_bias_max_m).collect::<Vec<_>>();
        let outcome = |m: &MethodResult| m.budgets.iter().map(|b| (b.iterations, b.outcome)).collect::<Vec<_>>();
        assert!(registered.budgets.iter().all(|b| b.error.is_none()), "{registered:?}");
        assert_eq!(bias(registered), bias(builtin));
        assert_eq!(outcome(registered), outcome(builtin));
        let b = bias(registered);
        assert!(b[0].is_some() && b[0] != b[1], "1 and 20 iterations gave the same static error: {b:?}");
    }
}
