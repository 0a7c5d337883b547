//! One episode's result record (a bench row, the `<prefix>/episode` message): the referee's
//! figures with the configuration that produced them.

pub use crate::cell::referee::{EpisodeTracker, Outcome};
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
    /// Hash of the full configuration.
    pub config_hash: String,
    /// Wall-clock seconds the episode took to compute.
    pub wall_s: f64,
}
