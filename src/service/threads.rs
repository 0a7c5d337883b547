//! The daemon's threads: the plant (realtime on the wall clock, or lock-step in virtual
//! time), the planner on its rollout pool, an optional recorder, and the channels between
//! them. `singulate run` adds the Zenoh I/O loop (`super::daemon`); `bench --timing
//! realtime` drives the same threads without it (`super::rtbench`).

use super::planner::{self as planner_thread, PlanInfo, PlannerLinks, PlannerStats};
use super::record::Recorder;
use crate::agent::hold_current_plan;
use crate::cell::scene::SceneIndex;
use crate::config::{Config, TimingMode};
use crate::mujoco::Model;
use crate::sim::record::{plant_recorder, Dropped};
use crate::sim::{
    spawn_realtime, PlanSlot, PlantCore, PlantEvent, RealtimeOptions, RealtimePlant, Snapshot,
    SnapshotLink, Stamped,
};
use crossbeam_channel::Receiver;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

/// The plant and planner threads and the channels between them and the I/O loop.
pub(super) struct Threads {
    pub(super) plant: RealtimePlant,
    pub(super) planner: std::thread::JoinHandle<()>,
    pub(super) planner_stop: Arc<AtomicBool>,
    pub(super) planner_stats: Arc<PlannerStats>,
    pub(super) state_link: SnapshotLink,
    pub(super) plans: Receiver<PlanInfo>,
    pub(super) faults: Receiver<String>,
    pub(super) events: Receiver<PlantEvent>,
    pub(super) model: Arc<Model>,
    pub(super) index: Arc<SceneIndex>,
    pub(super) recorder: Option<Recorder>,
}

/// Starts the plant thread (realtime or lock-step) and the planner thread.
pub(super) fn start_threads(
    cfg: &Config,
    timing: TimingMode,
    cmd_rx: Receiver<Stamped>,
    param_rx: Receiver<Config>,
    record: Option<&std::path::Path>,
    watched: bool,
) -> anyhow::Result<Threads> {
    let mut core = PlantCore::new(cfg, cfg.episode.scenario)?;
    core.target_hz = crate::agent::target_hz(cfg);
    let model = core.scene.model.clone();
    let (plant_rec, recorder) = match record {
        None => (None, None),
        Some(path) => {
            let dropped = Arc::new(Dropped::default());
            let (nq, nv) = (model.nq(), model.nv());
            let (mut tx, rx) = plant_recorder(nq, nv, dropped.clone());
            // On virtual time the plant can wait for the writer: nothing is dropped.
            tx.blocking = timing != TimingMode::Realtime;
            let r = Recorder::start(path, cfg, timing.as_str(), rx, dropped, (nq, nv))?;
            tracing::info!("recording to {}", path.display());
            (Some(tx), Some(r))
        }
    };
    let record_tx = recorder.as_ref().map(Recorder::sender);
    let index = core.scene.index.clone();
    let slot = Arc::new(PlanSlot::new(hold_current_plan(cfg, &core)));
    let (ev_tx, ev_rx) = crossbeam_channel::bounded::<PlantEvent>(4096);
    let mut tmpl = Snapshot::default();
    tmpl.fill(&core, 0);
    let planner_link = SnapshotLink::new(4, &tmpl);
    let state_link = SnapshotLink::new(4, &tmpl);
    let (lock_tx, lock_rx) = match timing {
        TimingMode::Realtime => (None, None),
        _ => {
            let (tx, rx) = crossbeam_channel::bounded::<f64>(1);
            (Some(tx), Some(rx))
        }
    };
    let opts = RealtimeOptions {
        period: Duration::from_secs_f64(1.0 / cfg.plant.rate_hz),
        spin: Duration::from_secs_f64(cfg.plant.spin_s),
        state_every: ((cfg.plant.rate_hz / cfg.zenoh.state_rate_hz).round() as u64).max(1),
        max_plan_age_s: cfg.plant.max_plan_age_s,
        max_ticks: None,
        auto_reset: cfg.episode.auto_reset,
        lockstep: lock_rx,
        timing: timing.as_str(),
        rt_priority: cfg.plant.rt_priority,
        record: plant_rec,
    };
    if timing == TimingMode::Realtime && cfg.plant.lock_memory {
        match crate::os::lock_memory() {
            Ok(()) => tracing::info!("plant.lock_memory: the process's memory is locked"),
            Err(e) => tracing::warn!("plant.lock_memory: not locked ({e})"),
        }
    }
    let plant = spawn_realtime(
        core,
        slot.clone(),
        cmd_rx,
        planner_link.clone(),
        Some(state_link.clone()),
        ev_tx,
        opts,
    )?;
    let (plan_tx, plan_rx) = crossbeam_channel::bounded::<PlanInfo>(64);
    let (fault_tx, fault_rx) = crossbeam_channel::bounded::<String>(256);
    let links = PlannerLinks {
        slot,
        link: planner_link,
        params: param_rx,
        out: plan_tx,
        stop: Arc::new(AtomicBool::new(false)),
        stats: Arc::new(PlannerStats::default()),
        faults: fault_tx,
        lockstep: lock_tx,
        record: record_tx,
        viewer: watched,
    };
    let (planner_stop, planner_stats) = (links.stop.clone(), links.stats.clone());
    let pcfg = cfg.clone();
    let planner = std::thread::Builder::new()
        .name("planner".into())
        .spawn(move || {
            if let Err(e) = planner_thread::run(pcfg, timing, links) {
                tracing::error!("planner thread failed: {e:#}");
            }
        })?;
    Ok(Threads {
        plant,
        planner,
        planner_stop,
        planner_stats,
        state_link,
        plans: plan_rx,
        faults: fault_rx,
        events: ev_rx,
        model,
        index,
        recorder,
    })
}
