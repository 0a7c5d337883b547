//! `singulate run`: the daemon (plant + planner + Zenoh service) until SIGINT/SIGTERM.

use super::{args::Common, timing_of, Failure};
use singulate::config::Config;
use std::path::Path;

/// Runs the daemon; `viewer` is `--viewer` as given (`Some("")` when given without ADDR).
pub fn run(
    cfg: Config,
    common: &Common,
    duration_s: Option<f64>,
    timing: &str,
    record: Option<&Path>,
    viewer: Option<String>,
) -> Result<(), Failure> {
    let t = timing_of(timing)?;
    let viewer = match viewer {
        Some(a) if !a.is_empty() => Some(a),
        Some(_) => Some(cfg.viewer.addr.clone()),
        None => cfg.viewer.enabled.then(|| cfg.viewer.addr.clone()),
    };
    singulate::service::run_daemon(
        cfg,
        t,
        &common.listen,
        &common.connect,
        duration_s,
        record,
        viewer.as_deref(),
    )
    .map_err(Failure::Runtime)
}
