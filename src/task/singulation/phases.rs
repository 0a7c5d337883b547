//! The task's stages on the plant's state: the switch from phase 1 (drag and get under) to
//! phase 2 (carry), and the hold hysteresis at the goal. Both are decided between planning
//! iterations, never inside a rollout.

use super::terms::Cost;
use crate::mujoco::Data;
use crate::sim;

/// Whether the plant state satisfies the phase-2 switch (shaping on, still phase 1): the
/// box dragged `switch_travel_m` outward, the near pad within `switch_under_m` of its
/// support point, and the far pad on the box top.
pub fn should_switch(cost: &Cost, data: &Data) -> bool {
    let s = cost.shaping();
    if !s.enabled || cost.phase >= 2 {
        return false;
    }
    let idx = cost.index();
    let pad = sim::pad_pos(data, idx, cost.near);
    // The far pad on the box top (within the box's footprint, at most 3 cm above it), so
    // that the carry starts from a clamp.
    let b = sim::box_pos(data, idx, cost.focus);
    let far = sim::pad_pos(data, idx, 1 - cost.near);
    let h = idx.box_size_m / 2.0;
    let on_top = (far.x - b.x).abs() <= h && (far.y - b.y).abs() <= h && far.z - (b.z + h) <= 0.03;
    cost.travel(data) >= s.switch_travel_m
        && (pad - cost.support_point(data)).norm() <= s.switch_under_m
        && on_top
}

/// Hold hysteresis: whether the focus box counts as held at the goal, given whether it did
/// at the last replan (in within `tolerance_m`, out beyond twice that).
pub fn holding(cost: &Cost, data: &Data, was: bool, tolerance_m: f64) -> bool {
    let d = (sim::box_pos(data, cost.index(), cost.focus) - cost.goal).norm();
    d <= tolerance_m || (was && d <= 2.0 * tolerance_m)
}
