//! Ancillary proposals: constant 12-D pad targets computed from the plant's state, which
//! the planner scores beside its samples (`planner.proposals`). Each moves a pad by a
//! bounded step (5 cm, 0.3 rad) from where it is, so that a proposal stays trackable.

use super::terms::Cost;
use crate::cell;
use crate::mujoco::Data;
use crate::plan::pose::{rot_from_xmat, PadTarget};
use crate::plan::{KNOT_DIM, POSE_DIM};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};

/// Largest position step of a proposal from the pad's current position (m).
pub const MAX_STEP_M: f64 = 0.05;
/// Largest rotation step of a proposal from the pad's current orientation (rad).
pub const MAX_TURN_RAD: f64 = 0.3;

/// The proposals for the state in `data`, appended to `out` (none with shaping off).
/// Phase 1: far pad just above the box top facing down and near pad at its support point
/// facing up; the same with the far pad pressing and dragging outward. Phase 2: a clamp
/// (near pad pushing up, far pad pressing down) held, or moved 5 cm towards the goal; and
/// both pads carried 10 cm towards the goal as they are.
pub fn proposals(cost: &Cost, data: &Data, out: &mut Vec<[f64; KNOT_DIM]>) {
    if !cost.shaping().enabled {
        return;
    }
    if cost.phase < 2 {
        drag(cost, data, out);
    } else {
        carry(cost, data, out);
    }
}

/// A target for `arm` at `pos` with its normal along `normal`, reached by a bounded step
/// from the arm's current pose ([`MAX_STEP_M`], [`MAX_TURN_RAD`]).
pub fn facing(
    cost: &Cost,
    data: &Data,
    arm: usize,
    pos: Vector3<f64>,
    normal: Vector3<f64>,
) -> PadTarget {
    let idx = cost.index();
    let s = idx.arms[arm].pad_site;
    let r = rot_from_xmat(&data.site_xmat()[9 * s..9 * s + 9]);
    let p = cell::pad_pos(data, idx, arm);
    let n = r * Vector3::z();
    let turn = Rotation3::rotation_between(&n, &normal)
        .unwrap_or_else(|| Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI));
    let ax = clip(
        UnitQuaternion::from_rotation_matrix(&turn).scaled_axis(),
        MAX_TURN_RAD,
    );
    let d = clip(pos - p, MAX_STEP_M);
    PadTarget::from_pose(arm, p + d, &(Rotation3::new(ax) * r))
}

/// `v` shortened to length `max` if it is longer.
fn clip(v: Vector3<f64>, max: f64) -> Vector3<f64> {
    if v.norm() > max {
        v * (max / v.norm())
    } else {
        v
    }
}

/// What both phases' proposals start from: the far arm, the focus box's centre and half
/// edge, and both pads' current targets.
struct Start {
    far: usize,
    b: Vector3<f64>,
    h: f64,
    current: [f64; KNOT_DIM],
}

impl Start {
    fn of(cost: &Cost, data: &Data) -> Start {
        let idx = cost.index();
        Start {
            far: 1 - cost.near,
            b: cell::box_pos(data, idx, cost.focus),
            h: idx.box_size_m / 2.0,
            current: crate::sim::controller::current_targets(data, idx),
        }
    }
}

/// Phase 1: over the top (far pad 2 cm above the box, near pad at the support point), and
/// press and drag (far pad `press_m` into the top, `drag_m` outward).
fn drag(cost: &Cost, data: &Data, out: &mut Vec<[f64; KNOT_DIM]>) {
    let Start { far, b, h, current } = Start::of(cost, data);
    let support = cost.support_point(data);
    let near_t = facing(cost, data, cost.near, support, Vector3::z());
    let s = cost.shaping();
    for (dz, dy) in [(0.02, 0.0), (-s.press_m, s.drag_m)] {
        let mut t = current;
        let top = Vector3::new(b.x, b.y, b.z + h + dz) + Vector3::y() * (cost.out_sign * dy);
        facing(cost, data, far, top, -Vector3::z()).write(&mut t[far * POSE_DIM..]);
        near_t.write(&mut t[cost.near * POSE_DIM..]);
        out.push(t);
    }
}

/// Phase 2: the clamp held and moved 5 cm towards the goal, and both pads carried 10 cm
/// towards the goal as they are.
fn carry(cost: &Cost, data: &Data, out: &mut Vec<[f64; KNOT_DIM]>) {
    let Start { far, b, h, current } = Start::of(cost, data);
    let idx = cost.index();
    let d = cost.goal - b;
    let press = cost.shaping().press_m;
    let top = Vector3::new(b.x, b.y, b.z + h - press);
    let support =
        cost.support_point(data) + (cell::box_quat(data, idx, cost.focus) * Vector3::z()) * press;
    for step in [Vector3::zeros(), clip(d, 0.05)] {
        let mut t = current;
        facing(cost, data, far, top + step, -Vector3::z()).write(&mut t[far * POSE_DIM..]);
        facing(cost, data, cost.near, support + step, Vector3::z())
            .write(&mut t[cost.near * POSE_DIM..]);
        out.push(t);
    }
    let step = clip(d, 0.1);
    let mut t = current;
    for a in 0..2 {
        for i in 0..3 {
            t[a * POSE_DIM + i] += step[i];
        }
    }
    out.push(t);
}
