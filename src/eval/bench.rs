//! Evaluation sweeps in the paper's columns (S, AH, AR, F1, F2, T): configurations ×
//! scenarios × episodes, parallel episodes, deterministic shards, JSON lines, merge.

use crate::config::check::is_zero;
use crate::config::{Config, PlannerKind, TimingMode};
use crate::sim::episode::{quantile, EpisodeResult, Outcome, RateFigures, RealtimeFigures};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// One configuration of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepConfig {
    /// Planner.
    pub planner: PlannerKind,
    /// Rollouts N.
    pub rollouts: usize,
    /// MPPI η band.
    pub eta: [f64; 2],
    /// CEM elite fraction.
    pub elite_frac: f64,
}

impl SweepConfig {
    /// The configuration's own planner (what [`SweepConfig::apply`] leaves unchanged).
    pub fn of(cfg: &Config) -> SweepConfig {
        let p = &cfg.planner;
        SweepConfig {
            planner: p.kind,
            rollouts: p.rollouts,
            eta: [p.eta_min, p.eta_max],
            elite_frac: p.elite_frac,
        }
    }

    /// Key used to group episodes of the same configuration.
    pub fn key(&self, timing: &str) -> String {
        format!(
            "{}|{}|{}|{}|{}|{}",
            self.planner.as_str(),
            self.rollouts,
            self.eta[0],
            self.eta[1],
            self.elite_frac,
            timing
        )
    }
    /// This configuration applied to `base`.
    pub fn apply(&self, base: &Config) -> Config {
        let mut c = base.clone();
        c.planner.kind = self.planner;
        c.planner.rollouts = self.rollouts;
        c.planner.eta_min = self.eta[0];
        c.planner.eta_max = self.eta[1];
        c.planner.elite_frac = self.elite_frac;
        c
    }
}

/// A sweep: configurations × scenarios × episodes.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// Configurations.
    pub configs: Vec<SweepConfig>,
    /// Scenarios (focus boxes).
    pub scenarios: Vec<usize>,
    /// Episodes per scenario and configuration.
    pub episodes: usize,
    /// Base seed.
    pub seed: u64,
    /// Timing mode.
    pub timing: TimingMode,
}

/// One unit of work.
#[derive(Debug, Clone)]
pub struct Job {
    /// Index into `configs`.
    pub config: usize,
    /// Scenario.
    pub scenario: usize,
    /// Seed of this episode.
    pub seed: u64,
}

impl Sweep {
    /// Every episode of the sweep in a fixed order; the seed depends only on the base
    /// seed, the scenario and the episode number (paired across configurations).
    pub fn tasks(&self) -> Vec<Job> {
        let mut t = Vec::new();
        for (ci, _) in self.configs.iter().enumerate() {
            for &s in &self.scenarios {
                for e in 0..self.episodes {
                    t.push(Job {
                        config: ci,
                        scenario: s,
                        seed: self.seed + 1000 * s as u64 + e as u64,
                    });
                }
            }
        }
        t
    }

    /// Shard `i` of `n` (0-based): every n-th task starting at i.
    pub fn shard(&self, i: usize, n: usize) -> Vec<Job> {
        self.tasks()
            .into_iter()
            .enumerate()
            .filter(|(k, _)| k % n == i)
            .map(|(_, t)| t)
            .collect()
    }
}

/// A table row over episodes, as the contract's summary object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Always true (marks summary lines in JSON lines).
    pub summary: bool,
    /// Planner.
    pub planner: String,
    /// Rollouts.
    pub rollouts: usize,
    /// η band.
    pub eta: [f64; 2],
    /// Elite fraction.
    pub elite_frac: f64,
    /// Timing mode.
    pub timing: String,
    /// Episodes.
    pub episodes: usize,
    /// Success %.
    #[serde(rename = "S")]
    pub s: f64,
    /// Mean held time over successes (s).
    #[serde(rename = "AH")]
    pub ah: f64,
    /// Mean reach time over successes (s); null if none.
    #[serde(rename = "AR")]
    pub ar: Option<f64>,
    /// Focus box fell %.
    #[serde(rename = "F1")]
    pub f1: f64,
    /// Another box fell %.
    #[serde(rename = "F2")]
    pub f2: f64,
    /// Time-out %.
    #[serde(rename = "T")]
    pub t: f64,
    /// Simulation fault % (S + F1 + F2 + T + fault = 100).
    #[serde(default)]
    pub fault: f64,
    /// Successes that held the box ≥ 5 s without a break, %.
    #[serde(rename = "S_hold5", default)]
    pub s_hold5: f64,
    /// Focus box within the goal tolerance at the episode's end, %.
    #[serde(rename = "S_end", default)]
    pub s_end: f64,
    /// 95 % Wilson interval of S, [low, high] in %.
    #[serde(rename = "S_ci95", default)]
    pub s_ci95: [f64; 2],
    /// `modeled` timing: steps per second per worker of the reference machine.
    #[serde(default)]
    pub steps_per_s: f64,
    /// `modeled` timing: workers of the reference machine.
    #[serde(default)]
    pub modeled_workers: usize,
    /// Cores of the hosts that computed the episodes (the largest).
    #[serde(default)]
    pub host_cores: usize,
    /// Mean replan rate (Hz).
    pub replan_hz: f64,
    /// Mean max lift of the focus box (m).
    pub max_lift_m: f64,
    /// The rate the episodes held (their `target_hz`; 0: N fixed; not written at 0).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub target_hz: f64,
    /// The replanning rates and N, where the episodes measured them (rate holding or
    /// realtime timing).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<RateSummary>,
}

/// The rates an episode group planned at (medians over episodes of the per-episode
/// figures), and on the wall clock the plant's timing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RateSummary {
    /// Median of the episodes' median replanning rates (Hz).
    pub replan_hz_p50: f64,
    /// Median of the episodes' 10th-percentile rates (Hz).
    pub replan_hz_p10: f64,
    /// Median of the episodes' median N.
    pub rollouts_p50: f64,
    /// Median of the episodes' median rollout step (s; 0 in summaries from before it).
    #[serde(default)]
    pub rollout_dt_p50_s: f64,
    /// Share of all iterations reported degraded, %.
    pub degraded_pct: f64,
    /// Realtime: the largest per-episode 99th percentile of the plan age at use (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan_age_p99_s: Option<f64>,
    /// Realtime: the worst tick lateness of any episode (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tick_late_max_s: Option<f64>,
    /// Realtime: missed ticks over all episodes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub missed_ticks: Option<u64>,
}

/// The [`RateSummary`] of `eps`, `None` when no episode measured its rates.
fn rate_summary(eps: &[EpisodeResult]) -> Option<RateSummary> {
    let rates: Vec<&RateFigures> = eps.iter().filter_map(|e| e.rate.as_ref()).collect();
    if rates.is_empty() {
        return None;
    }
    let med = |f: &dyn Fn(&RateFigures) -> f64| {
        let mut v: Vec<f64> = rates.iter().map(|r| f(r)).collect();
        quantile(&mut v, 0.5)
    };
    let rt: Vec<&RealtimeFigures> = eps.iter().filter_map(|e| e.realtime.as_ref()).collect();
    let realtime = !rt.is_empty();
    let worst = |f: &dyn Fn(&RealtimeFigures) -> f64| {
        realtime.then(|| rt.iter().map(|r| f(r)).fold(0.0, f64::max))
    };
    Some(RateSummary {
        replan_hz_p50: med(&|r| r.replan_hz_p50),
        replan_hz_p10: med(&|r| r.replan_hz_p10),
        rollouts_p50: med(&|r| r.rollouts_p50),
        rollout_dt_p50_s: med(&|r| r.rollout_dt_p50_s),
        degraded_pct: 100.0 * rates.iter().map(|r| r.degraded_frac).sum::<f64>()
            / rates.len() as f64,
        plan_age_p99_s: worst(&|r| r.plan_age_p99_s),
        tick_late_max_s: worst(&|r| r.max_lateness_ms * 1e-3),
        missed_ticks: realtime.then(|| rt.iter().map(|r| r.missed_ticks).sum()),
    })
}

/// The 95 % Wilson score interval of `k` successes in `n` trials, in % ([0, 100] for n = 0).
pub fn wilson95(k: usize, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 100.0];
    }
    let (k, n, z) = (k as f64, n as f64, 1.959963984540054);
    let p = k / n;
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    [
        100.0 * (centre - half).max(0.0),
        100.0 * (centre + half).min(1.0),
    ]
}

/// Summarizes episodes of one configuration (order-independent).
pub fn summarize(eps: &[EpisodeResult]) -> Summary {
    let n = eps.len().max(1) as f64;
    let count = |f: &dyn Fn(&EpisodeResult) -> bool| eps.iter().filter(|e| f(e)).count();
    let pct = |o: Outcome| 100.0 * count(&|e| e.outcome == o) as f64 / n;
    let wins = count(&|e| e.success);
    let hold5 = count(&|e| e.success && e.longest_hold_s >= 5.0);
    let at_end = count(&|e| e.outcome == Outcome::Success && e.at_goal_end);
    let succ: Vec<&EpisodeResult> = eps.iter().filter(|e| e.success).collect();
    let mean = |v: Vec<f64>| {
        if v.is_empty() {
            None
        } else {
            Some(v.iter().sum::<f64>() / v.len() as f64)
        }
    };
    let mut sorted: Vec<&EpisodeResult> = eps.iter().collect();
    sorted.sort_by_key(|e| (e.scenario, e.seed));
    let first = eps.first();
    Summary {
        summary: true,
        planner: first.map(|e| e.planner.clone()).unwrap_or_default(),
        rollouts: first.map(|e| e.rollouts).unwrap_or(0),
        eta: first.map(|e| e.eta).unwrap_or([0.0; 2]),
        elite_frac: first.map(|e| e.elite_frac).unwrap_or(0.0),
        timing: first.map(|e| e.timing.clone()).unwrap_or_default(),
        episodes: eps.len(),
        s: pct(Outcome::Success),
        ah: mean(succ.iter().map(|e| e.held_s).collect()).unwrap_or(0.0),
        ar: mean(succ.iter().filter_map(|e| e.reached_at_s).collect()),
        f1: pct(Outcome::FocusFell),
        f2: pct(Outcome::OtherFell),
        t: pct(Outcome::Timeout),
        fault: pct(Outcome::Fault),
        s_hold5: 100.0 * hold5 as f64 / n,
        s_end: 100.0 * at_end as f64 / n,
        s_ci95: wilson95(wins, eps.len()),
        steps_per_s: first.map(|e| e.steps_per_s).unwrap_or(0.0),
        modeled_workers: first.map(|e| e.modeled_workers).unwrap_or(0),
        host_cores: eps.iter().map(|e| e.host_cores).max().unwrap_or(0),
        replan_hz: mean(sorted.iter().map(|e| e.replan_hz).collect()).unwrap_or(0.0),
        max_lift_m: mean(sorted.iter().map(|e| e.max_lift_m).collect()).unwrap_or(0.0),
        target_hz: first.map(|e| e.target_hz).unwrap_or(0.0),
        rate: rate_summary(eps),
    }
}

/// Groups episodes by configuration (in first-seen order) and summarizes each.
pub fn summarize_all(eps: &[EpisodeResult]) -> Vec<Summary> {
    let mut keys: Vec<String> = Vec::new();
    let mut groups: Vec<Vec<EpisodeResult>> = Vec::new();
    for e in eps {
        let mut k = format!(
            "{}|{}|{}|{}|{}|{}",
            e.planner, e.rollouts, e.eta[0], e.eta[1], e.elite_frac, e.timing
        );
        if e.target_hz != 0.0 {
            k += &format!("|{}", e.target_hz);
        }
        match keys.iter().position(|x| *x == k) {
            Some(i) => groups[i].push(e.clone()),
            None => {
                keys.push(k);
                groups.push(vec![e.clone()]);
            }
        }
    }
    let mut order: Vec<usize> = (0..keys.len()).collect();
    order.sort_by(|&a, &b| {
        let (x, y) = (&groups[a][0], &groups[b][0]);
        (
            x.planner.as_str(),
            x.rollouts,
            x.eta[0].to_bits(),
            x.elite_frac.to_bits(),
            x.target_hz.to_bits(),
        )
            .cmp(&(
                y.planner.as_str(),
                y.rollouts,
                y.eta[0].to_bits(),
                y.elite_frac.to_bits(),
                y.target_hz.to_bits(),
            ))
    });
    order.into_iter().map(|i| summarize(&groups[i])).collect()
}

/// The markdown table in the paper's columns, with the stricter success rates beside S.
pub fn markdown(rows: &[Summary]) -> String {
    let mut s = String::from(
        "| planner | N | η band | elites | timing | episodes | S (%) | S 95 % CI | S_hold5 (%) \
         | S_end (%) | AH (s) | AR (s) | F1 (%) | F2 (%) | T (%) | replan Hz |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let ar = r.ar.map_or("inf".to_string(), |v| format!("{v:.1}"));
        let [lo, hi] = r.s_ci95;
        s += &format!(
            "| {} | {} | [{}, {}] | {} | {} | {} | {:.0} | {lo:.0}–{hi:.0} | {:.0} | {:.0} \
             | {:.1} | {ar} | {:.0} | {:.0} | {:.0} | {:.1} |\n",
            r.planner,
            r.rollouts,
            r.eta[0],
            r.eta[1],
            r.elite_frac,
            r.timing,
            r.episodes,
            r.s,
            r.s_hold5,
            r.s_end,
            r.ah,
            r.f1,
            r.f2,
            r.t,
            r.replan_hz
        );
    }
    s + &rate_markdown(rows)
}

/// The replanning rates under the main table, for rows that measured them (rate holding,
/// realtime timing); empty when none did.
fn rate_markdown(rows: &[Summary]) -> String {
    let rated: Vec<(&Summary, &RateSummary)> = rows
        .iter()
        .filter_map(|r| r.rate.as_ref().map(|x| (r, x)))
        .collect();
    if rated.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "\n| planner | N | target Hz | timing | replan Hz p50 | replan Hz p10 | N p50 \
         | rollout step p50 (ms) | degraded (%) | plan age p99 (ms) | tick late max (ms) \
         | missed ticks |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let ms = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{:.1}", v * 1e3));
    for (r, x) in rated {
        let target = match r.target_hz {
            0.0 => "off".to_string(),
            t => format!("{t:.1}"),
        };
        s += &format!(
            "| {} | {} | {target} | {} | {:.1} | {:.1} | {:.0} | {:.0} | {:.0} | {} | {} | {} |\n",
            r.planner,
            r.rollouts,
            r.timing,
            x.replan_hz_p50,
            x.replan_hz_p10,
            x.rollouts_p50,
            x.rollout_dt_p50_s * 1e3,
            x.degraded_pct,
            ms(x.plan_age_p99_s),
            ms(x.tick_late_max_s),
            x.missed_ticks.map_or("—".to_string(), |m| m.to_string()),
        );
    }
    s
}

/// Runs `tasks` with `jobs` parallel episodes; each result is passed to `sink` as it
/// completes (in completion order). Returns results sorted in task order.
pub fn run_tasks(
    base: &Config,
    sweep: &Sweep,
    tasks: &[Job],
    jobs: usize,
    sink: impl Fn(&EpisodeResult) + Send + Sync,
) -> anyhow::Result<Vec<EpisodeResult>> {
    run_tasks_observed(base, sweep, tasks, jobs, None, sink)
}

/// [`run_tasks`], each episode recorded through `observe` when given (`bench --record`).
pub fn run_tasks_observed(
    base: &Config,
    sweep: &Sweep,
    tasks: &[Job],
    jobs: usize,
    observe: Option<crate::eval::lockstep::Observe<'_>>,
    sink: impl Fn(&EpisodeResult) + Send + Sync,
) -> anyhow::Result<Vec<EpisodeResult>> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<EpisodeResult>>> = Mutex::new(vec![None; tasks.len()]);
    let err: Mutex<Option<String>> = Mutex::new(None);
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let jobs = jobs.clamp(1, tasks.len().max(1));
    let sink = Arc::new(sink);
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= tasks.len() || err.lock().unwrap().is_some() {
                    break;
                }
                let t = &tasks[i];
                let cfg = sweep.configs[t.config].apply(base);
                // The host's cores are shared out between parallel episodes; results are
                // identical for any thread count (the modeled compute time does not depend
                // on it either).
                let threads = (cores / jobs).max(1).min(cfg.planner.effective_workers());
                let observer = match observe.map(|o| o(&cfg, t.scenario, t.seed)).transpose() {
                    Ok(o) => o,
                    Err(e) => {
                        *err.lock().unwrap() = Some(format!("episode {i}: {e:#}"));
                        break;
                    }
                };
                match crate::eval::lockstep::run_episode_observed(
                    &cfg,
                    t.scenario,
                    t.seed,
                    sweep.timing,
                    threads,
                    observer,
                    |_, _| {},
                ) {
                    Ok(r) => {
                        sink(&r);
                        results.lock().unwrap()[i] = Some(r);
                    }
                    Err(e) => *err.lock().unwrap() = Some(format!("episode {i}: {e}")),
                }
            });
        }
    });
    if let Some(e) = err.into_inner().unwrap() {
        anyhow::bail!(e);
    }
    Ok(results
        .into_inner()
        .unwrap()
        .into_iter()
        .flatten()
        .collect())
}

/// Reads episode objects from JSON-lines files (summary lines are skipped).
pub fn read_jsonl(paths: &[std::path::PathBuf]) -> anyhow::Result<Vec<EpisodeResult>> {
    let mut out = Vec::new();
    for p in paths {
        let text =
            std::fs::read_to_string(p).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
        for (ln, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let v: serde_json::Value = serde_json::from_str(line)
                .map_err(|e| anyhow::anyhow!("{}:{}: {e}", p.display(), ln + 1))?;
            if v.get("summary").and_then(|s| s.as_bool()) == Some(true) {
                continue;
            }
            out.push(
                serde_json::from_value(v)
                    .map_err(|e| anyhow::anyhow!("{}:{}: {e}", p.display(), ln + 1))?,
            );
        }
    }
    out.sort_by(|a: &EpisodeResult, b: &EpisodeResult| {
        (a.planner.as_str(), a.rollouts, a.scenario, a.seed).cmp(&(
            b.planner.as_str(),
            b.rollouts,
            b.scenario,
            b.seed,
        ))
    });
    Ok(out)
}

/// Writes episodes then summaries as JSON lines.
pub fn write_jsonl(
    path: &std::path::Path,
    eps: &[EpisodeResult],
    sums: &[Summary],
) -> anyhow::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    for e in eps {
        writeln!(f, "{}", serde_json::to_string(e)?)?;
    }
    for s in sums {
        writeln!(f, "{}", serde_json::to_string(s)?)?;
    }
    Ok(())
}

/// The sweep flags of `singulate bench`; `None` takes the configuration's value, so that a
/// bench without flags measures the configuration it is given.
#[derive(Debug, Clone, Default)]
pub struct SweepFlags {
    /// `--planner`.
    pub planners: Option<Vec<PlannerKind>>,
    /// `--rollouts`.
    pub rollouts: Option<Vec<usize>>,
    /// `--eta` (MPPI bands).
    pub etas: Option<Vec<[f64; 2]>>,
    /// `--elite-frac` (CEM).
    pub elite_fracs: Option<Vec<f64>>,
}

impl SweepFlags {
    /// The sweep's configurations over `cfg` (the configuration after `--config` and
    /// `--set`). `sets` are the `--set` overrides: a sweep flag that contradicts one is an
    /// error naming the key, never silently overridden.
    pub fn configs(&self, cfg: &Config, sets: &[String]) -> Result<Vec<SweepConfig>, String> {
        self.check_against_sets(cfg, sets)?;
        let p = &cfg.planner;
        let planners = self.planners.clone().unwrap_or_else(|| vec![p.kind]);
        let rollouts = self.rollouts.clone().unwrap_or_else(|| vec![p.rollouts]);
        let etas = self
            .etas
            .clone()
            .unwrap_or_else(|| vec![[p.eta_min, p.eta_max]]);
        let elites = self
            .elite_fracs
            .clone()
            .unwrap_or_else(|| vec![p.elite_frac]);
        let own = |kind, n| SweepConfig {
            planner: kind,
            rollouts: n,
            eta: [p.eta_min, p.eta_max],
            elite_frac: p.elite_frac,
        };
        let mut out = Vec::new();
        for &kind in &planners {
            for &n in &rollouts {
                if n < 2 {
                    return Err(format!("--rollouts {n}: need at least 2"));
                }
                match kind {
                    PlannerKind::Mppi => out.extend(etas.iter().map(|&eta| SweepConfig {
                        eta,
                        ..own(kind, n)
                    })),
                    PlannerKind::Cem => out.extend(elites.iter().map(|&elite_frac| SweepConfig {
                        elite_frac,
                        ..own(kind, n)
                    })),
                    _ => out.push(own(kind, n)),
                }
            }
        }
        for c in &out {
            c.apply(cfg).validate().map_err(|e| e.to_string())?;
        }
        Ok(out)
    }

    /// A flag whose values differ from what a `--set` put in the configuration.
    fn check_against_sets(&self, cfg: &Config, sets: &[String]) -> Result<(), String> {
        let p = &cfg.planner;
        let set_keys: Vec<&str> = sets
            .iter()
            .filter_map(|s| s.split_once('=').map(|(k, _)| k.trim()))
            .collect();
        let conflict = |flag: &str, key: &str, differs: bool| -> Result<(), String> {
            if differs && set_keys.contains(&key) {
                let value = cfg.get(key).map(|v| v.to_string()).unwrap_or_default();
                Err(format!(
                    "{flag} contradicts --set {key}={value}: give one of them (without {flag} \
                     the bench runs the configuration's {key})"
                ))
            } else {
                Ok(())
            }
        };
        if let Some(v) = &self.planners {
            conflict("--planner", "planner.kind", v.iter().any(|k| *k != p.kind))?;
        }
        if let Some(v) = &self.rollouts {
            conflict(
                "--rollouts",
                "planner.rollouts",
                v.iter().any(|n| *n != p.rollouts),
            )?;
        }
        if let Some(v) = &self.etas {
            conflict(
                "--eta",
                "planner.eta_min",
                v.iter().any(|e| e[0] != p.eta_min),
            )?;
            conflict(
                "--eta",
                "planner.eta_max",
                v.iter().any(|e| e[1] != p.eta_max),
            )?;
        }
        if let Some(v) = &self.elite_fracs {
            let differs = v.iter().any(|f| *f != p.elite_frac);
            conflict("--elite-frac", "planner.elite_frac", differs)?;
        }
        Ok(())
    }
}
