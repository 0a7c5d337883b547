//! The subcommands of the `singulate` binary, one file each, and what they share: config
//! loading, logging, the failure type (usage → exit 2, runtime → exit 1), small parsers.

pub mod args;
pub mod bench;
pub mod client;
pub mod episode;
pub mod perf;
pub mod replay;
pub mod run;
pub mod scene;
pub mod tune;

use args::Common;
use singulate::config::{Config, ConfigError, TimingMode};

/// How a subcommand fails: a usage error (exit 2) or a runtime error (exit 1).
pub enum Failure {
    /// A bad flag or flag combination; the message names it.
    Usage(String),
    /// Anything that went wrong while running.
    Runtime(anyhow::Error),
}

impl From<anyhow::Error> for Failure {
    fn from(e: anyhow::Error) -> Self {
        Failure::Runtime(e)
    }
}

/// A parse error as a usage failure.
pub fn usage<T>(r: Result<T, String>) -> Result<T, Failure> {
    r.map_err(Failure::Usage)
}

/// A comma-separated list (empty items skipped); `what` names the flag in errors.
pub fn parse_list<T: std::str::FromStr>(s: &str, what: &str) -> Result<Vec<T>, String>
where
    T::Err: std::fmt::Display,
{
    s.split(',')
        .filter(|x| !x.trim().is_empty())
        .map(|x| {
            x.trim()
                .parse::<T>()
                .map_err(|e| format!("{what}: `{x}`: {e}"))
        })
        .collect()
}

/// A comma-separated flag that may be absent.
pub fn opt_list<T: std::str::FromStr>(
    s: &Option<String>,
    what: &str,
) -> Result<Option<Vec<T>>, String>
where
    T::Err: std::fmt::Display,
{
    s.as_ref().map(|s| parse_list(s, what)).transpose()
}

/// `--shard I/N` as (I, N).
pub fn parse_shard(s: &str) -> Result<(usize, usize), Failure> {
    let bad = |what: &str| Failure::Usage(format!("--shard {s}: {what}"));
    let (i, n) = s.split_once('/').ok_or_else(|| bad("expected I/N"))?;
    let i: usize = i.parse().map_err(|_| bad("bad I"))?;
    let n: usize = n.parse().map_err(|_| bad("bad N"))?;
    if n == 0 || i >= n {
        return Err(bad("need 0 <= I < N"));
    }
    Ok((i, n))
}

/// `--timing` as a mode.
pub fn timing_of(s: &str) -> Result<TimingMode, Failure> {
    s.parse().map_err(Failure::Usage)
}

/// The configuration: `--config` (the embedded defaults when it is the default path and
/// absent) with the `--set` overrides, and `--seed` over `planner.seed`.
pub fn load_config(c: &Common) -> Result<Config, ConfigError> {
    let path = if c.config.exists() {
        Some(c.config.as_path())
    } else if c.config.as_os_str() == "config/default.toml" {
        None // the embedded defaults are the same file
    } else {
        return Err(ConfigError::Io {
            path: c.config.display().to_string(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        });
    };
    let mut cfg = Config::load(path, &c.set)?;
    // The task registry sits above the config's layer: its names are checked here, at load.
    if let Err(e) = singulate::task::builder(&cfg) {
        return Err(ConfigError::Invalid {
            key: "episode.task".into(),
            value: format!("\"{}\"", e.name),
            reason: format!("no such task (known: {})", e.known),
        });
    }
    if cfg.timing.mode != singulate::config::TimingMode::Modeled {
        tracing::warn!(
            "timing.mode = \"{}\" is not read: pass --timing to the command (run: realtime \
             by default; episode and bench: modeled)",
            cfg.timing.mode.as_str()
        );
    }
    if let Some(s) = c.seed {
        cfg.planner.seed = s;
    }
    Ok(cfg)
}

/// Logs to stderr at the -v/-q level. Zenoh's own logs: warnings for the daemon; for the
/// client nothing below errors unless -v, so that it prints only its answer.
pub fn init_tracing(c: &Common, client: bool) {
    use tracing_subscriber::EnvFilter;
    let level = if c.quiet {
        "error"
    } else {
        match c.verbose {
            0 => "info",
            1 => "debug",
            _ => "trace",
        }
    };
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        let zenoh = match (client, c.verbose) {
            (true, 0) => "off",
            (false, 0) => "warn",
            _ => level,
        };
        EnvFilter::new(format!("{level},zenoh={zenoh}"))
    });
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}
