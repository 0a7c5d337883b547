//! The daemon's planner thread: replans back to back from the newest plant snapshot on the
//! rollout pool and publishes each plan to the plant's slot (and, in lock-step timing,
//! answers with the replan's compute time). It drives the task through the same
//! [`TaskDriver`] as the lock-step episodes.

use super::record::{IterationRecord, Record};
use crate::agent::TaskDriver;
use crate::config::{Config, TimingMode};
use crate::mpc::{hold_plan, Planner, RolloutPool, SamplingPlanner};
use crate::mujoco::Data;
use crate::plan::Plan;
use crate::sim::scene::{goal_for, Scene};
use crate::sim::{PlanSlot, Snapshot, SnapshotLink};
use crate::task::singulation::{SingulationTask, TERM_NAMES};
use crate::task::Task;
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
    crate::os::set_thread_nice(cfg.planner.nice);
    let mut lp = PlannerLoop::new(cfg, timing, links)?;
    // The pose noise of `[estimate]`, fixed at start (the plant thread applies its delay).
    let mut estimator = crate::sim::estimate::Estimator::new(&lp.cur, &lp.index);
    // A configuration that arrives while no snapshot does is kept for the next iteration.
    let mut changed = false;
    while !lp.links.stop.load(Ordering::Relaxed) {
        changed |= lp.take_params();
        let Some(snap) = lp.links.link.latest(Duration::from_millis(100)) else {
            continue;
        };
        // A new episode (time going back, or a new scenario) gets a fresh estimator, seeded
        // by the configuration in force, as in lock-step.
        if estimator.is_some() && (snap.time_s < lp.last.0 || snap.scenario != lp.last.1) {
            estimator = crate::sim::estimate::Estimator::new(&lp.cur, &lp.index);
        }
        let go_on = match &mut estimator {
            None => lp.iterate(&snap, changed),
            Some(e) => lp.iterate(e.observe(&snap), changed),
        };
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
        self.lp.planner.as_ref().map_or(0, |p| p.iteration())
    }

    /// The seed the next iteration runs with (`cfg` if it brings a new configuration).
    pub fn seed(&self, cfg: Option<&Config>) -> u64 {
        cfg.unwrap_or(&self.lp.cur).planner.seed
    }

    /// nq, nv, na of the planning model (what an input snapshot must match).
    pub fn sizes(&self) -> (usize, usize, usize) {
        let m = self.lp.scratch.model();
        (m.nq(), m.nv(), m.na())
    }

    /// One iteration from `snap`, with the configuration `cfg` if it changed before it;
    /// the plan it stores.
    pub fn iterate(&mut self, snap: &Snapshot, cfg: Option<Config>) -> Plan {
        let changed = cfg.is_some();
        if let Some(mut c) = cfg {
            c.fault.stall_s = 0.0;
            c.fault.panic_worker = false;
            self.lp.cur = c;
        }
        self.lp.iterate(snap, changed);
        self.lp.links.slot.current.load().2.clone()
    }
}

struct PlannerLoop {
    cur: Config,
    index: Arc<crate::sim::scene::SceneIndex>,
    links: PlannerLinks,
    timing: TimingMode,
    scratch: Data,
    probe: Data,
    driver: TaskDriver<SingulationTask>,
    /// The pool until the planner is built from the first snapshot.
    pool: Option<RolloutPool>,
    planner: Option<SamplingPlanner>,
    /// Time, scenario and goal of the last snapshot (a reset shows as time going back).
    last: (f64, usize, [f64; 3]),
    seq: u64,
    last_panics: usize,
}

impl PlannerLoop {
    fn new(cfg: Config, timing: TimingMode, links: PlannerLinks) -> anyhow::Result<PlannerLoop> {
        let scene = Scene::build(&cfg.scene, cfg.planner.dt_s)?;
        let scenario = cfg.episode.scenario;
        let task = SingulationTask::new(
            &cfg,
            scene.index.clone(),
            scenario,
            goal_for(&cfg.scene, scenario),
        );
        let workers = cfg.planner.effective_workers();
        let pool = RolloutPool::new(&scene, &cfg, workers, POOL_CAPACITY, task.cost())?;
        Ok(PlannerLoop {
            scratch: Data::new(&scene.model)?,
            probe: Data::new(&scene.model)?,
            index: scene.index.clone(),
            driver: TaskDriver::new(task),
            pool: Some(pool),
            planner: None,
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
        let p = self.planner.as_mut().expect("built in prepare");
        p.set_state(snap);
        let iteration = p.iteration();
        let t0 = Instant::now();
        let rep = p.optimize();
        self.inject_and_report_faults(rep.diverged);
        self.stall();
        let p = self.planner.as_ref().expect("built in prepare");
        let compute_s = match self.timing {
            // Modeled like `episode`/`bench`.
            TimingMode::Modeled => {
                crate::eval::lockstep::modeled_compute_s(&self.cur, p.rollouts())
            }
            TimingMode::Measured | TimingMode::Realtime => t0.elapsed().as_secs_f64(),
        };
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
        st.replans.fetch_add(1, Ordering::Relaxed);
        st.steps.fetch_add(rep.steps, Ordering::Relaxed);
        if let Ok(mut l) = st.latency.lock() {
            l.push(compute_s);
        }
        if let Some(r) = &self.links.record {
            let config_toml = changed.then(|| toml::to_string(&self.cur).unwrap_or_default());
            r.send(Record::Iteration(Box::new(IterationRecord {
                seq: self.seq,
                input: snap.clone(),
                plan: p.plan().clone(),
                best_cost: rep.best_cost,
                compute_s,
                rollouts: p.rollouts(),
                seed: self.cur.planner.seed,
                iteration,
                config_toml,
            })));
        }
        // The cost terms at the planner's state (contacts included) for the plots, on a
        // Data of their own (the planner's scratch holds kinematics only, as it must).
        let terms = match self.links.viewer {
            true => {
                snap.write_to(&mut self.probe);
                match self.probe.forward() {
                    Ok(()) => {
                        let t = self.driver.task.cost.terms(&self.probe);
                        TERM_NAMES.iter().copied().zip(t.values).collect()
                    }
                    Err(_) => Vec::new(),
                }
            }
            false => Vec::new(),
        };
        let candidates = match self.links.viewer {
            true => p.best_candidates(crate::service::viewer::CANDIDATES),
            false => Vec::new(),
        };
        let _ = self.links.out.try_send(PlanInfo {
            seq: self.seq,
            start_s: snap.time_s,
            plan: p.plan().clone(),
            best_cost: rep.best_cost,
            compute_s,
            rollouts: p.rollouts(),
            eta: rep.eta,
            lambda: rep.lambda,
            stage: self.driver.task.stage(),
            terms,
            candidates,
        });
        true
    }

    /// New settings, episode resets and goals go to the planner and the task; then the
    /// task's transition on the plant state.
    fn prepare(&mut self, snap: &Snapshot, changed: bool) {
        let cur = &self.cur;
        let pool = &mut self.pool;
        let p = self.planner.get_or_insert_with(|| {
            let plan = hold_plan(&cur.planner, snap.time_s, &snap.filter);
            let pool = pool.take().expect("pool");
            SamplingPlanner::new(&cur.planner, pool, self.driver.task.bounds(), &plan)
        });
        if changed {
            p.set_config(&cur.planner);
            p.set_controller(&cur.controller);
        }
        let (last_t, last_scenario, last_goal) = self.last;
        let reset = snap.time_s < last_t || snap.scenario != last_scenario;
        snap.write_to(&mut self.scratch);
        self.scratch.kinematics();
        let task = &mut self.driver.task;
        if reset {
            task.reset(snap.scenario, snap.goal, &snap.qpos);
        }
        if changed {
            task.configure(cur);
        }
        if snap.goal != last_goal {
            task.set_goal(snap.goal);
        }
        if reset || (changed && p.plan().knots() != cur.planner.knots) {
            p.reset(&hold_plan(&cur.planner, snap.time_s, &snap.filter));
        }
        self.last = (snap.time_s, snap.scenario, snap.goal);
        self.driver.prepare(p, &self.scratch);
    }

    /// `fault.panic_worker` (one-shot), and reports of caught rollout panics.
    fn inject_and_report_faults(&mut self, diverged: usize) {
        let p = self.planner.as_ref().expect("built in prepare");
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

    /// Fault injection: a stalled planner (sleeps in slices so shutdown stays prompt).
    fn stall(&self) {
        let until = Instant::now() + Duration::from_secs_f64(self.cur.fault.stall_s);
        while Instant::now() < until && !self.links.stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(20).min(until - Instant::now()));
        }
    }
}
