//! Recording a daemon run to MCAP (`singulate run --record FILE.mcap`): the plant's state at
//! every tick, every planner iteration with the snapshot it planned from, its seed and its
//! compute time, commands as received and as applied with their tick, parameter changes,
//! metrics, episode results and errors. Each goes on its own channel, encoded with the
//! protobuf messages of `proto/singulate.proto`, whose descriptor set is embedded as the
//! schema, so any MCAP tool decodes them.
//!
//! One writer thread owns the file. The plant hands it batches over the bounded, allocation
//! free queues of [`crate::sim::record`]; the planner and the I/O loop send [`Record`]s over
//! a bounded queue with `try_send`. A full queue drops the record and counts it; the counts
//! are in the final `/recording` message and in the log.

use super::proto;
use crate::config::Config;
use crate::plan::{Interpolation, Plan};
use crate::sim::record::{Applied, Dropped, PlantRecordRx, StateBatch};
use crate::sim::{unix_ns, Snapshot};
use anyhow::{anyhow, Context};
use crossbeam_channel::{Receiver, Sender};
use prost::Message;
use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::Arc;

/// The FileDescriptorSet of `proto/singulate.proto` (`scripts/gen-proto.py --fdset`).
pub const FDSET: &[u8] = include_bytes!("../../proto/singulate.fdset");

/// Records queued to the writer thread.
const QUEUE: usize = 4096;

/// The channels of a recording: (topic, message type).
pub const CHANNELS: &[(&str, &str)] = &[
    ("/recording", "RecordingInfo"),
    ("/plant/states", "StateBatch"),
    ("/commands/received", "CommandRecord"),
    ("/commands/applied", "CommandRecord"),
    ("/planner/iterations", "Iteration"),
    ("/params", "ParamChange"),
    ("/metrics", "Metrics"),
    ("/episodes", "Episode"),
    ("/errors", "Error"),
];

/// One planner iteration, as the planner thread saw it.
#[derive(Debug, Clone)]
pub struct IterationRecord {
    /// The plan's sequence number.
    pub seq: u64,
    /// The state it planned from (after `[estimate]`).
    pub input: Snapshot,
    /// The plan.
    pub plan: Plan,
    /// Lowest candidate cost.
    pub best_cost: f64,
    /// Compute time (s).
    pub compute_s: f64,
    /// Rollouts.
    pub rollouts: usize,
    /// `planner.seed`.
    pub seed: u64,
    /// The planner's iteration counter before this iteration (its noise stream).
    pub iteration: u64,
    /// The configuration, when it changed before this iteration.
    pub config_toml: Option<String>,
}

/// What the planner and the I/O loop record.
#[derive(Debug)]
pub enum Record {
    /// A command as received (key, id, the message as JSON).
    Received {
        /// Zenoh key.
        key: String,
        /// Command id (0: the daemon gives one).
        id: u64,
        /// The decoded message as JSON.
        json: String,
        /// When the daemon took it (wall clock, Unix ns).
        unix_ns: u64,
    },
    /// A planner iteration.
    Iteration(Box<IterationRecord>),
    /// A `params` set, accepted or refused.
    Param(proto::ParamChange),
    /// Published metrics.
    Metrics(proto::Metrics),
    /// An episode result.
    Episode(proto::Episode),
    /// An error answered on `errors`.
    Error(proto::Error),
    /// A message of the live view's channels (`/scene`: foxglove.SceneUpdate; `/plots/planner`:
    /// JSON), already encoded.
    Foxglove {
        /// `/scene` or `/plots/planner`.
        topic: &'static str,
        /// The encoded message.
        bytes: Vec<u8>,
    },
}

/// A sender of records, counting what a full queue drops.
#[derive(Clone)]
pub struct RecordTx {
    tx: Sender<Record>,
    dropped: Arc<Dropped>,
}

impl RecordTx {
    /// Queues `r`; a full queue drops it and counts it.
    pub fn send(&self, r: Record) {
        if self.tx.try_send(r).is_err() {
            self.dropped.records.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Queues `r`, waiting for room (lock-step episodes).
    pub fn send_blocking(&self, r: Record) {
        if self.tx.send(r).is_err() {
            self.dropped.records.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// What a finished recording holds.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct RecordingSummary {
    /// The file.
    pub path: PathBuf,
    /// Messages per channel.
    pub messages: BTreeMap<String, u64>,
    /// Plant ticks recorded.
    pub ticks: u64,
    /// Plant ticks lost (queue full).
    pub dropped_ticks: u64,
    /// Other records lost.
    pub dropped_records: u64,
    /// File size (bytes).
    pub bytes: u64,
}

/// A running recording: its writer thread and the senders into it.
pub struct Recorder {
    tx: RecordTx,
    handle: std::thread::JoinHandle<anyhow::Result<RecordingSummary>>,
}

impl Recorder {
    /// Creates `path` and starts the writer on the plant's queues `plant`. The first
    /// message, on `/recording`, holds the configuration and the timing mode.
    pub fn start(
        path: &Path,
        cfg: &Config,
        timing: &str,
        plant: PlantRecordRx,
        dropped: Arc<Dropped>,
        sizes: (usize, usize),
    ) -> anyhow::Result<Recorder> {
        Recorder::start_as(path, cfg, timing, "daemon", plant, dropped, sizes)
    }

    /// [`Recorder::start`] for a recording of `source`: `daemon` or `episode`.
    pub fn start_as(
        path: &Path,
        cfg: &Config,
        timing: &str,
        source: &str,
        plant: PlantRecordRx,
        dropped: Arc<Dropped>,
        sizes: (usize, usize),
    ) -> anyhow::Result<Recorder> {
        let file = std::fs::File::create(path)
            .with_context(|| format!("--record {}: cannot create the file", path.display()))?;
        let mut w = Writer::new(BufWriter::new(file))?;
        let info = proto::RecordingInfo {
            header: super::publish::header(0, 0.0),
            config_toml: toml::to_string(cfg).context("config as TOML")?,
            timing: timing.to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            nq: sizes.0 as u32,
            nv: sizes.1 as u32,
            scenario: cfg.episode.scenario as u32,
            source: source.to_string(),
            ..Default::default()
        };
        w.write("/recording", &info)?;
        let (tx, rx) = crossbeam_channel::bounded(QUEUE);
        let path = path.to_path_buf();
        let d = dropped.clone();
        let handle = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                // Below the command path and the plant: the writer is not in any loop.
                crate::os::set_thread_nice(0);
                let mut s = w.run(plant, rx, &d)?;
                s.path = path;
                s.bytes = std::fs::metadata(&s.path).map(|m| m.len()).unwrap_or(0);
                Ok(s)
            })?;
        Ok(Recorder {
            tx: RecordTx { tx, dropped },
            handle,
        })
    }

    /// A sender for the planner thread or the I/O loop.
    pub fn sender(&self) -> RecordTx {
        self.tx.clone()
    }

    /// [`Recorder::finish`], its summary (or its failure) in the log.
    pub fn close(self) {
        match self.finish() {
            Ok(s) => tracing::info!(
                "recorded {}: {} ticks, {} messages, {:.1} MB; dropped {} ticks, {} records",
                s.path.display(),
                s.ticks,
                s.messages.values().sum::<u64>(),
                s.bytes as f64 / 1e6,
                s.dropped_ticks,
                s.dropped_records
            ),
            Err(e) => tracing::error!("recording: {e:#}"),
        }
    }

    /// Waits for the writer to drain every queue (the plant and planner must have
    /// stopped, and every [`RecordTx`] been dropped) and closes the file.
    pub fn finish(self) -> anyhow::Result<RecordingSummary> {
        drop(self.tx);
        self.handle
            .join()
            .map_err(|_| anyhow!("the recorder thread panicked"))?
    }
}

/// The MCAP file and its channel ids.
struct Writer<W: Write + std::io::Seek> {
    mcap: mcap::Writer<W>,
    ids: BTreeMap<&'static str, u16>,
    seq: u32,
    counts: BTreeMap<String, u64>,
}

impl<W: Write + std::io::Seek> Writer<W> {
    fn new(out: W) -> anyhow::Result<Self> {
        let mut mcap = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(format!("singulate {}", env!("CARGO_PKG_VERSION")))
            .create(out)
            .map_err(|e| anyhow!("mcap: {e}"))?;
        let mut ids = BTreeMap::new();
        for (topic, ty) in CHANNELS {
            let name = format!("singulate.v1.{ty}");
            let schema = mcap
                .add_schema(&name, "protobuf", FDSET)
                .map_err(|e| anyhow!("mcap: {e}"))?;
            let id = mcap
                .add_channel(schema, topic, "protobuf", &BTreeMap::new())
                .map_err(|e| anyhow!("mcap: {e}"))?;
            ids.insert(*topic, id);
        }
        // The live view's channels: the scene in Foxglove's own schema, the plots as JSON.
        let scene = <foxglove::messages::SceneUpdate as foxglove::Encode>::get_schema()
            .ok_or_else(|| anyhow!("foxglove.SceneUpdate has no schema"))?;
        let schema = mcap
            .add_schema(&scene.name, &scene.encoding, &scene.data)
            .map_err(|e| anyhow!("mcap: {e}"))?;
        let id = mcap
            .add_channel(schema, "/scene", "protobuf", &BTreeMap::new())
            .map_err(|e| anyhow!("mcap: {e}"))?;
        ids.insert("/scene", id);
        let id = mcap
            .add_channel(0, "/plots/planner", "json", &BTreeMap::new())
            .map_err(|e| anyhow!("mcap: {e}"))?;
        ids.insert("/plots/planner", id);
        Ok(Writer {
            mcap,
            ids,
            seq: 0,
            counts: BTreeMap::new(),
        })
    }

    fn write(&mut self, topic: &'static str, m: &impl Message) -> anyhow::Result<()> {
        self.write_bytes(topic, &m.encode_to_vec())
    }

    fn write_bytes(&mut self, topic: &'static str, data: &[u8]) -> anyhow::Result<()> {
        let Some(&channel_id) = self.ids.get(topic) else {
            anyhow::bail!("recording: no channel {topic}");
        };
        let now = unix_ns();
        self.seq += 1;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.seq,
            log_time: now,
            publish_time: now,
        };
        self.mcap
            .write_to_known_channel(&header, data)
            .map_err(|e| anyhow!("mcap: {e}"))?;
        *self.counts.entry(topic.to_string()).or_default() += 1;
        Ok(())
    }

    /// Writes until every sender is gone, then the final `/recording` message and the
    /// MCAP summary.
    fn run(
        mut self,
        plant: PlantRecordRx,
        rx: Receiver<Record>,
        dropped: &Dropped,
    ) -> anyhow::Result<RecordingSummary> {
        let (mut full, mut applied, mut other) =
            (plant.full.clone(), plant.applied.clone(), rx.clone());
        let mut open = 3;
        let mut ticks = 0u64;
        while open > 0 {
            crossbeam_channel::select! {
                recv(full) -> m => match m {
                    Ok(mut b) => {
                        ticks += b.len() as u64;
                        self.write("/plant/states", &state_batch(&b))?;
                        b.clear();
                        let _ = plant.empty.try_send(b);
                    }
                    Err(_) => { full = crossbeam_channel::never(); open -= 1; }
                },
                recv(applied) -> m => match m {
                    Ok(a) => self.write("/commands/applied", &applied_record(&a))?,
                    Err(_) => { applied = crossbeam_channel::never(); open -= 1; }
                },
                recv(other) -> m => match m {
                    Ok(r) => self.record(r)?,
                    Err(_) => { other = crossbeam_channel::never(); open -= 1; }
                },
            }
        }
        let (dt, dr, dc) = (
            dropped.ticks.load(Ordering::Relaxed),
            dropped.records.load(Ordering::Relaxed),
            dropped.commands.load(Ordering::Relaxed),
        );
        let last = proto::RecordingInfo {
            header: super::publish::header(0, 0.0),
            dropped_ticks: dt,
            dropped_records: dr + dc,
            dropped_commands: dc,
            last: true,
            ..Default::default()
        };
        self.write("/recording", &last)?;
        self.mcap.finish().map_err(|e| anyhow!("mcap: {e}"))?;
        if dt + dr + dc > 0 {
            tracing::warn!(
                "recording lost {dt} plant ticks, {dc} applied commands and {dr} other records \
                 (queues full)"
            );
        }
        Ok(RecordingSummary {
            messages: self.counts,
            ticks,
            dropped_ticks: dt,
            dropped_records: dr + dc,
            ..Default::default()
        })
    }

    fn record(&mut self, r: Record) -> anyhow::Result<()> {
        match r {
            Record::Received {
                key,
                id,
                json,
                unix_ns,
            } => {
                let m = proto::CommandRecord {
                    id,
                    key,
                    command_json: json,
                    unix_ns,
                    ..Default::default()
                };
                self.write("/commands/received", &m)
            }
            Record::Iteration(it) => self.write("/planner/iterations", &iteration(&it)),
            Record::Param(m) => self.write("/params", &m),
            Record::Metrics(m) => self.write("/metrics", &m),
            Record::Episode(m) => self.write("/episodes", &m),
            Record::Error(m) => self.write("/errors", &m),
            Record::Foxglove { topic, bytes } => self.write_bytes(topic, &bytes),
        }
    }
}

fn state_batch(b: &StateBatch) -> proto::StateBatch {
    proto::StateBatch {
        header: None,
        first_tick: b.first_tick,
        nq: b.nq as u32,
        nv: b.nv as u32,
        plan_seq: b.plan_seq.clone(),
        time_s: b.time_s.clone(),
        qpos: b.qpos.clone(),
        qvel: b.qvel.clone(),
        dropped_before: b.dropped_before,
    }
}

fn applied_record(a: &Applied) -> proto::CommandRecord {
    proto::CommandRecord {
        header: None,
        id: a.cmd.id,
        key: String::new(),
        tick: a.tick,
        command_json: serde_json::to_string(&a.cmd.cmd).unwrap_or_default(),
        applied: true,
        error: a.error.clone().unwrap_or_default(),
        unix_ns: a.unix_ns,
    }
}

/// A plan as its protobuf message (shared with the `plan` topic).
pub fn plan_message(seq: u64, start_s: f64, plan: &Plan) -> proto::Plan {
    proto::Plan {
        header: super::publish::header(seq, start_s),
        seq,
        start_time_s: start_s,
        knot_times: plan.times.clone(),
        knot_values: plan.values.clone(),
        interpolation: format!("{:?}", plan.interp).to_lowercase(),
        ..Default::default()
    }
}

/// The plan a message holds.
pub fn plan_of(m: &proto::Plan) -> anyhow::Result<Plan> {
    let interp = match m.interpolation.as_str() {
        "zero" => Interpolation::Zero,
        "linear" => Interpolation::Linear,
        "cubic" => Interpolation::Cubic,
        other => anyhow::bail!("plan {}: unknown interpolation `{other}`", m.seq),
    };
    let plan = Plan {
        times: m.knot_times.clone(),
        values: m.knot_values.clone(),
        interp,
    };
    anyhow::ensure!(
        !plan.times.is_empty()
            && plan.values.len() == plan.times.len() * crate::plan::KNOT_DIM
            && plan.is_valid(),
        "plan {}: {} knot times and {} values do not make a plan",
        m.seq,
        plan.times.len(),
        plan.values.len()
    );
    Ok(plan)
}

fn iteration(it: &IterationRecord) -> proto::Iteration {
    let s = &it.input;
    let mut plan = plan_message(it.seq, s.time_s, &it.plan);
    plan.best_cost = it.best_cost;
    plan.compute_s = it.compute_s;
    plan.rollouts = it.rollouts as u32;
    proto::Iteration {
        header: super::publish::header(it.seq, s.time_s),
        seq: it.seq,
        input: Some(proto::PlannerInput {
            tick: s.tick,
            time_s: s.time_s,
            qpos: s.qpos.clone(),
            qvel: s.qvel.clone(),
            act: s.act.clone(),
            qacc_warmstart: s.qacc_warmstart.clone(),
            filter: s.filter.to_vec(),
            scenario: s.scenario as u32,
            goal: s.goal.to_vec(),
            plan_seq: s.plan_seq,
            plan_age_s: s.plan_age_s,
            episode_s: s.episode_s,
            outcome: s.outcome.map(|o| o.as_str()).unwrap_or_default().into(),
        }),
        plan: Some(plan),
        seed: it.seed,
        iteration: it.iteration,
        config_toml: it.config_toml.clone().unwrap_or_default(),
    }
}

/// The snapshot a recorded planner input holds (what replay feeds the planner).
pub fn snapshot_of(m: &proto::PlannerInput) -> anyhow::Result<Snapshot> {
    let arr = |v: &[f64], what: &str, n: usize| -> anyhow::Result<Vec<f64>> {
        anyhow::ensure!(
            v.len() == n,
            "planner input {what}: {} values, expected {n}",
            v.len()
        );
        Ok(v.to_vec())
    };
    let filter = arr(&m.filter, "filter", crate::plan::KNOT_DIM)?;
    let goal = arr(&m.goal, "goal", 3)?;
    let outcome = match m.outcome.as_str() {
        "" => None,
        o => Some(
            serde_json::from_value(serde_json::Value::String(o.into()))
                .map_err(|_| anyhow!("planner input: unknown outcome `{o}`"))?,
        ),
    };
    Ok(Snapshot {
        tick: m.tick,
        time_s: m.time_s,
        qpos: m.qpos.clone(),
        qvel: m.qvel.clone(),
        act: m.act.clone(),
        qacc_warmstart: m.qacc_warmstart.clone(),
        filter: filter.try_into().expect("length checked"),
        scenario: m.scenario as usize,
        goal: goal.try_into().expect("length checked"),
        plan_seq: m.plan_seq,
        plan_age_s: m.plan_age_s,
        episode_s: m.episode_s,
        outcome,
        ..Default::default()
    })
}

/// The recording of one lock-step episode (`singulate episode|bench --record DIR`): the same
/// channels as a daemon recording, written as the episode runs; the episode waits for the
/// writer rather than drop (there is no clock to keep).
pub struct EpisodeRecording {
    plant: Option<crate::sim::record::PlantRecorder>,
    tx: Option<RecordTx>,
    recorder: Option<Recorder>,
}

impl EpisodeRecording {
    /// `DIR/scenario{K}_seed{S}.mcap` for an episode of `cfg` (its seed set).
    pub fn create(
        dir: &Path,
        cfg: &Config,
        scenario: usize,
        seed: u64,
        timing: &str,
    ) -> anyhow::Result<EpisodeRecording> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("--record {}: cannot create the directory", dir.display()))?;
        let path = dir.join(format!("scenario{scenario}_seed{seed}.mcap"));
        let scene = crate::sim::scene::Scene::build(
            &crate::sim::plant::plant_scene(cfg).0,
            cfg.scene.timestep_s,
        )?;
        let (nq, nv) = (scene.model.nq(), scene.model.nv());
        let dropped = Arc::new(Dropped::default());
        let (mut plant, rx) = crate::sim::record::plant_recorder(nq, nv, dropped.clone());
        plant.blocking = true;
        let mut c = cfg.clone();
        c.planner.seed = seed;
        c.episode.scenario = scenario;
        let recorder = Recorder::start_as(&path, &c, timing, "episode", rx, dropped, (nq, nv))?;
        Ok(EpisodeRecording {
            plant: Some(plant),
            tx: Some(recorder.sender()),
            recorder: Some(recorder),
        })
    }
}

impl EpisodeRecording {
    /// Flushes the plant's last batch and closes the file.
    fn close(&mut self, last: Option<Record>) {
        if let Some(mut p) = self.plant.take() {
            p.flush();
        }
        if let Some(tx) = self.tx.take() {
            if let Some(r) = last {
                tx.send_blocking(r);
            }
        }
        if let Some(rec) = self.recorder.take() {
            rec.close();
        }
    }
}

impl Drop for EpisodeRecording {
    /// An episode that ended early (an error) still leaves a complete file.
    fn drop(&mut self) {
        self.close(None);
    }
}

impl crate::sim::record::EpisodeObserver for EpisodeRecording {
    fn tick(&mut self, tick: u64, plan_seq: u64, data: &crate::mujoco::Data) {
        if let Some(p) = &mut self.plant {
            p.tick(tick, plan_seq, data);
        }
    }

    fn iteration(&mut self, it: &crate::sim::record::Iteration<'_>) {
        if let Some(tx) = &self.tx {
            tx.send_blocking(Record::Iteration(Box::new(IterationRecord {
                seq: it.seq,
                input: it.input.clone(),
                plan: it.plan.clone(),
                best_cost: it.best_cost,
                compute_s: it.compute_s,
                rollouts: it.rollouts,
                seed: it.seed,
                iteration: it.iteration,
                config_toml: None,
            })));
        }
    }

    fn finish(&mut self, r: &crate::sim::episode::EpisodeResult) {
        self.close(Some(Record::Episode(proto::Episode {
            header: None,
            json: serde_json::to_string(r).unwrap_or_default(),
            success: r.success,
            outcome: r.outcome.as_str().into(),
            scenario: r.scenario as u32,
        })));
    }
}
