//! The static fixed-point solver (`fixed_point::solve`): plain iteration and its Anderson
//! acceleration find the same fixed points; methods whose fixed point is the exact
//! equilibrium (computed by the equilibrium solver's Newton minimisation, not by iterating a
//! step) converge to it from a start far from it; failures are reported, not hidden.

mod common;
use common::*;
use springbench::fixed_point::{FixedPointOptions, FixedPointStatus, solve};
use springbench::{AnyScene, Limits, Rope, Scene, equilibrium};

const PLAIN: FixedPointOptions =
    FixedPointOptions { tolerance: 1e-14, max_applications: 200_000, window: 32, plain_budget: f64::INFINITY };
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
        let e = springbench::metrics::static_fixed_point(&scene, it.as_mut(), &exact, 1e-14, 40).unwrap_err();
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
