//! Arbitrary bytes as a scene file. Every input must load as `Ok` or a clean `Err`;
//! a scene that validates must survive the TOML round trip, and every registered method
//! must build (or refuse cleanly) and take a few steps without panicking and without
//! moving a pinned node.
#![no_main]

use libfuzzer_sys::fuzz_target;
use springbench_core::method::reference;
use springbench_core::{
    AnyScene, Footprint, MethodOptions, OptionValue, RunOptions, Scene, build_integrator, methods, run,
};

/// Larger scenes are skipped so that each input stays fast (the work is per node).
const MAX_ITEMS: usize = 200;
/// A small time step: most methods are stable here on sensible scenes.
const DT: f64 = 1e-3;
/// The reference integrator takes dt·ω̂/accuracy RK4 substeps per step: on scenes with a
/// huge stiffness-to-mass ratio that is astronomically many, so those are skipped.
const MAX_REFERENCE_SUBSTEPS: usize = 2_000;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match AnyScene::from_toml_str(text) {
        Ok(scene) => {
            let back = AnyScene::from_toml_str(&scene.to_toml_string()).expect("a valid scene reloads");
            assert_eq!(back, scene, "the TOML round trip is lossless");
            match &scene {
                AnyScene::Planar(s) => exercise(s),
                AnyScene::Spatial(s) => exercise(s),
            }
        }
        // Formatting the error exercises every Display impl on the way.
        Err(e) => assert!(!e.to_string().is_empty()),
    }
});

fn exercise<const D: usize>(scene: &Scene<D>) {
    if scene.len() > MAX_ITEMS || scene.springs().len() > MAX_ITEMS {
        return;
    }
    // Five steps, every one recorded, so the pin check sees every intermediate state.
    let run_options =
        RunOptions { horizon: 5.0 * DT, stop_at_rest: false, record_every: Some(1), ..Default::default() };
    let defaults = MethodOptions::new();
    // The reference's step-halving check doubles its substeps until two solutions agree,
    // up to 2^24 substeps: on a scene whose forces are discontinuous along the path (a
    // spring starting at zero length) they never agree, and one step takes minutes (the
    // `timeout` input in fuzz/README.md). A tolerance no difference exceeds keeps the
    // check (both solutions are still computed and compared) but stops the doubling.
    let mut reference_options = MethodOptions::new();
    reference_options.insert("halving_tolerance".into(), OptionValue::Float(f64::MAX));
    for info in methods() {
        let mut options = &defaults;
        if info.name == reference::INFO.name {
            // The reference's own work estimate (its internal steps a step, the scheme
            // `auto` picks included): the fuzz run skips scenes it would spend minutes on.
            match reference::resources(&Footprint::new(scene), DT, &reference_options) {
                Ok(r) if r.work_per_step <= MAX_REFERENCE_SUBSTEPS as f64 => options = &reference_options,
                _ => continue,
            }
        }
        let mut integrator = match build_integrator(info.name, scene, DT, options) {
            Ok(i) => i,
            Err(e) => {
                assert!(!e.to_string().is_empty());
                continue;
            }
        };
        let result = match run(scene, integrator.as_mut(), None, &run_options) {
            Ok(r) => r,
            Err(e) => {
                assert!(!e.to_string().is_empty());
                continue;
            }
        };
        let states = result.frames.iter().chain(std::iter::once(&result.final_state.positions));
        for (f, positions) in states.enumerate() {
            assert_eq!(positions.len(), scene.len(), "{}: frame {f} has every node", info.name);
            for (n, node) in scene.nodes().iter().enumerate() {
                if node.pinned {
                    assert_eq!(positions[n], node.position, "{}: pinned node {n} moved (frame {f})", info.name);
                }
            }
        }
        for (n, node) in scene.nodes().iter().enumerate() {
            if node.pinned {
                assert!(
                    result.final_state.velocities[n].iter().all(|&c| c == 0.0),
                    "{}: pinned node {n} has a velocity",
                    info.name
                );
            }
        }
    }
}
