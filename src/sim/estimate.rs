//! What the planner sees of the plant (`[estimate]`): the newest state at least `delay_s`
//! old, with Gaussian noise on every box's position and orientation, seeded by the
//! episode's seed and the observation's count. With everything 0 the planner sees the exact
//! state and this is not used.

use super::scene::SceneIndex;
use super::snapshot::Snapshot;
use crate::config::Config;
use crate::rng::Rng;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::collections::VecDeque;

/// A delayed, noisy view of the plant's snapshots.
pub struct Estimator {
    noise_m: f64,
    noise_rad: f64,
    delay_s: f64,
    seed: u64,
    count: u64,
    box_qpos: Vec<usize>,
    history: VecDeque<Snapshot>,
    out: Snapshot,
}

impl Estimator {
    /// An estimator for `cfg.estimate`, or `None` when the planner sees the exact state.
    pub fn new(cfg: &Config, index: &SceneIndex) -> Option<Estimator> {
        let e = &cfg.estimate;
        (!e.exact()).then(|| Estimator {
            noise_m: e.pose_noise_m,
            noise_rad: e.pose_noise_rad,
            delay_s: e.delay_s,
            seed: cfg.planner.seed ^ 0x6573_7469_6d61_7465,
            count: 0,
            box_qpos: index.box_qpos.clone(),
            history: VecDeque::new(),
            out: Snapshot::default(),
        })
    }

    /// The planner's view of the true state `snap` (observed in time order; an episode
    /// reset, time going back, forgets the history).
    pub fn observe(&mut self, snap: &Snapshot) -> &Snapshot {
        if self.history.back().is_some_and(|b| snap.time_s < b.time_s) {
            self.history.clear();
        }
        self.history.push_back(snap.clone());
        let seen_at = snap.time_s - self.delay_s + 1e-12;
        while self.history.len() > 1 && self.history[1].time_s <= seen_at {
            self.history.pop_front();
        }
        self.out.assign(&self.history[0]);
        let mut rng = Rng::new(self.seed, self.count);
        self.count += 1;
        for &a in &self.box_qpos {
            let q = &mut self.out.qpos;
            for v in &mut q[a..a + 3] {
                *v += self.noise_m * rng.normal();
            }
            let turn = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * self.noise_rad;
            let now = UnitQuaternion::from_quaternion(Quaternion::new(
                q[a + 3],
                q[a + 4],
                q[a + 5],
                q[a + 6],
            ));
            let seen = UnitQuaternion::from_scaled_axis(turn) * now;
            q[a + 3..a + 7].copy_from_slice(&[seen.w, seen.i, seen.j, seen.k]);
        }
        &self.out
    }
}
