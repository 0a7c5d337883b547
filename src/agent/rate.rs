//! Holding the replanning rate (`planner.target_hz`): the paper's finding is that the rate
//! decides success, so when a replan would take longer than 1/target_hz the agent plans
//! with a coarser rollout step (`planner.dt_s` × m, up to `planner.dt_max_s`, over the same
//! horizon) and, when even the coarsest step is too slow for all of them, with fewer
//! rollouts, down to `planner.rollouts_min`, instead of replanning more slowly.
//! With `planner.keep_reference_rate` the target is the rate the configuration replans at
//! with its full N on the modeled reference machine ([`super::timing::REFERENCE`]): the
//! same episodes there, coarser or fewer rollouts on a slower or busier machine.
//!
//! The time of a replan is modeled as `overhead + per_rollout × N × steps(m) / steps(1)`.
//! In `modeled` timing that is [`modeled_compute_at`] itself, so the choice is deterministic
//! and the same on every host; in `measured` and `realtime` timing `per_rollout` is learned
//! from the measured compute times (an exponential average), so a busy machine lowers N.

use super::timing::{modeled_compute_at, modeled_compute_s, reference_compute_s};
use crate::config::{Config, TimingMode};

/// Weight of the newest measurement in the per-rollout average (measured timings).
const EMA_WEIGHT: f64 = 0.2;
/// Hysteresis of the degraded report: entered above this share of the target period at
/// `rollouts_min`, left below [`LEAVE_DEGRADED`].
const ENTER_DEGRADED: f64 = 1.05;
/// See [`ENTER_DEGRADED`].
const LEAVE_DEGRADED: f64 = 0.95;
/// Iterations in a row the condition must hold before the degraded report changes (a
/// measured machine's noise would otherwise toggle it every few replans).
const PERSIST: u32 = 5;

/// What the rate holder decided for the last iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateView {
    /// The target replanning rate (Hz).
    pub target_hz: f64,
    /// Rollouts of the iteration.
    pub rollouts: usize,
    /// Its rollout step as a multiple of `planner.dt_s` (1: the configured step).
    pub stride: usize,
    /// Its rollout step (s): `planner.dt_s` × `stride`.
    pub rollout_dt_s: f64,
    /// The predicted compute time at that N (s).
    pub predicted_s: f64,
    /// Even `rollouts_min` at the coarsest step cannot hold the target (for 5 iterations
    /// in a row; as long as it has not held it for 5 in a row again).
    pub degraded: bool,
}

/// Chooses each iteration's N so that a replan fits the target period.
#[derive(Debug, Clone)]
pub struct RateHolder {
    /// The target period (s): 1/target_hz, or the reference machine's replan time.
    period_s: f64,
    target_hz: f64,
    n_min: usize,
    n_max: usize,
    /// The coarsest stride (`planner.dt_max_s` / `planner.dt_s`).
    m_max: usize,
    overhead_s: f64,
    /// Seconds per rollout: the modeled value at start, learned when measured.
    per_rollout_s: f64,
    last: RateView,
    /// Iterations in a row that asked to change the degraded report.
    pending: u32,
}

/// The replanning rate `cfg` holds (Hz; 0 when N is fixed): `planner.target_hz`, or the
/// reference machine's rate under `planner.keep_reference_rate`.
pub fn target_hz(cfg: &Config) -> f64 {
    RateHolder::new(cfg).map_or(0.0, |r| r.target_hz)
}

impl RateHolder {
    /// The holder `cfg` asks for, or `None` when `planner.target_hz` is 0 and
    /// `planner.keep_reference_rate` false (N fixed).
    pub fn new(cfg: &Config) -> Option<RateHolder> {
        let p = &cfg.planner;
        let (period_s, target_hz) = match (p.target_hz > 0.0, p.keep_reference_rate) {
            (true, _) => (1.0 / p.target_hz, p.target_hz),
            (false, true) => {
                let period_s = reference_compute_s(cfg, p.rollouts);
                (period_s, 1.0 / period_s)
            }
            (false, false) => return None,
        };
        let overhead_s = cfg.timing.overhead_s;
        let per_rollout_s = modeled_compute_s(cfg, 1) - overhead_s;
        Some(RateHolder {
            period_s,
            target_hz,
            n_min: p.rollouts_min.min(p.rollouts),
            n_max: p.rollouts,
            m_max: p.max_stride(),
            overhead_s,
            per_rollout_s,
            last: RateView {
                target_hz,
                rollouts: p.rollouts,
                stride: 1,
                rollout_dt_s: p.dt_s,
                predicted_s: 0.0,
                degraded: false,
            },
            pending: 0,
        })
    }

    /// N for the next iteration, and its rollout step ([`RateView::stride`]): the most
    /// rollouts in `[rollouts_min, rollouts]` that fit 1/target_hz at some stride m in
    /// `[1, dt_max_s / dt_s]`, at the finest such m (`rollouts_min` at the coarsest stride
    /// when none fits: degraded). A coarser step costs less than fewer candidates
    /// (results/realtime-rate/).
    pub fn next_rollouts(&mut self, cfg: &Config, timing: TimingMode) -> usize {
        let period = self.period_s * (1.0 + 1e-9);
        let predict = |n: usize, m: usize| match timing {
            TimingMode::Modeled => modeled_compute_at(cfg, n, m),
            TimingMode::Measured | TimingMode::Realtime => {
                self.overhead_s + self.per_rollout_s * n as f64 * step_share(cfg, m)
            }
        };
        let (n, m) = (self.n_min..=self.n_max)
            .rev()
            .find_map(|n| {
                (1..=self.m_max)
                    .find(|&m| predict(n, m) <= period)
                    .map(|m| (n, m))
            })
            .unwrap_or((self.n_min, self.m_max));
        let at_min = predict(self.n_min, self.m_max) / self.period_s;
        let asks = if self.last.degraded {
            at_min <= LEAVE_DEGRADED
        } else {
            at_min > ENTER_DEGRADED
        };
        self.pending = if asks { self.pending + 1 } else { 0 };
        let mut degraded = self.last.degraded;
        if self.pending >= PERSIST {
            degraded = !degraded;
            self.pending = 0;
        }
        self.last = RateView {
            target_hz: self.target_hz,
            rollouts: n,
            stride: m,
            rollout_dt_s: cfg.planner.dt_s * m as f64,
            predicted_s: predict(n, m),
            degraded,
        };
        n
    }

    /// Learns from an iteration of `n` rollouts at stride `stride` that took `compute_s`
    /// (measured timings only; the modeled time is known exactly).
    pub fn observe(
        &mut self,
        cfg: &Config,
        n: usize,
        stride: usize,
        compute_s: f64,
        timing: TimingMode,
    ) {
        if timing == TimingMode::Modeled || n == 0 || !compute_s.is_finite() {
            return;
        }
        let per = ((compute_s - self.overhead_s) / (n as f64 * step_share(cfg, stride))).max(1e-7);
        self.per_rollout_s += EMA_WEIGHT * (per - self.per_rollout_s);
    }

    /// The last decision.
    pub fn view(&self) -> RateView {
        self.last
    }
}

/// A rollout's steps at stride `m` as a share of its steps at `planner.dt_s` (the learned
/// per-rollout time is at stride 1).
fn step_share(cfg: &Config, m: usize) -> f64 {
    cfg.planner.horizon_steps_at(m) as f64 / cfg.planner.horizon_steps() as f64
}
