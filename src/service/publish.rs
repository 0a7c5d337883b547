//! What the daemon publishes: `state`, `plan`, `metrics`, `episode` and `errors`, each with
//! its own sequence numbers, through the one fan-out of [`super::fanout`].

use super::fanout::{Message, Sinks, Topics};
use super::planner::{PlanInfo, PlannerStats};
use super::proto;
use crate::cell::scene::SceneIndex;
use crate::mujoco::Data;
use crate::sim::episode::{quantile, EpisodeResult};
use crate::sim::{PlantStats, Snapshot};
use std::sync::atomic::Ordering;
use std::time::Instant;

/// A message header stamped now.
pub fn header(seq: u64, sim_time_s: f64) -> Option<proto::Header> {
    Some(proto::Header {
        schema_version: proto::SCHEMA_VERSION,
        seq,
        stamp_unix_ns: crate::sim::unix_ns(),
        sim_time_s,
    })
}

/// The daemon's sinks and the counters its messages keep.
pub struct Outbox {
    /// Where every message goes (Zenoh, the live view, the recording).
    pub sinks: Sinks,
    seq_state: u64,
    seq_err: u64,
    seq_misc: u64,
    /// Errors reported (published or answered).
    pub n_errors: u64,
    /// Episodes ended.
    pub n_episodes: u64,
    last_replans: (Instant, u64, u64),
    /// Replans per second over the last metrics window (for `status`).
    pub replan_hz: f64,
}

impl Outbox {
    /// The outbox over the five publishers.
    pub fn new(zenoh: Topics) -> Outbox {
        Outbox {
            sinks: Sinks {
                zenoh,
                view: None,
                record: None,
            },
            seq_state: 0,
            seq_err: 0,
            seq_misc: 0,
            n_errors: 0,
            n_episodes: 0,
            last_replans: (Instant::now(), 0, 0),
            replan_hz: 0.0,
        }
    }

    /// JSON instead of protobuf (the daemon's `zenoh.encoding`).
    pub fn json(&self) -> bool {
        self.sinks.zenoh.json
    }

    /// Hands `m` to every sink (see [`Sinks::log`]).
    pub async fn log(&self, m: Message<'_>) {
        self.sinks.log(m).await;
    }

    /// Reports a rejected command (`key`: what it was sent on) on `<prefix>/errors` (and in
    /// the log).
    pub async fn error(&mut self, key: &str, reason: String, cmd_id: u64) {
        tracing::warn!(key = %key, "rejected: {reason}");
        self.publish_error(key, reason, cmd_id).await;
    }

    /// Reports a fault or state of one of the daemon's own parts (`part`: `planner`,
    /// `plant`, `viewer`) on `<prefix>/errors` (and in the log): not a refusal of a request.
    pub async fn fault(&mut self, part: &str, reason: String) {
        tracing::warn!(key = %part, "{reason}");
        self.publish_error(part, reason, 0).await;
    }

    async fn publish_error(&mut self, key: &str, reason: String, cmd_id: u64) {
        self.n_errors += 1;
        self.seq_err += 1;
        let m = proto::Error {
            header: header(self.seq_err, 0.0),
            key: key.to_string(),
            reason,
            cmd_id,
        };
        self.log(Message::Error(m)).await;
    }

    /// Publishes a plant snapshot; `scratch` computes the pad poses.
    pub async fn state(&mut self, s: &Snapshot, idx: &SceneIndex, scratch: &mut Data, up_s: f64) {
        self.seq_state += 1;
        let pads = pad_poses(scratch, idx, s);
        let m = state_msg(s, idx, self.seq_state, up_s, &pads);
        self.log(Message::State(m)).await;
    }

    /// Publishes a plan.
    pub async fn plan(&mut self, p: &PlanInfo) {
        self.log(Message::Plan(p)).await;
    }

    /// Publishes an episode's result.
    pub async fn episode(&mut self, r: &EpisodeResult) {
        self.n_episodes += 1;
        self.seq_misc += 1;
        let outcome = r.outcome.as_str();
        tracing::info!(
            scenario = r.scenario,
            outcome,
            held_s = r.held_s,
            "episode ended"
        );
        let m = proto::Episode {
            header: header(self.seq_misc, 0.0),
            json: serde_json::to_string(r).unwrap_or_default(),
            success: r.success,
            outcome: outcome.into(),
            scenario: r.scenario as u32,
        };
        self.log(Message::Episode(m)).await;
    }

    /// Publishes the metrics of the window since the last call.
    pub async fn metrics(&mut self, planner: &PlannerStats, plant: &PlantStats) {
        let now = Instant::now();
        let replans = planner.replans.load(Ordering::Relaxed);
        let steps = planner.steps.load(Ordering::Relaxed);
        let (t0, replans0, steps0) = self.last_replans;
        let dt = (now - t0).as_secs_f64().max(1e-9);
        let mut lat = {
            let mut l = planner.latency.lock().unwrap_or_else(|e| e.into_inner());
            std::mem::take(&mut *l)
        };
        let s = |ns: &std::sync::atomic::AtomicU64| ns.load(Ordering::Relaxed) as f64 * 1e-9;
        self.seq_misc += 1;
        let m = proto::Metrics {
            header: header(self.seq_misc, 0.0),
            replan_hz: (replans - replans0) as f64 / dt,
            planner_latency_p50_s: quantile(&mut lat, 0.5),
            planner_latency_p99_s: quantile(&mut lat, 0.99),
            tick_lateness_p50_s: s(&plant.late_p50_ns),
            tick_lateness_p99_s: s(&plant.late_p99_ns),
            tick_lateness_max_s: s(&plant.late_max_ns),
            missed_ticks: plant.missed.load(Ordering::Relaxed),
            rollouts_per_s: (steps - steps0) as f64 / dt,
            faults: plant.faults.load(Ordering::Relaxed),
        };
        self.last_replans = (now, replans, steps);
        self.replan_hz = m.replan_hz;
        let plan_age_s = s(&plant.plan_age_ns);
        self.log(Message::Metrics {
            metrics: m,
            plan_age_s,
        })
        .await;
    }
}

/// The `state` message of a snapshot with the pad poses `pads` (pos + quat).
pub fn state_msg(
    s: &Snapshot,
    core_idx: &SceneIndex,
    seq: u64,
    uptime: f64,
    pads: &[[f64; 7]; 2],
) -> proto::State {
    let pose = |a: usize| proto::Pose {
        pos: s.qpos[a..a + 3].to_vec(),
        quat: s.qpos[a + 3..a + 7].to_vec(),
    };
    let mut q = Vec::with_capacity(14);
    let mut qd = Vec::with_capacity(14);
    for arm in &core_idx.arms {
        q.extend(arm.qpos.iter().map(|&i| s.qpos[i]));
        qd.extend(arm.dof.iter().map(|&i| s.qvel[i]));
    }
    proto::State {
        header: header(seq, s.time_s),
        tick: s.tick,
        q,
        qd,
        pads: pads
            .iter()
            .map(|p| proto::Pose {
                pos: p[..3].to_vec(),
                quat: p[3..].to_vec(),
            })
            .collect(),
        boxes: core_idx.box_qpos.iter().map(|&a| pose(a)).collect(),
        pallet: Some(pose(core_idx.pallet_qpos)),
        scenario: s.scenario as u32,
        episode_s: s.episode_s,
        outcome: s
            .outcome
            .map(|o| o.as_str().to_string())
            .unwrap_or_default(),
        plan_seq: s.plan_seq,
        plan_age_s: s.plan_age_s,
        last_cmd_id: s.last_cmd_id,
        last_cmd_applied_unix_ns: s.last_cmd_applied_unix_ns,
        last_cmd_received_unix_ns: s.last_cmd_received_unix_ns,
        goal: s.goal.to_vec(),
        wall_time_s: uptime,
    }
}

/// Pad poses (pos + quat) from a snapshot's qpos via forward kinematics on a scratch Data.
pub fn pad_poses(d: &mut Data, idx: &SceneIndex, s: &Snapshot) -> [[f64; 7]; 2] {
    d.qpos_mut().copy_from_slice(&s.qpos);
    d.kinematics();
    let mut out = [[0.0; 7]; 2];
    for a in 0..2 {
        let p = crate::cell::pad_pos(d, idx, a);
        let site = idx.arms[a].pad_site;
        let r = crate::plan::pose::rot_from_xmat(&d.site_xmat()[9 * site..9 * site + 9]);
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&r);
        out[a] = [p.x, p.y, p.z, q.w, q.i, q.j, q.k];
    }
    out
}
