//! The Zenoh service: key expressions ([`Keys`]), messages ([`proto`]) and their
//! validation ([`codec`]), the daemon (a short I/O loop in `daemon` dispatching to
//! `commands`, `params` and `publish`, beside the [`planner`] thread, which drives the
//! [`crate::agent::Agent`]), one fan-out of every outgoing message to Zenoh, the live view
//! and the recording (`fanout`), and the clients. tokio runs I/O only; the plant and the
//! rollout workers are plain OS threads.

pub mod client;
pub mod codec;
mod commands;
pub mod config;
mod daemon;
mod fanout;
mod params;
pub mod planner;
pub mod proto;
mod publish;
pub mod record;
pub mod replay;
pub mod rtbench;
mod threads;
pub mod viewer;

pub use daemon::run_daemon;

/// Every key expression of the contract, under one prefix.
#[derive(Debug, Clone)]
#[allow(missing_docs)]
pub struct Keys {
    pub state: String,
    pub plan: String,
    pub metrics: String,
    pub episode: String,
    pub errors: String,
    pub goal: String,
    pub perturb: String,
    pub reset: String,
    /// `<prefix>/cmd/**`: every command key.
    pub commands: String,
    pub params: String,
    pub status: String,
    pub alive: String,
}

impl Keys {
    /// Keys under `prefix` (e.g. `singulate/sim0`).
    pub fn new(prefix: &str) -> Keys {
        let k = |s: &str| format!("{prefix}/{s}");
        Keys {
            state: k("state"),
            plan: k("plan"),
            metrics: k("metrics"),
            episode: k("episode"),
            errors: k("errors"),
            goal: k("cmd/goal"),
            perturb: k("cmd/perturb"),
            reset: k("cmd/reset"),
            commands: k("cmd/**"),
            params: k("params"),
            status: k("status"),
            alive: k("alive"),
        }
    }
}

/// Builds the Zenoh config: the file from `[zenoh].config` if it exists (else loopback
/// peer defaults), then `--listen` / `--connect` overrides.
pub fn zenoh_config(
    cfg: &crate::config::Config,
    listen: &[String],
    connect: &[String],
) -> anyhow::Result<zenoh::Config> {
    let path = std::path::Path::new(&cfg.zenoh.config);
    let mut z = if path.exists() {
        zenoh::Config::from_file(path)
            .map_err(|e| anyhow::anyhow!("zenoh config {}: {e}", path.display()))?
    } else {
        let mut z = zenoh::Config::default();
        z.insert_json5("mode", "\"peer\"")
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        z.insert_json5("listen/endpoints", "[\"tcp/127.0.0.1:7447\"]")
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        z.insert_json5("scouting/multicast/enabled", "false")
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        z
    };
    let list = |v: &[String]| serde_json::to_string(v).unwrap_or_default();
    if !listen.is_empty() {
        z.insert_json5("listen/endpoints", &list(listen))
            .map_err(|e| anyhow::anyhow!("--listen: {e}"))?;
    }
    if !connect.is_empty() {
        z.insert_json5("connect/endpoints", &list(connect))
            .map_err(|e| anyhow::anyhow!("--connect: {e}"))?;
    }
    Ok(z)
}
