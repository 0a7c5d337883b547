//! One episode's result record (a bench row, the `<prefix>/episode` message): the referee's
//! figures with the configuration that produced them.

pub use crate::cell::referee::{EpisodeTracker, Outcome};
use crate::config::check::is_zero;
use serde::{Deserialize, Serialize};

fn unit_scales() -> [f64; 2] {
    [1.0, 1.0]
}

/// One episode's result, as written to JSON lines and published on `<prefix>/episode`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EpisodeResult {
    /// Scenario (focus box index).
    pub scenario: usize,
    /// Seed of the planner RNG.
    pub seed: u64,
    /// True on success.
    pub success: bool,
    /// success | focus_fell | other_fell | timeout | fault.
    pub outcome: Outcome,
    /// First time the goal was reached (s), null if never.
    pub reached_at_s: Option<f64>,
    /// Time held at the goal (s).
    pub held_s: f64,
    /// Episode duration actually simulated (s).
    pub duration_s: f64,
    /// Number of replans.
    pub replans: u64,
    /// Replans per simulated second.
    pub replan_hz: f64,
    /// Highest lift of the focus box above its start (m).
    pub max_lift_m: f64,
    /// Longest stretch at the goal without a break (s); `S_hold5` counts ≥ 5 s.
    #[serde(default)]
    pub longest_hold_s: f64,
    /// The focus box within the goal tolerance at the episode's end (`S_end`).
    #[serde(default)]
    pub at_goal_end: bool,
    /// Closest the focus box's centre came to the goal (m; 0 when not recorded).
    #[serde(default)]
    pub min_goal_dist_m: f64,
    /// The focus box's distance to the goal at the episode's start (m; 0 when not recorded).
    #[serde(default)]
    pub start_goal_dist_m: f64,
    /// Planner name.
    pub planner: String,
    /// Rollouts per iteration.
    pub rollouts: usize,
    /// MPPI η band.
    pub eta: [f64; 2],
    /// CEM elite fraction.
    pub elite_frac: f64,
    /// Timing mode.
    pub timing: String,
    /// `modeled` timing: rollout steps per second per worker of the reference machine.
    #[serde(default)]
    pub steps_per_s: f64,
    /// `modeled` timing: the reference machine's workers.
    #[serde(default)]
    pub modeled_workers: usize,
    /// Cores of the host that computed the episode (results do not depend on it in
    /// `modeled` timing).
    #[serde(default)]
    pub host_cores: usize,
    /// The plant's `[mismatch]` draw: (mass scale, friction scale).
    #[serde(default = "unit_scales")]
    pub mismatch: [f64; 2],
    /// `[plant.model]`: box mass, box friction, box size, pad friction (0 = as `[scene]`).
    #[serde(default)]
    pub plant_model: [f64; 4],
    /// `[estimate]`: pose noise (m, rad) and delay (s) of the planner's view.
    #[serde(default)]
    pub estimate: [f64; 3],
    /// `estimate.rate_hz`: how often the box poses are measured (0 = at every replan).
    #[serde(default)]
    pub estimate_rate_hz: f64,
    /// `planner.robust`: model variants per candidate (0 = off).
    #[serde(default)]
    pub robust_variants: usize,
    /// `planner.robust`: the aggregation (`mean`, `worst`, `cvar0.5`; empty when off).
    #[serde(default)]
    pub robust_risk: String,
    /// The rate held (`planner.target_hz`, or the reference rate under
    /// `planner.keep_reference_rate`; 0: N fixed; not written at 0).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub target_hz: f64,
    /// Rate holding (on unless N is fixed): the rates and N it planned at (absent when
    /// off).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<RateFigures>,
    /// `bench --timing realtime`: the plant's and the planner's figures on the wall clock
    /// (absent in virtual time).
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub realtime: Option<RealtimeFigures>,
    /// `[adapt]`: the focus box's estimated mass at the episode's end (absent when off).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adapt: Option<AdaptFigures>,
    /// Hash of the full configuration.
    pub config_hash: String,
    /// Wall-clock seconds the episode took to compute.
    pub wall_s: f64,
}

/// `[adapt]`'s estimate at an episode's end, beside the plant's true box mass.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct AdaptFigures {
    /// The estimated mass (kg).
    pub mass_kg: f64,
    /// Its standard deviation (kg).
    pub sigma_kg: f64,
    /// Weighings taken.
    pub weighings: u32,
    /// The box mass the rollouts used at the end (kg).
    pub model_kg: f64,
    /// Episode time of the first change of the rollouts' model (s; absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_update_s: Option<f64>,
    /// The estimate (kg) once the box had been held 1, 2 and 5 s in all (`null`: not held
    /// that long).
    #[serde(default)]
    pub held_kg: [Option<f64>; 3],
    /// The plant's box mass (kg), for the estimate's error; the planner never reads it.
    pub true_kg: f64,
}

/// The replanning rate an episode planned at, and the N rate holding chose.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RateFigures {
    /// Median replanning rate (Hz): 1 / the time from one plan to the next.
    pub replan_hz_p50: f64,
    /// Its 10th percentile (the slow replans).
    pub replan_hz_p10: f64,
    /// Median rollouts per iteration.
    pub rollouts_p50: f64,
    /// Fewest rollouts of any iteration.
    pub rollouts_min: usize,
    /// Share of the iterations at which rate holding reported degraded.
    pub degraded_frac: f64,
    /// Median rollout step (s): `planner.dt_s`, or rate holding's coarser step (absent in
    /// rows from before it existed: 0).
    #[serde(default)]
    pub rollout_dt_p50_s: f64,
}

impl RateFigures {
    /// The figures of iterations that took `periods` (s) with `rollouts` each, rolled out
    /// every `dts` (s), `degraded` of them degraded; `None` without iterations.
    pub fn of(
        periods: &[f64],
        rollouts: &[usize],
        dts: &[f64],
        degraded: usize,
    ) -> Option<RateFigures> {
        if periods.is_empty() {
            return None;
        }
        let mut hz: Vec<f64> = periods.iter().map(|p| 1.0 / p.max(1e-9)).collect();
        let mut n: Vec<f64> = rollouts.iter().map(|&n| n as f64).collect();
        Some(RateFigures {
            replan_hz_p50: quantile(&mut hz, 0.5),
            replan_hz_p10: quantile(&mut hz, 0.1),
            rollouts_p50: quantile(&mut n, 0.5),
            rollouts_min: rollouts.iter().copied().min().unwrap_or(0),
            degraded_frac: degraded as f64 / periods.len() as f64,
            rollout_dt_p50_s: quantile(&mut dts.to_vec(), 0.5),
        })
    }
}

/// What an episode on the wall clock measured besides the referee's figures (the
/// contract's names; written flat into the row).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RealtimeFigures {
    /// 10th percentile of the replanning rate (Hz; the row's `replan_hz` is then the
    /// median).
    pub replan_hz_p10: f64,
    /// Age of the plan the plant followed (s), median over samples every 10 ms.
    pub plan_age_s: f64,
    /// Its 99th percentile (s).
    pub plan_age_p99_s: f64,
    /// Ticks at least [`LATE_TICK_MS`] past their 500 Hz deadline.
    pub late_ticks: u64,
    /// Ticks skipped because the plant fell more than a period behind.
    pub missed_ticks: u64,
    /// 99th percentile of the tick lateness (ms).
    pub lateness_p99_ms: f64,
    /// Worst tick lateness (ms).
    pub max_lateness_ms: f64,
}

/// A tick this late or later counts in [`RealtimeFigures::late_ticks`] (ms; half the
/// 500 Hz period).
pub const LATE_TICK_MS: f64 = 1.0;

/// The q-quantile of `v` (nearest rank; sorts `v`; 0 when empty).
pub fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 * q).ceil() as usize).clamp(1, v.len()) - 1]
}
