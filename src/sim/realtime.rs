//! The plant on its own OS thread: 500 Hz against the wall clock with deadline scheduling
//! (sleep most of the way, then spin), or lock-step on virtual time for `measured` and
//! `modeled` timing. Commands are applied between physics steps; lateness is recorded
//! without allocating.

use super::plant::{PlantCore, PlantEvent, Stamped};
use super::record::{Applied, PlantRecorder};
use super::snapshot::{unix_ns, PlanSlot, SnapshotLink};
use crate::plan::Plan;
use crossbeam_channel::{Receiver, RecvTimeoutError, Sender};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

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
    /// Samples of at least `d` (to the bucket: 1 µs).
    pub fn count_at_least(&self, d: Duration) -> u64 {
        let b = ((d.as_nanos() / 1000) as usize).min(self.buckets.len() - 1);
        self.buckets[b..].iter().map(|&c| c as u64).sum()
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
    /// Recording: every tick's state and every applied command, to a writer thread.
    pub record: Option<PlantRecorder>,
}

/// Runs `core` on a dedicated OS thread at the configured rate against the wall clock, or
/// in lock-step with the planner when `opts.lockstep` is set.
pub fn spawn_realtime(
    core: PlantCore,
    plans: Arc<PlanSlot>,
    commands: Receiver<Stamped>,
    planner_link: SnapshotLink,
    state_link: Option<SnapshotLink>,
    events: Sender<PlantEvent>,
    opts: RealtimeOptions,
) -> std::io::Result<RealtimePlant> {
    let stop = Arc::new(AtomicBool::new(false));
    let stats = Arc::new(PlantStats::default());
    let delay = super::estimate::DelayLine::start(&core.cfg, &core);
    let mut lp = PlantLoop {
        delay,
        active: plans.current.load_full(),
        seq0: plans.current.load().0,
        stale_to: None,
        last_t: core.data.time(),
        core,
        plans,
        commands,
        planner_link,
        state_link,
        events,
        stop: stop.clone(),
        stats: stats.clone(),
        hist: Histogram::default(),
        window: Histogram::default(),
        start: Instant::now(),
        tick: 0,
        hold: Hold::Following,
        owed: 0,
        opts,
        scheduled: Vec::with_capacity(MAX_SCHEDULED),
    };
    let handle = std::thread::Builder::new()
        .name("plant".into())
        .spawn(move || {
            let rt = match lp.opts.lockstep {
                None => lp.opts.rt_priority,
                Some(_) => 0,
            };
            crate::os::set_realtime_priority(rt, "plant.rt_priority");
            lp.run();
            (lp.core, lp.hist)
        })?;
    Ok(RealtimePlant {
        handle,
        stop,
        stats,
    })
}

/// Whether the plant follows plan `seq`, `raw_age` s old (simulation time since it was
/// computed): not when it predates the latest episode reset (`seq <= stale_to`, the plan in
/// use when the reset came; or lying in the future of the episode's clock), nor once it is
/// older than `max_age_s`. The pads hold still until a plan for the new episode arrives.
/// Replay applies the same rule.
pub fn follows(seq: u64, stale_to: Option<u64>, raw_age: f64, max_age_s: f64) -> bool {
    Hold::of(seq, stale_to, raw_age, max_age_s) == Hold::Following
}

/// Whether the plant follows the plan in use or holds the pads still, and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Hold {
    Following,
    /// The plan predates the latest episode reset (see [`follows`]).
    Reset,
    /// The plan is older than `plant.max_plan_age_s`.
    Stale,
}

impl Hold {
    /// The rule of [`follows`], with the reason when the plan is not followed.
    fn of(seq: u64, stale_to: Option<u64>, raw_age: f64, max_age_s: f64) -> Hold {
        if stale_to.is_some_and(|s| seq <= s) || raw_age < -1e-9 {
            Hold::Reset
        } else if raw_age.max(0.0) > max_age_s {
            Hold::Stale
        } else {
            Hold::Following
        }
    }
}

/// The scenario an episode that just ended restarts on: the next one if `advance`.
pub fn next_scenario(core: &PlantCore, advance: bool) -> usize {
    if advance {
        (core.tracker.scenario + 1) % core.scene.index.nbox()
    } else {
        core.tracker.scenario
    }
}

/// The plant thread's state between ticks.
struct PlantLoop {
    core: PlantCore,
    plans: Arc<PlanSlot>,
    commands: Receiver<Stamped>,
    planner_link: SnapshotLink,
    state_link: Option<SnapshotLink>,
    events: Sender<PlantEvent>,
    opts: RealtimeOptions,
    stop: Arc<AtomicBool>,
    stats: Arc<PlantStats>,
    hist: Histogram,
    window: Histogram,
    start: Instant,
    tick: u64,
    /// Whether the pads follow the plan in use, or hold still and why.
    hold: Hold,
    /// Lock-step: the plan in use, and the ticks still owed to it before switching.
    active: Arc<(u64, f64, Plan)>,
    owed: u64,
    /// Replans in the current episode: plan sequence numbers since its start (time going
    /// backwards marks a reset, by command or automatic).
    seq0: u64,
    /// The plan in use when the latest episode reset came: it and every earlier plan
    /// predate the reset (`None` before the first reset).
    stale_to: Option<u64>,
    last_t: f64,
    /// The states the planner is handed `estimate.delay_s` late (fixed at start); `None`:
    /// it gets the newest.
    delay: Option<super::estimate::DelayLine>,
    /// Commands waiting for their episode time (at most [`MAX_SCHEDULED`]; preallocated).
    scheduled: Vec<Stamped>,
}

/// Commands that may wait for their episode time at once; one more is refused.
pub const MAX_SCHEDULED: usize = 16;

impl PlantLoop {
    fn run(&mut self) {
        let mut deadline = self.start;
        while !self.stop.load(Ordering::Relaxed) {
            if self.opts.max_ticks.is_some_and(|m| self.tick >= m) {
                break;
            }
            if self.opts.lockstep.is_some() && !self.lockstep_wait() {
                break;
            }
            self.apply_commands();
            let (seq, age) = self.step_once();
            self.tick += 1;
            if let Some(r) = &mut self.opts.record {
                r.tick(self.tick, seq, &self.core.data);
            }
            self.stats.ticks.store(self.tick, Ordering::Relaxed);
            if let Some(d) = &mut self.delay {
                d.push(&self.core, self.tick);
            }
            if self.opts.lockstep.is_none() {
                self.publish_to_planner(seq, age);
            }
            if let Some(l) = &self.state_link {
                if self.tick.is_multiple_of(self.opts.state_every) {
                    l.publish(&self.core, self.tick, seq, age);
                }
            }
            if self.opts.lockstep.is_none() {
                deadline = self.wait_for_deadline(deadline);
            }
        }
        if let Some(r) = &mut self.opts.record {
            r.flush();
        }
    }

    /// Hands the planner the plant's state, `estimate.delay_s` late if configured.
    fn publish_to_planner(&self, seq: u64, age: f64) {
        match self.delay.as_ref().and_then(|d| d.delayed()) {
            Some(late) => self.planner_link.publish_snapshot(late, seq, age),
            None => self.planner_link.publish(&self.core, self.tick, seq, age),
        };
    }

    /// Lock-step: once the ticks owed to the active plan are spent, switch to the newest
    /// plan, publish a snapshot to the planner and wait for its compute time. False when
    /// the loop must stop.
    fn lockstep_wait(&mut self) -> bool {
        let Some(rx) = &self.opts.lockstep else {
            return true;
        };
        if self.owed == 0 {
            if self.tick > 0 {
                self.active = self.plans.current.load_full();
            }
            self.publish_to_planner(self.active.0, 0.0);
            let dt = self.core.cfg.scene.timestep_s;
            loop {
                match rx.recv_timeout(Duration::from_millis(50)) {
                    Ok(c) => {
                        self.owed = ((c / dt).round() as u64).max(1);
                        break;
                    }
                    Err(RecvTimeoutError::Timeout) => {
                        if self.stop.load(Ordering::Relaxed) {
                            return false;
                        }
                    }
                    Err(_) => return false,
                }
            }
        }
        self.owed -= 1;
        true
    }

    /// Commands: applied between physics steps, never written from other threads.
    fn apply_commands(&mut self) {
        let now_s = self.core.tracker.elapsed(self.core.data.time());
        while let Ok(s) = self.commands.try_recv() {
            match s.at_episode_s {
                Some(at) if at > now_s + 1e-9 => {
                    if self.scheduled.len() < MAX_SCHEDULED {
                        self.scheduled.push(s);
                    } else {
                        let why = format!("{MAX_SCHEDULED} commands already wait for their time");
                        self.refuse(s, why);
                    }
                }
                _ => self.apply_one(s),
            }
        }
        while let Some(i) = self
            .scheduled
            .iter()
            .position(|s| s.at_episode_s.is_some_and(|at| at <= now_s + 1e-9))
        {
            let s = self.scheduled.remove(i);
            self.apply_one(s);
        }
    }

    /// Applies one command now, reports it and records it as applied.
    fn apply_one(&mut self, s: Stamped) {
        let now = unix_ns();
        let error = match self.core.apply(&s.cmd) {
            Ok(()) => {
                if matches!(s.cmd, super::plant::Command::Reset { .. }) {
                    if let Some(d) = &mut self.delay {
                        d.clear();
                    }
                }
                self.core.last_cmd_id = s.id;
                self.core.last_cmd_applied_unix_ns = now;
                self.core.last_cmd_received_unix_ns = s.received_unix_ns;
                let _ = self.events.try_send(PlantEvent::Applied {
                    id: s.id,
                    latency_s: s.received.elapsed().as_secs_f64(),
                });
                None
            }
            Err(e) => {
                let msg = format!("command {}: {e}", s.id);
                let _ = self.events.try_send(PlantEvent::Fault(msg));
                Some(e.to_string())
            }
        };
        self.record_applied(s, error, now);
    }

    /// Reports and records a command the plant did not apply.
    fn refuse(&mut self, s: Stamped, why: String) {
        let _ = self
            .events
            .try_send(PlantEvent::Fault(format!("command {}: {why}", s.id)));
        self.record_applied(s, Some(why), unix_ns());
    }

    fn record_applied(&mut self, cmd: Stamped, error: Option<String>, unix_ns: u64) {
        if let Some(r) = &mut self.opts.record {
            r.applied(Applied {
                tick: self.tick,
                cmd,
                error,
                unix_ns,
            });
        }
    }

    /// One physics step on the plan in use (or holding still if it is stale); ends and
    /// restarts episodes. Returns the plan's sequence number and age.
    fn step_once(&mut self) -> (u64, f64) {
        let guard = match self.opts.lockstep {
            Some(_) => arc_swap::Guard::from_inner(self.active.clone()),
            None => self.plans.current.load(),
        };
        let (seq, t_plan, ref plan) = **guard;
        if self.core.data.time() < self.last_t {
            self.seq0 = seq;
            self.stale_to = Some(seq);
        }
        self.last_t = self.core.data.time();
        let raw_age = self.core.data.time() - t_plan;
        let age = raw_age.max(0.0);
        self.stats
            .plan_age_ns
            .store((age * 1e9) as u64, Ordering::Relaxed);
        let hold = Hold::of(seq, self.stale_to, raw_age, self.opts.max_plan_age_s);
        let use_plan = hold == Hold::Following;
        if hold != self.hold {
            self.hold = hold;
            self.report_staleness(seq, age);
        }
        match self.core.step(use_plan.then_some(plan)) {
            Ok(Some(_)) => self.end_episode(seq, self.opts.auto_reset),
            Ok(None) => {}
            Err(e) => {
                // The episode ends with the `fault` outcome and restarts on its scenario.
                self.stats.faults.fetch_add(1, Ordering::Relaxed);
                let msg = format!("{e}; episode reset");
                let _ = self.events.try_send(PlantEvent::Fault(msg));
                self.end_episode(seq, false);
            }
        }
        (seq, age)
    }

    /// Reports each change of [`Hold`] (a plan from before a reset is held for that reason
    /// however old it grows).
    fn report_staleness(&self, seq: u64, age: f64) {
        let msg = match self.hold {
            Hold::Reset => format!("plan {seq} predates the episode reset: holding the pads still"),
            Hold::Stale => format!(
                "plan {seq} is {age:.3} s old (> plant.max_plan_age_s {}): holding the pads still",
                self.opts.max_plan_age_s
            ),
            Hold::Following => format!("fresh plan {seq}: following plans again"),
        };
        let _ = self.events.try_send(PlantEvent::Fault(msg));
    }

    /// Reports the episode's result and starts the next one (the next scenario if
    /// `advance`, else the same).
    fn end_episode(&mut self, seq: u64, advance: bool) {
        let replans = seq.saturating_sub(self.seq0);
        let wall_s = self.start.elapsed().as_secs_f64();
        let r = self.core.result(replans, self.opts.timing, wall_s);
        let _ = self.events.try_send(PlantEvent::EpisodeEnd(Box::new(r)));
        if let Err(e) = self.core.reset(next_scenario(&self.core, advance)) {
            let _ = self.events.try_send(PlantEvent::Fault(e.to_string()));
        }
        if let Some(d) = &mut self.delay {
            d.clear();
        }
    }

    /// Deadline scheduling: sleep most of the way, then spin; records the lateness.
    fn wait_for_deadline(&mut self, mut deadline: Instant) -> Instant {
        let period = self.opts.period;
        deadline += period;
        let now = Instant::now();
        if now > deadline + period {
            let behind = ((now - deadline).as_nanos() / period.as_nanos()) as u32;
            self.stats
                .missed
                .fetch_add(behind as u64, Ordering::Relaxed);
            deadline += period * behind;
        }
        let now = Instant::now();
        if deadline > now + self.opts.spin {
            std::thread::sleep(deadline - now - self.opts.spin);
        }
        while Instant::now() < deadline {
            std::hint::spin_loop();
        }
        let late = Instant::now().saturating_duration_since(deadline);
        self.hist.record(late);
        self.window.record(late);
        if self.window.count() >= 500 {
            let st = &self.stats;
            let ns = |s: f64| (s * 1e9) as u64;
            st.late_p50_ns
                .store(ns(self.window.quantile_s(0.5)), Ordering::Relaxed);
            st.late_p99_ns
                .store(ns(self.window.quantile_s(0.99)), Ordering::Relaxed);
            st.late_max_ns
                .store(ns(self.window.max_s()), Ordering::Relaxed);
            self.window.clear();
        }
        deadline
    }
}
