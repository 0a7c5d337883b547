//! `[timing]`, `[episode]`, `[viewer]`, `[fault]` and `[zenoh]`: how the agent runs (the
//! timing modes, episodes, the live view, fault injection, the daemon's transport), with
//! their validation.

use super::{bad, range, ConfigResult};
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

/// `[episode]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct EpisodeConfig {
    pub duration_s: f64,
    pub goal_tolerance_m: f64,
    pub fall_height_m: f64,
    pub auto_reset: bool,
    pub scenario: usize,
    /// The task the agent plans, by its name in `crate::task::TASKS`: `singulation` (the
    /// paper's) or `push`. Left out of the hash at `singulation`.
    #[serde(default = "singulation", skip_serializing_if = "is_singulation")]
    pub task: String,
}

fn singulation() -> String {
    "singulation".into()
}

fn is_singulation(v: &String) -> bool {
    v == "singulation"
}

/// `[viewer]`: the live Foxglove view of `singulate run`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ViewerConfig {
    /// Serve the live view (also `--viewer`).
    pub enabled: bool,
    /// `HOST:PORT` of its WebSocket server.
    pub addr: String,
}

/// `[fault]`: fault injection for tests and drills (all off by default).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct FaultConfig {
    pub stall_s: f64,
    pub diverge: bool,
    pub panic_worker: bool,
}

/// `[zenoh]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ZenohConfig {
    pub config: String,
    pub client_config: String,
    pub prefix: String,
    pub encoding: String,
    pub state_rate_hz: f64,
    /// SCHED_FIFO priority (1–98, below plant.rt_priority) of the threads on the command
    /// path: the daemon's Zenoh I/O and command loop, and `singulate client`'s; 0 = the
    /// normal scheduler.
    pub rt_priority: i32,
}

impl TimingConfig {
    /// `[timing]`.
    pub(super) fn validate(&self) -> ConfigResult<()> {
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

impl EpisodeConfig {
    /// `[episode]`; `nbox` is the layer's box count (`scene.layer_rows × layer_cols`).
    pub(super) fn validate(&self, nbox: usize) -> ConfigResult<()> {
        range("episode.duration_s", self.duration_s, 0.01, 86400.0)?;
        range(
            "episode.goal_tolerance_m",
            self.goal_tolerance_m,
            0.001,
            1.0,
        )?;
        range("episode.fall_height_m", self.fall_height_m, -10.0, 10.0)?;
        let name_ok = |c: char| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_';
        if self.task.is_empty() || !self.task.chars().all(name_ok) {
            return Err(bad(
                "episode.task",
                &self.task,
                "must be a task's name (lower case, digits and _)",
            ));
        }
        if self.scenario >= nbox {
            return Err(bad(
                "episode.scenario",
                self.scenario,
                &format!("must be < {nbox} (boxes in the layer)"),
            ));
        }
        Ok(())
    }
}

impl ZenohConfig {
    /// `[zenoh]`; its `rt_priority` must be below the plant's, `plant_rt_priority`.
    pub(super) fn validate(&self, plant_rt_priority: i32) -> ConfigResult<()> {
        if self.prefix.is_empty()
            || self.prefix.contains(['*', '$', '#', '?'])
            || self.prefix.ends_with('/')
        {
            return Err(bad(
                "zenoh.prefix",
                &self.prefix,
                "must be a non-empty key expression without wildcards or a trailing /",
            ));
        }
        if self.encoding != "protobuf" && self.encoding != "json" {
            return Err(bad(
                "zenoh.encoding",
                &self.encoding,
                "must be protobuf or json",
            ));
        }
        range("zenoh.state_rate_hz", self.state_rate_hz, 0.1, 1000.0)?;
        range("zenoh.rt_priority", self.rt_priority as f64, 0.0, 98.0)?;
        if self.rt_priority > 0 && self.rt_priority >= plant_rt_priority {
            return Err(bad(
                "zenoh.rt_priority",
                self.rt_priority.to_string(),
                &format!(
                    "must be below plant.rt_priority ({plant_rt_priority}): the plant's ticks \
                     come before the command path (set both, or zenoh.rt_priority = 0)"
                ),
            ));
        }
        Ok(())
    }
}

impl FaultConfig {
    /// `[fault]`.
    pub(super) fn validate(&self) -> ConfigResult<()> {
        range("fault.stall_s", self.stall_s, 0.0, 60.0)
    }
}

impl ViewerConfig {
    /// `[viewer]`: `addr` is `HOST:PORT` or `PORT`.
    pub(super) fn validate(&self) -> ConfigResult<()> {
        let a = &self.addr;
        let port_ok = a
            .rsplit_once(':')
            .map_or(a.as_str(), |(_, p)| p)
            .parse::<u16>()
            .is_ok();
        if !port_ok {
            return Err(bad(
                "viewer.addr",
                a,
                "must be HOST:PORT or PORT, e.g. 127.0.0.1:8765",
            ));
        }
        Ok(())
    }
}
