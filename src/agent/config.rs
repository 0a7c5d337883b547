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
