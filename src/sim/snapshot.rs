//! What crosses between the plant thread and the planner without locks: recycled state
//! [`Snapshot`]s over a latest-value [`SnapshotLink`], and the newest plan in a [`PlanSlot`]
//! (an atomic swap; the plant never waits on the planner).

use super::plant::PlantCore;
use crate::cell::referee::Outcome;
use crate::mujoco::Data;
use crate::plan::{Plan, KNOT_DIM};
use arc_swap::ArcSwap;
use crossbeam_channel::{Receiver, Sender, TrySendError};
use std::sync::Arc;
use std::time::Duration;

/// A snapshot of the plant state, recycled through a pool (no allocation per tick).
#[derive(Debug, Clone, Default)]
pub struct Snapshot {
    /// Plant tick counter.
    pub tick: u64,
    /// Simulation time (s).
    pub time_s: f64,
    /// Generalized positions.
    pub qpos: Vec<f64>,
    /// Generalized velocities.
    pub qvel: Vec<f64>,
    /// Actuator activations.
    pub act: Vec<f64>,
    /// Warm-start accelerations.
    pub qacc_warmstart: Vec<f64>,
    /// Low-pass filter state (12 values).
    pub filter: [f64; KNOT_DIM],
    /// Focus box index.
    pub scenario: usize,
    /// Goal (world).
    pub goal: [f64; 3],
    /// Sequence number of the plan in use.
    pub plan_seq: u64,
    /// Age of that plan at this tick (s, simulation time since it was computed).
    pub plan_age_s: f64,
    /// Last applied command id.
    pub last_cmd_id: u64,
    /// When it was applied (Unix ns).
    pub last_cmd_applied_unix_ns: u64,
    /// When the daemon received that command (wall clock, Unix ns).
    pub last_cmd_received_unix_ns: u64,
    /// Episode time (s).
    pub episode_s: f64,
    /// Episode outcome if over.
    pub outcome: Option<Outcome>,
}

impl Snapshot {
    /// Fills from the plant core without reallocating (after the first time).
    pub fn fill(&mut self, core: &PlantCore, tick: u64) {
        let d = &core.data;
        self.tick = tick;
        self.time_s = d.time();
        fill_vec(&mut self.qpos, d.qpos());
        fill_vec(&mut self.qvel, d.qvel());
        fill_vec(&mut self.act, d.act());
        fill_vec(&mut self.qacc_warmstart, d.qacc_warmstart());
        self.filter = *core.pipe.filter.state();
        self.scenario = core.tracker.scenario;
        self.goal = core.tracker.goal;
        self.last_cmd_id = core.last_cmd_id;
        self.last_cmd_applied_unix_ns = core.last_cmd_applied_unix_ns;
        self.last_cmd_received_unix_ns = core.last_cmd_received_unix_ns;
        self.episode_s = core.tracker.elapsed(d.time());
        self.outcome = core.tracker.outcome;
    }

    /// Copies `src` into `self` without reallocating when the sizes match.
    pub fn assign(&mut self, src: &Snapshot) {
        self.tick = src.tick;
        self.time_s = src.time_s;
        fill_vec(&mut self.qpos, &src.qpos);
        fill_vec(&mut self.qvel, &src.qvel);
        fill_vec(&mut self.act, &src.act);
        fill_vec(&mut self.qacc_warmstart, &src.qacc_warmstart);
        self.filter = src.filter;
        self.scenario = src.scenario;
        self.goal = src.goal;
        self.plan_seq = src.plan_seq;
        self.plan_age_s = src.plan_age_s;
        self.last_cmd_id = src.last_cmd_id;
        self.last_cmd_applied_unix_ns = src.last_cmd_applied_unix_ns;
        self.last_cmd_received_unix_ns = src.last_cmd_received_unix_ns;
        self.episode_s = src.episode_s;
        self.outcome = src.outcome;
    }

    /// Writes this state into `data` (the rollout start state).
    pub fn write_to(&self, data: &mut Data) {
        data.set_time(self.time_s);
        data.qpos_mut().copy_from_slice(&self.qpos);
        data.qvel_mut().copy_from_slice(&self.qvel);
        data.act_mut().copy_from_slice(&self.act);
        data.qacc_warmstart_mut()
            .copy_from_slice(&self.qacc_warmstart);
        data.clear_warnings();
    }
}

/// Wall clock now, Unix nanoseconds.
pub fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

fn fill_vec(dst: &mut Vec<f64>, src: &[f64]) {
    if dst.len() != src.len() {
        dst.resize(src.len(), 0.0);
    }
    dst.copy_from_slice(src);
}

/// A lock-free latest-value channel of recycled snapshots: the producer takes a free
/// buffer, fills it and sends it; the consumer keeps the newest and returns the rest.
#[derive(Clone)]
pub struct SnapshotLink {
    free_tx: Sender<Box<Snapshot>>,
    free_rx: Receiver<Box<Snapshot>>,
    full_tx: Sender<Box<Snapshot>>,
    full_rx: Receiver<Box<Snapshot>>,
}

impl SnapshotLink {
    /// A link with `n` preallocated buffers sized like `template`.
    pub fn new(n: usize, template: &Snapshot) -> SnapshotLink {
        let (free_tx, free_rx) = crossbeam_channel::bounded(n);
        let (full_tx, full_rx) = crossbeam_channel::bounded(n);
        for _ in 0..n {
            let _ = free_tx.send(Box::new(template.clone()));
        }
        SnapshotLink {
            free_tx,
            free_rx,
            full_tx,
            full_rx,
        }
    }

    /// Producer side: publish the core's state if a buffer is free (never blocks).
    pub fn publish(&self, core: &PlantCore, tick: u64, plan_seq: u64, plan_age_s: f64) -> bool {
        self.send(|b| b.fill(core, tick), plan_seq, plan_age_s)
    }

    /// Producer side: publish a recorded state (the delayed one, [`super::estimate::DelayLine`]).
    pub fn publish_snapshot(&self, snap: &Snapshot, plan_seq: u64, plan_age_s: f64) -> bool {
        self.send(|b| b.assign(snap), plan_seq, plan_age_s)
    }

    fn send(&self, fill: impl FnOnce(&mut Snapshot), plan_seq: u64, plan_age_s: f64) -> bool {
        let mut b = match self.free_rx.try_recv() {
            Ok(b) => b,
            Err(_) => match self.full_rx.try_recv() {
                // The consumer is behind: recycle its oldest unread snapshot.
                Ok(b) => b,
                Err(_) => return false,
            },
        };
        fill(&mut b);
        b.plan_seq = plan_seq;
        b.plan_age_s = plan_age_s;
        match self.full_tx.try_send(b) {
            Ok(()) => true,
            Err(TrySendError::Full(b)) | Err(TrySendError::Disconnected(b)) => {
                let _ = self.free_tx.try_send(b);
                false
            }
        }
    }

    /// Consumer side: the newest snapshot, waiting up to `timeout` (older ones recycled).
    pub fn latest(&self, timeout: Duration) -> Option<Box<Snapshot>> {
        let mut newest = self.full_rx.recv_timeout(timeout).ok()?;
        while let Ok(n) = self.full_rx.try_recv() {
            let old = std::mem::replace(&mut newest, n);
            let _ = self.free_tx.try_send(old);
        }
        Some(newest)
    }

    /// Returns a consumed snapshot to the pool.
    pub fn recycle(&self, s: Box<Snapshot>) {
        let _ = self.free_tx.try_send(s);
    }
}

/// The newest plan, swapped atomically; the plant never waits on the planner.
#[derive(Debug)]
pub struct PlanSlot {
    /// (sequence number, simulation time the plan was computed for, plan).
    pub current: ArcSwap<(u64, f64, Plan)>,
}

impl PlanSlot {
    /// A slot holding `plan` as sequence 0.
    pub fn new(plan: Plan) -> PlanSlot {
        PlanSlot {
            current: ArcSwap::from_pointee((0, 0.0, plan)),
        }
    }
    /// Publishes a new plan.
    pub fn store(&self, seq: u64, t_s: f64, plan: Plan) {
        self.current.store(Arc::new((seq, t_s, plan)));
    }
}
