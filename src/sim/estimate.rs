//! What the planner sees of the plant (`[estimate]`): the newest state at least `delay_s`
//! old ([`DelayLine`], on the plant's side, fed every tick), with Gaussian noise on every
//! box's position and orientation ([`Estimator`], on the planner's side), seeded by the
//! episode's seed and the observation's count. With everything 0 the planner sees the exact
//! state and neither is used.

use super::plant::PlantCore;
use super::snapshot::Snapshot;
use crate::cell::scene::SceneIndex;
use crate::config::Config;
use crate::rng::Rng;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::collections::VecDeque;

/// The plant's state as the planner receives it `estimate.delay_s` late: a ring of the
/// plant's states, pushed every plant tick, from which the planner is handed the newest one
/// at least `delay_s` old. It runs on the plant's side of the link so that the delay is the
/// configured one at the plant's 2 ms resolution. (A delay taken over only the states the
/// planner is handed at its replans would round up to whole replan periods: at 21.8 Hz a
/// 20 ms delay became 46 ms.)
pub struct DelayLine {
    delay_s: f64,
    cap: usize,
    ring: VecDeque<Snapshot>,
    spare: Vec<Snapshot>,
}

impl DelayLine {
    /// A delay line for `cfg.estimate.delay_s` at the plant's timestep, or `None` when the
    /// delay is 0.
    pub fn new(cfg: &Config) -> Option<DelayLine> {
        let d = cfg.estimate.delay_s;
        (d > 0.0).then(|| {
            let cap = (d / cfg.scene.timestep_s).ceil() as usize + 2;
            DelayLine {
                delay_s: d,
                cap,
                ring: VecDeque::with_capacity(cap),
                spare: Vec::with_capacity(cap),
            }
        })
    }

    /// [`DelayLine::new`] started on `core`'s state (tick 0), with every buffer allocated
    /// here, so that pushing never allocates (the 500 Hz plant thread).
    pub fn start(cfg: &Config, core: &PlantCore) -> Option<DelayLine> {
        let mut d = DelayLine::new(cfg)?;
        let mut first = Snapshot::default();
        first.fill(core, 0);
        d.spare.extend((1..d.cap).map(|_| first.clone()));
        d.ring.push_back(first);
        Some(d)
    }

    /// Forgets every state (an episode reset).
    pub fn clear(&mut self) {
        self.spare.extend(self.ring.drain(..));
    }

    /// A buffer for the next state: the oldest once the ring is full (time going back, an
    /// episode reset, forgets the past first).
    fn slot(&mut self, time_s: f64) -> Snapshot {
        if self.ring.back().is_some_and(|b| time_s < b.time_s) {
            self.clear();
        }
        if self.ring.len() >= self.cap {
            self.ring.pop_front().unwrap_or_default()
        } else {
            self.spare.pop().unwrap_or_default()
        }
    }

    /// Records the plant's state at `tick` (call once per plant tick). Allocation-free once
    /// the ring has filled.
    pub fn push(&mut self, core: &PlantCore, tick: u64) {
        let mut s = self.slot(core.data.time());
        s.fill(core, tick);
        self.ring.push_back(s);
    }

    /// Records a state (in time order).
    pub fn push_snapshot(&mut self, snap: &Snapshot) {
        let mut s = self.slot(snap.time_s);
        s.assign(snap);
        self.ring.push_back(s);
    }

    /// The newest recorded state at least `delay_s` older than the newest one; the oldest
    /// while the line holds less than the delay (the start of an episode). `None` before the
    /// first push.
    pub fn delayed(&self) -> Option<&Snapshot> {
        let now = self.ring.back()?.time_s;
        let seen_at = now - self.delay_s + 1e-9;
        self.ring
            .iter()
            .rev()
            .find(|s| s.time_s <= seen_at)
            .or(self.ring.front())
    }
}

/// A noisy view of the (already delayed, see [`DelayLine`]) plant state: Gaussian noise on
/// every box's position and orientation, seeded by `planner.seed` and the observation's
/// count. Lock-step episodes and the daemon build a new one at every episode start.
pub struct Estimator {
    noise_m: f64,
    noise_rad: f64,
    /// `estimate.rate_hz`; 0: every observation is a new frame.
    rate_hz: f64,
    /// The last frame: its index on the frame grid (floor(t x rate_hz)) and its time.
    frame: Option<(i64, f64)>,
    /// The last frame's box poses (7 values per box).
    poses: Vec<f64>,
    seed: u64,
    count: u64,
    box_qpos: Vec<usize>,
    out: Snapshot,
}

impl Estimator {
    /// An estimator for `cfg.estimate`'s pose noise and frame rate, or `None` when the
    /// planner sees every box exactly at every replan.
    pub fn new(cfg: &Config, index: &SceneIndex) -> Option<Estimator> {
        let e = &cfg.estimate;
        (e.pose_noise_m > 0.0 || e.pose_noise_rad > 0.0 || e.rate_hz > 0.0).then(|| Estimator {
            noise_m: e.pose_noise_m,
            noise_rad: e.pose_noise_rad,
            rate_hz: e.rate_hz,
            frame: None,
            poses: Vec::with_capacity(7 * index.box_qpos.len()),
            seed: cfg.planner.seed ^ 0x6573_7469_6d61_7465,
            count: 0,
            box_qpos: index.box_qpos.clone(),
            out: Snapshot::default(),
        })
    }

    /// The planner's view of `snap`: the boxes' poses measured with fresh noise, or, with
    /// `estimate.rate_hz`, the poses of the last frame while `snap` falls in the same frame
    /// interval (frame k covers [k, k + 1) / rate_hz; a frame is taken at the first
    /// observation in its interval, so the planner sees at most min(rate, replan rate) new
    /// frames per second). Time going back (an episode reset) drops the held frame.
    pub fn observe(&mut self, snap: &Snapshot) -> &Snapshot {
        self.out.assign(snap);
        let grid = (self.rate_hz > 0.0).then(|| (snap.time_s * self.rate_hz + 1e-9).floor() as i64);
        if let (Some(k), Some((held, t))) = (grid, self.frame) {
            if k == held && snap.time_s >= t {
                for (i, &a) in self.box_qpos.iter().enumerate() {
                    self.out.qpos[a..a + 7].copy_from_slice(&self.poses[7 * i..7 * i + 7]);
                }
                return &self.out;
            }
        }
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
        if let Some(k) = grid {
            self.poses.clear();
            for &a in &self.box_qpos {
                self.poses.extend_from_slice(&self.out.qpos[a..a + 7]);
            }
            self.frame = Some((k, snap.time_s));
        }
        &self.out
    }
}
