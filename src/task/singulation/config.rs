//! `[cost]`, `[cost.shaping]` and `[cost.weights]`: the task cost's terms, its optional
//! two-phase shaping, and their validation; and [`MarginFrom`], the task's stage from which
//! two `[planner]` keys apply.

use crate::config::check::{is_false, is_one, is_zero, one, range};
use crate::config::ConfigResult;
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
    /// `windup` (phase 1) and `phase2_windup` (phase 2): the weight (per m) of each pad's
    /// tracking error beyond `windup_deadzone_m`, summed over the pads, in every rollout
    /// step: a plan the arm cannot follow costs, so the sampler pulls it back (the
    /// proposal-free drag stalls: the far pad's plan 10–15 cm past a pad that cannot move,
    /// every candidate tied with the nominal). 0: off (and not written, for the hashes).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub windup: f64,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub phase2_windup: f64,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub windup_deadzone_m: f64,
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
    pub fn validate(&self) -> ConfigResult<()> {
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
            ("windup", sh.windup, 1e4),
            ("phase2_windup", sh.phase2_windup, 1e4),
            ("windup_deadzone_m", sh.windup_deadzone_m, 0.5),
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

/// From which stage of the task Predictive Sampling's margin (`planner.ps_margin`) applies,
/// and the warm-start anchor (`planner.anchor_from`).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum MarginFrom {
    /// Always.
    #[default]
    Start,
    /// From the carry on (shaping phase 2, and the hold).
    Carry,
    /// Only while the focus box is held at the goal.
    Hold,
}

impl MarginFrom {
    /// The default, `start` (left out of the hash).
    pub fn is_start(&self) -> bool {
        *self == MarginFrom::Start
    }
}

/// The keys of `[planner]` that only the singulation reads: how its sampling shape changes
/// while it carries, holds or stalls. Flattened into `mpc::config::PlannerConfig`, so they
/// keep their names (`planner.couple_carry`, ...) and their place in the hash.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[allow(missing_docs)]
pub struct TaskSamplingKeys {
    pub couple_carry: bool,
    /// With `couple_carry`, the two pads' rotation noise is coupled the same way as their
    /// positions while carrying (a common turn and a `COUPLED_DIFFERENTIAL` share of a
    /// differential one), so the clamp's pads turn together instead of independently and
    /// stay nearly anti-parallel. false: rotations stay independent (not written at false).
    #[serde(default, skip_serializing_if = "is_false")]
    pub couple_carry_rot: bool,
    pub hold_sigma_scale: f64,
    /// While the singulation carries (`SamplingState::carrying`: shaping phase 2, a hold
    /// in it included; not a hold without the phase switch), every rotation noise std is
    /// scaled by this (1: unchanged; not written at 1). The traces of the proposal-free drops show the
    /// clamp turning: each candidate turns both pads independently by σ_rot, the argmax takes
    /// whichever turn the short horizon does not see, and the pinch drifts from the box's top
    /// and bottom to its sides, where the box rolls out.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub carry_rot_scale: f64,
    /// While the task reports carrying, the along-x position noise std of both pads (the
    /// layer's depth, already `sigma_x_scale` of σ) is scaled by this as well (1: unchanged;
    /// not written at 1). The traces of the proposal-free late drops show the clamp 4–9 cm
    /// off the box's centre in x through the carry; x noise at 0.3 σ corrects it slowly.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub carry_x_scale: f64,
    /// Stall mode (s): > 0 scales every noise std by `stall_sigma_scale`, and turns PS's
    /// margin off, while the task reports no progress for this long (the singulation: the
    /// focus box dragged less than 5 mm further outward in phase 1). 0: off (not written).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub stall_s: f64,
    /// Stall mode in phase 2 as well: while the focus box is carried but not held, the
    /// progress measure is its approach to the goal (5 mm closer than its closest so far).
    /// The traces of the proposal-free late reaches show a switch to phase 2 with the box
    /// half out and then 20 s with every candidate tied with the nominal. false: phase 1
    /// only (not written at false).
    #[serde(default, skip_serializing_if = "is_false")]
    pub stall_carry: bool,
    /// Scale on every noise std in stall mode (1: unchanged; not written at 1).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub stall_sigma_scale: f64,
    /// The warm-start anchor's radius in stall mode (m; 0: `anchor_m` as always; not
    /// written at 0).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub stall_anchor_m: f64,
}

impl TaskSamplingKeys {
    /// Their ranges, named under `planner.`.
    pub fn validate(&self) -> ConfigResult<()> {
        range("planner.hold_sigma_scale", self.hold_sigma_scale, 0.01, 1.0)?;
        range("planner.stall_s", self.stall_s, 0.0, 600.0)?;
        range(
            "planner.stall_sigma_scale",
            self.stall_sigma_scale,
            0.1,
            10.0,
        )?;
        range("planner.carry_rot_scale", self.carry_rot_scale, 0.01, 1.0)?;
        range("planner.carry_x_scale", self.carry_x_scale, 0.1, 10.0)?;
        range("planner.stall_anchor_m", self.stall_anchor_m, 0.0, 1.0)?;
        Ok(())
    }
}
