//! Scenario state helpers: reset to the start of a scenario, read box/pallet/pad poses.

use crate::cell::scene::SceneIndex;
use crate::mujoco::{Data, MjResult};
use nalgebra::{UnitQuaternion, Vector3};

/// Resets `data` to the start of `scenario`: the far arm at home, the near arm in its
/// ready posture, boxes and pallet at rest, time 0.
pub fn reset_to_start(data: &mut Data, index: &SceneIndex, scenario: usize) -> MjResult<()> {
    data.reset();
    {
        let q = data.qpos_mut();
        for (i, arm) in index.arms.iter().enumerate() {
            let home = index.posture(i, scenario);
            for (j, &a) in arm.qpos.iter().enumerate() {
                q[a] = home[j];
            }
        }
    }
    data.forward()
}

/// Position of body `b` (world).
pub fn body_pos(data: &Data, b: usize) -> Vector3<f64> {
    let x = &data.xpos()[3 * b..3 * b + 3];
    Vector3::new(x[0], x[1], x[2])
}

/// Position of box `k` from qpos (valid without a forward pass).
pub fn box_pos(data: &Data, index: &SceneIndex, k: usize) -> Vector3<f64> {
    let a = index.box_qpos[k];
    let q = data.qpos();
    Vector3::new(q[a], q[a + 1], q[a + 2])
}

/// Orientation of box `k` from qpos.
pub fn box_quat(data: &Data, index: &SceneIndex, k: usize) -> UnitQuaternion<f64> {
    let a = index.box_qpos[k] + 3;
    let q = data.qpos();
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q[a],
        q[a + 1],
        q[a + 2],
        q[a + 3],
    ))
}

/// Pallet position from qpos.
pub fn pallet_pos(data: &Data, index: &SceneIndex) -> Vector3<f64> {
    let a = index.pallet_qpos;
    let q = data.qpos();
    Vector3::new(q[a], q[a + 1], q[a + 2])
}

/// Pad-centre position of arm `a` (from the last kinematics pass).
pub fn pad_pos(data: &Data, index: &SceneIndex, a: usize) -> Vector3<f64> {
    let s = index.arms[a].pad_site;
    let x = &data.site_xpos()[3 * s..3 * s + 3];
    Vector3::new(x[0], x[1], x[2])
}

/// Pad outward normal (site z axis) of arm `a`.
pub fn pad_normal(data: &Data, index: &SceneIndex, a: usize) -> Vector3<f64> {
    let s = index.arms[a].pad_site;
    let m = &data.site_xmat()[9 * s..9 * s + 9];
    Vector3::new(m[2], m[5], m[8])
}
