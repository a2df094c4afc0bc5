//! The damping-target verdicts: which methods give the damping a scene asks for, at which
//! time steps ([`damping_targets`]).

use serde::Serialize;

use crate::study::sweep::SweepRow;

use super::cells::{fmt_axis, row_label};

/// A method meets a damping target when its measured ζ₁ is within this fraction of it.
pub const DAMPING_TARGET_TOLERANCE: f64 = 0.1;
/// For an undamped scene (target 0) a method meets it when |ζ₁| is at most this: a tenth
/// of the lightest damping the `damping` preset asks for (ζ₁ = 1 %).
pub const UNDAMPED_TOLERANCE: f64 = 1e-3;

/// Which runs of one (method, iterations) meet the damping target of one scene and
/// stiffness.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DampingTargetRow {
    /// "xpbd 20 it" or "symplectic-euler".
    pub label: String,
    /// Time steps (s) at which the measured ζ₁ is within the tolerance.
    pub meets: Vec<f64>,
    /// Time steps with the measured ζ₁ outside it, and the value.
    pub misses: Vec<(f64, f64)>,
    /// Time steps with no measured ζ₁ (diverged, over-damped).
    pub unmeasured: Vec<f64>,
}

/// The damping-target verdict of one (scene, stiffness): which methods give the damping
/// the scene asks for, within [`DAMPING_TARGET_TOLERANCE`] (or [`UNDAMPED_TOLERANCE`] for
/// an undamped scene), at which time steps.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DampingTarget {
    /// The scene (`scene` column).
    pub scene: String,
    /// Stiffness (N/m).
    pub stiffness: f64,
    /// The target ζ₁ (1).
    pub target: f64,
    /// One entry per (method, iterations), in sweep order.
    pub rows: Vec<DampingTargetRow>,
}

impl DampingTarget {
    /// Whether a measured ζ₁ meets `target`.
    pub fn meets(target: f64, measured: f64) -> bool {
        if target > 0.0 {
            (measured - target).abs() <= DAMPING_TARGET_TOLERANCE * target
        } else {
            measured.abs() <= UNDAMPED_TOLERANCE
        }
    }

    /// One sentence: "target ζ₁ = 0.01: met by reference (dt 0.1, 0.01, 0.001), …; by none at …".
    pub fn sentence(&self) -> String {
        let met: Vec<String> = self
            .rows
            .iter()
            .filter(|r| !r.meets.is_empty())
            .map(|r| {
                format!("{} (dt {})", r.label, r.meets.iter().map(|&d| fmt_axis(d)).collect::<Vec<_>>().join(", "))
            })
            .collect();
        let rule = if self.target > 0.0 {
            format!("within {:.0} % of ζ₁ = {:.4}", DAMPING_TARGET_TOLERANCE * 100.0, self.target)
        } else {
            format!("undamped scene, |ζ₁| ≤ {UNDAMPED_TOLERANCE}")
        };
        if met.is_empty() {
            format!("{rule}: no method meets it at any time step")
        } else {
            format!("{rule}: met by {}", met.join("; "))
        }
    }
}

/// The damping-target verdicts of a sweep: one per (scene, stiffness) whose rows have a
/// target (`damping_ratio_target_mode1`), in first-appearance order; empty for a table
/// without the modal columns.
pub fn damping_targets(rows: &[SweepRow]) -> Vec<DampingTarget> {
    let mut out: Vec<DampingTarget> = Vec::new();
    for r in rows {
        let Some(target) = r.damping_ratio_target_mode1 else { continue };
        let i = match out.iter().position(|t| t.scene == r.scene && t.stiffness == r.stiffness_n_per_m) {
            Some(i) => i,
            None => {
                out.push(DampingTarget {
                    scene: r.scene.clone(),
                    stiffness: r.stiffness_n_per_m,
                    target,
                    rows: Vec::new(),
                });
                out.len() - 1
            }
        };
        let label = row_label(r);
        let entry = match out[i].rows.iter().position(|e| e.label == label) {
            Some(j) => &mut out[i].rows[j],
            None => {
                out[i].rows.push(DampingTargetRow {
                    label,
                    meets: Vec::new(),
                    misses: Vec::new(),
                    unmeasured: Vec::new(),
                });
                out[i].rows.last_mut().expect("just pushed")
            }
        };
        match r.damping_ratio_mode1 {
            Some(z) if DampingTarget::meets(target, z) => entry.meets.push(r.time_step_s),
            Some(z) => entry.misses.push((r.time_step_s, z)),
            None => entry.unmeasured.push(r.time_step_s),
        }
    }
    out
}
