//! `[observer]`: the planner's estimate of every box's pose from the frames it is handed
//! (`[estimate]`'s noisy, delayed measurements). Planning from each frame as measured starts
//! every rollout from a box displaced by the frame's noise: a clamped box then sits millimetres
//! inside a pad or clear of it, and the plan chases the noise (the mismatch row's boxes
//! wandering out of the goal's tolerance while held).
//!
//! Each box's pose is predicted from the last estimate with the frame's velocities, then a
//! new frame moves the prediction by `observer.gain` of its residual (position, and rotation
//! as a rotation vector). `[estimate]` noises the poses only, so the velocities come exact;
//! the rollouts start from them too. The estimate's error variance is then gain / (2 − gain)
//! of the frames' for a still box and for one in steady motion alike, with no lag. A frame held
//! over (`estimate.rate_hz` slower than the replans) only advances the prediction. With an
//! exact view (no pose noise, no frame rate) there is nothing to filter, and it is not run.

use crate::cell::scene::SceneIndex;
use crate::config::{Config, ObserverConfig};
use crate::sim::Snapshot;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// One box's estimated pose.
#[derive(Debug, Clone, Copy)]
struct Pose {
    p: Vector3<f64>,
    q: UnitQuaternion<f64>,
}

impl Pose {
    fn read(qpos: &[f64]) -> Pose {
        Pose {
            p: Vector3::new(qpos[0], qpos[1], qpos[2]),
            q: UnitQuaternion::from_quaternion(Quaternion::new(qpos[3], qpos[4], qpos[5], qpos[6])),
        }
    }

    fn write(&self, qpos: &mut [f64]) {
        qpos[..3].copy_from_slice(self.p.as_slice());
        qpos[3..7].copy_from_slice(&[self.q.w, self.q.i, self.q.j, self.q.k]);
    }

    /// The pose `dt` later at a free joint's velocities `qvel`: linear in the world frame,
    /// angular in the body's frame (MuJoCo's convention).
    fn advanced(&self, qvel: &[f64], dt: f64) -> Pose {
        let v = Vector3::new(qvel[0], qvel[1], qvel[2]);
        let w = Vector3::new(qvel[3], qvel[4], qvel[5]);
        Pose {
            p: self.p + v * dt,
            q: self.q * UnitQuaternion::from_scaled_axis(w * dt),
        }
    }

    /// `self` moved by `gain` of the way to `to`.
    fn towards(&self, to: &Pose, gain: f64) -> Pose {
        let turn = (to.q * self.q.inverse()).scaled_axis();
        Pose {
            p: self.p + (to.p - self.p) * gain,
            q: UnitQuaternion::from_scaled_axis(turn * gain) * self.q,
        }
    }
}

/// The boxes' filtered poses (see the module's text).
pub struct PoseFilter {
    cfg: ObserverConfig,
    box_qpos: Vec<usize>,
    box_dof: Vec<usize>,
    /// Each box's estimated pose at `updated_s`.
    boxes: Vec<Pose>,
    /// Time of the last update (s); `None` before the first frame.
    updated_s: Option<f64>,
}

impl PoseFilter {
    /// The filter for `cfg.observer` over `index`'s boxes, or `None` when it is off or
    /// there is nothing to filter: with no pose noise and no frame rate (`[estimate]`) the
    /// planner sees every box exactly, and the filter would only add its prediction's error.
    pub fn new(cfg: &Config, index: &SceneIndex) -> Option<PoseFilter> {
        let e = &cfg.estimate;
        let measured = e.pose_noise_m > 0.0 || e.pose_noise_rad > 0.0 || e.rate_hz > 0.0;
        (cfg.observer.enabled && measured).then(|| PoseFilter {
            cfg: cfg.observer.clone(),
            box_qpos: index.box_qpos.clone(),
            box_dof: index.box_dof.clone(),
            boxes: Vec::with_capacity(index.box_qpos.len()),
            updated_s: None,
        })
    }

    /// Replaces the box poses of `seen` (at `seen.time_s`) with their estimates; `new_frame`
    /// says whether they were measured now or are the last frame's, held over. The first
    /// frame, one earlier than the last update (an episode reset) or one more than
    /// `observer.max_gap_s` after it starts the filter over on its poses as measured.
    pub fn filter(&mut self, seen: &mut Snapshot, new_frame: bool) {
        let t = seen.time_s;
        let restart = match self.updated_s {
            None => true,
            Some(u) => t < u || t - u > self.cfg.max_gap_s,
        };
        if restart {
            self.boxes.clear();
            for &a in &self.box_qpos {
                self.boxes.push(Pose::read(&seen.qpos[a..a + 7]));
            }
            self.updated_s = Some(t);
            return;
        }
        let dt = t - self.updated_s.unwrap_or(t);
        for ((est, &a), &d) in self.boxes.iter_mut().zip(&self.box_qpos).zip(&self.box_dof) {
            let predicted = est.advanced(&seen.qvel[d..d + 6], dt);
            *est = if new_frame {
                predicted.towards(&Pose::read(&seen.qpos[a..a + 7]), self.cfg.gain)
            } else {
                predicted
            };
            est.write(&mut seen.qpos[a..a + 7]);
        }
        self.updated_s = Some(t);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filter(gain: f64) -> PoseFilter {
        PoseFilter {
            cfg: ObserverConfig {
                enabled: true,
                gain,
                max_gap_s: 0.5,
            },
            box_qpos: vec![0],
            box_dof: vec![0],
            boxes: Vec::new(),
            updated_s: None,
        }
    }

    /// A frame at `t` of a box at `x` on the world x axis moving at `v` along it.
    fn frame(t: f64, x: f64, v: f64) -> Snapshot {
        Snapshot {
            time_s: t,
            qpos: vec![x, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            qvel: vec![v, 0.0, 0.0, 0.0, 0.0, 0.0],
            ..Default::default()
        }
    }

    /// The first frame is taken as measured; a still box's measured step of 1 m then moves
    /// the estimate by the gain, and the next frame by the gain of what is left; a frame held
    /// over changes nothing (its poses are not read).
    #[test]
    fn a_still_box_moves_by_the_gain_of_the_residual() {
        let mut f = filter(0.25);
        let mut s = frame(0.0, 0.0, 0.0);
        f.filter(&mut s, true);
        assert_eq!(s.qpos[0], 0.0);
        let mut s = frame(0.1, 1.0, 0.0);
        f.filter(&mut s, true);
        assert!((s.qpos[0] - 0.25).abs() < 1e-12, "{}", s.qpos[0]);
        let mut s = frame(0.2, 1.0, 0.0);
        f.filter(&mut s, true);
        assert!((s.qpos[0] - 0.4375).abs() < 1e-12, "{}", s.qpos[0]);
        let mut s = frame(0.3, 9.0, 0.0);
        f.filter(&mut s, false);
        assert!((s.qpos[0] - 0.4375).abs() < 1e-12, "{}", s.qpos[0]);
    }

    /// A box moving at 0.2 m/s is tracked without lag from the first frame, and a frame held
    /// over is advanced at its velocity.
    #[test]
    fn a_moving_box_is_tracked_without_lag() {
        let mut f = filter(0.2);
        for k in 0..20 {
            let t = k as f64 * 0.05;
            let mut s = frame(t, 0.2 * t, 0.2);
            f.filter(&mut s, true);
            assert!((s.qpos[0] - 0.2 * t).abs() < 1e-12, "{k}: {}", s.qpos[0]);
        }
        let mut s = frame(1.0, 0.0, 0.2);
        f.filter(&mut s, false);
        assert!((s.qpos[0] - 0.2).abs() < 1e-12, "{}", s.qpos[0]);
    }

    /// A box turning about its own z at 0.1 rad/s (the angular velocity in the body frame)
    /// is tracked without lag too, from a start turned off the world's axes.
    #[test]
    fn a_steady_turn_is_tracked() {
        let mut f = filter(0.2);
        let start = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.2, 0.1));
        let mut worst: f64 = 0.0;
        for k in 0..100 {
            let t = k as f64 * 0.05;
            let q = start * UnitQuaternion::from_scaled_axis(Vector3::z() * (0.1 * t));
            let mut s = frame(t, 0.0, 0.0);
            s.qpos[3..7].copy_from_slice(&[q.w, q.i, q.j, q.k]);
            s.qvel[5] = 0.1;
            f.filter(&mut s, true);
            worst = worst.max((Pose::read(&s.qpos).q * q.inverse()).angle());
        }
        assert!(worst < 1e-9, "{worst}");
    }

    /// On noise about a still box the estimate's variance is gain / (2 − gain) of the
    /// frames', within sampling error.
    #[test]
    fn noise_about_a_still_box_shrinks_by_the_known_ratio() {
        let gain = 0.2;
        let mut f = filter(gain);
        let mut rng = crate::rng::Rng::new(7, 0);
        let (mut ss, mut n) = (0.0, 0.0);
        for k in 0..40_000 {
            let mut s = frame(k as f64 * 0.05, rng.normal(), 0.0);
            f.filter(&mut s, true);
            if k >= 100 {
                ss += s.qpos[0] * s.qpos[0];
                n += 1.0;
            }
        }
        let want = gain / (2.0 - gain);
        let got = ss / n;
        assert!((got / want - 1.0).abs() < 0.05, "{got} against {want}");
    }

    /// Time going back (an episode reset) or a long gap starts over on the frame.
    #[test]
    fn a_reset_or_a_gap_starts_over() {
        let mut f = filter(0.3);
        f.filter(&mut frame(0.0, 0.0, 0.0), true);
        f.filter(&mut frame(0.1, 1.0, 0.0), true);
        let mut s = frame(0.05, 5.0, 0.0);
        f.filter(&mut s, true);
        assert_eq!(s.qpos[0], 5.0);
        let mut s = frame(1.0, 7.0, 0.0);
        f.filter(&mut s, true);
        assert_eq!(s.qpos[0], 7.0);
    }
}
