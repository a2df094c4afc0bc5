//! The static fixed-point solver (`fixed_point::solve`): plain iteration and its Anderson
//! acceleration find the same fixed points; methods whose fixed point is the exact
//! equilibrium (computed by the equilibrium solver's Newton minimisation, not by iterating a
//! step) converge to it from a start far from it; failures are reported, not hidden.

mod common;
use common::*;
use springbench::fixed_point::{FLOOR_RATIO, FixedPointOptions, FixedPointStatus, solve};
use springbench::{AnyScene, Error, Integrator, Limits, Rope, Scene, State, StepReport, Vector, equilibrium};

/// The absolute tolerance only (no relative one), plain iteration throughout.
const PLAIN: FixedPointOptions = FixedPointOptions {
    tolerance: 1e-14,
    relative_tolerance: 0.0,
    max_applications: 200_000,
    window: 32,
    plain_budget: f64::INFINITY,
};
const ANDERSON: FixedPointOptions = FixedPointOptions { plain_budget: 0.0, ..PLAIN };

fn rope(k: f64) -> Scene<2> {
    Rope { stiffness: k, ..Rope::default() }.build().unwrap()
}

#[test]
fn implicit_methods_converge_to_the_exact_equilibrium_from_the_straight_start() {
    // From the straight rope (0.2–0.4 m from the equilibrium), not from the equilibrium:
    // the solver has to iterate; Anderson is forced (plain budget 0).
    for k in [1e3, 1e6] {
        let scene = rope(k);
        let exact = equilibrium(&scene).unwrap().positions;
        let start = scene.initial_positions();
        for (method, n) in [("backward-euler", 5), ("implicit-midpoint", 20), ("bdf2", 20)] {
            // (At dt = 0.001 the map contracts at ρ ≈ 1/(1 + dt²ω₁²) ≈ 0.9998 at k = 1e3, so a
            // 1e-14 m residual leaves ~1e-10 m: the tolerance, not the solver, limits it.)
            for dt in [0.1, 0.01] {
                let mut it = integrator(method, &scene, dt, &iterations(n, &[]));
                let fp = solve(&scene, it.as_mut(), &start, &ANDERSON).unwrap();
                assert!(fp.status.converged(), "{method} k {k} dt {dt}: {fp:?}");
                assert!(fp.residual_m <= 1e-14, "{method}: residual {}", fp.residual_m);
                let d = max_distance(&fp.positions, &exact);
                eprintln!(
                    "{method} k {k:e} dt {dt}: {} ({} applications), {d:.1e} m from the exact equilibrium",
                    fp.status.label(),
                    fp.applications
                );
                // Newton stops at a force imbalance of 1e-9 N (its default tolerance), so every
                // shape within 1e-9 N of balance is a fixed point of the step: a band of width
                // ~1e-9 N / (m·ω₁²) ≈ 5e-11 m at k = 1e3 (ω₁ = 14.5 rad/s). Which point of it
                // the solve lands on depends on its path (Anderson m = 32 reaches 3.7e-11 m at
                // dt = 0.01; m = 8 happened to land closer), so the bound is the band's, 1e-10 m.
                assert!(d <= 1e-10, "{method} k {k} dt {dt}: {d} m from the exact equilibrium");
            }
        }
    }
}

#[test]
fn anderson_and_plain_iteration_agree_on_the_rope_at_both_stiffnesses() {
    for k in [1e3, 1e6] {
        let scene = rope(k);
        let exact = equilibrium(&scene).unwrap().positions;
        for (method, n) in [("pbd", 20), ("xpbd", 20), ("fast-mass-spring", 30), ("admm-pd", 20), ("vbd", 20)] {
            for dt in [0.01, 0.001] {
                let run = |o: &FixedPointOptions| {
                    let mut it = integrator(method, &scene, dt, &iterations(n, &[]));
                    solve(&scene, it.as_mut(), &exact, o).unwrap()
                };
                let (p, a) = (run(&PLAIN), run(&ANDERSON));
                assert_eq!(p.status, FixedPointStatus::Plain, "{method} k {k} dt {dt}: {p:?}");
                let d = max_distance(&p.positions, &a.positions);
                let rho = p.contraction.unwrap_or(0.0);
                // Plain iteration stops at a change ≤ tol, so it is within tol·ρ/(1 − ρ) of the
                // fixed point (Anderson's answer is as close); both bounds, with a margin.
                let bound = 4.0 * 1e-14 / (1.0 - rho).max(1e-6) + 1e-13;
                eprintln!(
                    "{method} {n} k {k:e} dt {dt}: plain {} applications, {} {} (ρ̂ {rho:.5}), differ by {d:.1e} m (bound {bound:.1e})",
                    p.applications,
                    a.status.label(),
                    a.applications,
                );
                assert!(a.status.converged(), "{method} k {k} dt {dt}: {a:?}");
                assert!(d <= bound, "{method} k {k} dt {dt}: {d} m apart, bound {bound}");
                if p.applications > 500 {
                    assert_eq!(a.status, FixedPointStatus::Anderson);
                    assert!(a.applications < p.applications, "{method}: {} vs {}", a.applications, p.applications);
                }
            }
        }
    }
}

#[test]
fn a_diverging_iteration_is_reported_not_returned() {
    // Symplectic Euler from rest: x ← x + dt²M⁻¹f(x), whose Jacobian I − dt²M⁻¹K has an
    // eigenvalue below −1 once dt·ω_max > √2 (ω_max ≈ 2√(k/m) = 200 rad/s at k = 1e3).
    let scene = rope(1e3);
    let exact = equilibrium(&scene).unwrap().positions;
    let mut it = integrator("symplectic-euler", &scene, 0.1, &springbench::MethodOptions::new());
    let fp = solve(&scene, it.as_mut(), &exact, &FixedPointOptions::default()).unwrap();
    assert_eq!(fp.status, FixedPointStatus::Diverged, "{fp:?}");
    assert!(fp.failure.as_deref().unwrap_or("").contains("diverged"), "{fp:?}");
    assert!(fp.positions.iter().all(|p| p.iter().all(|c| c.is_finite())));
    // Below √2/ω_max it is a contraction and its fixed point is the exact equilibrium.
    let mut it = integrator("symplectic-euler", &scene, 0.001, &springbench::MethodOptions::new());
    let fp = solve(&scene, it.as_mut(), &scene.initial_positions(), &FixedPointOptions::default()).unwrap();
    assert!(fp.status.converged(), "{fp:?}");
    assert!(max_distance(&fp.positions, &exact) < 1e-9, "{}", max_distance(&fp.positions, &exact));
}

#[test]
fn a_budget_too_small_is_reported_with_its_residual() {
    let scene = rope(1e3);
    let exact = equilibrium(&scene).unwrap().positions;
    for budget in [0.0, f64::INFINITY] {
        let mut it = integrator("pbd", &scene, 0.001, &iterations(1, &[]));
        let o = FixedPointOptions { max_applications: 40, plain_budget: budget, ..Default::default() };
        let fp = solve(&scene, it.as_mut(), &exact, &o).unwrap();
        assert_eq!(fp.status, FixedPointStatus::NotConverged, "{fp:?}");
        assert_eq!(fp.applications, 40);
        assert!(fp.residual_m > 1e-14 && fp.residual_m.is_finite(), "{}", fp.residual_m);
        assert!(fp.failure.as_deref().unwrap_or("").contains("not converged"), "{fp:?}");
        // The metrics wrapper turns it into an error naming the budget.
        let mut it = integrator("pbd", &scene, 0.001, &iterations(1, &[]));
        let e = springbench::fixed_point::static_fixed_point(&scene, it.as_mut(), &exact, 1e-14, 40).unwrap_err();
        assert!(e.to_string().contains("40"), "{e}");
    }
}

#[test]
fn bad_options_are_refused_naming_the_field() {
    let scene = rope(1e3);
    let exact = equilibrium(&scene).unwrap().positions;
    for (o, field) in [
        (FixedPointOptions { tolerance: 0.0, ..Default::default() }, "tolerance"),
        (FixedPointOptions { max_applications: 0, ..Default::default() }, "max_applications"),
        (FixedPointOptions { window: 0, ..Default::default() }, "window"),
        (FixedPointOptions { relative_tolerance: -1e-9, ..Default::default() }, "relative_tolerance"),
        (FixedPointOptions { relative_tolerance: f64::NAN, ..Default::default() }, "relative_tolerance"),
        (FixedPointOptions { plain_budget: f64::NAN, ..Default::default() }, "plain_budget"),
    ] {
        let mut it = integrator("pbd", &scene, 0.01, &iterations(1, &[]));
        let e = solve(&scene, it.as_mut(), &exact, &o).unwrap_err();
        assert!(e.to_string().contains(field), "{e}");
    }
}

#[test]
fn anderson_matches_plain_iteration_on_a_small_cloth_in_fewer_applications() {
    // A 3-D scene with shear and bend springs (the cloth of issue 19, small enough for plain
    // iteration): the accelerated solve (window 32, updated QR) lands on the plain
    // iteration's fixed point, within the plain stopping bound tol·ρ/(1 − ρ), and needs
    // fewer applications. A broken least-squares update fails the distance or the count.
    let AnyScene::Spatial(scene) =
        springbench::spec::build_spec("cloth:nx=6,ny=6", Some(1e4), &Limits::default()).unwrap()
    else {
        panic!("the cloth is 3-D")
    };
    let exact = equilibrium(&scene).unwrap().positions;
    for (method, n) in [("fast-mass-spring", 1), ("fast-mass-spring", 10), ("pbd", 5), ("admm-pd", 2)] {
        let run = |o: &FixedPointOptions| {
            let mut it = integrator(method, &scene, 1.0 / 60.0, &iterations(n, &[]));
            solve(&scene, it.as_mut(), &exact, o).unwrap()
        };
        let (p, a) = (run(&PLAIN), run(&ANDERSON));
        assert_eq!(p.status, FixedPointStatus::Plain, "{method} {n}: {p:?}");
        assert_eq!(a.status, FixedPointStatus::Anderson, "{method} {n}: {a:?}");
        let rho = p.contraction.unwrap_or(0.0);
        let bound = 4.0 * 1e-14 / (1.0 - rho).max(1e-6) + 1e-13;
        let d = max_distance(&p.positions, &a.positions);
        eprintln!(
            "cloth 6x6 {method} {n}: plain {} applications (ρ̂ {rho:.5}), anderson {} ({} restarts), {d:.1e} m apart (bound {bound:.1e})",
            p.applications, a.applications, a.restarts
        );
        assert!(d <= bound, "{method} {n}: {d} m apart, bound {bound}");
        assert!(a.applications < p.applications, "{method} {n}: {} vs {}", a.applications, p.applications);
    }
}

fn small_cloth() -> Scene<3> {
    let AnyScene::Spatial(scene) =
        springbench::spec::build_spec("cloth:nx=6,ny=6", Some(1e4), &Limits::default()).unwrap()
    else {
        panic!("the cloth is 3-D")
    };
    scene
}

#[test]
fn the_relative_tolerance_stops_early_within_its_bound() {
    // The default relative tolerance ends Anderson once residual/(1 − ρ̂) is within that
    // fraction of the bias: the point must be that close to the fixed point found by plain
    // iteration to 1e-14 m (within the plain stopping bound too), in fewer applications.
    let scene = small_cloth();
    let exact = equilibrium(&scene).unwrap().positions;
    let rtol = FixedPointOptions::default().relative_tolerance;
    assert!(rtol > 0.0);
    for (method, n) in [("fast-mass-spring", 1), ("fast-mass-spring", 10), ("pbd", 5), ("admm-pd", 2)] {
        let run = |o: &FixedPointOptions| {
            let mut it = integrator(method, &scene, 1.0 / 60.0, &iterations(n, &[]));
            solve(&scene, it.as_mut(), &exact, o).unwrap()
        };
        let (p, strict) = (run(&PLAIN), run(&ANDERSON));
        let relative = run(&FixedPointOptions { relative_tolerance: rtol, ..ANDERSON });
        assert_eq!(relative.status, FixedPointStatus::Anderson, "{method} {n}: {relative:?}");
        let rho = p.contraction.unwrap_or(0.0);
        let plain_bound = 4.0 * 1e-14 / (1.0 - rho).max(1e-6) + 1e-13;
        let bias = max_distance(&p.positions, &exact);
        let bound = relative.error_bound_m.expect("a bound");
        let d = max_distance(&relative.positions, &p.positions);
        eprintln!(
            "cloth 6x6 {method} {n}: strict {} applications, relative {} (residual {:.1e} m, bound {bound:.1e} m), \
             {d:.1e} m from plain, bias {bias:.3e} m",
            strict.applications, relative.applications, relative.residual_m
        );
        assert!(bound <= rtol * bias * (1.0 + 1e-9), "{method} {n}: bound {bound} above {rtol} × {bias}");
        assert!(d <= bound + plain_bound, "{method} {n}: {d} m from plain, bound {bound} + {plain_bound}");
        assert!(relative.applications <= strict.applications, "{method} {n}");
    }
}

#[test]
fn the_floor_bound_holds_against_a_long_plain_iteration_on_a_small_cloth() {
    // An unreachable tolerance (1e-20 m, below any step's round-off) makes every accelerated
    // solve stagnate at its round-off floor: it must end there, at once, as `floor`, and the
    // point it returns must be within its stated error bound of the fixed point that plain
    // iteration to 1e-14 m finds (plus that iteration's own stopping bound).
    let scene = small_cloth();
    let exact = equilibrium(&scene).unwrap().positions;
    let unreachable = FixedPointOptions { tolerance: 1e-20, ..ANDERSON };
    for (method, n) in [("fast-mass-spring", 1), ("fast-mass-spring", 10), ("pbd", 5), ("admm-pd", 2)] {
        let run = |o: &FixedPointOptions| {
            let mut it = integrator(method, &scene, 1.0 / 60.0, &iterations(n, &[]));
            solve(&scene, it.as_mut(), &exact, o).unwrap()
        };
        let (p, strict, floor) = (run(&PLAIN), run(&ANDERSON), run(&unreachable));
        assert_eq!(floor.status, FixedPointStatus::Floor, "{method} {n}: {floor:?}");
        assert!(floor.status.converged());
        let bound = floor.error_bound_m.expect("a floor states its bound");
        let rho = p.contraction.unwrap_or(0.0);
        let plain_bound = 4.0 * 1e-14 / (1.0 - rho).max(1e-6) + 1e-13;
        let bias = max_distance(&p.positions, &exact);
        let d = max_distance(&floor.positions, &p.positions);
        eprintln!(
            "cloth 6x6 {method} {n}: floor after {} applications (strict tolerance: {}), residual {:.1e} m, \
             bound {bound:.1e} m, {d:.1e} m from plain, bias {bias:.3e} m",
            floor.applications, strict.applications, floor.residual_m
        );
        assert!(floor.residual_m > 1e-20 && floor.residual_m < 1e-12, "{method} {n}: {}", floor.residual_m);
        assert!(bound <= FLOOR_RATIO * bias, "{method} {n}: bound {bound}, bias {bias}");
        assert!(d <= bound + plain_bound, "{method} {n}: {d} m from plain, bound {bound} + {plain_bound}");
        // Detected quickly: at most a few stagnation windows past the strict solve.
        assert!(floor.applications <= strict.applications + 64, "{method} {n}: {}", floor.applications);
    }
}

/// Φ(x) = x* + ρ (x − x*) + noise: a contraction with a known fixed point x* whose every
/// application adds a deterministic pseudo-random error of `noise` m per coordinate — a
/// step with a round-off floor at a chosen level.
struct Noisy<const D: usize> {
    target: Vec<Vector<D>>,
    pinned: Vec<bool>,
    rho: f64,
    noise: f64,
    seed: u64,
}

impl<const D: usize> Integrator<D> for Noisy<D> {
    fn name(&self) -> &str {
        "noisy-contraction"
    }
    fn time_step(&self) -> f64 {
        0.01
    }
    fn uses_stiffness(&self) -> bool {
        false
    }
    fn step(&mut self, current: &State<D>, next: &mut State<D>) -> Result<StepReport, Error> {
        for (i, (x, y)) in current.positions.iter().zip(next.positions.iter_mut()).enumerate() {
            if self.pinned[i] {
                *y = *x;
                continue;
            }
            let t = self.target[i];
            *y = t + (x - t) * self.rho;
            for c in y.iter_mut() {
                self.seed = self.seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                *c += self.noise * ((self.seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0);
            }
        }
        next.velocities.iter_mut().for_each(|v| *v = Vector::zeros());
        Ok(StepReport { iterations: 1, residual: f64::NAN, max_violation_m: f64::NAN })
    }
}

#[test]
fn a_floor_is_accepted_only_when_its_error_bound_is_small_against_the_bias() {
    // The fixed point x* is 1e-3 m from the start on every free node. At ρ = 0.9, a floor at
    // noise 1e-13 m gives an error bound ~1e-12 m ≤ 1e-6 × 1e-3 m: accepted as `floor`, and
    // the point is within the bound (plus the noise's own share ε/(1 − ρ), which a noisy
    // map's apparent fixed points differ by) of x*. At 1e-8 m the bound ~1e-7 m is far
    // above 1e-9 m: not converged, reported with its residual, and given up quickly rather
    // than after hundreds of fallback applications.
    let scene = rope(1e3);
    let start = scene.initial_positions();
    let pinned: Vec<bool> = (0..scene.len()).map(|n| scene.is_pinned(n)).collect();
    let target: Vec<Vector<2>> =
        start.iter().zip(&pinned).map(|(x, &p)| if p { *x } else { x + Vector::<2>::new(6e-4, -8e-4) }).collect();
    let rho = 0.9;
    for noise in [1e-13, 1e-8] {
        let mut it = Noisy { target: target.clone(), pinned: pinned.clone(), rho, noise, seed: 3 };
        let options = FixedPointOptions { relative_tolerance: 0.0, ..ANDERSON };
        let fp = solve(&scene, &mut it, &start, &options).unwrap();
        let d = max_distance(&fp.positions, &target);
        eprintln!(
            "noise {noise:e}: {} after {} applications, residual {:.2e} m, bound {:?}, {d:.2e} m from x*",
            fp.status.label(),
            fp.applications,
            fp.residual_m,
            fp.error_bound_m
        );
        if noise < 1e-10 {
            assert_eq!(fp.status, FixedPointStatus::Floor, "{fp:?}");
            let bound = fp.error_bound_m.unwrap();
            assert!(bound <= FLOOR_RATIO * 1e-3, "{bound}");
            assert!(d <= bound + 2.0 * noise / (1.0 - rho), "{d} m from x*, bound {bound}");
        } else {
            assert_eq!(fp.status, FixedPointStatus::NotConverged, "{fp:?}");
            assert!(!fp.status.converged());
            assert!(fp.error_bound_m.is_none());
            assert!(fp.residual_m > noise * 0.1, "{}", fp.residual_m);
            assert!(fp.failure.as_deref().unwrap_or("").contains("stagnated"), "{fp:?}");
            assert!(fp.applications < 400, "gave up after {} applications", fp.applications);
        }
    }
}
