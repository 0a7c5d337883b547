//! `singulate episode`: one lock-step episode with a progress line (or, with `--trace`, the
//! cost terms every 0.1 s) on stderr and the metrics as one JSON object on stdout.

use super::{timing_of, Failure};
use singulate::cell::scene::Scene;
use singulate::config::{Config, TimingMode};
use singulate::eval::lockstep::Progress;
use singulate::mujoco::{Data, MjResult};
use singulate::task::singulation::Cost;
use std::path::PathBuf;

/// Checks the flags against the configuration, then runs the episode.
pub fn episode_cmd(
    cfg: &Config,
    scenario: usize,
    timing: &str,
    render: Option<PathBuf>,
    trace: bool,
    record: Option<PathBuf>,
) -> Result<(), Failure> {
    let t = timing_of(timing)?;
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
    episode(cfg, scenario, t, render, trace, record).map_err(Failure::Runtime)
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
    if trace && cfg.episode.task != "singulation" {
        anyhow::bail!(
            "--trace prints the singulation's cost terms; episode.task = \"{}\" has its own \
             (the live view plots them: singulate run --viewer)",
            cfg.episode.task
        );
    }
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
        let mut tracer = Tracer::new(cfg, scenario)?;
        let threads = cfg.planner.effective_workers();
        singulate::eval::lockstep::run_episode_observed(
            cfg,
            scenario,
            seed,
            t,
            threads,
            observer,
            |p, data| {
                if trace {
                    if let Some(line) = tracer.line(p, data) {
                        eprintln!("{line}");
                    }
                } else if last.elapsed().as_secs_f64() > 0.5 {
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

/// `--trace`: the plant state's cost terms, pads and box every 0.1 s of episode time.
struct Tracer {
    scene: Scene,
    cost: Cost,
    scenario: usize,
    next: f64,
}

impl Tracer {
    fn new(cfg: &Config, scenario: usize) -> MjResult<Self> {
        let scene = Scene::build(&cfg.scene, cfg.scene.timestep_s)?;
        let cost = Cost::for_scenario(
            cfg,
            scene.index.clone(),
            scenario,
            singulate::cell::scene::goal_for(&cfg.scene, scenario),
        );
        Ok(Tracer {
            scene,
            cost,
            scenario,
            next: 0.0,
        })
    }

    /// The trace line once the episode has reached the next 0.1 s mark, else None.
    fn line(&mut self, p: &Progress, data: &Data) -> Option<serde_json::Value> {
        if p.episode_s < self.next {
            return None;
        }
        self.next += 0.1;
        if self.cost.phase != p.phase {
            self.cost.set_phase(p.phase); // the terms of the phase the planner is in
        }
        let terms = self.cost.terms(data);
        let idx = &self.scene.index;
        let scenario = self.scenario;
        let v3 = |v: nalgebra::Vector3<f64>| [v.x, v.y, v.z];
        Some(serde_json::json!({
            "t": p.episode_s,
            "phase": p.phase,
            "terms": singulate::task::singulation::TERM_NAMES.iter().zip(terms.values).map(|(n, v)| (n.to_string(), v)).collect::<std::collections::BTreeMap<_, _>>(),
            "pad_l": v3(singulate::cell::pad_pos(data, idx, 0)), "pad_r": v3(singulate::cell::pad_pos(data, idx, 1)),
            "n_l": v3(singulate::cell::pad_normal(data, idx, 0)), "n_r": v3(singulate::cell::pad_normal(data, idx, 1)),
            "box": v3(singulate::cell::box_pos(data, idx, scenario)),
            "plan0": p.plan_ends[0], "plan1": p.plan_ends[1], "best": p.report.best_cost, "nominal": p.report.nominal_cost, "spread": p.report.spread, "lambda": p.report.lambda, "eta": p.report.eta,
        }))
    }
}
