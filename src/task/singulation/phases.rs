//! The task's stages on the plant's state: the switch from phase 1 (drag and get under) to
//! phase 2 (carry), and the hold hysteresis at the goal. Both are decided between planning
//! iterations, never inside a rollout.

use super::terms::Cost;
use crate::cell;
use crate::config::ShapingConfig;
use crate::mujoco::Data;
use nalgebra::Vector3;

/// Whether the plant state satisfies the phase-2 switch (shaping and the switch on, still
/// phase 1): see [`switch_ready`].
pub fn should_switch(cost: &Cost, data: &Data) -> bool {
    let s = cost.shaping();
    if !s.enabled || !s.phase_switch || cost.phase >= 2 {
        return false;
    }
    let idx = cost.index();
    let at = SwitchState {
        travel_m: cost.travel(data),
        near_pad: cell::pad_pos(data, idx, cost.near),
        support: cost.support_point(data),
        far_pad: cell::pad_pos(data, idx, 1 - cost.near),
        box_pos: cell::box_pos(data, idx, cost.focus),
        half_m: idx.box_size_m / 2.0,
    };
    switch_ready(&at, s)
}

/// Whether the plant state calls for the return from phase 2 to phase 1
/// (`cost.shaping.phase_return`): the focus box rests on the pallet again, see [`resting`].
pub fn should_return(cost: &Cost, data: &Data) -> bool {
    let s = cost.shaping();
    if !s.enabled || !s.phase_switch || !s.phase_return || cost.phase < 2 {
        return false;
    }
    let b = cell::box_pos(data, cost.index(), cost.focus);
    resting(b.z - cost.rest_height(), cost.travel(data), s)
}

/// The return rule: the box's centre within 1 cm of its start height, and its travel (from
/// the calibrated ledge) short of half of `switch_travel_m`: it stands on the pallet again,
/// well back from where the carry began (the half is the hysteresis, as for the hold, so a box
/// that settles just after the switch does not flip the phase back and forth).
pub fn resting(height_above_rest_m: f64, travel_m: f64, s: &ShapingConfig) -> bool {
    height_above_rest_m.abs() <= 0.01 && travel_m < 0.5 * s.switch_travel_m
}

/// What the phase switch looks at.
#[derive(Debug, Clone, Copy)]
pub struct SwitchState {
    /// Outward travel of the focus box since the start (m).
    pub travel_m: f64,
    /// Near pad centre.
    pub near_pad: Vector3<f64>,
    /// The near pad's support point under the box.
    pub support: Vector3<f64>,
    /// Far pad centre.
    pub far_pad: Vector3<f64>,
    /// Focus box centre.
    pub box_pos: Vector3<f64>,
    /// Half the box edge (m).
    pub half_m: f64,
}

/// The switch rule: the box dragged `switch_travel_m` outward, the near pad within
/// `switch_under_m` of its support point, and the far pad on the box top (within its
/// footprint, at most 3 cm above it) so that the carry starts from a clamp.
pub fn switch_ready(at: &SwitchState, s: &ShapingConfig) -> bool {
    let (far, b, h) = (at.far_pad, at.box_pos, at.half_m);
    let on_top = (far.x - b.x).abs() <= h && (far.y - b.y).abs() <= h && far.z - (b.z + h) <= 0.03;
    at.travel_m >= s.switch_travel_m
        && (at.near_pad - at.support).norm() <= s.switch_under_m
        && on_top
}

/// Hold hysteresis: whether the focus box counts as held at the goal, given whether it did
/// at the last replan (see [`hold_hysteresis`]).
pub fn holding(cost: &Cost, data: &Data, was: bool, tolerance_m: f64) -> bool {
    hold_hysteresis(cost.goal_distance(data), was, tolerance_m)
}

/// In within `tolerance_m` of the goal, out only beyond twice that.
pub fn hold_hysteresis(dist_m: f64, was: bool, tolerance_m: f64) -> bool {
    dist_m <= tolerance_m || (was && dist_m <= 2.0 * tolerance_m)
}

/// Least progress (m of outward drag) that restarts the stall clock.
pub const STALL_PROGRESS_M: f64 = 0.005;

/// The stall detector (`planner.stall_s`): stalled while the progress measure (the focus
/// box's outward travel in phase 1) has not grown by [`STALL_PROGRESS_M`] for `after_s`
/// seconds of plant time. Outside phase 1 (no measure) it is never stalled, and the clock
/// starts again when the measure comes back.
#[derive(Debug, Clone, Copy, Default)]
pub struct Stall {
    /// Seconds without progress before stalling (0: never).
    pub after_s: f64,
    /// Whether the last update found a stall.
    pub stalled: bool,
    best: Option<f64>,
    since_s: f64,
}

impl Stall {
    /// A detector that stalls after `after_s` seconds without progress (0: never).
    pub fn new(after_s: f64) -> Self {
        Stall {
            after_s,
            ..Stall::default()
        }
    }

    /// Forgets the progress so far (a new episode).
    pub fn restart(&mut self) {
        self.best = None;
        self.stalled = false;
    }

    /// Takes the progress measure at plant time `t_s` (`None`: not measured in this
    /// stage).
    pub fn update(&mut self, t_s: f64, progress: Option<f64>) {
        let Some(p) = progress else {
            self.restart();
            return;
        };
        match self.best {
            Some(b) if p < b + STALL_PROGRESS_M => {}
            _ => {
                self.best = Some(p);
                self.since_s = t_s;
            }
        }
        self.stalled = self.after_s > 0.0 && t_s - self.since_s > self.after_s;
    }
}
