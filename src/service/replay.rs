//! `singulate replay FILE.mcap`: re-simulates the plant of a recording from its plans and
//! commands at their recorded ticks and compares every state with the recorded one, bit for
//! bit; `--replan T` re-runs the planner on the recorded inputs up to the iteration nearest
//! T and compares its plan with the recorded one. A realtime run thus becomes reproducible
//! offline, and "was it the planner or the cost?" can be asked after the fact.

use super::proto;
use super::record::{plan_of, snapshot_of};
use crate::config::Config;
use crate::plan::Plan;
use crate::sim::frames as render;
use crate::sim::realtime::{follows, next_scenario};
use crate::sim::{Command, PlantCore};
use anyhow::{anyhow, bail, Context};
use prost::Message;
use std::collections::HashMap;
use std::path::Path;

/// A recording, read whole.
pub struct Recording {
    /// The first `/recording` message.
    pub info: proto::RecordingInfo,
    /// The final one, if the recording was closed.
    pub last: Option<proto::RecordingInfo>,
    /// The configuration in force at start.
    pub cfg: Config,
    /// `/plant/states`, in order.
    pub states: Vec<proto::StateBatch>,
    /// `/commands/applied`, in order.
    pub applied: Vec<proto::CommandRecord>,
    /// `/planner/iterations`, in order.
    pub iterations: Vec<proto::Iteration>,
    /// Messages per topic.
    pub counts: HashMap<String, u64>,
}

fn decode<T: Message + Default>(topic: &str, data: &[u8]) -> anyhow::Result<T> {
    T::decode(data).map_err(|e| anyhow!("{topic}: undecodable message ({e})"))
}

impl Recording {
    /// Reads `path`: a clear error for a missing file, a file that is not MCAP, a truncated
    /// one, or an MCAP file that is not a singulate recording.
    pub fn read(path: &Path) -> anyhow::Result<Recording> {
        let bytes = std::fs::read(path).with_context(|| format!("{}", path.display()))?;
        let name = path.display();
        if bytes.len() < 8 || &bytes[..8] != b"\x89MCAP0\r\n" {
            bail!("{name}: not an MCAP file (no MCAP magic at the start)");
        }
        let stream = mcap::MessageStream::new(&bytes).map_err(|e| anyhow!("{name}: {e}"))?;
        let (mut info, mut last) = (None, None);
        let (mut states, mut applied, mut iterations) = (Vec::new(), Vec::new(), Vec::new());
        let mut counts = HashMap::new();
        for (n, m) in stream.enumerate() {
            let m = m.map_err(|e| {
                anyhow!(
                    "{name}: truncated or damaged MCAP after {n} messages ({e}); a recording \
                     is complete only once the daemon has shut down"
                )
            })?;
            let topic = m.channel.topic.as_str();
            *counts.entry(topic.to_string()).or_insert(0u64) += 1;
            match topic {
                "/recording" => {
                    let r: proto::RecordingInfo = decode(topic, &m.data)?;
                    if r.last {
                        last = Some(r);
                    } else {
                        info.get_or_insert(r);
                    }
                }
                "/plant/states" => states.push(decode(topic, &m.data)?),
                "/commands/applied" => applied.push(decode(topic, &m.data)?),
                "/planner/iterations" => iterations.push(decode(topic, &m.data)?),
                _ => {}
            }
        }
        let info = info.ok_or_else(|| {
            anyhow!("{name}: an MCAP file, but not a singulate recording (no /recording channel)")
        })?;
        let cfg = Config::from_toml_str(&info.config_toml)
            .map_err(|e| anyhow!("{name}: the recorded configuration: {e}"))?;
        Ok(Recording {
            info,
            last,
            cfg,
            states,
            applied,
            iterations,
            counts,
        })
    }
}

/// Where replay first differs from the recording.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Divergence {
    /// Tick (after that many steps).
    pub tick: u64,
    /// `time`, `qpos` or `qvel`.
    pub field: &'static str,
    /// Index in the field.
    pub index: usize,
    /// Recorded value.
    pub recorded: f64,
    /// Replayed value.
    pub replayed: f64,
}

/// The outcome of a plant replay.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PlantReplay {
    /// Ticks re-simulated and compared.
    pub ticks: u64,
    /// Commands applied.
    pub commands: usize,
    /// Distinct plans followed.
    pub plans: usize,
    /// The first difference (None: bit for bit).
    pub divergence: Option<Divergence>,
    /// Why replay stopped before the end, if it did (a gap of dropped ticks).
    pub stopped: Option<String>,
}

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits()
}

/// Compares the core's state after `tick` with the recorded `i`-th state of `b`.
fn compare(core: &PlantCore, b: &proto::StateBatch, i: usize, tick: u64) -> Option<Divergence> {
    let d = &core.data;
    let (nq, nv) = (b.nq as usize, b.nv as usize);
    let div = |field, index, recorded, replayed| Divergence {
        tick,
        field,
        index,
        recorded,
        replayed,
    };
    if !same(b.time_s[i], d.time()) {
        return Some(div("time", 0, b.time_s[i], d.time()));
    }
    let fields = [
        ("qpos", &b.qpos[i * nq..(i + 1) * nq], d.qpos()),
        ("qvel", &b.qvel[i * nv..(i + 1) * nv], d.qvel()),
    ];
    for (field, rec, now) in fields {
        if let Some(j) = (0..rec.len()).find(|&j| !same(rec[j], now[j])) {
            return Some(div(field, j, rec[j], now[j]));
        }
    }
    None
}

/// Re-simulates the plant: the recorded commands at their ticks, the recorded plan at each
/// step, the same stale-plan and episode rules as the plant thread.
pub fn replay_plant(rec: &Recording) -> anyhow::Result<PlantReplay> {
    let cfg = &rec.cfg;
    let episode = rec.info.source == "episode";
    let mut core = PlantCore::new(cfg, rec.info.scenario as usize)?;
    if episode {
        // As the lock-step agent starts its episode (`Agent::reset`).
        core.reset(rec.info.scenario as usize)?;
    }
    let mut plans: HashMap<u64, (f64, Plan)> = HashMap::new();
    plans.insert(0, (0.0, crate::agent::hold_current_plan(cfg, &core)));
    for it in &rec.iterations {
        let p = it
            .plan
            .as_ref()
            .ok_or_else(|| anyhow!("iteration {}: no plan", it.seq))?;
        plans.insert(it.seq, (p.start_time_s, plan_of(p)?));
    }
    let mut cmds = rec.applied.iter().peekable();
    let (mut ticks, mut commands, mut used) = (0u64, 0usize, std::collections::HashSet::new());
    let mut expect = 1u64;
    let (mut last_t, mut stale_to) = (core.data.time(), None);
    for b in &rec.states {
        if b.first_tick != expect || b.dropped_before > 0 {
            let why = format!(
                "ticks {expect}..{} were not recorded (the writer fell behind): compared up to {}",
                b.first_tick.saturating_sub(1),
                expect - 1
            );
            return Ok(PlantReplay {
                ticks,
                commands,
                plans: used.len(),
                divergence: None,
                stopped: Some(why),
            });
        }
        anyhow::ensure!(
            b.nq as usize == core.data.qpos().len() && b.nv as usize == core.data.qvel().len(),
            "the recorded state sizes (nq {}, nv {}) are not this model's",
            b.nq,
            b.nv
        );
        let n = b.time_s.len();
        anyhow::ensure!(
            b.plan_seq.len() == n
                && b.qpos.len() == n * b.nq as usize
                && b.qvel.len() == n * b.nv as usize,
            "state batch at tick {}: {n} times but {} plan numbers, {} qpos and {} qvel values",
            b.first_tick,
            b.plan_seq.len(),
            b.qpos.len(),
            b.qvel.len()
        );
        for i in 0..b.time_s.len() {
            let tick = b.first_tick + i as u64;
            while let Some(c) = cmds.next_if(|c| c.tick + 1 == tick) {
                let cmd: Command = serde_json::from_str(&c.command_json)
                    .with_context(|| format!("applied command {} at tick {}", c.id, c.tick))?;
                let _ = core.apply(&cmd);
                commands += 1;
            }
            let seq = b.plan_seq[i];
            let (t_plan, plan) = plans
                .get(&seq)
                .ok_or_else(|| anyhow!("tick {tick}: plan {seq} is not in the recording"))?;
            used.insert(seq);
            // A lock-step episode follows every plan and ends at its end; the daemon's
            // plant holds stale plans still and restarts episodes (time going backwards: the
            // plan in use and those before it predate the reset).
            if core.data.time() < last_t {
                stale_to = Some(seq);
            }
            last_t = core.data.time();
            let raw_age = core.data.time() - t_plan;
            let use_plan = episode || follows(seq, stale_to, raw_age, cfg.plant.max_plan_age_s);
            match (core.step(use_plan.then_some(plan)), episode) {
                (_, true) | (Ok(None), false) => {}
                (Ok(Some(_)), false) => core.reset(next_scenario(&core, cfg.episode.auto_reset))?,
                (Err(_), false) => core.reset(core.tracker.scenario)?,
            }
            ticks += 1;
            if let Some(d) = compare(&core, b, i, tick) {
                return Ok(PlantReplay {
                    ticks,
                    commands,
                    plans: used.len(),
                    divergence: Some(d),
                    stopped: None,
                });
            }
        }
        expect = b.first_tick + b.time_s.len() as u64;
    }
    Ok(PlantReplay {
        ticks,
        commands,
        plans: used.len(),
        divergence: None,
        stopped: None,
    })
}

/// The outcome of a planner replay.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PlannerReplay {
    /// The iteration replayed (its plan's sequence number).
    pub seq: u64,
    /// Its input's tick and simulation time.
    pub tick: u64,
    /// Simulation time of its input (s).
    pub time_s: f64,
    /// Iterations re-run to reach it (the planner warm-starts from the previous one).
    pub iterations_run: usize,
    /// Whether the plan equals the recorded one, bit for bit.
    pub identical: bool,
    /// Largest |difference| of a knot value (0 when identical).
    pub max_abs_diff: f64,
    /// The first earlier iteration whose plan already differed, if any.
    pub first_different: Option<u64>,
}

/// Re-runs the planner on the recorded inputs, in order, up to the iteration whose input
/// is nearest `t_s` seconds into the recording, and compares its plan with the recorded one.
pub fn replay_planner(rec: &Recording, t_s: f64) -> anyhow::Result<PlannerReplay> {
    anyhow::ensure!(
        rec.info.source != "episode",
        "--replan replays daemon recordings (`run --record`); a lock-step episode drives its \
         planner from the plant's own state and is reproduced whole by re-running it \
         (`singulate episode --scenario {} --seed {} --timing {}`)",
        rec.info.scenario,
        rec.cfg.planner.seed,
        rec.info.timing
    );
    let rate = rec.cfg.plant.rate_hz;
    let target = rec
        .iterations
        .iter()
        .enumerate()
        .min_by(|(_, a), (_, b)| {
            let d = |it: &proto::Iteration| {
                (it.input.as_ref().map_or(0, |i| i.tick) as f64 / rate - t_s).abs()
            };
            d(a).total_cmp(&d(b))
        })
        .map(|(k, _)| k)
        .ok_or_else(|| anyhow!("the recording holds no planner iteration"))?;
    anyhow::ensure!(
        rec.iterations[0].seq == 1,
        "the recording's first iteration is {} (not 1): earlier ones were dropped, so the \
         planner's warm start cannot be rebuilt",
        rec.iterations[0].seq
    );
    let mut planner = super::planner::OfflinePlanner::new(rec.cfg.clone())?;
    let mut first_different = None;
    let mut last = (true, 0.0);
    for (k, it) in rec.iterations[..=target].iter().enumerate() {
        anyhow::ensure!(
            it.seq == k as u64 + 1,
            "iteration {} is missing (dropped)",
            k + 1
        );
        let input = it
            .input
            .as_ref()
            .ok_or_else(|| anyhow!("iteration {}: no input", it.seq))?;
        let cfg = match it.config_toml.as_str() {
            "" => None,
            t => Some(Config::from_toml_str(t).map_err(|e| anyhow!("iteration {}: {e}", it.seq))?),
        };
        anyhow::ensure!(
            planner.iteration() == it.iteration && it.seed == planner.seed(cfg.as_ref()),
            "iteration {}: recorded noise stream {} (seed {}), replay at {} (seed {})",
            it.seq,
            it.iteration,
            it.seed,
            planner.iteration(),
            planner.seed(cfg.as_ref())
        );
        let snap = snapshot_of(input)?;
        let (nq, nv, na) = planner.sizes();
        anyhow::ensure!(
            snap.qpos.len() == nq
                && snap.qvel.len() == nv
                && snap.act.len() == na
                && snap.qacc_warmstart.len() == nv,
            "iteration {}: the recorded input's sizes are not this model's",
            it.seq
        );
        // The N and stride it was recorded with (0: a recording from before the field was
        // written; stride 0: 1).
        let n = it
            .plan
            .as_ref()
            .filter(|p| p.rollouts > 0)
            .map(|p| (p.rollouts as usize, p.rollout_stride.max(1) as usize));
        let got = planner.iterate(&snap, cfg, n);
        let want = plan_of(
            it.plan
                .as_ref()
                .ok_or_else(|| anyhow!("iteration {}: no plan", it.seq))?,
        )?;
        let (identical, max_abs_diff) = compare_plans(&got, &want);
        if !identical && first_different.is_none() && k < target {
            first_different = Some(it.seq);
        }
        last = (identical, max_abs_diff);
    }
    let it = &rec.iterations[target];
    let input = it.input.as_ref().expect("checked above");
    Ok(PlannerReplay {
        seq: it.seq,
        tick: input.tick,
        time_s: input.time_s,
        iterations_run: target + 1,
        identical: last.0,
        max_abs_diff: last.1,
        first_different,
    })
}

/// Whether two plans are equal bit for bit, and their largest knot difference (infinite
/// when their shapes differ).
fn compare_plans(got: &Plan, want: &Plan) -> (bool, f64) {
    let identical = got.times.len() == want.times.len()
        && got.values.len() == want.values.len()
        && got.times.iter().zip(&want.times).all(|(a, b)| same(*a, *b))
        && got
            .values
            .iter()
            .zip(&want.values)
            .all(|(a, b)| same(*a, *b));
    let max_abs_diff = if got.values.len() == want.values.len() {
        got.values
            .iter()
            .zip(&want.values)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    } else {
        f64::INFINITY
    };
    (identical, max_abs_diff)
}

// Pictures of a recording (`singulate replay FILE --render DIR`).

/// One stretch of a recording between resets: the plant's time restarts at each reset.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Segment {
    /// First recorded tick.
    pub first_tick: u64,
    /// Plant time at its first and last recorded state (s).
    pub start_s: f64,
    /// See `start_s`.
    pub end_s: f64,
}

/// The segments of a recording's plant states, split where the plant time goes back.
pub fn segments(rec: &Recording) -> Vec<Segment> {
    let mut out: Vec<Segment> = Vec::new();
    let mut prev = f64::NEG_INFINITY;
    for b in &rec.states {
        for (i, &t) in b.time_s.iter().enumerate() {
            match out.last_mut() {
                Some(seg) if t >= prev => seg.end_s = t,
                _ => out.push(Segment {
                    first_tick: b.first_tick + i as u64,
                    start_s: t,
                    end_s: t,
                }),
            }
            prev = t;
        }
    }
    out
}

/// Renders the recorded plant states of segment `segment` between `from_s` and `to_s` (its
/// plant time) as `frame_NNNN.png` every [`render::FRAME_DT_S`] and `strip.png` in `dir`, from the
/// recorded `qpos` alone (kinematics only, no re-simulation). Returns the frames written.
pub fn recording_frames(
    rec: &Recording,
    segment: usize,
    from_s: f64,
    to_s: f64,
    dir: &Path,
) -> anyhow::Result<usize> {
    let segs = segments(rec);
    let seg = *segs.get(segment).ok_or_else(|| {
        anyhow::anyhow!(
            "segment {segment}: the recording has {} (0..{})",
            segs.len(),
            segs.len().saturating_sub(1)
        )
    })?;
    anyhow::ensure!(
        from_s <= to_s && from_s <= seg.end_s && to_s >= seg.start_s,
        "--from {from_s} --to {to_s}: outside segment {segment} ({:.2}..{:.2} s)",
        seg.start_s,
        seg.end_s
    );
    std::fs::create_dir_all(dir)?;
    let core = crate::sim::PlantCore::new(&rec.cfg, rec.info.scenario as usize)?;
    let mut data = crate::mujoco::Data::new(&core.scene.model)?;
    // The recorded scenario's goal (a goal a client set later is not in the states).
    render::show_goal(&mut data, core.tracker.goal);
    let mut r =
        crate::mujoco::render::Renderer::new(&core.scene.model, render::FRAME_W, render::FRAME_H)?;
    r.set_camera(render::default_view(&rec.cfg));
    let (mut rgb, mut paths) = (Vec::new(), Vec::<std::path::PathBuf>::new());
    // The segment's ticks: from its first to the next segment's first.
    let ticks = seg.first_tick..segs.get(segment + 1).map_or(u64::MAX, |s| s.first_tick);
    let mut next_t = from_s;
    for b in &rec.states {
        let nq = b.nq as usize;
        anyhow::ensure!(
            nq == data.qpos().len(),
            "the recorded nq ({nq}) is not this model's ({})",
            data.qpos().len()
        );
        for (i, &t) in b.time_s.iter().enumerate() {
            let in_segment = ticks.contains(&(b.first_tick + i as u64));
            if !in_segment || t + 1e-9 < next_t || t > to_s + 1e-9 {
                continue;
            }
            next_t += render::FRAME_DT_S;
            data.qpos_mut()
                .copy_from_slice(&b.qpos[i * nq..(i + 1) * nq]);
            data.set_time(t);
            data.forward()?;
            r.render(&mut data, &mut rgb);
            let path = dir.join(format!("frame_{:04}.png", paths.len()));
            render::write_png(&path, &rgb, render::FRAME_W, render::FRAME_H)?;
            paths.push(path);
        }
    }
    render::write_strip(dir, &paths)?;
    Ok(paths.len())
}
