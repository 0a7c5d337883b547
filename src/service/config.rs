//! `[viewer]`, `[fault]` and `[zenoh]`: the daemon's live view, fault injection and
//! transport, with their validation.

use crate::config::check::{bad, range};
use crate::config::ConfigResult;
use serde::{Deserialize, Serialize};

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

impl ZenohConfig {
    /// `[zenoh]`; its `rt_priority` must be below the plant's, `plant_rt_priority`.
    pub fn validate(&self, plant_rt_priority: i32) -> ConfigResult<()> {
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
    pub fn validate(&self) -> ConfigResult<()> {
        range("fault.stall_s", self.stall_s, 0.0, 60.0)
    }
}

impl ViewerConfig {
    /// `[viewer]`: `addr` is `HOST:PORT` or `PORT`.
    pub fn validate(&self) -> ConfigResult<()> {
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
