//! The daemon's planner thread: replans back to back from the newest plant snapshot on the
//! rollout pool and publishes each plan to the plant's slot (and, in lock-step timing,
//! answers with the replan's compute time). It plans through the same
//! [`crate::agent::Agent`] as the lock-step episodes.

use super::record::{IterationRecord, Record};
use crate::agent::Agent;
use crate::cell::scene::goal_for;
use crate::config::{Config, TimingMode};
use crate::mpc::{hold_plan, Planner};
use crate::plan::Plan;
use crate::sim::{PlanSlot, Snapshot, SnapshotLink};
use crossbeam_channel::{Receiver, Sender};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Largest batch the daemon's pool is built for (`planner.rollouts` above it needs a
/// restart).
pub const POOL_CAPACITY: usize = 512;

/// One published plan, for the `plan` topic.
pub struct PlanInfo {
    /// Sequence number.
    pub seq: u64,
    /// Simulation time it was planned from (s).
    pub start_s: f64,
    /// The plan.
    pub plan: Plan,
    /// Lowest candidate cost.
    pub best_cost: f64,
    /// Compute time (measured or modeled, s).
    pub compute_s: f64,
    /// Rollouts of the iteration.
    pub rollouts: usize,
    /// Their step as a multiple of `planner.dt_s` (rate holding's coarser step; 1: none).
    pub stride: usize,
    /// MPPI: η of the iteration and the temperature λ after it (0 for PS and CEM).
    pub eta: f64,
    /// See `eta`.
    pub lambda: f64,
    /// The task's stage (phase) at the planner's state.
    pub stage: u8,
    /// Every cost term at the planner's state, by name.
    pub terms: Vec<(&'static str, f64)>,
    /// The best few candidates of the iteration (only for the live view).
    pub candidates: Vec<Plan>,
    /// `[adapt]`'s estimate of the focus box's mass after the iteration (`None`: off).
    pub mass: Option<crate::agent::MassView>,
}

/// Counters the planner thread shares with the I/O loop.
#[derive(Default)]
pub struct PlannerStats {
    /// Replans so far.
    pub replans: AtomicU64,
    /// Rollout steps so far.
    pub steps: AtomicU64,
    /// Compute times since the last metrics report (s).
    pub latency: Mutex<Vec<f64>>,
    /// Rollouts of the last iteration.
    pub rollouts_now: AtomicU64,
    /// Their step (s, as `f64` bits; 0 before the first iteration).
    pub rollout_dt_bits: AtomicU64,
    /// Rate holding cannot hold `planner.target_hz` (see [`crate::agent::RateView`]).
    pub degraded: AtomicBool,
    /// `[adapt]`'s last estimate (`None`: off).
    pub mass: Mutex<Option<crate::agent::MassView>>,
}

/// What the planner thread is connected to.
pub struct PlannerLinks {
    /// The plant's plan slot.
    pub slot: Arc<PlanSlot>,
    /// Plant snapshots (latest value).
    pub link: SnapshotLink,
    /// New configurations from `params`.
    pub params: Receiver<Config>,
    /// Published plans, for the `plan` topic.
    pub out: Sender<PlanInfo>,
    /// Set to stop.
    pub stop: Arc<AtomicBool>,
    /// Shared counters.
    pub stats: Arc<PlannerStats>,
    /// Fault reports, for `<prefix>/errors`.
    pub faults: Sender<String>,
    /// Lock-step timing: where to send each replan's compute time.
    pub lockstep: Option<Sender<f64>>,
    /// Recording: every iteration with its input, seed and plan.
    pub record: Option<super::record::RecordTx>,
    /// A live view is on: send the best candidates with each plan.
    pub viewer: bool,
}

/// Runs the planner until `links.stop` is set.
pub fn run(cfg: Config, timing: TimingMode, links: PlannerLinks) -> anyhow::Result<()> {
    // planner.workers = 0: every core, in realtime too. The 500 Hz plant thread needs ~3 %
    // of a core and preempts the rollout threads from SCHED_FIFO (plant.rt_priority); the
    // rollouts (this thread included) run at `planner.nice`.
    if cfg.planner.nice < 0 {
        crate::os::set_autogroup_nice(cfg.planner.nice);
    }
    crate::os::set_thread_nice(cfg.planner.nice);
    let mut lp = PlannerLoop::new(cfg, timing, links)?;
    // A configuration that arrives while no snapshot does is kept for the next iteration.
    let mut changed = false;
    while !lp.links.stop.load(Ordering::Relaxed) {
        changed |= lp.take_params();
        let Some(snap) = lp.links.link.latest(Duration::from_millis(100)) else {
            continue;
        };
        let go_on = lp.iterate(&snap, changed);
        changed = false;
        lp.links.link.recycle(snap);
        if !go_on {
            break;
        }
    }
    Ok(())
}

/// The planner thread's loop without the thread: `singulate replay --replan` feeds it the
/// inputs a recording holds, one iteration after another, as the thread did.
pub struct OfflinePlanner {
    lp: PlannerLoop,
}

impl OfflinePlanner {
    /// A planner on `cfg` (fault injection off), its links going nowhere.
    pub fn new(mut cfg: Config) -> anyhow::Result<OfflinePlanner> {
        cfg.fault.stall_s = 0.0;
        cfg.fault.panic_worker = false;
        let tmpl = Snapshot::default();
        let (params_tx, params) = crossbeam_channel::bounded(1);
        drop(params_tx);
        let links = PlannerLinks {
            slot: Arc::new(PlanSlot::new(Plan::constant(
                0.0,
                1.0,
                2,
                cfg.planner.interpolation,
                &[0.0; crate::plan::KNOT_DIM],
            ))),
            link: SnapshotLink::new(1, &tmpl),
            params,
            out: crossbeam_channel::bounded(1).0,
            stop: Arc::new(AtomicBool::new(false)),
            stats: Arc::new(PlannerStats::default()),
            faults: crossbeam_channel::bounded(1).0,
            lockstep: None,
            record: None,
            viewer: false,
        };
        Ok(OfflinePlanner {
            lp: PlannerLoop::new(cfg, TimingMode::Modeled, links)?,
        })
    }

    /// The planner's iteration counter (the next iteration's noise stream).
    pub fn iteration(&self) -> u64 {
        self.lp.agent.planner.iteration()
    }

    /// The seed the next iteration runs with (`cfg` if it brings a new configuration).
    pub fn seed(&self, cfg: Option<&Config>) -> u64 {
        cfg.unwrap_or(&self.lp.cur).planner.seed
    }

    /// nq, nv, na of the planning model (what an input snapshot must match).
    pub fn sizes(&self) -> (usize, usize, usize) {
        self.lp.agent.sizes()
    }

    /// One iteration from `snap`, with the configuration `cfg` if it changed before it and
    /// `rollouts` candidates at that rollout stride when given (the recorded N and stride;
    /// see [`crate::agent::Agent::pin_rollouts`]); the plan it stores.
    pub fn iterate(
        &mut self,
        snap: &Snapshot,
        cfg: Option<Config>,
        rollouts: Option<(usize, usize)>,
    ) -> Plan {
        let changed = cfg.is_some();
        if let Some(mut c) = cfg {
            c.fault.stall_s = 0.0;
            c.fault.panic_worker = false;
            self.lp.cur = c;
        }
        self.lp.agent.pin_rollouts(rollouts);
        self.lp.iterate(snap, changed);
        self.lp.links.slot.current.load().2.clone()
    }
}

struct PlannerLoop {
    /// The configuration in force (the agent's is the one of the last iteration).
    cur: Config,
    links: PlannerLinks,
    timing: TimingMode,
    agent: Agent,
    /// Time, scenario and goal of the last snapshot (a reset shows as time going back).
    last: (f64, usize, [f64; 3]),
    seq: u64,
    last_panics: usize,
}

impl PlannerLoop {
    fn new(cfg: Config, timing: TimingMode, links: PlannerLinks) -> anyhow::Result<PlannerLoop> {
        let scenario = cfg.episode.scenario;
        let goal = goal_for(&cfg.scene, scenario);
        let workers = cfg.planner.effective_workers();
        // A placeholder plan: the first snapshot starts an episode, which restarts the plan
        // from the plant's filter state.
        let start = hold_plan(&cfg.planner, 0.0, &[0.0; crate::plan::KNOT_DIM]);
        let agent = Agent::new(&cfg, scenario, goal, workers, POOL_CAPACITY, &start)?;
        Ok(PlannerLoop {
            agent,
            last: (f64::INFINITY, usize::MAX, [f64::NAN; 3]),
            seq: 0,
            last_panics: 0,
            timing,
            cur: cfg,
            links,
        })
    }

    /// Takes the newest configuration from `params`; true if there was one.
    fn take_params(&mut self) -> bool {
        let mut changed = false;
        while let Ok(c) = self.links.params.try_recv() {
            self.cur = c;
            changed = true;
        }
        changed
    }

    /// One replan from `snap`; false when the lock-step plant has gone away.
    fn iterate(&mut self, snap: &Snapshot, changed: bool) -> bool {
        self.prepare(snap, changed);
        let r = self.agent.replan(snap, None, self.timing);
        self.inject_and_report_faults(r.report.diverged);
        self.stall();
        let (rep, compute_s) = (r.report, r.compute_s);
        let p = &self.agent.planner;
        self.seq += 1;
        self.links
            .slot
            .store(self.seq, snap.time_s, p.plan().clone());
        if let Some(tx) = &self.links.lockstep {
            if tx.send(compute_s).is_err() {
                return false;
            }
        }
        let st = &self.links.stats;
        self.report_rate(p.rollouts(), p.pool().stride());
        st.replans.fetch_add(1, Ordering::Relaxed);
        st.steps.fetch_add(rep.steps, Ordering::Relaxed);
        if let Ok(mut l) = st.latency.lock() {
            l.push(compute_s);
        }
        if let Some(rec) = &self.links.record {
            let config_toml = changed.then(|| toml::to_string(&self.cur).unwrap_or_default());
            rec.send(Record::Iteration(Box::new(IterationRecord {
                seq: self.seq,
                input: self.agent.seen().clone(),
                plan: p.plan().clone(),
                best_cost: rep.best_cost,
                compute_s,
                rollouts: p.rollouts(),
                stride: p.pool().stride(),
                seed: self.cur.planner.seed,
                iteration: r.iteration,
                config_toml,
            })));
        }
        self.publish(snap.time_s, rep, compute_s);
        true
    }

    /// The iteration's plan for the `plan` topic, with the task's terms at the planner's
    /// state and the best candidates when a live view is on.
    fn publish(&mut self, start_s: f64, rep: crate::mpc::IterationReport, compute_s: f64) {
        let viewer = self.links.viewer;
        let terms = match viewer {
            true => self.agent.telemetry(),
            false => Vec::new(),
        };
        let p = &self.agent.planner;
        let candidates = match viewer {
            true => p.best_candidates(crate::service::viewer::CANDIDATES),
            false => Vec::new(),
        };
        let _ = self.links.out.try_send(PlanInfo {
            seq: self.seq,
            start_s,
            plan: p.plan().clone(),
            best_cost: rep.best_cost,
            compute_s,
            rollouts: p.rollouts(),
            stride: p.pool().stride(),
            eta: rep.eta,
            lambda: rep.lambda,
            stage: self.agent.task.stage(),
            terms,
            candidates,
            mass: self.agent.mass(),
        });
    }

    /// New settings, episode resets and goals go to the planner and the task, in that
    /// order; the task's transition then runs in [`Agent::replan`].
    fn prepare(&mut self, snap: &Snapshot, changed: bool) {
        let cur = &self.cur;
        let agent = &mut self.agent;
        let (last_t, last_scenario, last_goal) = self.last;
        let reset = snap.time_s < last_t || snap.scenario != last_scenario;
        if changed {
            agent.set_planner_config(cur);
            agent.planner.set_controller(&cur.controller);
        }
        if reset {
            agent.reset_task(snap.scenario, snap.goal, &snap.qpos);
        }
        if changed {
            agent.task.configure(cur);
        }
        if snap.goal != last_goal {
            agent.task.set_goal(snap.goal);
        }
        if reset || (changed && agent.planner.plan().knots() != cur.planner.knots) {
            agent.restart_plan(&hold_plan(&cur.planner, snap.time_s, &snap.filter));
        }
        self.last = (snap.time_s, snap.scenario, snap.goal);
    }

    /// `fault.panic_worker` (one-shot), and reports of caught rollout panics.
    fn inject_and_report_faults(&mut self, diverged: usize) {
        let p = &self.agent.planner;
        if self.cur.fault.panic_worker {
            self.cur.fault.panic_worker = false;
            p.pool().inject_panic();
        }
        let panics = p.pool().panics();
        if panics > self.last_panics {
            let _ = self.links.faults.try_send(format!(
                "{} rollout(s) panicked (caught; the worker went on, the candidate scored as \
                 diverged)",
                panics - self.last_panics
            ));
            self.last_panics = panics;
        }
        if diverged > 0 {
            tracing::debug!("{diverged} rollouts diverged");
        }
    }

    /// The iteration's N, and a report on `errors` whenever rate holding starts or stops
    /// being degraded.
    fn report_rate(&self, rollouts: usize, stride: usize) {
        let st = &self.links.stats;
        st.rollouts_now.store(rollouts as u64, Ordering::Relaxed);
        let dt = self.agent.planner.pool().dt_s * stride as f64;
        st.rollout_dt_bits.store(dt.to_bits(), Ordering::Relaxed);
        *st.mass.lock().unwrap_or_else(|e| e.into_inner()) = self.agent.mass();
        let Some(v) = self.agent.rate() else {
            st.degraded.store(false, Ordering::Relaxed);
            return;
        };
        if st.degraded.swap(v.degraded, Ordering::Relaxed) == v.degraded {
            return;
        }
        let msg = match v.degraded {
            true => format!(
                "degraded: the target rate {:.1} Hz cannot be held even at \
                 planner.rollouts_min = {} rolled out every {:.0} ms (a replan takes {:.1} ms: \
                 {:.1} Hz)",
                v.target_hz,
                v.rollouts,
                v.rollout_dt_s * 1e3,
                v.predicted_s * 1e3,
                1.0 / v.predicted_s
            ),
            false => format!(
                "holding the target rate {:.1} Hz again (N = {}, rolled out every {:.0} ms)",
                v.target_hz,
                v.rollouts,
                v.rollout_dt_s * 1e3
            ),
        };
        tracing::warn!("{msg}");
        let _ = self.links.faults.try_send(msg);
    }

    /// Fault injection: a stalled planner (sleeps in slices so shutdown stays prompt).
    fn stall(&self) {
        let until = Instant::now() + Duration::from_secs_f64(self.cur.fault.stall_s);
        while Instant::now() < until && !self.links.stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(20).min(until - Instant::now()));
        }
    }
}
