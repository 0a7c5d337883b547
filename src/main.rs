//! The `singulate` command line: parses the arguments and dispatches to the subcommands in
//! [`cli`] (daemon, episodes, benches, tuning, perf, scene export, replay, clients).

mod cli;

use clap::Parser;
use cli::args::{Cli, Cmd};
use cli::Failure;
use singulate::config::Config;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    cli::init_tracing(&cli.common, matches!(cli.cmd, Cmd::Client { .. }));
    let cfg = match cli::load_config(&cli.common) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    match dispatch(cli, cfg) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Usage(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(2)
        }
        Err(Failure::Runtime(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

/// Runs the subcommand on the loaded configuration.
fn dispatch(cli: Cli, cfg: Config) -> Result<(), Failure> {
    let common = &cli.common;
    match cli.cmd {
        Cmd::Run {
            duration_s,
            timing,
            record,
            viewer,
        } => cli::run::run(cfg, common, duration_s, &timing, record.as_deref(), viewer),
        Cmd::Episode {
            scenario,
            timing,
            render,
            trace,
            record,
        } => cli::episode::episode_cmd(&cfg, scenario, &timing, render, trace, record),
        Cmd::Bench(b) => cli::bench::bench_cmd(&cfg, b, &common.set, common.seed),
        Cmd::Tune(t) => cli::tune::tune_cmd(&cfg, t, common.seed),
        Cmd::Perf { seconds, export } => cli::perf::perf(&cfg, seconds, export.as_deref()),
        Cmd::Scene { write } => cli::scene::scene(&cfg, &write),
        Cmd::Demo { duration_s } => {
            singulate::eval::demo::run(&cfg, duration_s).map_err(Failure::Runtime)
        }
        Cmd::Client { cmd } => cli::client::client(cfg, common, cmd),
        Cmd::Replay {
            file,
            replan,
            render,
            segment,
            from,
            to,
        } => cli::replay::replay_cmd(&file, replan, render.as_deref(), segment, from, to),
    }
}
