//! `singulate bench`: evaluation sweeps with a progress bar and a partial results file, and
//! `bench merge` of shards' results.

use super::args::{BenchArgs, BenchSub};
use super::{opt_list, parse_list, parse_shard, timing_of, usage, Failure};
use anyhow::Context;
use singulate::config::{Config, TimingMode};
use singulate::eval::bench::{self, Sweep, SweepFlags};
use std::io::Write;
use std::path::PathBuf;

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
    if timing == TimingMode::Realtime && b.record.is_some() {
        return Err(Failure::Usage(
            "--record needs --timing modeled|measured (a realtime episode is recorded by \
             `singulate run --record`)"
                .into(),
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
    /// A bar for `total` episodes, starting now; the partial file created if given.
    fn new(total: usize, partial: Option<&std::path::Path>) -> anyhow::Result<Self> {
        Ok(BenchProgress {
            total,
            done: Default::default(),
            succ: Default::default(),
            start: std::time::Instant::now(),
            partial: partial
                .map(|p| std::fs::File::create(p).with_context(|| format!("{}", p.display())))
                .transpose()?
                .map(std::sync::Mutex::new),
        })
    }

    /// Appends the episode to the partial file and redraws the bar.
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

/// Realtime episodes, one at a time (each on the wall clock, through the daemon's plant and
/// planner threads), in task order.
fn realtime_tasks(
    cfg: &Config,
    sweep: &Sweep,
    tasks: &[bench::Job],
    progress: &BenchProgress,
) -> anyhow::Result<Vec<singulate::sim::episode::EpisodeResult>> {
    let mut eps = Vec::with_capacity(tasks.len());
    for (i, t) in tasks.iter().enumerate() {
        let c = sweep.configs[t.config].apply(cfg);
        let r = singulate::service::rtbench::run_episode(&c, t.scenario, t.seed)
            .with_context(|| format!("realtime episode {i}"))?;
        progress.episode(&r);
        eps.push(r);
    }
    Ok(eps)
}

/// Runs the sweep (or its shard) the flags describe and prints its table, or merges shards.
pub fn bench_cmd(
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
    let parallel = match sweep.timing {
        TimingMode::Realtime => "one at a time on the wall clock".to_string(),
        _ => format!("{} parallel", b.jobs),
    };
    eprintln!(
        "bench: {} episodes ({} configurations × {} scenarios × {}), {parallel}",
        tasks.len(),
        sweep.configs.len(),
        sweep.scenarios.len(),
        sweep.episodes,
    );
    let partial = b.out.as_deref().map(partial_path);
    let progress = BenchProgress::new(tasks.len(), partial.as_deref())?;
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
    let eps = match sweep.timing {
        TimingMode::Realtime => realtime_tasks(cfg, &sweep, &tasks, &progress)?,
        _ => bench::run_tasks_observed(cfg, &sweep, &tasks, b.jobs, observe, |r| {
            progress.episode(r)
        })?,
    };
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
