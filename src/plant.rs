//! The plant: physics at 500 Hz following the newest plan through the low-pass filter and
//! impedance controller; applies queued commands between steps; tracks the episode.
//!
//! [`PlantCore`] is the single-threaded core, also driven in lock-step by the `measured`
//! and `modeled` timing modes. [`spawn_realtime`] runs it on a dedicated OS thread against
//! the wall clock with deadline scheduling (sleep most of the way, then spin).

use crate::config::{Config, ControllerConfig};
use crate::controller::{current_targets, Pipeline, TrackingError};
use crate::episode::{EpisodeTracker, Outcome};
use crate::mujoco::{Data, MjError, MjResult};
use crate::pose::KNOT_DIM;
use crate::scene::{self, Scene};
use crate::sim;
use crate::spline::Plan;
use arc_swap::ArcSwap;
use crossbeam_channel::{Receiver, Sender, TrySendError};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A command from outside, applied by the plant between physics steps.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// New goal position of the focus box.
    Goal([f64; 3]),
    /// A world-frame wrench `[fx, fy, fz, tx, ty, tz]` on a body for a duration.
    Wrench {
        /// Body id.
        body: usize,
        /// Force (N) and torque (N m).
        wrench: [f64; 6],
        /// Duration (s).
        duration_s: f64,
    },
    /// New pose and velocity of a free body (a box or the pallet).
    BodyState {
        /// qpos address of the body's free joint.
        qpos_adr: usize,
        /// dof address of the body's free joint.
        dof_adr: usize,
        /// Position (m).
        pos: [f64; 3],
        /// Orientation quaternion (w, x, y, z), normalized by the plant.
        quat: [f64; 4],
        /// Linear velocity (m/s).
        linvel: [f64; 3],
        /// Angular velocity (rad/s).
        angvel: [f64; 3],
    },
    /// Reset to the start of a scenario.
    Reset {
        /// Focus box index.
        scenario: usize,
    },
    /// New controller gains / filter cutoff.
    Controller(ControllerConfig),
    /// Fault injection: make the state non-finite before the next step.
    InjectDivergence,
}

/// A command with the id the sender chose (echoed in `state` once applied).
#[derive(Debug, Clone)]
pub struct Stamped {
    /// Command id.
    pub id: u64,
    /// The command.
    pub cmd: Command,
    /// When it was received (for latency).
    pub received: Instant,
}

const MAX_WRENCHES: usize = 8;

/// Events the plant reports (faults, applied commands, episode ends).
#[derive(Debug, Clone)]
pub enum PlantEvent {
    /// A fault: the plant held its last command and, for divergence, reset the episode.
    Fault(String),
    /// A command was applied at this simulation tick; latency from receipt.
    Applied {
        /// Command id.
        id: u64,
        /// Receipt → applied (s).
        latency_s: f64,
    },
    /// An episode ended.
    EpisodeEnd(crate::episode::EpisodeResult),
}

/// The plant's state for one scenario: physics data, controller pipeline, episode.
pub struct PlantCore {
    /// The scene (2 ms model).
    pub scene: Scene,
    /// Simulation state.
    pub data: Data,
    /// Filter + impedance.
    pub pipe: Pipeline,
    /// Episode bookkeeping.
    pub tracker: EpisodeTracker,
    /// Configuration in force.
    pub cfg: Config,
    wrenches: [(usize, [f64; 6], f64); MAX_WRENCHES],
    nwrench: usize,
    /// Id of the last applied command (0 = none).
    pub last_cmd_id: u64,
    /// Wall clock (Unix ns) when it was applied.
    pub last_cmd_applied_unix_ns: u64,
    /// Count of faults.
    pub faults: u64,
    /// Last tracking errors.
    pub tracking: [TrackingError; 2],
}

impl PlantCore {
    /// Builds the plant for `scenario`.
    pub fn new(cfg: &Config, scenario: usize) -> MjResult<PlantCore> {
        let scene = Scene::build(&cfg.scene, cfg.scene.timestep_s)?;
        let data = Data::new(&scene.model)?;
        let pipe = Pipeline::new(
            &cfg.controller,
            scene.index.clone(),
            scene.model.nv(),
            cfg.scene.timestep_s,
        );
        let goal = scene::goal_for(&cfg.scene, scenario);
        let tracker = EpisodeTracker::new(&cfg.episode, scenario, goal, 0.0, 0.0);
        let mut p = PlantCore {
            scene,
            data,
            pipe,
            tracker,
            cfg: cfg.clone(),
            wrenches: [(0, [0.0; 6], 0.0); MAX_WRENCHES],
            nwrench: 0,
            last_cmd_id: 0,
            last_cmd_applied_unix_ns: 0,
            faults: 0,
            tracking: Default::default(),
        };
        p.reset(scenario)?;
        Ok(p)
    }

    /// Resets to the start of `scenario` (time 0, filter at the current pad poses).
    pub fn reset(&mut self, scenario: usize) -> MjResult<()> {
        let nbox = self.scene.index.nbox();
        if scenario >= nbox {
            return Err(MjError::Runtime(format!(
                "scenario {scenario} out of range (layer has {nbox} boxes)"
            )));
        }
        sim::reset_to_start(&mut self.data, &self.scene.index, scenario)?;
        self.pipe.set_scenario(scenario);
        let hold = current_targets(&self.data, &self.scene.index);
        self.pipe.sync_filter_state(&hold);
        let goal = scene::goal_for(&self.cfg.scene, scenario);
        let z0 = sim::box_pos(&self.data, &self.scene.index, scenario).z;
        self.tracker = EpisodeTracker::new(&self.cfg.episode, scenario, goal, self.data.time(), z0);
        self.nwrench = 0;
        self.data.xfrc_applied_mut().fill(0.0);
        Ok(())
    }

    /// The episode's result so far (final once the tracker has an outcome).
    pub fn result(&self, replans: u64, timing: &str, wall_s: f64) -> crate::episode::EpisodeResult {
        let t = &self.tracker;
        let dur = t.elapsed(self.data.time());
        let outcome = t.outcome.unwrap_or(Outcome::Timeout);
        let p = &self.cfg.planner;
        crate::episode::EpisodeResult {
            scenario: t.scenario,
            seed: p.seed,
            success: outcome == Outcome::Success,
            outcome,
            reached_at_s: t.reached_at_s,
            held_s: t.held_s,
            duration_s: dur,
            replans,
            replan_hz: if dur > 0.0 { replans as f64 / dur } else { 0.0 },
            max_lift_m: t.max_lift_m,
            planner: p.kind.as_str().into(),
            rollouts: p.rollouts,
            eta: [p.eta_min, p.eta_max],
            elite_frac: p.elite_frac,
            timing: timing.into(),
            config_hash: self.cfg.hash_hex(),
            wall_s,
        }
    }

    /// The 12-D target that holds both pads where they are now.
    pub fn hold_target(&self) -> [f64; KNOT_DIM] {
        current_targets(&self.data, &self.scene.index)
    }

    /// Applies one command (between steps).
    pub fn apply(&mut self, cmd: &Command) -> MjResult<()> {
        match cmd {
            Command::Goal(g) => self.tracker.goal = *g,
            Command::Wrench {
                body,
                wrench,
                duration_s,
            } => {
                if self.nwrench == MAX_WRENCHES {
                    return Err(MjError::Runtime(format!(
                        "too many concurrent wrenches (max {MAX_WRENCHES})"
                    )));
                }
                self.wrenches[self.nwrench] = (*body, *wrench, self.data.time() + duration_s);
                self.nwrench += 1;
            }
            Command::BodyState {
                qpos_adr,
                dof_adr,
                pos,
                quat,
                linvel,
                angvel,
            } => {
                let n = quat.iter().map(|v| v * v).sum::<f64>().sqrt();
                let q = self.data.qpos_mut();
                q[*qpos_adr..qpos_adr + 3].copy_from_slice(pos);
                for i in 0..4 {
                    q[qpos_adr + 3 + i] = quat[i] / n;
                }
                let v = self.data.qvel_mut();
                v[*dof_adr..dof_adr + 3].copy_from_slice(linvel);
                v[dof_adr + 3..dof_adr + 6].copy_from_slice(angvel);
            }
            Command::Reset { scenario } => self.reset(*scenario)?,
            Command::Controller(c) => {
                self.cfg.controller = c.clone();
                self.pipe.set_config(c, self.cfg.scene.timestep_s);
            }
            Command::InjectDivergence => {
                self.data.qvel_mut()[0] = f64::NAN;
            }
        }
        Ok(())
    }

    fn apply_wrenches(&mut self) {
        let t = self.data.time();
        let mut i = 0;
        while i < self.nwrench {
            if t >= self.wrenches[i].2 {
                let (b, _, _) = self.wrenches[i];
                self.data.xfrc_applied_mut()[6 * b..6 * b + 6].fill(0.0);
                self.wrenches[i] = self.wrenches[self.nwrench - 1];
                self.nwrench -= 1;
            } else {
                i += 1;
            }
        }
        let xf = self.data.xfrc_applied_mut();
        xf.fill(0.0);
        for &(b, w, _) in &self.wrenches[..self.nwrench] {
            for j in 0..6 {
                xf[6 * b + j] += w[j];
            }
        }
    }

    /// One physics step following `plan` (or holding still if `plan` is `None`).
    /// On a simulation fault the episode restarts and the error is returned.
    pub fn step(&mut self, plan: Option<&Plan>) -> Result<Option<Outcome>, String> {
        if self.nwrench > 0 || self.data.xfrc_applied().iter().any(|v| *v != 0.0) {
            self.apply_wrenches();
        }
        let r = match plan {
            Some(p) => self.pipe.step(&mut self.data, p),
            None => {
                let h = *self.pipe.filter.state();
                self.pipe.step_to(&mut self.data, &h)
            }
        };
        match r {
            Ok(e) => {
                self.tracking = e;
                Ok(self.tracker.update(&self.data, &self.scene.index))
            }
            Err(e) => {
                self.faults += 1;
                let scenario = self.tracker.scenario;
                let msg = format!("t={:.3}s: {e}; episode reset", self.data.time());
                if let Err(e2) = self.reset(scenario) {
                    return Err(format!("{msg}; reset failed: {e2}"));
                }
                Err(msg)
            }
        }
    }
}

/// Fixed-bucket latency histogram (1 µs buckets up to 50 ms); records without allocating.
#[derive(Debug, Clone)]
pub struct Histogram {
    buckets: Vec<u32>,
    count: u64,
    max_ns: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Histogram {
            buckets: vec![0; 50_000],
            count: 0,
            max_ns: 0,
        }
    }
}

impl Histogram {
    /// Records one sample.
    pub fn record(&mut self, d: Duration) {
        let ns = d.as_nanos() as u64;
        let b = ((ns / 1000) as usize).min(self.buckets.len() - 1);
        self.buckets[b] += 1;
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
    }
    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.count
    }
    /// The q-quantile in seconds (bucket upper edge).
    pub fn quantile_s(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let target = ((self.count as f64) * q).ceil().max(1.0) as u64;
        let mut acc = 0u64;
        for (i, &c) in self.buckets.iter().enumerate() {
            acc += c as u64;
            if acc >= target {
                return (i + 1) as f64 * 1e-6;
            }
        }
        self.max_s()
    }
    /// Maximum in seconds.
    pub fn max_s(&self) -> f64 {
        self.max_ns as f64 * 1e-9
    }
    /// Clears all samples.
    pub fn clear(&mut self) {
        self.buckets.fill(0);
        self.count = 0;
        self.max_ns = 0;
    }
}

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
        let mut b = match self.free_rx.try_recv() {
            Ok(b) => b,
            Err(_) => match self.full_rx.try_recv() {
                // The consumer is behind: recycle its oldest unread snapshot.
                Ok(b) => b,
                Err(_) => return false,
            },
        };
        b.fill(core, tick);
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

/// Counters of the realtime plant, readable from any thread.
#[derive(Debug, Default)]
pub struct PlantStats {
    /// Ticks stepped.
    pub ticks: AtomicU64,
    /// Ticks skipped because the loop fell more than a period behind.
    pub missed: AtomicU64,
    /// Faults.
    pub faults: AtomicU64,
    /// Tick lateness p50/p99/max over the last report window (ns).
    pub late_p50_ns: AtomicU64,
    /// p99 (ns).
    pub late_p99_ns: AtomicU64,
    /// max (ns).
    pub late_max_ns: AtomicU64,
    /// Plan age at use, last tick (ns).
    pub plan_age_ns: AtomicU64,
}

/// Handles to a running realtime plant.
pub struct RealtimePlant {
    /// Join handle; the thread returns its core and lateness histogram.
    pub handle: std::thread::JoinHandle<(PlantCore, Histogram)>,
    /// Set to stop the thread.
    pub stop: Arc<AtomicBool>,
    /// Live counters.
    pub stats: Arc<PlantStats>,
}

/// Options of the realtime loop.
#[derive(Clone)]
pub struct RealtimeOptions {
    /// Tick period.
    pub period: Duration,
    /// Busy-wait before each deadline.
    pub spin: Duration,
    /// Publish to `state_link` every this many ticks.
    pub state_every: u64,
    /// Plans older than this (sim s) are not followed; the pads hold still.
    pub max_plan_age_s: f64,
    /// Stop after this many ticks (None = until `stop`).
    pub max_ticks: Option<u64>,
    /// Start the next scenario automatically when an episode ends.
    pub auto_reset: bool,
    /// Lock-step (virtual time, `measured`/`modeled` timing): instead of following the
    /// wall clock, the plant publishes a snapshot to the planner and waits; the planner
    /// answers on this channel with the replan's compute time c (s) after storing the
    /// plan; the plant then runs c of simulated time on the previous plan, switches to the
    /// new one and publishes the next snapshot. The same rule as `episode`/`bench`.
    pub lockstep: Option<Receiver<f64>>,
    /// The timing mode written into episode records (`realtime`, or the lock-step mode).
    pub timing: &'static str,
    /// SCHED_FIFO priority of the plant thread in realtime (0 = the normal scheduler).
    pub rt_priority: i32,
}

/// Puts the calling thread on SCHED_FIFO at `priority` (Linux); a refusal (no privilege) is
/// logged and the thread stays on the normal scheduler.
fn set_realtime_priority(priority: i32) {
    if priority <= 0 {
        return;
    }
    #[cfg(target_os = "linux")]
    {
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: `param` is a valid sched_param that outlives the call; pthread_self is
        // the calling thread.
        let r =
            unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if r == 0 {
            tracing::info!("plant thread on SCHED_FIFO priority {priority}");
        } else {
            tracing::warn!(
                "plant.rt_priority = {priority}: SCHED_FIFO refused ({}); the plant thread runs on the normal scheduler (grant CAP_SYS_NICE or an rtprio limit, or set planner.nice = 10 so the rollouts yield to it)",
                std::io::Error::from_raw_os_error(r)
            );
        }
    }
}

/// Runs `core` on a dedicated OS thread at the configured rate against the wall clock.
pub fn spawn_realtime(
    mut core: PlantCore,
    plans: Arc<PlanSlot>,
    commands: Receiver<Stamped>,
    planner_link: SnapshotLink,
    state_link: Option<SnapshotLink>,
    events: Sender<PlantEvent>,
    opts: RealtimeOptions,
) -> std::io::Result<RealtimePlant> {
    let stop = Arc::new(AtomicBool::new(false));
    let stats = Arc::new(PlantStats::default());
    let (stop2, stats2) = (stop.clone(), stats.clone());
    let handle = std::thread::Builder::new()
        .name("plant".into())
        .spawn(move || {
            if opts.lockstep.is_none() {
                set_realtime_priority(opts.rt_priority);
            }
            let mut hist = Histogram::default();
            let mut window = Histogram::default();
            let start = Instant::now();
            let mut deadline = start;
            let mut tick: u64 = 0;
            let mut holding = false;
            // Lock-step: the plan in use, and the ticks still owed to it before switching.
            let mut active = plans.current.load_full();
            let mut owed: u64 = 0;
            let dt = core.cfg.scene.timestep_s;
            // Replans in the current episode: plan sequence numbers since its start (time
            // going backwards marks a reset, by command or automatic).
            let mut seq0 = plans.current.load().0;
            let mut last_t = core.data.time();
            'ticks: while !stop2.load(Ordering::Relaxed) {
                if opts.max_ticks.is_some_and(|m| tick >= m) {
                    break;
                }
                if let Some(rx) = &opts.lockstep {
                    if owed == 0 {
                        if tick > 0 {
                            active = plans.current.load_full();
                        }
                        planner_link.publish(&core, tick, active.0, 0.0);
                        loop {
                            match rx.recv_timeout(Duration::from_millis(50)) {
                                Ok(c) => {
                                    owed = ((c / dt).round() as u64).max(1);
                                    break;
                                }
                                Err(crossbeam_channel::RecvTimeoutError::Timeout) => {
                                    if stop2.load(Ordering::Relaxed) {
                                        break 'ticks;
                                    }
                                }
                                Err(_) => break 'ticks,
                            }
                        }
                    }
                    owed -= 1;
                }
                // Commands: applied between physics steps, never written from other threads.
                while let Ok(s) = commands.try_recv() {
                    match core.apply(&s.cmd) {
                        Ok(()) => {
                            core.last_cmd_id = s.id;
                            core.last_cmd_applied_unix_ns = unix_ns();
                            let _ = events.try_send(PlantEvent::Applied {
                                id: s.id,
                                latency_s: s.received.elapsed().as_secs_f64(),
                            });
                        }
                        Err(e) => {
                            let _ = events
                                .try_send(PlantEvent::Fault(format!("command {}: {e}", s.id)));
                        }
                    }
                }
                let guard = match opts.lockstep {
                    Some(_) => arc_swap::Guard::from_inner(active.clone()),
                    None => plans.current.load(),
                };
                let (seq, t_plan, ref plan) = **guard;
                if core.data.time() < last_t {
                    seq0 = seq;
                }
                last_t = core.data.time();
                let raw_age = core.data.time() - t_plan;
                let age = raw_age.max(0.0);
                stats2
                    .plan_age_ns
                    .store((age * 1e9) as u64, Ordering::Relaxed);
                // A plan from before an episode reset lies in the future of the new
                // episode's clock: it is not followed either (the pads hold still until a
                // plan for the new episode arrives).
                let use_plan = raw_age >= -1e-9 && age <= opts.max_plan_age_s;
                if use_plan == holding {
                    holding = !use_plan;
                    let msg = if holding && raw_age < 0.0 {
                        format!("plan {seq} predates the episode reset: holding the pads still")
                    } else if holding {
                        format!(
                            "plan {seq} is {age:.3} s old (> plant.max_plan_age_s {}): holding the pads still",
                            opts.max_plan_age_s
                        )
                    } else {
                        format!("fresh plan {seq}: following plans again")
                    };
                    let _ = events.try_send(PlantEvent::Fault(msg));
                }
                match core.step(use_plan.then_some(plan)) {
                    Ok(Some(_)) => {
                        let replans = seq.saturating_sub(seq0);
                        let r = core.result(replans, opts.timing, start.elapsed().as_secs_f64());
                        let _ = events.try_send(PlantEvent::EpisodeEnd(r));
                        let next = if opts.auto_reset {
                            (core.tracker.scenario + 1) % core.scene.index.nbox()
                        } else {
                            core.tracker.scenario
                        };
                        if let Err(e) = core.reset(next) {
                            let _ = events.try_send(PlantEvent::Fault(e.to_string()));
                        }
                    }
                    Ok(None) => {}
                    Err(e) => {
                        stats2.faults.fetch_add(1, Ordering::Relaxed);
                        let _ = events.try_send(PlantEvent::Fault(e));
                    }
                }
                drop(guard);
                tick += 1;
                stats2.ticks.store(tick, Ordering::Relaxed);
                if opts.lockstep.is_none() {
                    planner_link.publish(&core, tick, seq, age);
                }
                if let Some(l) = &state_link {
                    if tick.is_multiple_of(opts.state_every) {
                        l.publish(&core, tick, seq, age);
                    }
                }
                if opts.lockstep.is_some() {
                    // Virtual time: no deadlines, no lateness.
                    continue;
                }
                // Deadline scheduling.
                deadline += opts.period;
                let now = Instant::now();
                if now > deadline + opts.period {
                    let behind = ((now - deadline).as_nanos() / opts.period.as_nanos()) as u32;
                    stats2.missed.fetch_add(behind as u64, Ordering::Relaxed);
                    deadline += opts.period * behind;
                }
                let now = Instant::now();
                if deadline > now + opts.spin {
                    std::thread::sleep(deadline - now - opts.spin);
                }
                while Instant::now() < deadline {
                    std::hint::spin_loop();
                }
                let late = Instant::now().saturating_duration_since(deadline);
                hist.record(late);
                window.record(late);
                if window.count() >= 500 {
                    stats2
                        .late_p50_ns
                        .store((window.quantile_s(0.5) * 1e9) as u64, Ordering::Relaxed);
                    stats2
                        .late_p99_ns
                        .store((window.quantile_s(0.99) * 1e9) as u64, Ordering::Relaxed);
                    stats2
                        .late_max_ns
                        .store((window.max_s() * 1e9) as u64, Ordering::Relaxed);
                    window.clear();
                }
            }
            (core, hist)
        })?;
    Ok(RealtimePlant {
        handle,
        stop,
        stats,
    })
}
