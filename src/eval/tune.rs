//! `singulate tune`: CMA-ES ([`super::cmaes`]) over config values (cost weights, planner
//! hyperparameters), each trial scored on the same tuning episodes.
//!
//! The run is a pure function of its space, seed, population and scores, so the trial log
//! is its whole state: every process replays the log to rebuild the strategy, evaluates
//! the trials of the first unfinished generation that are its own (trial `i` of a
//! generation belongs to shard `i mod N`), appends each to its own file as it finishes, and
//! moves on once every trial of the generation is in the directory. An interrupted run
//! resumes by running the same command again; shards on machines sharing the directory
//! wait for each other, shards without a shared directory exchange their files
//! (`tune merge`) and run again.
//!
//! The objective (lower is better) is lexicographic: the share of failed episodes first,
//! then, as a tie-break worth less than one episode, the mean of a per-episode score: a
//! success scores its time to reach over the episode's duration (in [0, 1]); a failure
//! scores 1 + its closest approach to the goal over its start distance (in [1, 2]), plus 1
//! if a box fell. So S first, then AR (and, with no success, how near the box came).

use super::cmaes::{default_popsize, Cmaes};
use crate::config::Config;
use crate::sim::episode::{EpisodeResult, Outcome};
use anyhow::{anyhow, bail, Context};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// One tuned config value: its dotted key and range, searched linearly or in log space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Param {
    /// Dotted config key.
    pub key: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Search ln(value) instead of the value.
    pub log: bool,
    /// The key holds an integer (rounded).
    pub integer: bool,
}

impl Param {
    /// Parses `KEY=LO:HI` or `KEY=LO:HI:log`; `base` says whether the key is an integer.
    pub fn parse(spec: &str, base: &Config) -> anyhow::Result<Param> {
        let (key, range) = spec
            .split_once('=')
            .ok_or_else(|| anyhow!("tune parameter `{spec}`: expected KEY=LO:HI[:log]"))?;
        let key = key.trim().to_string();
        let parts: Vec<&str> = range.split(':').map(str::trim).collect();
        let num = |s: &str| -> anyhow::Result<f64> {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| anyhow!("tune parameter `{key}`: `{s}` is not a finite number"))
        };
        let (lo, hi, log) = match parts.as_slice() {
            [lo, hi] => (num(lo)?, num(hi)?, false),
            [lo, hi, "log"] => (num(lo)?, num(hi)?, true),
            _ => bail!("tune parameter `{key}`: expected LO:HI or LO:HI:log, got `{range}`"),
        };
        if lo >= hi {
            bail!("tune parameter `{key}`: LO {lo} must be below HI {hi}");
        }
        if log && lo <= 0.0 {
            bail!("tune parameter `{key}`: a log range needs LO > 0, got {lo}");
        }
        let integer = match base.get(&key) {
            Some(toml::Value::Integer(_)) => true,
            Some(toml::Value::Float(_)) => false,
            Some(v) => bail!("tune parameter `{key}`: not a number (it is `{v}`)"),
            None => bail!("tune parameter `{key}`: no such config key"),
        };
        let p = Param {
            key,
            lo,
            hi,
            log,
            integer,
        };
        for v in [lo, hi] {
            base.with(&p.key, p.toml(v))
                .with_context(|| format!("tune parameter `{}`: bound {v}", p.key))?;
        }
        Ok(p)
    }

    /// The value at `u` ∈ [0, 1] of the range.
    pub fn value(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        let v = if self.log {
            (self.lo.ln() + u * (self.hi.ln() - self.lo.ln())).exp()
        } else {
            self.lo + u * (self.hi - self.lo)
        };
        if self.integer {
            v.round()
        } else {
            v
        }
    }

    /// Where `v` sits in the range, in [0, 1].
    pub fn unit(&self, v: f64) -> f64 {
        let u = if self.log {
            (v.max(self.lo).ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        };
        u.clamp(0.0, 1.0)
    }

    fn toml(&self, v: f64) -> toml::Value {
        if self.integer {
            toml::Value::Integer(v.round() as i64)
        } else {
            toml::Value::Float(v)
        }
    }
}

/// Reads a space file: one `KEY=LO:HI[:log]` per line; `#` starts a comment.
pub fn read_space(path: &Path, base: &Config) -> anyhow::Result<Vec<Param>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("tune space {}", path.display()))?;
    text.lines()
        .enumerate()
        .map(|(i, l)| (i, l.split('#').next().unwrap_or("").trim()))
        .filter(|(_, l)| !l.is_empty())
        .map(|(i, l)| {
            Param::parse(l, base).with_context(|| format!("{}:{}", path.display(), i + 1))
        })
        .collect()
}

/// The searched values of a space file and `--param` specs, in that order.
pub fn space_of(
    base: &Config,
    file: Option<&Path>,
    params: &[String],
) -> anyhow::Result<Vec<Param>> {
    let mut space = match file {
        Some(f) => read_space(f, base)?,
        None => Vec::new(),
    };
    for p in params {
        space.push(Param::parse(p, base)?);
    }
    if space.is_empty() {
        bail!("tune: give --param KEY=LO:HI or --space FILE");
    }
    for (i, p) in space.iter().enumerate() {
        if space[..i].iter().any(|q| q.key == p.key) {
            bail!("tune parameter `{}` is given twice", p.key);
        }
    }
    Ok(space)
}

/// What a trial scored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Score {
    /// The objective (lower is better).
    pub objective: f64,
    /// S (%) over the trial's episodes.
    #[serde(rename = "S")]
    pub s: f64,
    /// AR (s) over the successes (null: none).
    #[serde(rename = "AR")]
    pub ar: Option<f64>,
    /// AH (s) over the successes.
    #[serde(rename = "AH")]
    pub ah: f64,
    /// Episodes that dropped a box (%).
    pub fell: f64,
    /// Episodes scored.
    pub episodes: usize,
    /// Why the point was not run (a config the validation refused).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The objective of a point the configuration refuses: worse than any episode set.
pub const INFEASIBLE: f64 = 10.0;

/// One episode's score (see the module doc).
pub fn episode_score(e: &EpisodeResult, duration_s: f64) -> f64 {
    if e.success {
        return (e.reached_at_s.unwrap_or(duration_s) / duration_s).clamp(0.0, 1.0);
    }
    let approach = if e.start_goal_dist_m > 0.0 {
        (e.min_goal_dist_m / e.start_goal_dist_m).clamp(0.0, 1.0)
    } else {
        1.0
    };
    let fell = matches!(e.outcome, Outcome::FocusFell | Outcome::OtherFell);
    1.0 + approach + if fell { 1.0 } else { 0.0 }
}

/// Scores a trial's episodes.
pub fn score(eps: &[EpisodeResult], duration_s: f64) -> Score {
    let n = eps.len().max(1) as f64;
    let wins: Vec<&EpisodeResult> = eps.iter().filter(|e| e.success).collect();
    let k = wins.len() as f64;
    let fell = eps
        .iter()
        .filter(|e| matches!(e.outcome, Outcome::FocusFell | Outcome::OtherFell))
        .count();
    let fails = eps.len() as f64 - k;
    let mean = eps
        .iter()
        .map(|e| episode_score(e, duration_s))
        .sum::<f64>()
        / n;
    Score {
        // Failures first (each counts 1/n), then the mean episode score (in [0, 3], scaled
        // below one failure's 1/n): a trial with more successes always ranks first.
        objective: (fails + mean / 3.01) / n,
        s: 100.0 * k / n,
        ar: (k > 0.0).then(|| wins.iter().filter_map(|e| e.reached_at_s).sum::<f64>() / k),
        ah: if k > 0.0 {
            wins.iter().map(|e| e.held_s).sum::<f64>() / k
        } else {
            0.0
        },
        fell: 100.0 * fell as f64 / n,
        episodes: eps.len(),
        error: None,
    }
}

/// One line of the trial log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    /// Generation.
    pub generation: u64,
    /// Index within the generation.
    pub index: usize,
    /// The shard that evaluated it.
    pub shard: usize,
    /// The config values tried.
    pub params: BTreeMap<String, f64>,
    /// The same in the unit box the strategy searches.
    pub x: Vec<f64>,
    /// What it scored.
    #[serde(flatten)]
    pub score: Score,
    /// Wall seconds it took.
    pub wall_s: f64,
}

impl Trial {
    /// One progress line: what it scored, what it tried, the best so far.
    pub fn line(&self, best: &Option<Trial>) -> String {
        let params: Vec<String> = self
            .params
            .iter()
            .map(|(k, v)| format!("{k}={v:.4}"))
            .collect();
        format!(
            "trial {}.{}: objective {:.4} S {:.0} % AR {} | {}{}",
            self.generation,
            self.index,
            self.score.objective,
            self.score.s,
            self.score.ar.map_or("inf".into(), |a| format!("{a:.1} s")),
            params.join(" "),
            best.as_ref().map_or(String::new(), |b| format!(
                " (best so far {:.4})",
                b.score.objective
            )),
        )
    }
}

/// The first line of every trial file: what the run is, so that files of another run are
/// refused rather than mixed in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Always true.
    pub tune: bool,
    /// The searched values.
    pub space: Vec<Param>,
    /// Tuner seed.
    pub seed: u64,
    /// Population per generation.
    pub popsize: usize,
    /// Initial step (of the unit range).
    pub sigma0: f64,
    /// Hash of the base configuration (before the tuned values).
    pub base_hash: String,
    /// What the objective runs (episodes, scenarios, seed), for the record.
    pub objective: String,
}

/// A tuning run's settings.
#[derive(Debug, Clone)]
pub struct TuneSpec {
    /// What is run.
    pub header: Header,
    /// Generations to run.
    pub generations: u64,
    /// This process's shard `(i, n)`.
    pub shard: (usize, usize),
    /// The directory of trial files (shared by the shards).
    pub dir: PathBuf,
    /// Wait for other shards' trials (a shared directory) instead of stopping.
    pub wait: bool,
    /// With `wait`: give up (as [`Finish::Incomplete`]) once a generation has taken this
    /// long and still misses other shards' trials; `None` waits as long as they take.
    pub wait_limit: Option<std::time::Duration>,
    /// Stop after this many new evaluations (an interruption, for tests).
    pub max_new: Option<usize>,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Finish {
    /// Every generation is done; the best trial.
    Done(Trial),
    /// Stopped at `generation`, which lacks trials of other shards (or `max_new` was hit).
    Incomplete {
        /// The unfinished generation.
        generation: u64,
        /// Its missing trial indices.
        missing: Vec<usize>,
    },
}

/// The trial file of shard `(i, n)`.
pub fn trial_file(dir: &Path, shard: (usize, usize)) -> PathBuf {
    if shard.1 <= 1 {
        dir.join("trials.jsonl")
    } else {
        dir.join(format!("trials.shard{}of{}.jsonl", shard.0, shard.1))
    }
}

/// Reads every `trials*.jsonl` in `dir`: trials by (generation, index). Files of another
/// run (another header) are refused; a last line cut short by an interruption is dropped.
pub fn read_trials(dir: &Path, header: &Header) -> anyhow::Result<BTreeMap<(u64, usize), Trial>> {
    let mut out = BTreeMap::new();
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Ok(out);
    };
    let mut files: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let n = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            n.starts_with("trials") && n.ends_with(".jsonl")
        })
        .collect();
    files.sort();
    for f in files {
        let text = std::fs::read_to_string(&f).with_context(|| f.display().to_string())?;
        read_trial_text(&text, &f, header, &mut out)?;
    }
    Ok(out)
}

fn read_trial_text(
    text: &str,
    f: &Path,
    header: &Header,
    out: &mut BTreeMap<(u64, usize), Trial>,
) -> anyhow::Result<()> {
    let complete = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let last_cut = i + 1 == lines.len() && !complete;
        if i == 0 {
            let h: Header = serde_json::from_str(line)
                .with_context(|| format!("{}: line 1 is not a tuning header", f.display()))?;
            if &h != header {
                bail!(
                    "{} belongs to another tuning run (space, seed, population, sigma0, base \
                     config or objective differ); use another --out directory",
                    f.display()
                );
            }
            continue;
        }
        match serde_json::from_str::<Trial>(line) {
            Ok(t) => {
                out.insert((t.generation, t.index), t);
            }
            Err(_) if last_cut => {
                tracing::warn!(
                    "{}: dropping a trial cut short at line {}",
                    f.display(),
                    i + 1
                )
            }
            Err(e) => bail!("{}:{}: not a trial: {e}", f.display(), i + 1),
        }
    }
    Ok(())
}

/// The config of the unit-box point `x`.
pub fn config_at(base: &Config, space: &[Param], x: &[f64]) -> anyhow::Result<Config> {
    let mut c = base.clone();
    for (p, u) in space.iter().zip(x) {
        c = c.with(&p.key, p.toml(p.value(*u)))?;
    }
    Ok(c)
}

/// The starting point: the base config's values in the unit box.
pub fn start_point(base: &Config, space: &[Param]) -> Vec<f64> {
    space
        .iter()
        .map(|p| {
            let v = match base.get(&p.key) {
                Some(toml::Value::Integer(i)) => i as f64,
                Some(toml::Value::Float(f)) => f,
                _ => p.lo,
            };
            p.unit(v)
        })
        .collect()
}

fn params_of(space: &[Param], x: &[f64]) -> BTreeMap<String, f64> {
    space
        .iter()
        .zip(x)
        .map(|(p, u)| (p.key.clone(), p.value(*u)))
        .collect()
}

/// Runs (or resumes) the tuning run `spec` from `base`, scoring each trial's config with
/// `objective`; `progress` sees every trial this process evaluates.
pub fn run(
    spec: &TuneSpec,
    base: &Config,
    objective: impl Fn(&Config) -> anyhow::Result<Score>,
    mut progress: impl FnMut(&Trial, &Option<Trial>),
) -> anyhow::Result<Finish> {
    let h = &spec.header;
    std::fs::create_dir_all(&spec.dir).with_context(|| spec.dir.display().to_string())?;
    // The header check of every file in the directory comes first: a mistyped command must
    // not leave a file of its own there.
    let mut log = read_trials(&spec.dir, h)?;
    prepare_own_file(&trial_file(&spec.dir, spec.shard), h)?;
    let mut cma = Cmaes::new(&start_point(base, &h.space), h.sigma0, h.popsize, h.seed);
    let mut best: Option<Trial> = None;
    let mut waited = std::time::Instant::now();
    let mut new = 0usize;
    for g in 0..spec.generations {
        let xs = cma.ask();
        let generation_start = std::time::Instant::now();
        let mut scores = vec![f64::NAN; xs.len()];
        loop {
            let pass = generation_pass(
                spec,
                base,
                &objective,
                (g, &xs),
                &log,
                &scores,
                &mut new,
                |t| progress(t, &best),
            )?;
            for t in pass {
                log.insert((g, t.index), t);
            }
            for i in 0..xs.len() {
                if let Some(t) = log.get(&(g, i)) {
                    scores[i] = t.score.objective;
                }
            }
            let left: Vec<usize> = (0..xs.len()).filter(|i| scores[*i].is_nan()).collect();
            if left.is_empty() {
                break;
            }
            let ours_left = left.iter().any(|i| i % spec.shard.1.max(1) == spec.shard.0);
            let out_of_time = spec
                .wait_limit
                .is_some_and(|l| generation_start.elapsed() >= l);
            if !spec.wait || ours_left || out_of_time {
                return Ok(Finish::Incomplete {
                    generation: g,
                    missing: left,
                });
            }
            if waited.elapsed().as_secs() >= 30 {
                tracing::info!(
                    "tune: generation {g} waits on trials {left:?} of other shards in {}",
                    spec.dir.display()
                );
                waited = std::time::Instant::now();
            }
            std::thread::sleep(std::time::Duration::from_millis(200));
            log = read_trials(&spec.dir, h)?;
        }
        for i in 0..xs.len() {
            let t = &log[&(g, i)];
            if best
                .as_ref()
                .is_none_or(|b| t.score.objective < b.score.objective)
            {
                best = Some(t.clone());
            }
        }
        cma.tell(&scores);
    }
    best.map(Finish::Done)
        .ok_or_else(|| anyhow!("no generations to run"))
}

/// Creates this process's trial file with its header, or readies it for appending: a
/// line cut short by an interruption is cut off, an empty file gets its header.
fn prepare_own_file(mine: &Path, h: &Header) -> anyhow::Result<()> {
    let header = serde_json::to_string(h)? + "\n";
    let text = match std::fs::read_to_string(mine) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(e).with_context(|| mine.display().to_string()),
    };
    let keep = if text.ends_with('\n') {
        text.len()
    } else {
        text.rfind('\n').map_or(0, |i| i + 1)
    };
    if keep == text.len() && keep > 0 {
        return Ok(());
    }
    let body = if keep == 0 {
        header
    } else {
        text[..keep].to_string()
    };
    std::fs::write(mine, body).with_context(|| mine.display().to_string())
}

/// Checks the logged trials of generation `g` against the strategy's candidates and
/// evaluates this shard's missing ones (up to `max_new`).
#[allow(clippy::too_many_arguments)]
fn generation_pass(
    spec: &TuneSpec,
    base: &Config,
    objective: &impl Fn(&Config) -> anyhow::Result<Score>,
    (g, xs): (u64, &[Vec<f64>]),
    log: &BTreeMap<(u64, usize), Trial>,
    scores: &[f64],
    new: &mut usize,
    mut progress: impl FnMut(&Trial),
) -> anyhow::Result<Vec<Trial>> {
    let mut evaluated = Vec::new();
    let mine = trial_file(&spec.dir, spec.shard);
    for (i, x) in xs.iter().enumerate() {
        if let Some(t) = log.get(&(g, i)) {
            if t.x.len() != x.len() || t.x.iter().zip(x).any(|(a, b)| (a - b).abs() > 1e-9) {
                bail!(
                    "trial {g}.{i} in {} was not drawn by this run (its point differs): the \
                     log and the run disagree; use another --out directory",
                    spec.dir.display()
                );
            }
            continue;
        }
        if i % spec.shard.1.max(1) != spec.shard.0 || !scores[i].is_nan() {
            continue;
        }
        if spec.max_new.is_some_and(|m| *new >= m) {
            break;
        }
        let t0 = std::time::Instant::now();
        // A point the config refuses (a cross-key rule such as sigma2 >= sigma1) is scored
        // worse than any episode, and the run goes on.
        let score = match config_at(base, &spec.header.space, x) {
            Ok(cfg) => objective(&cfg).with_context(|| format!("trial {g}.{i}"))?,
            Err(e) => Score {
                objective: INFEASIBLE,
                error: Some(format!("{e:#}")),
                ..Score::default()
            },
        };
        if !score.objective.is_finite() {
            bail!(
                "trial {g}.{i}: the objective is not finite ({})",
                score.objective
            );
        }
        let t = Trial {
            generation: g,
            index: i,
            shard: spec.shard.0,
            params: params_of(&spec.header.space, x),
            x: x.clone(),
            score,
            wall_s: t0.elapsed().as_secs_f64(),
        };
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&mine)
            .with_context(|| mine.display().to_string())?;
        f.write_all((serde_json::to_string(&t)? + "\n").as_bytes())?;
        f.sync_data().ok();
        *new += 1;
        progress(&t);
        evaluated.push(t);
    }
    Ok(evaluated)
}

/// A header for `space` with population `popsize` (0: CMA-ES's default).
pub fn header(
    space: Vec<Param>,
    seed: u64,
    popsize: usize,
    sigma0: f64,
    base: &Config,
    objective: String,
) -> Header {
    let popsize = if popsize == 0 {
        default_popsize(space.len())
    } else {
        popsize
    };
    Header {
        tune: true,
        space,
        seed,
        popsize,
        sigma0,
        base_hash: base.hash_hex(),
        objective,
    }
}

/// Writes the best trial's full configuration as TOML (loadable with `--config`).
pub fn write_best(path: &Path, base: &Config, space: &[Param], best: &Trial) -> anyhow::Result<()> {
    let cfg = config_at(base, space, &best.x)?;
    let mut text = format!(
        "# singulate tune: best of the run, trial {}.{}: objective {:.4}, S {:.1} %, AR {}, AH {:.1} s over {} episodes\n",
        best.generation,
        best.index,
        best.score.objective,
        best.score.s,
        best.score.ar.map_or("inf".into(), |a| format!("{a:.2} s")),
        best.score.ah,
        best.score.episodes
    );
    for (k, v) in &best.params {
        text.push_str(&format!("# tuned: {k} = {v}\n"));
    }
    text.push_str(&toml::to_string(&cfg.to_value())?);
    std::fs::write(path, text).with_context(|| path.display().to_string())?;
    Ok(())
}

/// Combines shard trial files into one `trials.jsonl` in `out_dir`.
pub fn merge(files: &[PathBuf], out_dir: &Path) -> anyhow::Result<usize> {
    let mut header: Option<Header> = None;
    let mut all = BTreeMap::new();
    let path = out_dir.join("trials.jsonl");
    let mut inputs: Vec<PathBuf> = files.to_vec();
    if path.exists() && !inputs.contains(&path) {
        inputs.push(path.clone()); // what is there already is kept, not overwritten
    }
    for f in &inputs {
        let text = std::fs::read_to_string(f).with_context(|| f.display().to_string())?;
        if text.trim().is_empty() {
            continue;
        }
        let first = text.lines().next().unwrap_or("");
        let h: Header = serde_json::from_str(first)
            .with_context(|| format!("{}: line 1 is not a tuning header", f.display()))?;
        let h = header.get_or_insert(h).clone();
        read_trial_text(&text, f, &h, &mut all)?;
    }
    let h = header.ok_or_else(|| anyhow!("tune merge: no trial files with a header"))?;
    std::fs::create_dir_all(out_dir)?;
    let mut text = serde_json::to_string(&h)? + "\n";
    for t in all.values() {
        text += &(serde_json::to_string(t)? + "\n");
    }
    std::fs::write(&path, text).with_context(|| path.display().to_string())?;
    Ok(all.len())
}

/// The tuning episodes: every trial runs the same ones (common random numbers), in
/// `modeled` timing.
#[derive(Debug, Clone)]
pub struct EpisodeSet {
    /// Scenarios.
    pub scenarios: Vec<usize>,
    /// Episodes per scenario.
    pub episodes: usize,
    /// Base seed (episode e of scenario K has seed + 1000 K + e).
    pub seed: u64,
    /// Parallel episodes.
    pub jobs: usize,
}

impl EpisodeSet {
    /// What it runs, for the header.
    pub fn describe(&self) -> String {
        format!(
            "objective v2 (failures, then mean episode score); episodes {} per scenario, scenarios {:?}, seed {}, modeled timing",
            self.episodes, self.scenarios, self.seed
        )
    }

    /// Runs the episodes on `cfg` and scores them.
    pub fn score(&self, cfg: &Config) -> anyhow::Result<Score> {
        let sweep = super::bench::Sweep {
            configs: vec![super::bench::SweepConfig::of(cfg)],
            scenarios: self.scenarios.clone(),
            episodes: self.episodes,
            seed: self.seed,
            timing: crate::config::TimingMode::Modeled,
        };
        let eps = super::bench::run_tasks(cfg, &sweep, &sweep.tasks(), self.jobs, |_| {})?;
        Ok(score(&eps, cfg.episode.duration_s))
    }
}
