//! A method registered from outside core in one of the study's families is compared in the
//! conclusions as a built-in method of that family is: the families come from the
//! [`Methods`] the conclusions are given, not from the static registry.

use std::collections::BTreeMap;

use springbench_core::conclusions::{Conclusion, Verdict, check_all};
use springbench_core::method::backward_euler;
use springbench_core::sweep::{SweepGrid, SweepRow, sweep};
use springbench_core::{Error, Integrator, Method, MethodInfo, MethodOptions, Methods, Scene};

/// Backward Euler's step under another name and colour: an implicit method with an
/// `iterations` option, in the study (its `study` counts are backward Euler's).
static MY_NEWTON: MethodInfo = MethodInfo {
    name: "my-newton",
    summary: "backward Euler, registered from outside",
    color: [200, 120, 0],
    ..backward_euler::INFO
};

fn build<const D: usize>(scene: &Scene<D>, dt: f64, options: &MethodOptions) -> Result<Box<dyn Integrator<D>>, Error> {
    springbench_core::build_integrator("backward-euler", scene, dt, options)
}

fn registered() -> Methods {
    Methods::builtin()
        .register(Method { info: &MY_NEWTON, build_2d: build::<2>, build_3d: build::<3>, resources: None })
        .unwrap()
}

/// XPBD beside `implicit` (1 and 5 iterations) on the study's rope, two time steps.
fn rows(implicit: &str, methods: &Methods) -> Vec<SweepRow> {
    let grid = SweepGrid {
        methods: vec![implicit.into(), "xpbd".into()],
        iterations: BTreeMap::from([(implicit.to_string(), vec![1, 5]), ("xpbd".to_string(), vec![1, 20])]),
        time_steps: vec![0.01, 0.005],
        stiffnesses: vec![1e3],
        horizon: 4.0,
        reference_window: 1.0,
        ..SweepGrid::default()
    };
    sweep(&grid, None, Some(2), &|_, _| {}, methods).unwrap()
}

/// A check's verdict, agreeing, disagreeing and excluded counts, and its evidence.
type Decided = (Verdict, usize, usize, usize, Vec<String>);

/// Everything a conclusion decides and says, with `from` renamed `to` in its sentences.
fn decided(c: &Conclusion, from: &str, to: &str) -> (Verdict, String, Vec<Decided>) {
    let checks = c
        .checks
        .iter()
        .map(|k| {
            let evidence = k.evidence.iter().map(|e| format!("{:?} {}", e.agrees, e.text.replace(from, to))).collect();
            (k.verdict, k.agree, k.disagree, k.excluded, evidence)
        })
        .collect();
    (c.verdict, c.why.replace(from, to), checks)
}

#[test]
fn a_registered_implicit_method_is_compared_as_backward_euler_is() {
    let methods = registered();
    let builtin = check_all(&rows("backward-euler", &Methods::builtin()), &Methods::builtin());
    let mine_rows = rows("my-newton", &methods);
    let mine = check_all(&mine_rows, &methods);
    // XPBD is compared with the implicit family in conclusions 2 and 5: with backward
    // Euler there, and with the registered method in its place.
    assert!(builtin[1].checks[0].agree + builtin[1].checks[0].disagree > 0, "{:#?}", builtin[1]);
    assert_eq!(builtin.len(), mine.len());
    for (b, m) in builtin.iter().zip(&mine) {
        assert_eq!(decided(b, "", ""), decided(m, "my-newton", "backward-euler"), "conclusion {}", b.number);
    }
    // Without its entry (the built-in methods only) it is in no family: XPBD has nothing
    // implicit to be compared with.
    let unrouted = check_all(&mine_rows, &Methods::builtin());
    assert_eq!(unrouted[1].verdict, Verdict::Untested, "{:#?}", unrouted[1]);
    assert_eq!(unrouted[4].checks[0].verdict, Verdict::Untested, "{:#?}", unrouted[4].checks[0]);
    assert_ne!(mine[4].checks[0].verdict, Verdict::Untested, "{:#?}", mine[4].checks[0]);
}
