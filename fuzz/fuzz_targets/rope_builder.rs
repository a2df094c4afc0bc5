//! Structured rope parameters (any f64, NaN, infinities and negatives included, any
//! pinned indices) into `Rope::build` in 2-D and 3-D, and the exact equilibrium of every
//! rope that builds: `Ok` or a clean `Err`, never a panic, never a NaN in an `Ok`.
#![no_main]

use arbitrary::Arbitrary;
use libfuzzer_sys::fuzz_target;
use springbench_core::equilibrium::equilibrium_with;
use springbench_core::scene::RopeMass;
use springbench_core::{EquilibriumOptions, Rope, Scene, equilibrium};

/// Ropes up to this many nodes: enough for every code path, small enough to be fast.
const MAX_NODES: u8 = 64;

#[derive(Debug, Arbitrary)]
struct Input {
    nodes: u8,
    length: f64,
    /// The mass, per node or in total.
    mass: f64,
    total_mass: bool,
    stiffness: f64,
    /// Up to 255 may be out of range, which must be an error.
    pinned: Vec<u8>,
    span: Option<f64>,
    gravity: f64,
    gravity_vector: Option<[f64; 3]>,
}

fuzz_target!(|input: Input| {
    let rope = Rope {
        nodes: usize::from(input.nodes % (MAX_NODES + 1)),
        length: input.length,
        mass: if input.total_mass { RopeMass::Total(input.mass) } else { RopeMass::PerNode(input.mass) },
        stiffness: input.stiffness,
        pinned: input.pinned.iter().map(|&p| usize::from(p)).collect(),
        span: input.span,
        gravity: input.gravity,
        gravity_vector: input.gravity_vector,
    };
    match rope.build::<2>() {
        Ok(scene) => check_equilibrium(&scene),
        Err(e) => assert!(!e.to_string().is_empty()),
    }
    match rope.build::<3>() {
        Ok(scene) => check_equilibrium(&scene),
        Err(e) => assert!(!e.to_string().is_empty()),
    }
});

fn check_equilibrium<const D: usize>(scene: &Scene<D>) {
    // A rope with no pin under gravity has no equilibrium (its potential is unbounded
    // below): `equilibrium` makes its 1000 Newton iterations and returns an error, ~0.5 s
    // per input under the sanitizer, which cut the fuzzer to 3 inputs/s. Such ropes run
    // the same solver with a lower iteration cap; every other rope gets `equilibrium`.
    let free_fall = scene.free_nodes().len() == scene.len() && scene.gravity().iter().any(|&g| g != 0.0);
    let result = if free_fall {
        equilibrium_with(scene, &EquilibriumOptions { max_iterations: 50, ..EquilibriumOptions::default() })
    } else {
        equilibrium(scene)
    };
    match result {
        Ok(eq) => {
            assert_eq!(eq.positions.len(), scene.len());
            assert!(
                eq.positions.iter().all(|p| p.iter().all(|c| c.is_finite())),
                "non-finite equilibrium position: {eq:?}"
            );
            assert!(!eq.relative_gradient.is_nan(), "NaN relative gradient: {eq:?}");
            for (n, node) in scene.nodes().iter().enumerate() {
                if node.pinned {
                    assert_eq!(eq.positions[n], node.position, "pinned node {n} moved in the equilibrium");
                }
            }
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}
