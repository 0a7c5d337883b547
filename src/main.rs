//! The `singulate` command line: daemon, episodes, benches, perf, scene export, clients.

use anyhow::{anyhow, Context};
use clap::{Args, Parser, Subcommand};
use singulate::config::{Config, ConfigError, TimingMode};
use singulate::eval::bench::{self, Sweep, SweepFlags};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "singulate",
    version,
    about = "Dual-arm box singulation from a pallet layer by sampling-based MPC over MuJoCo rollouts",
    long_about = "A simulated dual-arm robot with flat pads pulls one box out of a tightly packed pallet layer \
and carries it to a goal, planned online by sampling-based MPC (PS, MPPI, CEM) over MuJoCo rollouts.\n\n\
Examples:\n  singulate demo\n  singulate episode --scenario 0\n  singulate bench --rollouts 13,39 --episodes 2\n  \
singulate perf\n  singulate run --duration-s 60\n  singulate client goal 0 0.3 0.9"
)]
struct Cli {
    #[command(flatten)]
    common: Common,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Args, Clone)]
struct Common {
    /// Config file (TOML) merged over the embedded defaults.
    #[arg(long, global = true, default_value = "config/default.toml")]
    config: PathBuf,
    /// Override a config key, e.g. --set planner.rollouts=26 (repeatable).
    #[arg(long = "set", global = true, value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Planner seed (overrides planner.seed).
    #[arg(long, global = true)]
    seed: Option<u64>,
    /// Zenoh endpoint to listen on (overrides the Zenoh config file).
    #[arg(long, global = true, value_name = "ENDPOINT")]
    listen: Vec<String>,
    /// Zenoh endpoint to connect to (overrides the Zenoh config file).
    #[arg(long, global = true, value_name = "ENDPOINT")]
    connect: Vec<String>,
    /// More logging (-v debug, -vv trace).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    verbose: u8,
    /// Less logging (errors only).
    #[arg(short, long, global = true)]
    quiet: bool,
}

#[derive(Subcommand)]
enum Cmd {
    /// The daemon: plant + planner + Zenoh service, until SIGINT/SIGTERM.
    #[command(after_help = "Example: singulate run --duration-s 120 --listen tcp/127.0.0.1:7447")]
    Run {
        /// Stop after this many seconds.
        #[arg(long)]
        duration_s: Option<f64>,
        /// Timing: realtime (500 Hz against the wall clock), or lock-step on virtual time:
        /// modeled (each replan takes its modeled compute time, reproducible) or measured.
        #[arg(long, default_value = "realtime")]
        timing: String,
        /// Record the run to this MCAP file: plant state at every tick, every planner
        /// iteration with its input and seed, commands as received and applied, params,
        /// metrics, episodes, errors. `singulate replay FILE` re-simulates it.
        #[arg(long, value_name = "FILE.mcap")]
        record: Option<std::path::PathBuf>,
        /// Serve the live view for Foxglove or Lichtblick on ADDR (HOST:PORT; default
        /// viewer.addr, 127.0.0.1:8765). Also on with viewer.enabled = true.
        #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "")]
        viewer: Option<String>,
    },
    /// One episode; a progress line on stderr, the metrics as one JSON object on stdout.
    #[command(after_help = "Example: singulate episode --scenario 2 --timing modeled --seed 3")]
    Episode {
        /// Scenario K: box K of the layer is the focus box.
        #[arg(long, default_value_t = 0)]
        scenario: usize,
        /// modeled | measured.
        #[arg(long, default_value = "modeled")]
        timing: String,
        /// Write PNG frames and a contact-sheet strip to this directory.
        #[arg(long)]
        render: Option<PathBuf>,
        /// Print the plant state's cost terms, pad and box positions every 0.1 s (stderr, JSON lines).
        #[arg(long)]
        trace: bool,
        /// Record the episode to DIR/scenario{K}_seed{S}.mcap (`singulate replay` re-simulates it).
        #[arg(long, value_name = "DIR")]
        record: Option<PathBuf>,
    },
    /// Evaluation sweeps (a markdown table in the paper's columns; JSON lines with --out).
    #[command(
        after_help = "Examples:\n  singulate bench --planner mppi --rollouts 39 --eta 5,10 --episodes 10 --scenarios 0,1,2,3 --timing modeled --seed 1\n  \
singulate bench --planner cem --rollouts 13,26 --elite-frac 0.1,0.2 --jobs 2 --out cem.jsonl\n  \
singulate bench --shard 0/4 --out part0.jsonl ...   then   singulate bench merge part*.jsonl --out all.jsonl"
    )]
    Bench(BenchArgs),
    /// Automatic tuning: CMA-ES over config values (weights, planner hyperparameters), every
    /// trial scored on the same modeled episodes: S first, then AR.
    #[command(
        after_help = "Every trial is one JSON line in OUT/trials.jsonl (OUT/trials.shardIofN.jsonl with --shard);
the best configuration is OUT/best.toml, loadable with --config. Run the same command again
to resume an interrupted run. Shards that share OUT wait for each other; shards on machines
without a shared directory stop at the end of their share of a generation: copy the others'
trial files into OUT (or `singulate tune merge`) and run again.

Examples:
  singulate tune --param cost.weights.bring=1:50:log --param planner.sigma1=0.01:0.08 \
      --trials 48 --episodes 2 --jobs 2 --out tune-bring
  singulate tune --config config/paper.toml --space config/tune/paper.space --trials 96 --out tune-paper
  singulate tune --space config/tune/paper.space --shard 0/2 --out /shared/tune   (and 1/2 elsewhere)
  singulate bench --config tune-paper/best.toml --seed 101 --episodes 10   (held-out seeds)"
    )]
    Tune(TuneArgs),
    /// Throughput figures (bare mj_step and rollout steps/s) as one JSON object.
    #[command(
        after_help = "Every figure is measured in 7 interleaved rounds (medians), takes about 15 × SECONDS.
Key ratios:
  pool_efficiency_planning_states   pool steps/s ÷ (bare mj_step on the same planning work × workers)
  pool_vs_parallel_bare_planning_states   pool ÷ that bare work in as many threads at once
  pool_efficiency                   pool ÷ (bare mj_step with the arms held still × workers)
The still-arm baseline converges in ~1 solver iteration per step (step_load_still_arms), the
planning work in ~3 (step_load_planning_states). Run it on a quiet machine."
    )]
    Perf {
        /// Seconds per measurement.
        #[arg(long, default_value_t = 2.0)]
        seconds: f64,
        /// Write one planning iteration's rollouts (scene.xml, rollouts.json) to DIR for
        /// `python3 scripts/peer_rollout.py DIR`, which replays them with mujoco.rollout.
        #[arg(long, value_name = "DIR")]
        export: Option<PathBuf>,
    },
    /// Writes the MJCF generated from [scene] (with --set overrides).
    Scene {
        /// Output file.
        #[arg(long)]
        write: PathBuf,
    },
    /// The plant alone at 500 Hz tracking a scripted pose plan; prints tracking error and
    /// tick lateness.
    Demo {
        /// Seconds to run.
        #[arg(long, default_value_t = 4.0)]
        duration_s: f64,
    },
    /// Re-simulates a recording (`run --record`): the plant from its recorded plans and
    /// commands at their ticks, compared with the recorded states bit for bit; prints a JSON
    /// report and exits 1 at the first difference. It runs on the recorded configuration:
    /// --config, --set and --seed do not apply.
    #[command(
        after_help = "Examples:\n  singulate run --record run.mcap   (then Ctrl-C)\n  singulate replay run.mcap\n  singulate replay run.mcap --replan 12.5"
    )]
    Replay {
        /// The recording.
        file: std::path::PathBuf,
        /// Instead: re-run the planner on the recorded inputs up to the iteration nearest T
        /// seconds into the recording and compare its plan with the recorded one.
        #[arg(long, value_name = "T")]
        replan: Option<f64>,
        /// Instead: render the recorded plant states (no re-simulation) to PNG frames every
        /// 0.2 s and a 5-frame strip.png in DIR; without --segment, list the recording's
        /// segments (the plant time restarts at each reset) as JSON.
        #[arg(long, value_name = "DIR")]
        render: Option<std::path::PathBuf>,
        /// With --render: the segment to render (0-based).
        #[arg(long, requires = "render")]
        segment: Option<usize>,
        /// With --render: from this plant time in the segment (s).
        #[arg(long, requires = "render", default_value_t = 0.0)]
        from: f64,
        /// With --render: up to this plant time in the segment (s).
        #[arg(long, requires = "render", default_value_t = f64::INFINITY)]
        to: f64,
    },
    /// Zenoh client for humans and scripts.
    Client {
        #[command(subcommand)]
        cmd: ClientCmd,
    },
}

#[derive(Args)]
struct BenchArgs {
    #[command(subcommand)]
    merge: Option<BenchSub>,
    /// Record every episode to DIR/scenario{K}_seed{S}.mcap.
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// Planners: ps, mppi, mppi-fixed, cem (comma-separated) [default: planner.kind].
    #[arg(long)]
    planner: Option<String>,
    /// Rollout counts N (comma-separated) [default: planner.rollouts].
    #[arg(long)]
    rollouts: Option<String>,
    /// MPPI η bands, each MIN,MAX (repeatable) [default: planner.eta_min,eta_max].
    #[arg(long)]
    eta: Vec<String>,
    /// CEM elite fractions (comma-separated) [default: planner.elite_frac].
    #[arg(long)]
    elite_frac: Option<String>,
    /// Episodes per scenario and configuration.
    #[arg(long, default_value_t = 1)]
    episodes: usize,
    /// Scenarios (comma-separated).
    #[arg(long, default_value = "0,1,2,3")]
    scenarios: String,
    /// modeled | measured.
    #[arg(long, default_value = "modeled")]
    timing: String,
    /// Parallel episodes.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// JSON-lines output file (episodes stream to OUT.partial as they finish; an interrupted
    /// sweep keeps them there, and `bench merge` reads that file).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run one deterministic share I/N of the sweep (0-based I).
    #[arg(long)]
    shard: Option<String>,
}

#[derive(Args)]
struct TuneArgs {
    #[command(subcommand)]
    merge: Option<TuneSub>,
    /// A searched value KEY=LO:HI, or KEY=LO:HI:log for a log scale (repeatable).
    #[arg(long = "param", value_name = "KEY=LO:HI[:log]")]
    params: Vec<String>,
    /// A file of searched values, one KEY=LO:HI[:log] per line (# comments).
    #[arg(long, value_name = "FILE")]
    space: Option<PathBuf>,
    /// Trial budget (rounded up to whole generations).
    #[arg(long, default_value_t = 48)]
    trials: usize,
    /// Trials per generation [default: 4 + 3 ln(parameters)].
    #[arg(long, default_value_t = 0)]
    popsize: usize,
    /// Initial step, as a fraction of each range.
    #[arg(long, default_value_t = 0.3)]
    sigma0: f64,
    /// Tuner seed (the episodes' seed is --seed, default 1).
    #[arg(long, default_value_t = 1)]
    tuner_seed: u64,
    /// Episodes per scenario per trial.
    #[arg(long, default_value_t = 1)]
    episodes: usize,
    /// Scenarios (comma-separated).
    #[arg(long, default_value = "0,1,2,3")]
    scenarios: String,
    /// Parallel episodes.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Evaluate one share I/N of every generation (0-based I).
    #[arg(long)]
    shard: Option<String>,
    /// With --shard: stop when a generation waits on other shards instead of polling OUT.
    #[arg(long)]
    no_wait: bool,
    /// Directory of the trial log and best.toml.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Subcommand)]
enum TuneSub {
    /// Combines shards' trial files into OUT/trials.jsonl.
    Merge {
        /// Shard trial files.
        files: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Subcommand)]
enum BenchSub {
    /// Combines shards' JSON lines into one table.
    Merge {
        /// Shard files.
        files: Vec<PathBuf>,
        /// Combined JSON-lines output.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum ClientCmd {
    /// Set the focus box goal.
    Goal { x: f64, y: f64, z: f64 },
    /// Perturb a body: a wrench for a duration, or a new pose/velocity.
    Perturb {
        /// Body name (e.g. box0, pallet).
        #[arg(long)]
        body: String,
        /// Force FX,FY,FZ (N).
        #[arg(long)]
        force: Option<String>,
        /// Torque TX,TY,TZ (N m).
        #[arg(long)]
        torque: Option<String>,
        /// Wrench duration (s).
        #[arg(long, default_value_t = 0.1)]
        duration_s: f64,
        /// New position X,Y,Z (m) (pose reset).
        #[arg(long)]
        pos: Option<String>,
        /// New orientation W,X,Y,Z.
        #[arg(long)]
        quat: Option<String>,
        /// New linear velocity (m/s).
        #[arg(long)]
        linvel: Option<String>,
    },
    /// Reset to a scenario.
    Reset {
        #[arg(long)]
        scenario: Option<u32>,
    },
    /// Get or set live parameters.
    Params {
        #[command(subcommand)]
        cmd: ParamsCmd,
    },
    /// Daemon status.
    Status,
    /// Measure command → applied latency, plan age, replan rate, tick lateness (JSON).
    Latency {
        #[arg(long, default_value_t = 100)]
        count: usize,
    },
}

#[derive(Subcommand)]
enum ParamsCmd {
    /// Get all values, or one dotted key.
    Get { key: Option<String> },
    /// Set KEY=VALUE pairs.
    Set { pairs: Vec<String> },
}

fn parse_list<T: std::str::FromStr>(s: &str, what: &str) -> Result<Vec<T>, String>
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

fn load_config(c: &Common) -> Result<Config, ConfigError> {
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
    if let Some(s) = c.seed {
        cfg.planner.seed = s;
    }
    Ok(cfg)
}

/// Logs to stderr at the -v/-q level. Zenoh's own logs: warnings for the daemon; for the
/// client nothing below errors unless -v, so that it prints only its answer.
fn init_tracing(c: &Common, client: bool) {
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

enum Failure {
    Usage(String),
    Runtime(anyhow::Error),
}

impl From<anyhow::Error> for Failure {
    fn from(e: anyhow::Error) -> Self {
        Failure::Runtime(e)
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_tracing(&cli.common, matches!(cli.cmd, Cmd::Client { .. }));
    let cfg = match load_config(&cli.common) {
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

fn timing_of(s: &str) -> Result<TimingMode, Failure> {
    s.parse().map_err(Failure::Usage)
}

fn dispatch(cli: Cli, cfg: Config) -> Result<(), Failure> {
    match cli.cmd {
        Cmd::Run {
            duration_s,
            timing,
            record,
            viewer,
        } => {
            let t = timing_of(&timing)?;
            let viewer = match viewer {
                Some(a) if !a.is_empty() => Some(a),
                Some(_) => Some(cfg.viewer.addr.clone()),
                None => cfg.viewer.enabled.then(|| cfg.viewer.addr.clone()),
            };
            singulate::service::run_daemon(
                cfg,
                t,
                &cli.common.listen,
                &cli.common.connect,
                duration_s,
                record.as_deref(),
                viewer.as_deref(),
            )
            .map_err(Failure::Runtime)
        }
        Cmd::Episode {
            scenario,
            timing,
            render,
            trace,
            record,
        } => {
            let t = timing_of(&timing)?;
            if t == TimingMode::Realtime {
                return Err(Failure::Usage(
                    "episode supports --timing modeled|measured (realtime runs in `run`)".into(),
                ));
            }
            let nbox = cfg.scene.layer_rows * cfg.scene.layer_cols;
            if scenario >= nbox {
                return Err(Failure::Usage(format!(
                    "--scenario {scenario}: the layer has {nbox} boxes (0..{})",
                    nbox - 1
                )));
            }
            if record.is_some() && render.is_some() {
                return Err(Failure::Usage(
                    "--record and --render: one at a time".into(),
                ));
            }
            episode(&cfg, scenario, t, render, trace, record).map_err(Failure::Runtime)
        }
        Cmd::Bench(b) => bench_cmd(&cfg, b, &cli.common.set, cli.common.seed),
        Cmd::Tune(t) => tune_cmd(&cfg, t, cli.common.seed),
        Cmd::Perf {
            seconds,
            export: Some(dir),
        } => {
            let r = singulate::eval::perf::export(&cfg, seconds, &dir)?;
            println!(
                "{}",
                serde_json::to_string(&r).map_err(|e| Failure::Runtime(e.into()))?
            );
            Ok(())
        }
        Cmd::Perf { seconds, .. } => {
            let r = singulate::eval::perf::measure(&cfg, seconds)
                .map_err(|e| Failure::Runtime(anyhow!(e)))?;
            println!(
                "{}",
                serde_json::to_string_pretty(&r).map_err(|e| Failure::Runtime(e.into()))?
            );
            Ok(())
        }
        Cmd::Scene { write } => {
            let xml = singulate::sim::scene::mjcf(&cfg.scene, cfg.scene.timestep_s);
            singulate::mujoco::Model::from_xml_str(&xml).map_err(|e| Failure::Runtime(e.into()))?;
            std::fs::write(&write, xml).with_context(|| format!("writing {}", write.display()))?;
            eprintln!("wrote {}", write.display());
            Ok(())
        }
        Cmd::Demo { duration_s } => {
            singulate::eval::demo::run(&cfg, duration_s).map_err(Failure::Runtime)
        }
        Cmd::Client { cmd } => client(cfg, &cli.common, cmd),
        Cmd::Replay {
            file,
            replan,
            render: Some(dir),
            segment,
            from,
            to,
        } => {
            if replan.is_some() {
                return Err(Failure::Usage(
                    "--replan and --render: one at a time".into(),
                ));
            }
            render_recording(&file, &dir, segment, from, to)
        }
        Cmd::Replay { file, replan, .. } => replay(&file, replan),
    }
}

fn render_recording(
    file: &std::path::Path,
    dir: &std::path::Path,
    segment: Option<usize>,
    from: f64,
    to: f64,
) -> Result<(), Failure> {
    use singulate::service::replay as r;
    let rec = r::Recording::read(file)?;
    let segs = r::segments(&rec);
    let Some(k) = segment else {
        for (i, s) in segs.iter().enumerate() {
            println!(
                "{}",
                serde_json::json!({"segment": i, "first_tick": s.first_tick,
                    "start_s": s.start_s, "end_s": s.end_s})
            );
        }
        return Ok(());
    };
    let n = r::recording_frames(&rec, k, from, to, dir)?;
    eprintln!("{n} frames and strip.png in {}", dir.display());
    Ok(())
}

fn replay(file: &std::path::Path, replan: Option<f64>) -> Result<(), Failure> {
    use singulate::service::replay as r;
    let rec = r::Recording::read(file)?;
    eprintln!(
        "{}: {} state batches, {} iterations, {} applied commands{}",
        file.display(),
        rec.states.len(),
        rec.iterations.len(),
        rec.applied.len(),
        match &rec.last {
            Some(l) if l.dropped_ticks + l.dropped_records > 0 => format!(
                "; the recording lost {} ticks, {} applied commands and {} other records \
                 (a replay past them diverges)",
                l.dropped_ticks,
                l.dropped_commands,
                l.dropped_records - l.dropped_commands
            ),
            Some(_) => String::new(),
            None => "; no closing record (the daemon did not shut down cleanly)".into(),
        }
    );
    let differs = match replan {
        Some(t) => {
            let rep = r::replay_planner(&rec, t)?;
            println!(
                "{}",
                serde_json::to_string_pretty(&rep).map_err(anyhow::Error::from)?
            );
            (!rep.identical).then(|| format!("plan {} differs from the recorded one", rep.seq))
        }
        None => {
            let rep = r::replay_plant(&rec)?;
            println!(
                "{}",
                serde_json::to_string_pretty(&rep).map_err(anyhow::Error::from)?
            );
            rep.divergence.as_ref().map(|d| {
                format!(
                    "the plant diverges from the recording at tick {} ({}[{}])",
                    d.tick, d.field, d.index
                )
            })
        }
    };
    match differs {
        Some(why) => Err(Failure::Runtime(anyhow::anyhow!(why))),
        None => Ok(()),
    }
}

fn episode(
    cfg: &Config,
    scenario: usize,
    t: TimingMode,
    render: Option<PathBuf>,
    trace: bool,
    record: Option<PathBuf>,
) -> anyhow::Result<()> {
    let seed = cfg.planner.seed;
    let observer: Option<Box<dyn singulate::sim::record::EpisodeObserver>> = match &record {
        Some(dir) => Some(Box::new(
            singulate::service::record::EpisodeRecording::create(
                dir,
                cfg,
                scenario,
                seed,
                t.as_str(),
            )?,
        )),
        None => None,
    };
    let mut last = std::time::Instant::now();
    let r = if let Some(dir) = &render {
        singulate::eval::render::episode_with_frames(cfg, scenario, seed, t, dir)?
    } else {
        let scene = singulate::sim::scene::Scene::build(&cfg.scene, cfg.scene.timestep_s)?;
        let mut cost = singulate::task::singulation::Cost::for_scenario(
            cfg,
            scene.index.clone(),
            scenario,
            singulate::sim::scene::goal_for(&cfg.scene, scenario),
        );
        let mut next_trace = 0.0;
        let threads = cfg.planner.effective_workers();
        singulate::eval::lockstep::run_episode_observed(
            cfg,
            scenario,
            seed,
            t,
            threads,
            observer,
            |p, data| {
                if trace && p.episode_s >= next_trace {
                    next_trace += 0.1;
                    if cost.phase != p.phase {
                        cost.set_phase(p.phase); // the terms of the phase the planner is in
                    }
                    let terms = cost.terms(data);
                    let idx = &scene.index;
                    let v3 = |v: nalgebra::Vector3<f64>| [v.x, v.y, v.z];
                    let line = serde_json::json!({
                        "t": p.episode_s,
                        "phase": p.phase,
                        "terms": singulate::task::singulation::TERM_NAMES.iter().zip(terms.values).map(|(n, v)| (n.to_string(), v)).collect::<std::collections::BTreeMap<_, _>>(),
                        "pad_l": v3(singulate::sim::pad_pos(data, idx, 0)), "pad_r": v3(singulate::sim::pad_pos(data, idx, 1)),
                        "n_l": v3(singulate::sim::pad_normal(data, idx, 0)), "n_r": v3(singulate::sim::pad_normal(data, idx, 1)),
                        "box": v3(singulate::sim::box_pos(data, idx, scenario)),
                        "plan0": p.plan_ends[0], "plan1": p.plan_ends[1], "best": p.report.best_cost, "nominal": p.report.nominal_cost, "spread": p.report.spread, "lambda": p.report.lambda, "eta": p.report.eta,
                    });
                    eprintln!("{line}");
                }
                if !trace && last.elapsed().as_secs_f64() > 0.5 {
                    last = std::time::Instant::now();
                    eprint!(
                        "\r  t {:5.1}/{:.0} s  replans {:4}  best cost {:9.2}  box→goal {:.3} m   ",
                        p.episode_s,
                        cfg.episode.duration_s,
                        p.replans,
                        p.report.best_cost,
                        p.goal_dist_m
                    );
                }
            },
        )?
    };
    eprintln!();
    println!("{}", serde_json::to_string(&r)?);
    Ok(())
}

fn usage<T>(r: Result<T, String>) -> Result<T, Failure> {
    r.map_err(Failure::Usage)
}

/// The sweep flags as given (absent flags take the configuration's values).
fn sweep_flags(b: &BenchArgs) -> Result<SweepFlags, Failure> {
    let mut etas = Vec::new();
    for e in &b.eta {
        let v: Vec<f64> = usage(parse_list(e, "--eta"))?;
        if v.len() != 2 || v[0] > v[1] || v[0] < 1.0 {
            return Err(Failure::Usage(format!(
                "--eta {e}: expected MIN,MAX with 1 <= MIN <= MAX"
            )));
        }
        etas.push([v[0], v[1]]);
    }
    Ok(SweepFlags {
        planners: usage(opt_list(&b.planner, "--planner"))?,
        rollouts: usage(opt_list(&b.rollouts, "--rollouts"))?,
        etas: (!etas.is_empty()).then_some(etas),
        elite_fracs: usage(opt_list(&b.elite_frac, "--elite-frac"))?,
    })
}

/// A comma-separated flag that may be absent.
fn opt_list<T: std::str::FromStr>(s: &Option<String>, what: &str) -> Result<Option<Vec<T>>, String>
where
    T::Err: std::fmt::Display,
{
    s.as_ref().map(|s| parse_list(s, what)).transpose()
}

/// `--shard I/N` as (I, N).
fn parse_shard(s: &str) -> Result<(usize, usize), Failure> {
    let bad = |what: &str| Failure::Usage(format!("--shard {s}: {what}"));
    let (i, n) = s.split_once('/').ok_or_else(|| bad("expected I/N"))?;
    let i: usize = i.parse().map_err(|_| bad("bad I"))?;
    let n: usize = n.parse().map_err(|_| bad("bad N"))?;
    if n == 0 || i >= n {
        return Err(bad("need 0 <= I < N"));
    }
    Ok((i, n))
}

/// The sweep the flags describe over `cfg`.
fn sweep_of(
    cfg: &Config,
    b: &BenchArgs,
    sets: &[String],
    seed: Option<u64>,
) -> Result<Sweep, Failure> {
    let configs = usage(sweep_flags(b)?.configs(cfg, sets))?;
    let scenarios: Vec<usize> = usage(parse_list(&b.scenarios, "--scenarios"))?;
    let nbox = cfg.scene.layer_rows * cfg.scene.layer_cols;
    if let Some(s) = scenarios.iter().find(|s| **s >= nbox) {
        return Err(Failure::Usage(format!(
            "--scenarios: {s} is not a box of the {nbox}-box layer"
        )));
    }
    let timing = timing_of(&b.timing)?;
    if timing == TimingMode::Realtime {
        return Err(Failure::Usage(
            "bench supports --timing modeled|measured".into(),
        ));
    }
    Ok(Sweep {
        configs,
        scenarios,
        episodes: b.episodes,
        seed: seed.unwrap_or(cfg.planner.seed),
        timing,
    })
}

fn bench_merge(files: &[PathBuf], out: Option<&PathBuf>) -> Result<(), Failure> {
    if files.is_empty() {
        return Err(Failure::Usage("bench merge needs at least one file".into()));
    }
    let eps = bench::read_jsonl(files)?;
    let sums = bench::summarize_all(&eps);
    if let Some(o) = out {
        bench::write_jsonl(o, &eps, &sums)?;
    }
    print!("{}", bench::markdown(&sums));
    Ok(())
}

/// `<out>.partial`: each episode is appended as it completes, so an interrupted sweep keeps
/// what it measured (`bench merge` reads the file); removed once `--out` is written.
fn partial_path(out: &std::path::Path) -> PathBuf {
    let mut p = out.to_path_buf().into_os_string();
    p.push(".partial");
    PathBuf::from(p)
}

/// The progress bar and the partial file, fed with each finished episode.
struct BenchProgress {
    total: usize,
    done: std::sync::atomic::AtomicUsize,
    succ: std::sync::atomic::AtomicUsize,
    start: std::time::Instant,
    partial: Option<std::sync::Mutex<std::fs::File>>,
}

impl BenchProgress {
    fn episode(&self, r: &singulate::sim::episode::EpisodeResult) {
        use std::sync::atomic::Ordering::SeqCst;
        if let (Some(f), Ok(line)) = (&self.partial, serde_json::to_string(r)) {
            let mut f = f.lock().unwrap_or_else(|e| e.into_inner());
            if let Err(e) = writeln!(f, "{line}") {
                tracing::warn!("writing the partial results: {e}");
            }
        }
        let d = self.done.fetch_add(1, SeqCst) + 1;
        let s = self.succ.fetch_add(r.success as usize, SeqCst) + r.success as usize;
        let total = self.total;
        let el = self.start.elapsed().as_secs_f64();
        let eta = el / d as f64 * (total - d) as f64;
        let w = 30;
        let filled = w * d / total.max(1);
        eprint!(
            "\r[{}{}] {d}/{total}  success {s}/{d}  elapsed {el:.0}s  eta {eta:.0}s   ",
            "#".repeat(filled),
            ".".repeat(w - filled)
        );
        let _ = std::io::stderr().flush();
    }
}

fn bench_cmd(
    cfg: &Config,
    b: BenchArgs,
    sets: &[String],
    seed: Option<u64>,
) -> Result<(), Failure> {
    if let Some(BenchSub::Merge { files, out }) = &b.merge {
        return bench_merge(files, out.as_ref());
    }
    let sweep = sweep_of(cfg, &b, sets, seed)?;
    let tasks = match &b.shard {
        Some(s) => {
            let (i, n) = parse_shard(s)?;
            sweep.shard(i, n)
        }
        None => sweep.tasks(),
    };
    eprintln!(
        "bench: {} episodes ({} configurations × {} scenarios × {}), {} parallel",
        tasks.len(),
        sweep.configs.len(),
        sweep.scenarios.len(),
        sweep.episodes,
        b.jobs
    );
    let partial = b.out.as_deref().map(partial_path);
    let progress = BenchProgress {
        total: tasks.len(),
        done: Default::default(),
        succ: Default::default(),
        start: std::time::Instant::now(),
        partial: partial
            .as_ref()
            .map(|p| std::fs::File::create(p).with_context(|| format!("{}", p.display())))
            .transpose()?
            .map(std::sync::Mutex::new),
    };
    let timing = sweep.timing.as_str();
    let rec = b.record.clone();
    let observe = move |c: &Config,
                        scenario: usize,
                        seed: u64|
          -> anyhow::Result<Box<dyn singulate::sim::record::EpisodeObserver>> {
        let dir = rec.as_deref().expect("only called with --record");
        Ok(Box::new(
            singulate::service::record::EpisodeRecording::create(dir, c, scenario, seed, timing)?,
        ))
    };
    let observe: Option<singulate::eval::lockstep::Observe<'_>> =
        b.record.is_some().then_some(&observe as _);
    let eps = bench::run_tasks_observed(cfg, &sweep, &tasks, b.jobs, observe, |r| {
        progress.episode(r)
    })?;
    eprintln!();
    let sums = bench::summarize_all(&eps);
    if let Some(o) = &b.out {
        bench::write_jsonl(o, &eps, &sums)?;
        eprintln!("wrote {}", o.display());
        if let Some(p) = &partial {
            let _ = std::fs::remove_file(p);
        }
    }
    print!("{}", bench::markdown(&sums));
    Ok(())
}

fn tune_cmd(cfg: &Config, t: TuneArgs, seed: Option<u64>) -> Result<(), Failure> {
    use singulate::eval::tune;
    if let Some(TuneSub::Merge { files, out }) = &t.merge {
        let n = tune::merge(files, out)?;
        eprintln!("wrote {} ({n} trials)", out.join("trials.jsonl").display());
        return Ok(());
    }
    let space = tune::space_of(cfg, t.space.as_deref(), &t.params)
        .map_err(|e| Failure::Usage(format!("{e:#}")))?;
    if t.popsize == 1 {
        return Err(Failure::Usage(
            "--popsize 1: CMA-ES needs at least 2 (0 = its default)".into(),
        ));
    }
    if !(t.sigma0 > 0.0 && t.sigma0 <= 1.0) {
        return Err(Failure::Usage(format!(
            "--sigma0 {}: must be in (0, 1]",
            t.sigma0
        )));
    }
    let nbox = cfg.scene.layer_rows * cfg.scene.layer_cols;
    let scenarios = parse_list::<usize>(&t.scenarios, "--scenarios").map_err(Failure::Usage)?;
    if let Some(s) = scenarios.iter().find(|s| **s >= nbox) {
        return Err(Failure::Usage(format!(
            "--scenarios: {s} is not a box of the layer (0..{})",
            nbox - 1
        )));
    }
    let set = tune::EpisodeSet {
        scenarios,
        episodes: t.episodes.max(1),
        seed: seed.unwrap_or(1),
        jobs: t.jobs,
    };
    let header = tune::header(
        space,
        t.tuner_seed,
        t.popsize,
        t.sigma0,
        cfg,
        set.describe(),
    );
    let shard = t
        .shard
        .as_deref()
        .map(parse_shard)
        .transpose()?
        .unwrap_or((0, 1));
    let generations = t.trials.div_ceil(header.popsize).max(1) as u64;
    let spec = tune::TuneSpec {
        header,
        generations,
        shard,
        dir: t.out.clone(),
        wait: !t.no_wait,
        max_new: None,
    };
    eprintln!(
        "tune: {} generations × {} trials, {} episodes each ({}), shard {}/{}, log in {}",
        generations,
        spec.header.popsize,
        set.episodes * set.scenarios.len(),
        set.describe(),
        shard.0,
        shard.1,
        t.out.display()
    );
    let fin = tune::run(
        &spec,
        cfg,
        |c| set.score(c),
        |tr, best| eprintln!("{}", tr.line(best)),
    )?;
    match fin {
        tune::Finish::Done(best) => {
            let path = t.out.join("best.toml");
            tune::write_best(&path, cfg, &spec.header.space, &best)?;
            eprintln!("wrote {}", path.display());
            println!(
                "{}",
                serde_json::to_string(&best).map_err(|e| Failure::Runtime(e.into()))?
            );
            Ok(())
        }
        tune::Finish::Incomplete {
            generation,
            missing,
        } => {
            eprintln!(
                "tune: generation {generation} waits on trials {missing:?} of other shards; \
                 bring their trial files into {} and run again",
                t.out.display()
            );
            Ok(())
        }
    }
}

fn client(cfg: Config, common: &Common, cmd: ClientCmd) -> Result<(), Failure> {
    use singulate::service::client as c;
    // Its Zenoh threads inherit this, so that a command leaves at once on a busy host; a
    // refusal (no privilege) is not worth a line on a CLI that prints only its answer.
    if let Err(e) = singulate::os::try_realtime_priority(cfg.zenoh.rt_priority) {
        tracing::debug!("zenoh.rt_priority: SCHED_FIFO refused ({e})");
    }
    let conn = c::Conn::new(&cfg, &common.listen, &common.connect);
    let r = match cmd {
        ClientCmd::Goal { x, y, z } => c::goal(&conn, [x, y, z]),
        ClientCmd::Perturb {
            body,
            force,
            torque,
            duration_s,
            pos,
            quat,
            linvel,
        } => {
            let v3 = |s: &Option<String>, w: &str| -> Result<Option<Vec<f64>>, Failure> {
                s.as_ref()
                    .map(|s| parse_list::<f64>(s, w).map_err(Failure::Usage))
                    .transpose()
            };
            c::perturb(
                &conn,
                &body,
                v3(&force, "--force")?,
                v3(&torque, "--torque")?,
                duration_s,
                v3(&pos, "--pos")?,
                v3(&quat, "--quat")?,
                v3(&linvel, "--linvel")?,
            )
        }
        ClientCmd::Reset { scenario } => c::reset(&conn, scenario),
        ClientCmd::Params {
            cmd: ParamsCmd::Get { key },
        } => c::params(&conn, key.as_deref().unwrap_or(""), &[]),
        ClientCmd::Params {
            cmd: ParamsCmd::Set { pairs },
        } => c::params(&conn, "", &pairs),
        ClientCmd::Status => c::status(&conn),
        ClientCmd::Latency { count } => c::latency(&conn, count),
    };
    r.map_err(Failure::Runtime)
}
