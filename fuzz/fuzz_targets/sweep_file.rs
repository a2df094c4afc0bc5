//! Arbitrary bytes as a sweep file: parsing and validating must return `Ok` or a clean
//! `Err`, never panic. The sweep itself is never run (seconds per cell).
#![no_main]

use libfuzzer_sys::fuzz_target;
use springbench_core::sweep::SweepGrid;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match SweepGrid::from_toml_str(text) {
        Ok(grid) => {
            if let Err(e) = grid.validate(&springbench_core::Methods::builtin()) {
                assert!(!e.to_string().is_empty());
            } else {
                // A valid grid must also expand into its cells without trouble; the
                // count is bounded by the axes, so cap it to keep each input fast.
                let axes = grid.methods.len() * grid.time_steps.len() * grid.stiffnesses.len() * grid.nodes.len();
                if axes <= 10_000 {
                    // The scene axis as `SweepPlan` builds it: the ropes of `nodes`, then the
                    // specs (their node counts only label the cells).
                    let mut axis: Vec<(String, usize)> = grid.nodes.iter().map(|&n| ("rope".to_string(), n)).collect();
                    axis.extend(grid.scenes.iter().map(|s| (s.to_string(), 0)));
                    assert!(
                        axis.is_empty() || !grid.cells(&axis, &springbench_core::Methods::builtin()).is_empty(),
                        "a valid grid has at least one cell"
                    );
                }
            }
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
});
