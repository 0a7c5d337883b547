//! `singulate bench --timing realtime`: one episode at a time through the daemon's own
//! threads (the 500 Hz plant on the wall clock, SCHED_FIFO where allowed, and the planner
//! thread on its pool), without Zenoh. Each episode's row is the lock-step bench's, plus
//! what only the wall clock shows: the replanning rate each plan was made at, the N rate
//! holding chose, the age of the plan the plant followed, tick lateness and missed ticks.

use super::threads::start_threads;
use crate::config::{Config, TimingMode};
use crate::sim::episode::{quantile, EpisodeResult, RateFigures, RealtimeFigures, LATE_TICK_MS};
use crate::sim::PlantEvent;
use anyhow::{anyhow, Context};
use crossbeam_channel::select;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// How often the plan age is sampled (the plant publishes the age of its last tick).
const AGE_SAMPLE: Duration = Duration::from_millis(10);
/// Wall time allowed beyond `episode.duration_s` before the episode counts as lost.
const GRACE_S: f64 = 15.0;

/// Runs one episode of `scenario` with planner seed `seed` in realtime and returns its row.
pub fn run_episode(cfg: &Config, scenario: usize, seed: u64) -> anyhow::Result<EpisodeResult> {
    let mut c = cfg.clone();
    c.planner.seed = seed;
    c.episode.scenario = scenario;
    c.episode.auto_reset = false;
    let (_commands, cmd_rx) = crossbeam_channel::bounded(1);
    let (_params, param_rx) = crossbeam_channel::bounded(1);
    let t = start_threads(&c, TimingMode::Realtime, cmd_rx, param_rx, None, false)
        .context("starting the plant and planner threads")?;
    let deadline = Instant::now() + Duration::from_secs_f64(c.episode.duration_s + GRACE_S);
    let mut log = Log::default();
    let mut next_age = Instant::now() + AGE_SAMPLE;
    let result = loop {
        if Instant::now() > deadline {
            break Err(anyhow!(
                "no episode end within {:.0} s of wall time",
                c.episode.duration_s + GRACE_S
            ));
        }
        let wait = next_age.saturating_duration_since(Instant::now());
        select! {
            recv(t.plans) -> p => if let Ok(p) = p {
                let dt = c.planner.dt_s * p.stride as f64;
                log.plan(p.rollouts, dt, t.planner_stats.degraded.load(Ordering::Relaxed));
            },
            recv(t.events) -> e => match e {
                Ok(PlantEvent::EpisodeEnd(r)) => break Ok(*r),
                Ok(PlantEvent::Fault(f)) => tracing::debug!("plant: {f}"),
                Ok(PlantEvent::Applied { .. }) => {}
                Err(_) => break Err(anyhow!("the plant thread ended")),
            },
            default(wait) => {
                let age = t.plant.stats.plan_age_ns.load(Ordering::Relaxed);
                log.ages.push(age as f64 * 1e-9);
                next_age += AGE_SAMPLE;
            },
        }
        while let Ok(f) = t.faults.try_recv() {
            tracing::warn!("planner: {f}");
        }
    };
    t.planner_stop.store(true, Ordering::Relaxed);
    t.plant.stop.store(true, Ordering::Relaxed);
    let _ = t.planner.join();
    let missed = t.plant.stats.missed.load(Ordering::Relaxed);
    let (_, hist) = t
        .plant
        .handle
        .join()
        .map_err(|_| anyhow!("the plant thread panicked"))?;
    let mut r = result?;
    r.rate = RateFigures::of(&log.periods(), &log.rollouts, &log.dts, log.degraded);
    let late = Duration::from_secs_f64(LATE_TICK_MS * 1e-3);
    r.realtime = Some(RealtimeFigures {
        replan_hz_p10: r.rate.as_ref().map_or(0.0, |x| x.replan_hz_p10),
        plan_age_s: quantile(&mut log.ages, 0.5),
        plan_age_p99_s: quantile(&mut log.ages, 0.99),
        late_ticks: hist.count_at_least(late),
        missed_ticks: missed,
        lateness_p99_ms: hist.quantile_s(0.99) * 1e3,
        max_lateness_ms: hist.max_s() * 1e3,
    });
    // On the wall clock the row's rate is the median of the plan-to-plan rates.
    if let Some(x) = &r.rate {
        r.replan_hz = x.replan_hz_p50;
    }
    Ok(r)
}

/// What the episode's loop saw.
#[derive(Default)]
struct Log {
    /// When each plan arrived.
    arrivals: Vec<Instant>,
    /// Its rollouts.
    rollouts: Vec<usize>,
    /// Their step (s).
    dts: Vec<f64>,
    /// Plans made while rate holding reported degraded.
    degraded: usize,
    /// Plan age samples (s).
    ages: Vec<f64>,
}

impl Log {
    fn plan(&mut self, rollouts: usize, dt: f64, degraded: bool) {
        self.arrivals.push(Instant::now());
        self.rollouts.push(rollouts);
        self.dts.push(dt);
        self.degraded += degraded as usize;
    }

    /// The time from each plan to the next (s).
    fn periods(&self) -> Vec<f64> {
        self.arrivals
            .windows(2)
            .map(|w| (w[1] - w[0]).as_secs_f64())
            .collect()
    }
}
