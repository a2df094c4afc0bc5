//! Methods supplied at run time (`springbench::custom`): a registry method wrapped as a
//! custom one under another name gives the registry method's rows in sweeps and stability
//! maps (all but the method name and the wall times), the custom method's `uses_stiffness`
//! decides the divergence bound, and names are checked.

use std::sync::Arc;

use springbench::custom::{CustomMethod, Factory, Methods};
use springbench::stability::{StabilityGrid, stability_map};
use springbench::sweep::{SweepGrid, SweepRow, sweep};
use springbench::{Error, Integrator, MethodOptions, Scene, State, StepReport, build_integrator};

/// A registry method under another name: the name is all that differs.
struct Renamed<const D: usize> {
    inner: Box<dyn Integrator<D>>,
    name: String,
    uses_stiffness: bool,
}

impl<const D: usize> Integrator<D> for Renamed<D> {
    fn name(&self) -> &str {
        &self.name
    }
    fn time_step(&self) -> f64 {
        self.inner.time_step()
    }
    fn uses_stiffness(&self) -> bool {
        self.uses_stiffness
    }
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        self.inner.step(current, next)
    }
}

fn factory<const D: usize>(of: &'static str, name: &'static str, uses_stiffness: bool) -> Arc<Factory<D>> {
    Arc::new(move |scene: &Scene<D>, dt: f64| {
        let inner = build_integrator(of, scene, dt, &MethodOptions::new())?;
        Ok(Box::new(Renamed { inner, name: name.to_string(), uses_stiffness }) as Box<dyn Integrator<D>>)
    })
}

fn renamed(of: &'static str, name: &'static str, uses_stiffness: bool) -> CustomMethod {
    CustomMethod::new(
        name,
        uses_stiffness,
        factory::<2>(of, name, uses_stiffness),
        factory::<3>(of, name, uses_stiffness),
    )
}

fn without_wall(mut r: SweepRow) -> SweepRow {
    r.method.clear();
    (r.wall_s, r.wall_per_step_s, r.wall_per_simulated_s) = (0.0, 0.0, 0.0);
    (r.cpu_s, r.cpu_per_simulated_s) = (None, None);
    r
}

#[test]
fn a_wrapped_method_sweeps_like_the_registry_one() {
    let set = Methods::builtin().with(renamed("symplectic-euler", "my-euler", true)).unwrap();
    let grid = SweepGrid {
        methods: vec!["my-euler".into()],
        iterations: Default::default(),
        time_steps: vec![0.01, 0.001],
        stiffnesses: vec![1e3],
        horizon: 2.0,
        reference_window: 1.0,
        ..SweepGrid::default()
    };
    let mine = sweep(&grid, None, Some(2), &|_, _| {}, &set).unwrap();
    let builtin = sweep(
        &SweepGrid { methods: vec!["symplectic-euler".into()], ..grid.clone() },
        None,
        Some(1),
        &|_, _| {},
        &springbench::Methods::builtin(),
    )
    .unwrap();
    assert!(mine.iter().all(|r| r.method == "my-euler"));
    let (mine, builtin): (Vec<_>, Vec<_>) =
        (mine.into_iter().map(without_wall).collect(), builtin.into_iter().map(without_wall).collect());
    assert_eq!(format!("{mine:?}"), format!("{builtin:?}")); // NaN-proof equality
    // The registry alone does not know it.
    assert!(matches!(
        sweep(&grid, None, Some(1), &|_, _| {}, &springbench::Methods::builtin()),
        Err(Error::UnknownMethod { .. })
    ));
}

#[test]
fn a_wrapped_method_maps_like_the_registry_one() {
    let set = Methods::builtin().with(renamed("xpbd", "my-xpbd", true)).unwrap();
    let grid = StabilityGrid {
        methods: vec!["my-xpbd".into()],
        time_steps: vec![1e-2],
        stiffnesses: vec![1e2, 1e6],
        horizon: 2.0,
        ..StabilityGrid::default()
    };
    let mine = stability_map(&grid, Some(2), &|_, _| {}, &set).unwrap();
    // A custom method has no iterations: the registry's xpbd at its default count.
    let builtin = stability_map(
        &StabilityGrid { methods: vec!["xpbd".into()], iterations: vec![20], ..grid },
        Some(1),
        &|_, _| {},
        &springbench::Methods::builtin(),
    )
    .unwrap();
    assert_eq!(mine.len(), builtin.len());
    for (a, b) in mine.iter().zip(&builtin) {
        assert_eq!(
            (a.class, a.outcome, a.static_bias_max_m, a.error_max_m),
            (b.class, b.outcome, b.static_bias_max_m, b.error_max_m)
        );
        assert_eq!((a.method.as_str(), a.iterations), ("my-xpbd", None));
    }
}

#[test]
fn names_are_checked() {
    let clash = Methods::builtin().with(renamed("xpbd", "xpbd", false));
    assert!(matches!(clash, Err(Error::MethodOption { .. })), "{clash:?}");
    let twice = Methods::builtin().with(renamed("xpbd", "a", false)).unwrap().with(renamed("pbd", "a", false));
    assert!(twice.is_err());
    let set = Methods::builtin().with(renamed("xpbd", "a", false)).unwrap();
    let unknown = set.check("b").unwrap_err().to_string();
    assert!(unknown.contains("and the custom a"), "{unknown}");
    let scene: Scene<2> = springbench::Rope::default().build().unwrap();
    let mut options = MethodOptions::new();
    options.insert("iterations".into(), springbench::OptionValue::Int(3));
    assert!(set.build("a", &scene, 0.01, &options).is_err());
    assert!(set.build("a", &scene, 0.01, &MethodOptions::new()).is_ok());
}

/// A custom method that breaks the step contract in one way: `Pin` moves pinned node 0 by
/// 1 mm, `NaN` writes NaN into node 1's velocity; otherwise the registry's symplectic Euler.
#[derive(Clone, Copy)]
enum Breach {
    Pin,
    NaN,
}

struct Breaking<const D: usize> {
    inner: Box<dyn Integrator<D>>,
    breach: Breach,
}

impl<const D: usize> Integrator<D> for Breaking<D> {
    fn name(&self) -> &str {
        "breaking"
    }
    fn time_step(&self) -> f64 {
        self.inner.time_step()
    }
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        let report = self.inner.step(current, next)?;
        match self.breach {
            Breach::Pin => next.positions[0][0] -= 1e-3,
            Breach::NaN => next.velocities[1][0] = f64::NAN,
        }
        Ok(report)
    }
}

fn breaking(breach: Breach, hook: Arc<springbench::custom::ViolationHook>) -> CustomMethod {
    fn make<const D: usize>(breach: Breach) -> Arc<Factory<D>> {
        Arc::new(move |scene: &Scene<D>, dt: f64| {
            let inner = build_integrator("symplectic-euler", scene, dt, &MethodOptions::new())?;
            Ok(Box::new(Breaking { inner, breach }) as Box<dyn Integrator<D>>)
        })
    }
    CustomMethod::new("breaking", true, make::<2>(breach), make::<3>(breach)).on_violation(hook)
}

#[test]
fn core_checks_the_step_contract_of_every_custom_method() {
    use std::sync::Mutex;
    let scene: Scene<2> = springbench::Rope::default().build().unwrap();
    let state = State::initial(&scene);
    for (breach, needle, hooked) in [
        (Breach::Pin, "step() at t = 0.01 s moved pinned node 0: positions[0] = [-0.001, 0.0] (was [0.0, 0.0])", true),
        (Breach::NaN, "step() at t = 0.01 s returned velocities[1] = [NaN, ", false),
    ] {
        let seen: Arc<Mutex<Vec<String>>> = Arc::default();
        let log = seen.clone();
        let hook = Arc::new(move |m: &str| log.lock().unwrap().push(m.to_string()));
        let set = Methods::builtin().with(breaking(breach, hook)).unwrap();
        let mut it = set.build("breaking", &scene, 0.01, &MethodOptions::new()).unwrap();
        let mut next = state.clone();
        match it.step(&state, &mut next) {
            Err(Error::CustomMethod { method, message }) => {
                assert_eq!(method, "breaking");
                assert!(message.contains(needle), "{message}");
            }
            other => panic!("a broken contract must fail the step, got {other:?}"),
        }
        let seen = seen.lock().unwrap();
        assert_eq!(seen.len(), usize::from(hooked), "the hook hears pin violations only: {seen:?}");
    }
    // The same method without a breach steps as the registry's does.
    let set = Methods::builtin().with(renamed("symplectic-euler", "fine", true)).unwrap();
    let mut it = set.build("fine", &scene, 0.01, &MethodOptions::new()).unwrap();
    let mut next = state.clone();
    assert!(it.step(&state, &mut next).is_ok());
}
