//! `[planner]` and `[planner.robust]`: the sampling planner's kind, noise, horizon, margins,
//! anchor, stall mode and robust scoring, with their serde defaults and validation.

use crate::config::check::{bad, is_false, is_zero, range};
use crate::config::ConfigResult;
use crate::plan::spline::Interpolation;
use crate::task::singulation::config::{MarginFrom, TaskSamplingKeys};
use serde::{Deserialize, Serialize};

/// Which sampling planner.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum PlannerKind {
    /// Predictive Sampling: the best candidate wins.
    Ps,
    /// MPPI with the evolutionary temperature rule.
    Mppi,
    /// MPPI with fixed temperature.
    MppiFixed,
    /// Cross-Entropy Method with diagonal refit.
    Cem,
}

impl PlannerKind {
    /// The CLI/config spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            PlannerKind::Ps => "ps",
            PlannerKind::Mppi => "mppi",
            PlannerKind::MppiFixed => "mppi-fixed",
            PlannerKind::Cem => "cem",
        }
    }
}

impl std::str::FromStr for PlannerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "ps" => Ok(PlannerKind::Ps),
            "mppi" => Ok(PlannerKind::Mppi),
            "mppi-fixed" => Ok(PlannerKind::MppiFixed),
            "cem" => Ok(PlannerKind::Cem),
            _ => Err(format!("unknown planner `{s}` (ps|mppi|mppi-fixed|cem)")),
        }
    }
}

fn is_default_rollouts_min(v: &usize) -> bool {
    *v == DEFAULT_ROLLOUTS_MIN
}

fn default_rollouts_min() -> usize {
    DEFAULT_ROLLOUTS_MIN
}

/// Rollout steps over `horizon_s` at the step `dt_s` × `stride` (at least 1).
pub fn horizon_steps_over(horizon_s: f64, dt_s: f64, stride: usize) -> usize {
    ((horizon_s / (dt_s * stride.max(1) as f64)).round() as usize).max(1)
}

fn is_default_dt_max_s(v: &f64) -> bool {
    *v == DEFAULT_DT_MAX_S
}

fn default_dt_max_s() -> f64 {
    DEFAULT_DT_MAX_S
}

/// `planner.dt_max_s` when not given: the coarsest rollout step rate holding may take
/// (results/realtime-rate/).
pub const DEFAULT_DT_MAX_S: f64 = 0.04;

/// `planner.rollouts_min` when not given: below 8 candidates the default's drag over the
/// pallet edge often never starts (results/realtime-rate/).
pub const DEFAULT_ROLLOUTS_MIN: usize = 8;

fn one_usize() -> usize {
    1
}

fn is_one_usize(v: &usize) -> bool {
    *v == 1
}

fn half() -> f64 {
    0.5
}

fn is_half(v: &f64) -> bool {
    *v == 0.5
}

/// `[planner]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
// No deny_unknown_fields: serde does not support it with flatten; the merge over the
// embedded defaults rejects an unknown key by name before serde sees it.
#[allow(missing_docs)]
pub struct PlannerConfig {
    pub kind: PlannerKind,
    pub rollouts: usize,
    /// Rate holding (Hz): > 0 sets each iteration's N between `rollouts_min` and `rollouts`
    /// so that one replan takes at most 1/target_hz (modeled in `modeled` timing, measured
    /// otherwise); `status` says `degraded` when even `rollouts_min` cannot hold it. 0: off,
    /// N = `rollouts` always (not written at 0).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub target_hz: f64,
    /// Rate holding at the reference rate (on by default): the target is the rate this
    /// configuration replans at with N = `rollouts` on the modeled reference machine
    /// (`agent::timing::REFERENCE`, the embedded default `[timing]`), so on that machine nothing
    /// changes and a slower or busier one lowers N. `target_hz` > 0 takes precedence. Not
    /// written when false, so a fixed-N configuration keeps the hash it had before this key.
    #[serde(default, skip_serializing_if = "is_false")]
    pub keep_reference_rate: bool,
    /// Annealed sampling ([`crate::mpc::anneal`]): passes per replan over the same N (1:
    /// the single-pass rule; not written at 1).
    #[serde(default = "one_usize", skip_serializing_if = "is_one_usize")]
    pub anneal_passes: usize,
    /// Noise scale per later pass (pass p: decay^p; not written at 0.5).
    #[serde(default = "half", skip_serializing_if = "is_half")]
    pub anneal_decay: f64,
    /// How much noisier the last knot is than the first within a pass (0: alike; the first
    /// knot's scale is 1 − this; not written at 0).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub anneal_horizon: f64,
    /// The fewest rollouts rate holding may use (at most `rollouts`: the smaller of the two
    /// is the floor; not written at its default, 8).
    #[serde(
        default = "default_rollouts_min",
        skip_serializing_if = "is_default_rollouts_min"
    )]
    pub rollouts_min: usize,
    /// The coarsest rollout step rate holding may take (s): when even `rollouts_min` cannot
    /// hold the target at `dt_s`, it rolls out at `dt_s` × m (m = 2, 3, ... while at most
    /// this), over the same horizon in fewer steps. At or below `dt_s`: never coarser (not
    /// written at its default, 0.04).
    #[serde(
        default = "default_dt_max_s",
        skip_serializing_if = "is_default_dt_max_s"
    )]
    pub dt_max_s: f64,
    pub horizon_s: f64,
    pub dt_s: f64,
    pub knots: usize,
    pub knot_span_frac: f64,
    pub interpolation: Interpolation,
    pub sigma1: f64,
    pub sigma1_rot: f64,
    pub sigma2: f64,
    pub sigma2_rot: f64,
    pub p_explore: f64,
    /// Correlation of a candidate's noise from one knot to the next (an AR(1) chain over the
    /// knots, each knot's std unchanged): 0 draws every knot independently; towards 1 a
    /// candidate becomes one offset held over the whole plan ("go there and stay"), the
    /// coloured noise of iCEM. Not written at 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub noise_correlation: f64,
    pub sigma_x_scale: f64,
    pub alternate_arms: bool,
    /// The `[planner]` keys only the task reads (`couple_carry`, `couple_carry_rot`,
    /// `hold_sigma_scale`, `carry_*`, `stall_*`), declared by it; flattened, so users write
    /// them under `[planner]` as before and the hash is the one from before the move.
    #[serde(flatten)]
    pub task: TaskSamplingKeys,
    /// Predictive Sampling keeps the nominal unless a candidate's cost is lower by this
    /// share of the nominal's (0: the plain argmax).
    pub ps_margin: f64,
    /// Predictive Sampling only: the task stage from which `ps_margin` applies (before it,
    /// the plain argmax).
    pub ps_margin_from: MarginFrom,
    /// Predictive Sampling only: > 0 measures the margin against the candidates' spread
    /// instead of the nominal's cost: the nominal stays unless the best candidate is cheaper
    /// by this many robust standard deviations (1.4826 × the median absolute deviation) of
    /// the iteration's costs that did not diverge. 0 (the default): `ps_margin` × |nominal
    /// cost|. `ps_margin_from` decides when either applies. (Not written when 0, so that
    /// the configs' hashes stay those from before the key.)
    #[serde(default, skip_serializing_if = "is_zero")]
    pub ps_margin_spread: f64,
    /// Warm-start anchor (m): > 0 translates each pad's knot positions of the shifted plan
    /// so that its first knot lies at most this far from the pad's measured position (the
    /// plan's anti-windup: a target the arm cannot reach stops drifting away from it). 0:
    /// off (and then not written, as `ps_margin_spread`).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub anchor_m: f64,
    /// The task stage from which `anchor_m` applies (start: always; the stages as for
    /// `ps_margin_from`). `anchor_m` in every phase caps the drag's deep press; the carry's
    /// plans are wound up 10-44 cm past the pads (seed 201's traces), but anchoring them
    /// from the carry on lost the holds. Not written at start.
    #[serde(default, skip_serializing_if = "MarginFrom::is_start")]
    pub anchor_from: MarginFrom,
    pub proposals: bool,
    pub proposal_share: f64,
    pub eta_min: f64,
    pub eta_max: f64,
    pub lambda_init: f64,
    pub lambda_min: f64,
    pub lambda_max: f64,
    pub lambda_decrease: f64,
    pub lambda_increase: f64,
    pub elite_frac: f64,
    pub sigma_min: f64,
    /// CEM: the share of the previous Σ1 kept at each refit, on the variance:
    /// σ1² ← s σ1² + (1 − s) σ1_fit² (0: the paper's plain refit; not written at 0). With
    /// few elites the plain refit narrows Σ1 fast; smoothing slows that, as iCEM and PETS do.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub cem_smoothing: f64,
    pub workers: usize,
    /// Niceness (−20–19) of the rollout threads: above 0 the 500 Hz plant thread (nice 0)
    /// preempts them when they share a core; below 0 (with CAP_SYS_NICE) they win the cores
    /// from other programs.
    pub nice: i32,
    pub seed: u64,
    /// `[planner.robust]`: candidates scored over model variants.
    #[serde(default)]
    pub robust: RobustConfig,
}

/// How `[planner.robust]` aggregates a candidate's costs over the model variants.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum Risk {
    /// The mean over the variants.
    #[default]
    Mean,
    /// The worst variant.
    Worst,
    /// CVaR_α: the mean of the worst ⌈α K⌉ variants.
    Cvar,
}

impl Risk {
    /// The config spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Risk::Mean => "mean",
            Risk::Worst => "worst",
            Risk::Cvar => "cvar",
        }
    }
}

/// `[planner.robust]`: each candidate is rolled out on K model variants (the nominal model
/// and K − 1 drawn from the ranges), and its cost is their mean, worst or CVaR_α.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RobustConfig {
    pub variants: usize,
    pub risk: Risk,
    pub alpha: f64,
    pub mass_scale: [f64; 2],
    pub friction_scale: [f64; 2],
    pub size_scale: [f64; 2],
    pub bank: usize,
}

impl Default for RobustConfig {
    fn default() -> Self {
        RobustConfig {
            variants: 0,
            risk: Risk::Mean,
            alpha: 0.5,
            mass_scale: [0.5, 2.0],
            friction_scale: [0.7, 1.3],
            size_scale: [1.0, 1.0],
            bank: 4,
        }
    }
}

impl RobustConfig {
    /// Rollouts per candidate (1 when off).
    pub fn per_candidate(&self) -> usize {
        self.variants.max(1)
    }
}

impl PlannerConfig {
    /// Worker threads actually used (0 → available cores).
    pub fn effective_workers(&self) -> usize {
        if self.workers == 0 {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        } else {
            self.workers
        }
    }
    /// Time spanned by the knots (s): `horizon_s × knot_span_frac`; the rollout then holds
    /// the last knot for the rest of the horizon, so the last knot's effect is scored.
    pub fn knot_span_s(&self) -> f64 {
        self.horizon_s * self.knot_span_frac
    }
    /// Rollout steps per candidate.
    pub fn horizon_steps(&self) -> usize {
        self.horizon_steps_at(1)
    }
    /// Rollout steps per candidate at the rollout step `dt_s` × `stride`.
    pub fn horizon_steps_at(&self, stride: usize) -> usize {
        horizon_steps_over(self.horizon_s, self.dt_s, stride)
    }
    /// The largest stride rate holding may roll out at: m with `dt_s` × m ≤ `dt_max_s` (1
    /// when `dt_max_s` ≤ `dt_s`).
    pub fn max_stride(&self) -> usize {
        ((self.dt_max_s / self.dt_s + 1e-9).floor() as usize).max(1)
    }
}

impl PlannerConfig {
    /// `[planner]`, then `[planner.robust]`.
    pub fn validate(&self) -> ConfigResult<()> {
        range("planner.rollouts", self.rollouts as f64, 2.0, 4096.0)?;
        self.validate_timing()?;
        range(
            "planner.anneal_passes",
            self.anneal_passes as f64,
            1.0,
            (self.rollouts / 2).clamp(1, 16) as f64,
        )?;
        if !(self.anneal_decay > 0.0 && self.anneal_decay <= 1.0) {
            return Err(bad(
                "planner.anneal_decay",
                self.anneal_decay,
                "must be in (0, 1]",
            ));
        }
        range("planner.anneal_horizon", self.anneal_horizon, 0.0, 1.0)?;
        range("planner.knots", self.knots as f64, 2.0, 64.0)?;
        range("planner.knot_span_frac", self.knot_span_frac, 0.1, 1.0)?;
        range("planner.sigma1", self.sigma1, 0.0, 1.0)?;
        range("planner.sigma1_rot", self.sigma1_rot, 0.0, 3.2)?;
        range("planner.sigma2", self.sigma2, 0.0, 2.0)?;
        range("planner.sigma2_rot", self.sigma2_rot, 0.0, 6.3)?;
        if self.sigma2 < self.sigma1 {
            return Err(bad(
                "planner.sigma2",
                self.sigma2,
                "must be >= planner.sigma1",
            ));
        }
        if self.sigma2_rot < self.sigma1_rot {
            return Err(bad(
                "planner.sigma2_rot",
                self.sigma2_rot,
                "must be >= planner.sigma1_rot",
            ));
        }
        range("planner.p_explore", self.p_explore, 0.0, 1.0)?;
        range(
            "planner.noise_correlation",
            self.noise_correlation,
            0.0,
            0.99,
        )?;
        range("planner.sigma_x_scale", self.sigma_x_scale, 0.0, 10.0)?;
        range("planner.eta_min", self.eta_min, 1.0, 1e6)?;
        range("planner.eta_max", self.eta_max, 1.0, 1e6)?;
        if self.eta_max < self.eta_min {
            return Err(bad(
                "planner.eta_max",
                self.eta_max,
                "must be >= planner.eta_min",
            ));
        }
        range("planner.lambda_min", self.lambda_min, 1e-12, 1e12)?;
        range("planner.lambda_max", self.lambda_max, 1e-12, 1e12)?;
        if self.lambda_max < self.lambda_min {
            return Err(bad(
                "planner.lambda_max",
                self.lambda_max,
                "must be >= planner.lambda_min",
            ));
        }
        range(
            "planner.lambda_init",
            self.lambda_init,
            self.lambda_min,
            self.lambda_max,
        )?;
        range("planner.lambda_decrease", self.lambda_decrease, 0.01, 0.999)?;
        range(
            "planner.lambda_increase",
            self.lambda_increase,
            1.001,
            100.0,
        )?;
        range("planner.elite_frac", self.elite_frac, 0.0, 1.0)?;
        range("planner.sigma_min", self.sigma_min, 0.0, 1.0)?;
        range("planner.cem_smoothing", self.cem_smoothing, 0.0, 0.99)?;
        self.task.validate()?;
        range("planner.ps_margin", self.ps_margin, 0.0, 0.5)?;
        range("planner.ps_margin_spread", self.ps_margin_spread, 0.0, 10.0)?;
        range("planner.anchor_m", self.anchor_m, 0.0, 1.0)?;
        range("planner.proposal_share", self.proposal_share, 0.0, 1.0)?;
        if self.proposal_share > 0.0 && self.alternate_arms {
            return Err(bad(
                "planner.proposal_share",
                self.proposal_share,
                "needs planner.alternate_arms = false (the importance weights need a \
                 full-support sampling density)",
            ));
        }
        range("planner.workers", self.workers as f64, 0.0, 256.0)?;
        range("planner.nice", self.nice as f64, -20.0, 19.0)?;
        self.robust.validate()
    }

    /// The horizon, the rollout step and rate holding's keys.
    fn validate_timing(&self) -> ConfigResult<()> {
        range("planner.target_hz", self.target_hz, 0.0, 1000.0)?;
        range(
            "planner.rollouts_min",
            self.rollouts_min as f64,
            2.0,
            4096.0,
        )?;
        range("planner.horizon_s", self.horizon_s, 0.01, 10.0)?;
        range("planner.dt_s", self.dt_s, 1e-4, 0.05)?;
        range("planner.dt_max_s", self.dt_max_s, 0.0, 0.05)?;
        if self.dt_s > self.horizon_s {
            return Err(bad(
                "planner.dt_s",
                self.dt_s,
                "must not exceed planner.horizon_s",
            ));
        }
        Ok(())
    }
}

impl RobustConfig {
    /// `[planner.robust]`.
    fn validate(&self) -> ConfigResult<()> {
        range("planner.robust.variants", self.variants as f64, 0.0, 16.0)?;
        range("planner.robust.bank", self.bank as f64, 1.0, 16.0)?;
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return Err(bad("planner.robust.alpha", self.alpha, "must be in (0, 1]"));
        }
        for (key, [lo, hi], (min, max)) in [
            ("planner.robust.mass_scale", self.mass_scale, (0.05, 20.0)),
            (
                "planner.robust.friction_scale",
                self.friction_scale,
                (0.05, 5.0),
            ),
            ("planner.robust.size_scale", self.size_scale, (0.5, 1.0)),
        ] {
            range(&format!("{key}[0]"), lo, min, max)?;
            range(&format!("{key}[1]"), hi, min, max)?;
            if hi < lo {
                return Err(bad(&format!("{key}[1]"), hi, "must be >= the lower bound"));
            }
        }
        Ok(())
    }
}
