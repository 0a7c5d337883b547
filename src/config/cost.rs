//! `[cost]`, `[cost.shaping]` and `[cost.weights]`: the task cost's terms, its optional
//! two-phase shaping, and their validation.

use super::{range, ConfigResult};
use serde::{Deserialize, Serialize};

/// `[cost.weights]`: one weight per paper term.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct CostWeights {
    pub reach_left: f64,
    pub reach_right: f64,
    pub bring: f64,
    pub opposite_contact: f64,
    pub surface_alignment: f64,
    pub anti_parallel: f64,
    pub y_difference: f64,
    pub careful: f64,
    pub pallet: f64,
}

/// `[cost.shaping]`: the optional two-phase task shaping (see `config/default.toml`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ShapingConfig {
    pub enabled: bool,
    pub phase_switch: bool,
    pub phase_return: bool,
    pub overhang: f64,
    pub overhang_target_m: f64,
    pub under: f64,
    pub tilt: f64,
    pub phase2_bring: f64,
    pub phase2_tilt: f64,
    pub phase2_under: f64,
    pub switch_travel_m: f64,
    pub ledge_ref_m: f64,
    pub switch_under_m: f64,
    pub under_gap_m: f64,
    pub press_m: f64,
    pub drag_m: f64,
    pub press: f64,
    pub press_force_n: f64,
    pub phase2_grip: f64,
    pub grip_force_n: f64,
    pub phase2_centre: f64,
    pub over: f64,
    pub phase2_over: f64,
    pub phase2_support_centre: bool,
}

/// `[cost]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct CostConfig {
    pub careful_allow_arm_focus_contact: bool,
    pub terminal_scale: f64,
    pub contact_range_m: f64,
    pub pallet_scale_per_m: f64,
    pub obstacle_scale_per_m: f64,
    pub fall_cost: f64,
    pub shaping: ShapingConfig,
    pub weights: CostWeights,
}

impl CostConfig {
    /// `[cost]`, its shaping and its weights.
    pub(super) fn validate(&self) -> ConfigResult<()> {
        range("cost.terminal_scale", self.terminal_scale, 0.0, 1e4)?;
        range("cost.contact_range_m", self.contact_range_m, 0.0, 0.5)?;
        range("cost.pallet_scale_per_m", self.pallet_scale_per_m, 0.0, 1e6)?;
        range(
            "cost.obstacle_scale_per_m",
            self.obstacle_scale_per_m,
            0.0,
            1e6,
        )?;
        range("cost.fall_cost", self.fall_cost, 0.0, 1e6)?;
        let sh = &self.shaping;
        for (k, v, hi) in [
            ("overhang", sh.overhang, 1e4),
            ("overhang_target_m", sh.overhang_target_m, 0.5),
            ("under", sh.under, 1e4),
            ("tilt", sh.tilt, 1e4),
            ("phase2_bring", sh.phase2_bring, 1e4),
            ("phase2_tilt", sh.phase2_tilt, 1e4),
            ("phase2_under", sh.phase2_under, 1e4),
            ("switch_travel_m", sh.switch_travel_m, 0.5),
            ("switch_under_m", sh.switch_under_m, 0.5),
            ("under_gap_m", sh.under_gap_m, 0.2),
            ("press_m", sh.press_m, 0.1),
            ("drag_m", sh.drag_m, 0.2),
            ("press", sh.press, 1e4),
            ("phase2_grip", sh.phase2_grip, 1e4),
            ("phase2_centre", sh.phase2_centre, 1e4),
            ("over", sh.over, 1e4),
            ("phase2_over", sh.phase2_over, 1e4),
        ] {
            range(&format!("cost.shaping.{k}"), v, 0.0, hi)?;
        }
        range("cost.shaping.ledge_ref_m", sh.ledge_ref_m, -0.5, 0.5)?;
        range("cost.shaping.press_force_n", sh.press_force_n, 0.1, 1e3)?;
        range("cost.shaping.grip_force_n", sh.grip_force_n, 0.1, 1e3)?;
        let w = &self.weights;
        for (k, v) in [
            ("reach_left", w.reach_left),
            ("reach_right", w.reach_right),
            ("bring", w.bring),
            ("opposite_contact", w.opposite_contact),
            ("surface_alignment", w.surface_alignment),
            ("anti_parallel", w.anti_parallel),
            ("y_difference", w.y_difference),
            ("careful", w.careful),
            ("pallet", w.pallet),
        ] {
            range(&format!("cost.weights.{k}"), v, 0.0, 1e4)?;
        }
        Ok(())
    }
}
