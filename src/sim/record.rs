//! The plant thread's side of a recording: every tick's state into preallocated batches, and
//! every applied command with its tick, handed to a writer thread over bounded queues. The
//! plant never allocates, blocks or does I/O here: a batch is filled in place, sent with
//! `try_send` and replaced by an empty one the writer returned; when the writer falls
//! behind, ticks and commands are dropped and counted, never lost silently.

use super::episode::EpisodeResult;
use super::plant::Stamped;
use super::snapshot::Snapshot;
use crate::mujoco::Data;
use crate::plan::Plan;
use crossbeam_channel::{Receiver, Sender};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// Ticks per batch (0.1 s at 500 Hz).
pub const BATCH_TICKS: usize = 50;
/// Batches in flight between the plant and the writer: 6.4 s of states at 500 Hz (about
/// 3 MB preallocated for the default scene), so a writer thread starved by a busy machine
/// for a few seconds loses nothing.
pub const BATCHES: usize = 64;
/// Applied commands queued to the writer.
pub const APPLIED_QUEUE: usize = 1024;

/// States after consecutive ticks, flat.
#[derive(Debug, Clone, Default)]
pub struct StateBatch {
    /// Tick of the first state (tick k: after k physics steps).
    pub first_tick: u64,
    /// Sizes of one state.
    pub nq: usize,
    /// Sizes of one state.
    pub nv: usize,
    /// Per tick: the plan in use at the step.
    pub plan_seq: Vec<u64>,
    /// Per tick: simulation time after the step.
    pub time_s: Vec<f64>,
    /// `[ticks * nq]`.
    pub qpos: Vec<f64>,
    /// `[ticks * nv]`.
    pub qvel: Vec<f64>,
    /// Ticks dropped between the previous batch and this one.
    pub dropped_before: u64,
}

impl StateBatch {
    /// An empty batch with room for `BATCH_TICKS` states.
    pub fn with_capacity(nq: usize, nv: usize) -> StateBatch {
        StateBatch {
            first_tick: 0,
            nq,
            nv,
            plan_seq: Vec::with_capacity(BATCH_TICKS),
            time_s: Vec::with_capacity(BATCH_TICKS),
            qpos: Vec::with_capacity(BATCH_TICKS * nq),
            qvel: Vec::with_capacity(BATCH_TICKS * nv),
            dropped_before: 0,
        }
    }

    /// States held.
    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }

    /// Empties it, keeping its capacity.
    pub fn clear(&mut self) {
        self.plan_seq.clear();
        self.time_s.clear();
        self.qpos.clear();
        self.qvel.clear();
        self.dropped_before = 0;
    }
}

/// A command as the plant applied it.
#[derive(Debug)]
pub struct Applied {
    /// Steps done before it was applied.
    pub tick: u64,
    /// The command, moved from the queue (no copy on the plant thread).
    pub cmd: Stamped,
    /// Why the plant refused it, if it did.
    pub error: Option<String>,
    /// Wall clock when applied (Unix ns).
    pub unix_ns: u64,
}

/// Counts of what a recording lost.
#[derive(Debug, Default)]
pub struct Dropped {
    /// Plant ticks.
    pub ticks: AtomicU64,
    /// Records of the planner and the I/O loop.
    pub records: AtomicU64,
    /// Applied commands (a replay without them diverges).
    pub commands: AtomicU64,
}

/// The writer's ends of the plant's queues.
pub struct PlantRecordRx {
    /// Full batches.
    pub full: Receiver<StateBatch>,
    /// Where the writer returns emptied batches.
    pub empty: Sender<StateBatch>,
    /// Applied commands.
    pub applied: Receiver<Applied>,
}

/// What a lock-step episode (`singulate episode|bench --record DIR`) reports to its
/// recording: every tick's state and every replan, on the episode's own thread.
pub trait EpisodeObserver: Send {
    /// The state after step `tick`, stepped on plan `plan_seq` (0: the initial hold plan).
    fn tick(&mut self, tick: u64, plan_seq: u64, data: &Data);
    /// Replan `seq`: the state it planned from, the plan, and how it was made.
    fn iteration(&mut self, it: &Iteration<'_>);
    /// The episode's result; the recording is closed.
    fn finish(&mut self, result: &EpisodeResult);
}

/// One replan as [`EpisodeObserver::iteration`] sees it.
pub struct Iteration<'a> {
    /// The plan's sequence number (the replan count, from 1).
    pub seq: u64,
    /// The state it planned from (after `[estimate]`).
    pub input: &'a Snapshot,
    /// The plan.
    pub plan: &'a Plan,
    /// Compute time (s).
    pub compute_s: f64,
    /// Lowest candidate cost.
    pub best_cost: f64,
    /// Rollouts.
    pub rollouts: usize,
    /// Their step as a multiple of `planner.dt_s`.
    pub stride: usize,
    /// `planner.seed`.
    pub seed: u64,
    /// The planner's iteration counter before it.
    pub iteration: u64,
}

/// The plant's ends.
pub struct PlantRecorder {
    /// Wait for the writer instead of dropping (lock-step episodes: no clock to keep).
    pub blocking: bool,
    batch: Option<StateBatch>,
    full: Sender<StateBatch>,
    empty: Receiver<StateBatch>,
    applied: Sender<Applied>,
    dropped: Arc<Dropped>,
    pending_drop: u64,
}

/// The queues between a plant with `nq`/`nv` and its writer, their buffers preallocated.
pub fn plant_recorder(
    nq: usize,
    nv: usize,
    dropped: Arc<Dropped>,
) -> (PlantRecorder, PlantRecordRx) {
    let (full_tx, full_rx) = crossbeam_channel::bounded(BATCHES);
    let (empty_tx, empty_rx) = crossbeam_channel::bounded(BATCHES);
    for _ in 0..BATCHES - 1 {
        let _ = empty_tx.try_send(StateBatch::with_capacity(nq, nv));
    }
    let (applied_tx, applied_rx) = crossbeam_channel::bounded(APPLIED_QUEUE);
    (
        PlantRecorder {
            blocking: false,
            batch: Some(StateBatch::with_capacity(nq, nv)),
            full: full_tx,
            empty: empty_rx,
            applied: applied_tx,
            dropped,
            pending_drop: 0,
        },
        PlantRecordRx {
            full: full_rx,
            empty: empty_tx,
            applied: applied_rx,
        },
    )
}

impl PlantRecorder {
    /// The state after step `tick`, stepped on plan `seq`.
    pub fn tick(&mut self, tick: u64, seq: u64, data: &Data) {
        if self.batch.is_none() {
            self.batch = match self.blocking {
                true => self.empty.recv().ok(),
                false => self.empty.try_recv().ok(),
            };
        }
        let Some(b) = self.batch.as_mut() else {
            self.drop_ticks(1);
            return;
        };
        if b.is_empty() {
            b.first_tick = tick;
            b.dropped_before = std::mem::take(&mut self.pending_drop);
        }
        b.plan_seq.push(seq);
        b.time_s.push(data.time());
        b.qpos.extend_from_slice(data.qpos());
        b.qvel.extend_from_slice(data.qvel());
        if b.len() >= BATCH_TICKS {
            self.flush();
        }
    }

    /// Sends the batch being filled, if any states are in it.
    pub fn flush(&mut self) {
        let Some(b) = self.batch.take() else {
            return;
        };
        if b.is_empty() {
            self.batch = Some(b);
            return;
        }
        if self.blocking {
            let _ = self.full.send(b);
            return;
        }
        if let Err(e) = self.full.try_send(b) {
            // The writer is behind: these states are lost; the buffer is kept.
            let mut b = e.into_inner();
            self.drop_ticks(b.len() as u64);
            b.clear();
            self.batch = Some(b);
        }
    }

    fn drop_ticks(&mut self, n: u64) {
        self.pending_drop += n;
        self.dropped.ticks.fetch_add(n, Ordering::Relaxed);
    }

    /// A command the plant applied (or refused) before step `tick + 1`.
    pub fn applied(&mut self, a: Applied) {
        let sent = match self.blocking {
            true => self.applied.send(a).is_ok(),
            false => self.applied.try_send(a).is_ok(),
        };
        if !sent {
            self.dropped.commands.fetch_add(1, Ordering::Relaxed);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A writer that never reads: the plant keeps going, counts every lost tick, and the
    /// batches it did send hold exactly the ticks before the loss.
    #[test]
    fn a_stalled_writer_costs_counted_ticks_not_the_plant() {
        let scene =
            crate::cell::scene::Scene::build(&crate::config::Config::default().scene, 0.002)
                .unwrap();
        let data = Data::new(&scene.model).unwrap();
        let dropped = Arc::new(Dropped::default());
        let (mut rec, rx) = plant_recorder(scene.model.nq(), scene.model.nv(), dropped.clone());
        let ticks = (BATCHES + 3) * BATCH_TICKS;
        for k in 1..=ticks as u64 {
            rec.tick(k, 0, &data);
        }
        let sent: Vec<StateBatch> = rx.full.try_iter().collect();
        // Every preallocated buffer was filled and sent (BATCHES of them), then the full
        // queue refused the next; nothing beyond them was stored.
        assert_eq!(sent.len(), BATCHES);
        assert!(sent.iter().all(|b| b.len() == BATCH_TICKS));
        assert_eq!(sent[0].first_tick, 1);
        let kept = (BATCHES * BATCH_TICKS) as u64;
        assert_eq!(dropped.ticks.load(Ordering::Relaxed), ticks as u64 - kept);
        // Once the writer returns a buffer, the next batch says how many were lost.
        let mut b = sent.into_iter().next().unwrap();
        b.clear();
        rx.empty.send(b).unwrap();
        rec.tick(ticks as u64 + 1, 0, &data);
        for k in 2..=BATCH_TICKS as u64 {
            rec.tick(ticks as u64 + k, 0, &data);
        }
        let next = rx.full.try_recv().unwrap();
        assert_eq!(next.first_tick, ticks as u64 + 1);
        assert_eq!(next.dropped_before, ticks as u64 - kept);
    }
}
