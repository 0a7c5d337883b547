//! The command line's grammar: every subcommand, flag, default and help text (clap).
//!
//! Users' scripts rely on it: a change here is a change of the interface. The types carry
//! no `///` of their own where clap would take it for help text (it reads doc comments).

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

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
pub struct Cli {
    #[command(flatten)]
    pub common: Common,
    #[command(subcommand)]
    pub cmd: Cmd,
}

#[derive(Args, Clone)]
pub struct Common {
    /// Config file (TOML) merged over the embedded defaults.
    #[arg(long, global = true, default_value = "config/default.toml")]
    pub config: PathBuf,
    /// Override a config key, e.g. --set planner.rollouts=26 (repeatable).
    #[arg(long = "set", global = true, value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Planner seed (overrides planner.seed).
    #[arg(long, global = true)]
    pub seed: Option<u64>,
    /// Zenoh endpoint to listen on (overrides the Zenoh config file).
    #[arg(long, global = true, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Zenoh endpoint to connect to (overrides the Zenoh config file).
    #[arg(long, global = true, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// More logging (-v debug, -vv trace).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
    /// Less logging (errors only).
    #[arg(short, long, global = true)]
    pub quiet: bool,
}

#[derive(Subcommand)]
pub enum Cmd {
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
singulate bench --shard 0/4 --out part0.jsonl ...   then   singulate bench merge part*.jsonl --out all.jsonl\n  \
singulate bench --timing realtime --episodes 2 --set planner.target_hz=12 --out rt.jsonl"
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
pub struct BenchArgs {
    #[command(subcommand)]
    pub merge: Option<BenchSub>,
    /// Record every episode to DIR/scenario{K}_seed{S}.mcap.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Planners: ps, mppi, mppi-fixed, cem (comma-separated) [default: planner.kind].
    #[arg(long)]
    pub planner: Option<String>,
    /// Rollout counts N (comma-separated) [default: planner.rollouts].
    #[arg(long)]
    pub rollouts: Option<String>,
    /// MPPI η bands, each MIN,MAX (repeatable) [default: planner.eta_min,eta_max].
    #[arg(long)]
    pub eta: Vec<String>,
    /// CEM elite fractions (comma-separated) [default: planner.elite_frac].
    #[arg(long)]
    pub elite_frac: Option<String>,
    /// Episodes per scenario and configuration.
    #[arg(long, default_value_t = 1)]
    pub episodes: usize,
    /// Scenarios (comma-separated).
    #[arg(long, default_value = "0,1,2,3")]
    pub scenarios: String,
    /// modeled | measured (virtual time: host-independent with modeled) | realtime (one
    /// episode at a time through the daemon's 500 Hz plant and planner threads on the wall
    /// clock; adds the replanning rate, plan age, tick lateness and missed ticks; depends
    /// on the machine and its load).
    #[arg(long, default_value = "modeled")]
    pub timing: String,
    /// Parallel episodes (virtual time only; realtime runs one at a time).
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// JSON-lines output file (episodes stream to OUT.partial as they finish; an interrupted
    /// sweep keeps them there, and `bench merge` reads that file).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run one deterministic share I/N of the sweep (0-based I).
    #[arg(long)]
    pub shard: Option<String>,
}

#[derive(Args)]
pub struct TuneArgs {
    #[command(subcommand)]
    pub merge: Option<TuneSub>,
    /// A searched value KEY=LO:HI, or KEY=LO:HI:log for a log scale (repeatable).
    #[arg(long = "param", value_name = "KEY=LO:HI[:log]")]
    pub params: Vec<String>,
    /// A file of searched values, one KEY=LO:HI[:log] per line (# comments).
    #[arg(long, value_name = "FILE")]
    pub space: Option<PathBuf>,
    /// Trial budget (rounded up to whole generations).
    #[arg(long, default_value_t = 48)]
    pub trials: usize,
    /// Trials per generation [default: 4 + 3 ln(parameters)].
    #[arg(long, default_value_t = 0)]
    pub popsize: usize,
    /// Initial step, as a fraction of each range.
    #[arg(long, default_value_t = 0.3)]
    pub sigma0: f64,
    /// Tuner seed (the episodes' seed is --seed, default 1).
    #[arg(long, default_value_t = 1)]
    pub tuner_seed: u64,
    /// Episodes per scenario per trial.
    #[arg(long, default_value_t = 1)]
    pub episodes: usize,
    /// Scenarios (comma-separated).
    #[arg(long, default_value = "0,1,2,3")]
    pub scenarios: String,
    /// Parallel episodes.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Evaluate one share I/N of every generation (0-based I).
    #[arg(long)]
    pub shard: Option<String>,
    /// With --shard: stop when a generation waits on other shards instead of polling OUT.
    #[arg(long)]
    pub no_wait: bool,
    /// Directory of the trial log and best.toml.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Subcommand)]
pub enum TuneSub {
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
pub enum BenchSub {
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
pub enum ClientCmd {
    /// Set the focus box goal (m, world), at once or at an episode time.
    Goal {
        /// x (m).
        x: f64,
        /// y (m).
        y: f64,
        /// z (m).
        z: f64,
        /// Apply it when the running episode reaches this time (s) instead of at once.
        #[arg(long, value_name = "S")]
        at_episode_s: Option<f64>,
    },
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
pub enum ParamsCmd {
    /// Get all values, or one dotted key.
    Get { key: Option<String> },
    /// Set KEY=VALUE pairs.
    Set { pairs: Vec<String> },
}
