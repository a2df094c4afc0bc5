//! The contract every registered method keeps: documented defaults are the defaults,
//! unknown options are refused by name, pinned nodes never move, a 3-D rope with z = 0
//! gives the 2-D numbers, and the symmetric rope stays symmetric (except for the
//! Gauss–Seidel sweeps of PBD and XPBD, whose fixed spring order breaks the mirror).

mod common;
use common::*;
use springbench::method::catalogue::accelerated_labels;
use springbench::{Error, OptionValue, Rope, Scene, State, build_integrator, methods};

fn rope2() -> Scene<2> {
    Rope::default().build().unwrap()
}

#[test]
fn documented_defaults_are_the_defaults() {
    let scene = rope2();
    for m in methods() {
        let plain = advance(integrator(m.name, &scene, 0.01, &options(&[])).as_mut(), &State::initial(&scene), 20);
        let explicit: Vec<(&str, OptionValue)> =
            m.options.iter().map(|o| (o.name, OptionValue::parse(o.default))).collect();
        let with = advance(integrator(m.name, &scene, 0.01, &options(&explicit)).as_mut(), &State::initial(&scene), 20);
        assert_eq!(plain, with, "{}: documented defaults differ from the built-in ones", m.name);
    }
}

#[test]
fn unknown_options_and_bad_time_steps_are_refused() {
    let scene = rope2();
    for m in methods() {
        match build_integrator(m.name, &scene, 0.01, &options(&[("bogus_option", OptionValue::Int(1))])) {
            Err(Error::MethodOption { method, message }) => {
                assert_eq!(method, m.name);
                assert!(message.contains("bogus_option"), "{}: {message}", m.name);
            }
            Err(e) => panic!("{}: wrong error {e}", m.name),
            Ok(_) => panic!("{}: accepted an unknown option", m.name),
        }
        for dt in [0.0, -0.01, f64::NAN, f64::INFINITY] {
            assert!(
                matches!(build_integrator(m.name, &scene, dt, &options(&[])), Err(Error::Parameter { .. })),
                "{} dt={dt}",
                m.name
            );
        }
    }
    assert!(matches!(build_integrator("nope", &scene, 0.01, &options(&[])), Err(Error::UnknownMethod { .. })));
}

#[test]
fn pinned_nodes_never_move() {
    let scene = rope2();
    for m in methods() {
        let mut it = integrator(m.name, &scene, 0.01, &options(&[]));
        let end = advance(it.as_mut(), &State::initial(&scene), 100);
        for n in [0, 9] {
            assert_eq!(end.positions[n], scene.nodes()[n].position, "{}: pinned node {n} moved", m.name);
            assert_eq!(end.velocities[n].norm(), 0.0, "{}: pinned node {n} has a velocity", m.name);
        }
    }
}

#[test]
fn three_d_rope_with_zero_z_gives_the_two_d_numbers() {
    let (s2, s3): (Scene<2>, Scene<3>) = (rope2(), Rope::default().build().unwrap());
    for m in methods() {
        let a = advance(integrator(m.name, &s2, 0.01, &options(&[])).as_mut(), &State::initial(&s2), 100);
        let b = advance(integrator(m.name, &s3, 0.01, &options(&[])).as_mut(), &State::initial(&s3), 100);
        for (p, q) in a.positions.iter().zip(&b.positions) {
            assert!(q[2] == 0.0, "{}: z became {}", m.name, q[2]);
            assert!((p[0] - q[0]).abs() <= 1e-12 && (p[1] - q[1]).abs() <= 1e-12, "{}: {p:?} vs {q:?}", m.name);
        }
    }
}

#[test]
fn symmetric_rope_stays_symmetric() {
    let scene = rope2();
    for m in methods() {
        let end = advance(integrator(m.name, &scene, 0.01, &options(&[])).as_mut(), &State::initial(&scene), 100);
        let asymmetry = (0..10)
            .map(|i| {
                let (p, q) = (end.positions[i], end.positions[9 - i]);
                (p[0] + q[0] - 1.0).abs().max((p[1] - q[1]).abs())
            })
            .fold(0.0, f64::max);
        if m.name == "pbd" || m.name == "xpbd" {
            eprintln!("{}: mirror asymmetry after 1 s at dt = 0.01: {asymmetry:.3e} m (Gauss-Seidel order)", m.name);
            assert!(asymmetry > 1e-9, "{}: the sweep order should show", m.name);
        } else if m.name == "vbd" {
            // Gauss–Seidel too, colour by colour: mirror nodes sit in different colours, but
            // 20 sweeps converge each step to ~1e-12 m of the implicit step, so the order
            // shows only at that level (1.7e-12 m measured).
            eprintln!("vbd: mirror asymmetry after 1 s at dt = 0.01: {asymmetry:.3e} m (colour order)");
            assert!(asymmetry <= 1e-10, "vbd: asymmetry {asymmetry:.3e} m");
        } else {
            assert!(asymmetry <= 1e-12, "{}: asymmetry {asymmetry:.3e} m", m.name);
        }
    }
}

#[test]
fn accelerated_variants_keep_the_contract() {
    let (s2, s3): (Scene<2>, Scene<3>) = (rope2(), Rope::default().build().unwrap());
    let labels: Vec<String> = accelerated_labels().map(|l| l.to_string()).collect();
    assert!(labels.len() >= 5, "the catalogue lost accelerated variants: {labels:?}");
    for label in &labels {
        let label = label.as_str();
        let a = advance(integrator(label, &s2, 0.01, &options(&[])).as_mut(), &State::initial(&s2), 100);
        let b = advance(integrator(label, &s3, 0.01, &options(&[])).as_mut(), &State::initial(&s3), 100);
        for n in [0, 9] {
            assert_eq!(a.positions[n], s2.nodes()[n].position, "{label}: pinned node {n} moved");
            assert_eq!(a.velocities[n].norm(), 0.0, "{label}: pinned node {n} has a velocity");
        }
        for (p, q) in a.positions.iter().zip(&b.positions) {
            assert!(q[2] == 0.0, "{label}: z became {}", q[2]);
            assert!((p[0] - q[0]).abs() <= 1e-12 && (p[1] - q[1]).abs() <= 1e-12, "{label}: {p:?} vs {q:?}");
        }
        let asymmetry = (0..10)
            .map(|i| {
                let (p, q) = (a.positions[i], a.positions[9 - i]);
                (p[0] + q[0] - 1.0).abs().max((p[1] - q[1]).abs())
            })
            .fold(0.0, f64::max);
        eprintln!("{label}: mirror asymmetry after 1 s at dt = 0.01: {asymmetry:.3e} m");
        assert!(asymmetry <= 1e-10, "{label}: asymmetry {asymmetry:.3e} m");
    }
}
