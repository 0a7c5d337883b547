//! `singulate perf`: throughput figures, or one planning iteration's rollouts exported.

use super::Failure;
use anyhow::anyhow;
use singulate::config::Config;
use std::path::Path;

/// Measures for `seconds` per figure and prints the figures (pretty JSON); with `export`,
/// writes one planning iteration's rollouts to that directory and prints its summary.
pub fn perf(cfg: &Config, seconds: f64, export: Option<&Path>) -> Result<(), Failure> {
    match export {
        Some(dir) => {
            let r = singulate::eval::perf::export(cfg, seconds, dir)?;
            println!(
                "{}",
                serde_json::to_string(&r).map_err(|e| Failure::Runtime(e.into()))?
            );
            Ok(())
        }
        None => {
            let r = singulate::eval::perf::measure(cfg, seconds)
                .map_err(|e| Failure::Runtime(anyhow!(e)))?;
            println!(
                "{}",
                serde_json::to_string_pretty(&r).map_err(|e| Failure::Runtime(e.into()))?
            );
            Ok(())
        }
    }
}
