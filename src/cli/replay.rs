//! `singulate replay`: re-simulates a recording and reports the first difference, re-runs
//! one planner iteration, or renders the recorded plant states.

use super::Failure;
use std::path::Path;

/// The replay the flags ask for: `--render` (not with `--replan`), else a re-simulation of
/// the plant or, with `--replan T`, of one planner iteration.
pub fn replay_cmd(
    file: &Path,
    replan: Option<f64>,
    render: Option<&Path>,
    segment: Option<usize>,
    from: f64,
    to: f64,
) -> Result<(), Failure> {
    match render {
        Some(dir) => {
            if replan.is_some() {
                return Err(Failure::Usage(
                    "--replan and --render: one at a time".into(),
                ));
            }
            render_recording(file, dir, segment, from, to)
        }
        None => replay(file, replan),
    }
}

/// Renders segment `segment` of the recording from `from` to `to` s into `dir`, or lists
/// the segments (JSON lines) without one.
fn render_recording(
    file: &Path,
    dir: &Path,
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

/// Re-simulates the plant (or, with `replan`, the planner iteration nearest that time) and
/// prints the report; a difference is a runtime failure.
fn replay(file: &Path, replan: Option<f64>) -> Result<(), Failure> {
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
