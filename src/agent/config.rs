//! `[timing]`: how the agent's replanning is timed (realtime, measured, or the modeled
//! reference machine), with its validation.

use crate::config::check::range;
use crate::config::ConfigResult;
use serde::{Deserialize, Serialize};

/// Timing modes of the agent.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum TimingMode {
    /// Plant at 500 Hz on the wall clock; planner replans back to back.
    Realtime,
    /// Lockstep: the plant advances by each replan's measured compute time.
    Measured,
    /// Lockstep with a deterministic compute-time model.
    Modeled,
}

impl TimingMode {
    /// The CLI/config spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            TimingMode::Realtime => "realtime",
            TimingMode::Measured => "measured",
            TimingMode::Modeled => "modeled",
        }
    }
}

impl std::str::FromStr for TimingMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "realtime" => Ok(TimingMode::Realtime),
            "measured" => Ok(TimingMode::Measured),
            "modeled" => Ok(TimingMode::Modeled),
            _ => Err(format!(
                "unknown timing mode `{s}` (realtime|measured|modeled)"
            )),
        }
    }
}

/// `[timing]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct TimingConfig {
    pub mode: TimingMode,
    pub steps_per_s: f64,
    pub overhead_s: f64,
    pub modeled_workers: usize,
}

impl TimingConfig {
    /// `[timing]`.
    pub fn validate(&self) -> ConfigResult<()> {
        range("timing.steps_per_s", self.steps_per_s, 1.0, 1e9)?;
        range("timing.overhead_s", self.overhead_s, 0.0, 10.0)?;
        range(
            "timing.modeled_workers",
            self.modeled_workers as f64,
            1.0,
            1024.0,
        )
    }
}

/// `[adapt]`: the online estimate of the focus box's mass, and the rollouts' model following
/// it (`crate::agent::adapt`). Left out of the hash while every key is at its default, so
/// `enabled = false` keeps every configuration's hash and behaviour.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AdaptConfig {
    /// Estimate the box's mass and plan with it.
    pub enabled: bool,
    /// The prior's standard deviation, as a share of the model's box mass.
    pub prior_sigma_frac: f64,
    /// One weighing's spread (kg): the box's weight from the pads' commanded vertical
    /// forces at one replan. The median of n weighings counts with variance π/2 · this² / n.
    pub noise_kg: f64,
    /// The box is weighed only while at least this far above where it rested (m).
    pub min_lift_m: f64,
    /// ... and while both pads move vertically slower than this (m/s); quasi-static
    /// weighing needs them still (0.05), the dynamic one weighs through the motion (1.0).
    pub max_speed_m_s: f64,
    /// The rollouts' box mass follows the estimate once its standard deviation is below
    /// this share of it ...
    pub max_sigma_frac: f64,
    /// ... and it differs from the mass the rollouts use by more than this share.
    pub update_frac: f64,
    /// With robust sampling (`planner.robust.variants` ≥ 2): the variants' box masses are
    /// the estimate's posterior quantiles instead of draws from `planner.robust.mass_scale`,
    /// drawn again whenever one of them would move by more than `update_frac`.
    pub posterior_variants: bool,
    /// Weigh with the arms' dynamics accounted for: the pads' commanded forces less the
    /// arms' own inertial forces, over `g` plus the pads' vertical acceleration, averaged
    /// over the interval between two observations. false: quasi-static, the commanded
    /// forces over `g` at one observation.
    pub dynamic: bool,
}

impl Default for AdaptConfig {
    fn default() -> Self {
        AdaptConfig {
            enabled: false,
            prior_sigma_frac: 0.5,
            noise_kg: 0.3,
            min_lift_m: 0.03,
            max_speed_m_s: 1.0,
            max_sigma_frac: 0.15,
            update_frac: 0.05,
            posterior_variants: false,
            dynamic: true,
        }
    }
}

impl AdaptConfig {
    /// Every key at its default (the section is then left out of the hash).
    pub fn is_default(&self) -> bool {
        *self == AdaptConfig::default()
    }

    /// `[adapt]`.
    pub fn validate(&self) -> ConfigResult<()> {
        range("adapt.prior_sigma_frac", self.prior_sigma_frac, 0.01, 10.0)?;
        range("adapt.noise_kg", self.noise_kg, 1e-4, 100.0)?;
        range("adapt.min_lift_m", self.min_lift_m, 0.0, 1.0)?;
        range("adapt.max_speed_m_s", self.max_speed_m_s, 1e-4, 10.0)?;
        range("adapt.max_sigma_frac", self.max_sigma_frac, 1e-3, 10.0)?;
        range("adapt.update_frac", self.update_frac, 0.0, 10.0)
    }
}
