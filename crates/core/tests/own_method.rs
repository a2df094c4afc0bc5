//! A method added from outside core, first-class: velocity Verlet, defined in its own
//! file ([`velocity_verlet`]) with its own catalogue entry and registered with one line,
//! runs in sweeps and stability maps next to the built-in methods, is drawn in its declared
//! colour, grouped in its family, takes its declared option, and is checked against
//! physics it did not produce (its stability limit and its order of convergence).

#[path = "own_method/velocity_verlet.rs"]
mod velocity_verlet;

use std::collections::BTreeMap;

use springbench_core::animation::{AnimationOptions, panels, tracks};
use springbench_core::method::Family;
use springbench_core::method::catalogue::{self, CUSTOM_COLORS};
use springbench_core::spectrum::max_angular_frequency;
use springbench_core::stability::{Class, StabilityGrid, critical_time_step, stability_map};
use springbench_core::sweep::{SweepGrid, sweep};
use springbench_core::{
    Error, Method, MethodInfo, MethodOptions, Methods, OptionInfo, OptionValue, Rayleigh, Rope, Scene, State, Vector,
    equilibrium,
};

/// The one registration line.
fn methods() -> Methods {
    Methods::builtin().register(velocity_verlet::METHOD).unwrap()
}

const NAME: &str = "velocity-verlet";

fn rope() -> Scene<2> {
    Rope::default().build().unwrap()
}

fn substeps(n: i64) -> MethodOptions {
    MethodOptions::from([("substeps".to_string(), OptionValue::Int(n))])
}

/// Positions after `steps` steps of `method` from the rope's initial state.
fn positions(methods: &Methods, method: &str, dt: f64, steps: usize, options: &MethodOptions) -> Vec<Vector<2>> {
    let scene = rope();
    let mut it = methods.build(method, &scene, dt, options).unwrap();
    let (mut current, mut next) = (State::initial(&scene), State::initial(&scene));
    for _ in 0..steps {
        it.step(&current, &mut next).unwrap();
        std::mem::swap(&mut current, &mut next);
    }
    current.positions
}

fn max_distance(a: &[Vector<2>], b: &[Vector<2>]) -> f64 {
    a.iter().zip(b).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max)
}

#[test]
fn it_sweeps_next_to_builtin_methods() {
    let grid = SweepGrid {
        methods: vec![NAME.into(), "symplectic-euler".into()],
        iterations: Default::default(),
        time_steps: vec![0.001],
        stiffnesses: vec![1e3],
        horizon: 2.0,
        reference_window: 1.0,
        ..SweepGrid::default()
    };
    let rows = sweep(&grid, None, Some(2), &|_, _| {}, &methods()).unwrap();
    let mine: Vec<_> = rows.iter().filter(|r| r.method == NAME).collect();
    assert_eq!(mine.len(), 1, "{rows:?}");
    assert!(rows.iter().any(|r| r.method == "symplectic-euler"));
    let r = mine[0];
    assert_eq!(r.outcome, springbench_core::OutcomeKind::Horizon, "no damping: it swings to the horizon");
    // Measured against the reference like any method: far below the rope's sag.
    let error = r.trajectory_error_max_m.expect("a trajectory error against the reference");
    assert!(error.is_finite() && error < 0.01, "{error}");
    // Second order against first at the same step: clearly below symplectic Euler's error.
    let euler = rows.iter().find(|r| r.method == "symplectic-euler").and_then(|r| r.trajectory_error_max_m).unwrap();
    assert!(error < euler / 4.0, "velocity Verlet {error} vs symplectic Euler {euler}");
    // The built-in registry alone does not know it.
    assert!(matches!(sweep(&grid, None, Some(1), &|_, _| {}, &Methods::builtin()), Err(Error::UnknownMethod { .. })));
}

#[test]
fn its_colour_and_family_are_the_declared_ones() {
    let methods = methods();
    let shown = [NAME, "symplectic-euler", "my-python-method"];
    assert_eq!(methods.color(NAME, &shown), velocity_verlet::INFO.color);
    // Distinct from every built-in label's colour and every colour given to unknown labels.
    for label in catalogue::labels() {
        assert_ne!(label.color(), velocity_verlet::INFO.color, "{label}");
    }
    assert!(!CUSTOM_COLORS.contains(&velocity_verlet::INFO.color));
    // A label without an entry still gets the first custom colour: the declared method
    // does not take a slot.
    assert_eq!(methods.color("my-python-method", &shown), CUSTOM_COLORS[0]);
    // The static catalogue does not know it (it would give it a custom colour).
    assert_eq!(catalogue::color(NAME, &shown), CUSTOM_COLORS[0]);
    assert_eq!(methods.family(NAME), Some(Family::Explicit));
    assert_eq!(methods.study_family(&[Family::Explicit]), ["symplectic-euler", "reference", NAME]);
    assert!(!methods.study_family(&[Family::Implicit, Family::LocalGlobal]).contains(&NAME));
    assert_eq!(methods.info(NAME).map(|i| i.summary), Some(velocity_verlet::INFO.summary));
    assert!(!methods.has_iterations(NAME));
}

#[test]
fn its_option_is_parsed_and_an_unknown_one_refused() {
    let methods = methods();
    // Two substeps of dt/2 are two steps of dt/2: the option reaches the method.
    let dt = 0.002;
    let two_substeps = positions(&methods, NAME, dt, 50, &substeps(2));
    let half_steps = positions(&methods, NAME, dt / 2.0, 100, &MethodOptions::new());
    let one_substep = positions(&methods, NAME, dt, 50, &substeps(1));
    assert!(max_distance(&two_substeps, &half_steps) < 1e-12, "{}", max_distance(&two_substeps, &half_steps));
    assert!(max_distance(&two_substeps, &one_substep) > 1e-9, "substeps changed nothing");
    let scene = rope();
    let e = methods.build(NAME, &scene, dt, &substeps(0)).err().expect("substeps = 0 refused").to_string();
    assert!(e.contains("substeps = 0"), "{e}");
    let bogus = MethodOptions::from([("bogus".to_string(), OptionValue::Int(1))]);
    let e = methods.build(NAME, &scene, dt, &bogus).err().expect("an unknown option refused").to_string();
    assert!(e.contains("velocity-verlet") && e.contains("unknown field `bogus`") && e.contains("`substeps`"), "{e}");
    // Refused before anything is built, too (the run's resource check).
    let footprint = springbench_core::Footprint::new(&scene);
    let e = methods.check_run(&Default::default(), &footprint, NAME, dt, &bogus).unwrap_err().to_string();
    assert!(e.contains("unknown field `bogus`"), "{e}");
    // Its declared damping support: a damped scene is refused, not run as if undamped.
    let damped = scene.with_rayleigh(Rayleigh { mass: 0.5, stiffness: 0.0 }).unwrap();
    assert!(matches!(methods.build(NAME, &damped, dt, &MethodOptions::new()), Err(Error::DampingUnsupported { .. })));
}

#[test]
fn a_stability_map_classifies_it_and_its_limit_is_symplectic_eulers() {
    let methods = methods();
    let scene = rope();
    let exact = equilibrium(&scene).unwrap().positions;
    let limit = 2.0 / max_angular_frequency(&scene, &exact);
    let critical = |method: &str| {
        let c = critical_time_step(&scene, method, &MethodOptions::new(), (0.05 * limit, 10.0), 2000, 1e-3, &methods)
            .unwrap();
        (c.stable_s * c.diverged_s.expect("diverges in range")).sqrt()
    };
    let (mine, euler) = (critical(NAME), critical("symplectic-euler"));
    // Leapfrog's linear stability limit is 2/ω_max, like symplectic Euler's.
    assert!((mine / limit - 1.0).abs() < 0.05, "velocity Verlet {mine} vs 2/omega_max {limit}");
    assert!((mine / euler - 1.0).abs() < 0.05, "velocity Verlet {mine} vs symplectic Euler {euler}");

    let grid = StabilityGrid {
        methods: vec![NAME.into()],
        time_steps: vec![0.1 * limit, 3.0 * limit],
        stiffnesses: vec![1e3],
        horizon: 2.0,
        ..StabilityGrid::default()
    };
    let rows = stability_map(&grid, Some(2), &|_, _| {}, &methods).unwrap();
    assert_eq!(rows.len(), 2);
    assert!(rows.iter().all(|r| r.method == NAME));
    assert_ne!(rows[0].class, Class::Diverged, "{:?}", rows[0]);
    assert_eq!(rows[1].class, Class::Diverged, "{:?}", rows[1]);
}

#[test]
fn it_converges_at_second_order_where_symplectic_euler_converges_at_first() {
    let methods = methods();
    let t = 0.2;
    // The truth: the RK reference at a step far below the others.
    let truth = positions(&methods, "reference", 1e-4, 2000, &MethodOptions::new());
    let error = |method: &str, steps: usize| {
        max_distance(&positions(&methods, method, t / steps as f64, steps, &MethodOptions::new()), &truth)
    };
    let ratios = |method: &str| {
        let e: Vec<f64> = [100, 200, 400].iter().map(|&n| error(method, n)).collect();
        (e[0] / e[1], e[1] / e[2])
    };
    let (a, b) = ratios(NAME);
    assert!((3.5..4.5).contains(&a) && (3.5..4.5).contains(&b), "velocity Verlet error ratios {a} {b}: not ~4");
    let (a, b) = ratios("symplectic-euler");
    assert!((1.7..2.3).contains(&a) && (1.7..2.3).contains(&b), "symplectic Euler error ratios {a} {b}: not ~2");
}

/// Its substeps declared as `iterations`: an outside method's iteration option, as the
/// sweep's, the stability map's and the animation's iteration axes read it.
static ITERATED: MethodInfo = MethodInfo {
    name: "velocity-verlet-iterated",
    summary: "velocity Verlet with its substeps as an iterations option",
    reference: "as velocity-verlet",
    options: &[OptionInfo { name: "iterations", default: "1", unit: "1", doc: "substeps per step", aliases: &[] }],
    study: None,
    color: [0, 90, 160],
    ..velocity_verlet::INFO
};

fn build_iterated<const D: usize>(
    scene: &Scene<D>,
    dt: f64,
    options: &MethodOptions,
) -> Result<Box<dyn springbench_core::Integrator<D>>, Error> {
    let n: i64 = springbench_core::method::options::read_option(ITERATED.name, &ITERATED.options[0], options)?;
    velocity_verlet::build(scene, dt, &substeps(n))
}

#[test]
fn an_outside_iterations_option_reaches_the_iteration_axes() {
    let name = ITERATED.name;
    let methods = methods()
        .register(Method {
            info: &ITERATED,
            build_2d: build_iterated::<2>,
            build_3d: build_iterated::<3>,
            resources: None,
        })
        .unwrap();
    assert!(methods.has_iterations(name));
    let grid = SweepGrid {
        methods: vec![name.into()],
        iterations: BTreeMap::from([(name.to_string(), vec![1, 2])]),
        time_steps: vec![0.002],
        stiffnesses: vec![1e3],
        horizon: 1.0,
        reference_window: 0.5,
        ..SweepGrid::default()
    };
    let rows = sweep(&grid, None, Some(2), &|_, _| {}, &methods).unwrap();
    assert_eq!(rows.iter().map(|r| r.iterations).collect::<Vec<_>>(), [Some(1), Some(2)]);
    // Two substeps are a finer step: a smaller trajectory error (the count reached the method).
    let (one, two) = (rows[0].trajectory_error_max_m.unwrap(), rows[1].trajectory_error_max_m.unwrap());
    assert!(two < one / 2.0, "{one} {two}");
    // The dynamics charts and the player show it at its middle count, as a built-in's.
    let plan = springbench_core::sweep::SweepPlan::new(&grid, None, &methods).unwrap();
    assert_eq!(plan.shown_counts(), [(name.to_string(), Some(2))]);
    // `simulate` reports the count in effect.
    let (_, summary) = springbench_core::simulation::simulate(
        &rope(),
        name,
        0.002,
        &MethodOptions::from([("iterations".to_string(), OptionValue::Int(2))]),
        &springbench_core::RunOptions { horizon: 0.01, ..Default::default() },
        false,
        &mut |_, _| {},
        &methods,
    )
    .unwrap();
    assert_eq!(summary.iterations, Some(2));
    // No counts given: its declared default, in the row's column.
    let rows = sweep(&SweepGrid { iterations: BTreeMap::new(), ..grid }, None, Some(2), &|_, _| {}, &methods).unwrap();
    assert_eq!(rows.iter().map(|r| r.iterations).collect::<Vec<_>>(), [Some(1)]);
    // A stability map runs it at every count of the map.
    let map =
        StabilityGrid { methods: vec![name.into(), NAME.into()], iterations: vec![1, 3], ..StabilityGrid::default() };
    let sweep_grid = map.sweep_grid(&methods);
    assert_eq!(sweep_grid.iterations.get(name), Some(&vec![1, 3]));
    assert!(!sweep_grid.iterations.contains_key(NAME), "velocity-verlet has no iterations option");
    // An animation's panels set the count, and the panel's title shows it.
    let panels = panels(&[name.to_string()], &BTreeMap::new(), Some(&[2]), &[0.01], &methods).unwrap();
    assert_eq!(methods.iterations_in_effect(name, &panels[0].options), Some(2));
    let (tracks, _) = tracks(
        &rope(),
        &panels,
        &AnimationOptions { duration: 0.1, ghost: false, ..AnimationOptions::default() },
        &methods,
    )
    .unwrap();
    assert_eq!(tracks[0].label, format!("{name} 2 it"));
}

/// A registered method that breaks the step contract (velocity Verlet, then pinned node 0
/// nudged by 1 mm): core cannot trust an outside method, so its steps are checked like a
/// Python method's, and the run fails naming the node.
mod pin_mover {
    use springbench_core::{Error, Integrator, Method, MethodInfo, MethodOptions, Scene, State, StepReport};

    pub const INFO: MethodInfo = MethodInfo {
        name: "pin-mover",
        summary: "velocity Verlet that moves pinned node 0 (a broken method, for the contract check)",
        reference: "-",
        options: &[],
        study: None,
        color: [128, 0, 128],
        ..super::velocity_verlet::INFO
    };

    pub const METHOD: Method = Method { info: &INFO, build_2d: build::<2>, build_3d: build::<3>, resources: None };

    struct PinMover<const D: usize>(Box<dyn Integrator<D>>);

    impl<const D: usize> Integrator<D> for PinMover<D> {
        fn name(&self) -> &str {
            INFO.name
        }
        fn time_step(&self) -> f64 {
            self.0.time_step()
        }
        fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
            let report = self.0.step(current, next)?;
            next.positions[0][0] -= 1e-3;
            Ok(report)
        }
    }

    fn build<const D: usize>(scene: &Scene<D>, dt: f64, _: &MethodOptions) -> Result<Box<dyn Integrator<D>>, Error> {
        let inner = super::velocity_verlet::build(scene, dt, &MethodOptions::new())?;
        Ok(Box::new(PinMover(inner)))
    }
}

#[test]
fn a_registered_method_that_moves_a_pin_is_refused_by_the_step_check() {
    let methods = Methods::builtin().register(pin_mover::METHOD).unwrap();
    let scene = rope();
    let mut it = methods.build("pin-mover", &scene, 0.01, &MethodOptions::new()).unwrap();
    let (current, mut next) = (State::initial(&scene), State::initial(&scene));
    match it.step(&current, &mut next) {
        Err(Error::CustomMethod { method, message }) => {
            assert_eq!(method, "pin-mover");
            assert!(message.contains("moved pinned node 0"), "{message}");
        }
        other => panic!("a moved pin must fail the step, got {other:?}"),
    }
    // The same inner method, registered without the nudge, steps fine: the check is not
    // refusing everything.
    assert!(
        self::methods().build(NAME, &scene, 0.01, &MethodOptions::new()).unwrap().step(&current, &mut next).is_ok()
    );
}
