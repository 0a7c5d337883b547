//! The Zenoh service: daemon and clients.
pub mod client;

/// Runs the daemon.
pub fn run_daemon(_cfg: crate::config::Config, _listen: &[String], _connect: &[String], _duration_s: Option<f64>) -> anyhow::Result<()> {
    anyhow::bail!("`singulate run` is not yet implemented")
}
