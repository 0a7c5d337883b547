//! `singulate tune`: CMA-ES over configuration values, every trial scored on the same
//! modeled episodes, and `tune merge` of shards' trial files.

use super::args::{TuneArgs, TuneSub};
use super::{parse_list, parse_shard, Failure};
use singulate::config::Config;
use singulate::eval::tune;

/// Runs (or resumes) the tuning the flags describe, or merges shards' trial files.
pub fn tune_cmd(cfg: &Config, t: TuneArgs, seed: Option<u64>) -> Result<(), Failure> {
    if let Some(TuneSub::Merge { files, out }) = &t.merge {
        let n = tune::merge(files, out)?;
        eprintln!("wrote {} ({n} trials)", out.join("trials.jsonl").display());
        return Ok(());
    }
    let (spec, set) = spec_of(cfg, &t, seed)?;
    eprintln!(
        "tune: {} generations × {} trials, {} episodes each ({}), shard {}/{}, log in {}",
        spec.generations,
        spec.header.popsize,
        set.episodes * set.scenarios.len(),
        set.describe(),
        spec.shard.0,
        spec.shard.1,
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

/// The run the flags describe over `cfg`, and the episodes every trial is scored on.
fn spec_of(
    cfg: &Config,
    t: &TuneArgs,
    seed: Option<u64>,
) -> Result<(tune::TuneSpec, tune::EpisodeSet), Failure> {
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
        wait_limit: None,
        max_new: None,
    };
    Ok((spec, set))
}
