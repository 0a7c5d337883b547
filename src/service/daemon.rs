//! `singulate run`: the realtime plant thread, the planner thread on its rollout pool, and
//! the Zenoh I/O loop (one tokio task) that publishes state/plan/metrics/episodes and turns
//! commands into queued plant commands. The loop only dispatches: decoding and validation
//! live in [`super::commands`] and [`super::params`], the messages in [`super::publish`].

use super::commands::{self, CommandQueue};
use super::fanout::{Message, Topics};
use super::params::Params;
use super::publish::Outbox;
use super::record::Recorder;
use super::threads::{start_threads, Threads};
use super::viewer::{ParamOp, Viewer, Watch};
use super::{codec, proto, zenoh_config, Keys};
use crate::config::{Config, TimingMode};
use crate::mujoco::Data;
use crate::sim::{PlantEvent, Stamped};
use anyhow::{anyhow, Context};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;
use zenoh::handlers::FifoChannelHandler;
use zenoh::query::Query;
use zenoh::sample::Sample;

/// Runs the daemon until SIGINT/SIGTERM or `duration_s`.
/// `timing`: `realtime` (the plant follows the wall clock at 500 Hz) or a lock-step mode,
/// `modeled` or `measured` (virtual time: the plant advances by each replan's modeled or
/// measured compute time, as in `episode` and `bench`).
pub fn run_daemon(
    cfg: Config,
    timing: TimingMode,
    listen: &[String],
    connect: &[String],
    duration_s: Option<f64>,
    record: Option<&std::path::Path>,
    viewer: Option<&str>,
) -> anyhow::Result<()> {
    // The command path (this thread's loop, the tokio worker and Zenoh's I/O threads, which
    // all inherit this thread's policy) preempts the rollouts; the planner and rollout
    // threads return to the normal scheduler and the plant takes its own priority.
    if timing == TimingMode::Realtime {
        crate::os::set_realtime_priority(cfg.zenoh.rt_priority, "zenoh.rt_priority");
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .context("tokio runtime")?;
    rt.block_on(async {
        let zcfg = zenoh_config(&cfg, listen, connect)?;
        let session = zenoh::open(zcfg)
            .await
            .map_err(|e| anyhow!("opening the Zenoh session: {e}"))?;
        let mut d = Daemon::start(cfg, timing, &session, record, viewer).await?;
        tracing::info!(listen = ?listen, "singulate daemon up");
        let r = d.serve(duration_s).await;
        d.shutdown().await;
        session.close().await.map_err(zerr)?;
        r
    })
}

fn zerr(e: zenoh::Error) -> anyhow::Error {
    anyhow!("zenoh: {e}")
}

type Sub = zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>;
type Queryable = zenoh::query::Queryable<FifoChannelHandler<Query>>;

/// The Zenoh subscribers and queryables the loop waits on.
struct Inbox {
    /// Every `cmd/*` key on one subscriber, so that commands are handled in the order they
    /// arrive whatever their key.
    commands: Sub,
    params: Queryable,
    status: Queryable,
    alive: zenoh::liveliness::LivelinessToken,
}

impl Inbox {
    async fn declare(session: &zenoh::Session, keys: &Keys) -> anyhow::Result<Inbox> {
        let qbl = |k: &String| session.declare_queryable(k.clone());
        Ok(Inbox {
            commands: session
                .declare_subscriber(keys.commands.clone())
                .await
                .map_err(zerr)?,
            params: qbl(&keys.params).await.map_err(zerr)?,
            status: qbl(&keys.status).await.map_err(zerr)?,
            alive: session
                .liveliness()
                .declare_token(keys.alive.clone())
                .await
                .map_err(zerr)?,
        })
    }
}

async fn declare_outbox(
    session: &zenoh::Session,
    keys: &Keys,
    json: bool,
) -> anyhow::Result<Outbox> {
    let enc = if json {
        Encoding::APPLICATION_JSON
    } else {
        Encoding::APPLICATION_PROTOBUF
    };
    let mut pubs = Vec::new();
    for k in [
        &keys.state,
        &keys.plan,
        &keys.metrics,
        &keys.episode,
        &keys.errors,
    ] {
        let p = session.declare_publisher(k.clone()).encoding(enc.clone());
        pubs.push(p.await.map_err(zerr)?);
    }
    let [state, plan, metrics, episode, errors]: [_; 5] =
        pubs.try_into().map_err(|_| anyhow!("five publishers"))?;
    Ok(Outbox::new(Topics {
        state,
        plan,
        metrics,
        episode,
        errors,
        json,
    }))
}

/// A validated command: its id, the command, when to apply it (episode time; None: now).
type Queued = (u64, crate::sim::Command, Option<f64>);

/// The running daemon: its threads, its Zenoh ends and its live state.
struct Daemon {
    cfg: Config,
    timing: TimingMode,
    keys: Keys,
    started: Instant,
    threads: Threads,
    inbox: Inbox,
    out: Outbox,
    queue: CommandQueue,
    params: Params,
    scratch: Data,
    /// The scenario of the newest state (for resets without one).
    scenario: usize,
    /// The live view and the recorded scene.
    watch: Watch,
}

impl Daemon {
    async fn start(
        cfg: Config,
        timing: TimingMode,
        session: &zenoh::Session,
        record: Option<&std::path::Path>,
        viewer: Option<&str>,
    ) -> anyhow::Result<Daemon> {
        let keys = Keys::new(&cfg.zenoh.prefix);
        let (cmd_tx, cmd_rx) = crossbeam_channel::bounded::<Stamped>(1024);
        let (param_tx, param_rx) = crossbeam_channel::unbounded::<Config>();
        let watched = record.is_some() || viewer.is_some();
        let threads = start_threads(&cfg, timing, cmd_rx, param_rx, record, watched)?;
        let mut out = declare_outbox(session, &keys, cfg.zenoh.encoding == "json").await?;
        out.sinks.record = threads.recorder.as_ref().map(Recorder::sender);
        let (watch, view_err) = Watch::start(&threads.model, viewer, record.is_some()).await;
        out.sinks.view = watch.viewer.as_ref().map(Viewer::sink);
        if let Some(e) = view_err {
            out.fault("viewer", e).await;
        }
        let inbox = Inbox::declare(session, &keys).await?;
        tracing::info!(
            prefix = %cfg.zenoh.prefix,
            "plant {} Hz, planner {} N={}",
            cfg.plant.rate_hz,
            cfg.planner.kind.as_str(),
            cfg.planner.rollouts
        );
        Ok(Daemon {
            scratch: Data::new(&threads.model)?,
            scenario: cfg.episode.scenario,
            params: Params::new(cfg.clone(), param_tx),
            queue: CommandQueue::new(cmd_tx),
            started: Instant::now(),
            cfg,
            timing,
            keys,
            threads,
            inbox,
            out,
            watch,
        })
    }

    /// The I/O loop: until a signal or the deadline.
    async fn serve(&mut self, duration_s: Option<f64>) -> anyhow::Result<()> {
        let period = Duration::from_secs_f64(1.0 / self.cfg.zenoh.state_rate_hz);
        let mut state_tick = tokio::time::interval(period);
        state_tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut metrics_tick = tokio::time::interval(Duration::from_secs(1));
        let deadline = duration_s.map(|d| tokio::time::Instant::now() + Duration::from_secs_f64(d));
        let until_deadline = async {
            match deadline {
                Some(d) => tokio::time::sleep_until(d).await,
                None => std::future::pending().await,
            }
        };
        tokio::pin!(until_deadline);
        // Both listeners live across the loop: a `tokio::signal::ctrl_c()` made anew each
        // turn misses a SIGINT that arrives while a branch's body runs (no listener then).
        use tokio::signal::unix::{signal, SignalKind};
        let mut int = signal(SignalKind::interrupt()).context("SIGINT handler")?;
        let mut term = signal(SignalKind::terminate()).context("SIGTERM handler")?;
        loop {
            tokio::select! {
                _ = int.recv() => {
                    tracing::info!("SIGINT: shutting down");
                    break;
                }
                _ = term.recv() => {
                    tracing::info!("SIGTERM: shutting down");
                    break;
                }
                _ = &mut until_deadline => {
                    tracing::info!("--duration-s reached: shutting down");
                    break;
                }
                _ = state_tick.tick() => self.publish_pending().await,
                _ = metrics_tick.tick() => {
                    let t = &self.threads;
                    self.out.metrics(&t.planner_stats, &t.plant.stats).await;
                }
                r = self.inbox.commands.recv_async() => if let Ok(s) = r { self.on_command(&s).await },
                r = self.inbox.params.recv_async() => if let Ok(q) = r { self.on_params(&q).await },
                r = self.inbox.status.recv_async() => if let Ok(q) = r { self.on_status(&q).await },
                op = self.watch.param_op() => if let Some(op) = op { self.on_viewer_params(op).await },
            }
        }
        Ok(())
    }

    /// The newest state, then every plan, fault and plant event since the last tick.
    async fn publish_pending(&mut self) {
        let t = &self.threads;
        if let Some(s) = t.state_link.latest(Duration::ZERO) {
            self.scenario = s.scenario;
            let up_s = self.started.elapsed().as_secs_f64();
            self.out.state(&s, &t.index, &mut self.scratch, up_s).await;
            if let Some(scene) = self.watch.scene(&self.scratch, s.goal) {
                self.out.log(scene).await;
            }
            t.state_link.recycle(s);
        }
        while let Ok(p) = t.plans.try_recv() {
            self.out.plan(&p).await;
            self.watch.plan(&p);
        }
        while let Ok(f) = t.faults.try_recv() {
            self.out.fault("planner", f).await;
        }
        while let Ok(e) = t.events.try_recv() {
            match e {
                PlantEvent::EpisodeEnd(r) => self.out.episode(&r).await,
                PlantEvent::Fault(f) => self.out.fault("plant", f).await,
                PlantEvent::Applied { .. } => {}
            }
        }
    }

    /// Queues a decoded command, or reports why it was refused or dropped.
    async fn enqueue(&mut self, key: &str, cmd: Result<Queued, String>) {
        let r = match cmd {
            Ok((id, c, at)) => self.queue.enqueue(id, c, at),
            Err(e) => Err((e, 0)),
        };
        if let Err((why, id)) = r {
            self.out.error(key, why, id).await;
        }
    }

    /// One command sample: decoded once, recorded, converted and queued by its kind.
    async fn on_command(&mut self, s: &Sample) {
        let key = s.key_expr().as_str().to_string();
        let msg = commands::Incoming::decode(s, &self.keys);
        if self.out.sinks.record.is_some() {
            let unix_ns = crate::sim::unix_ns();
            let (id, json) = commands::as_received(&msg);
            let key = key.clone();
            let m = Message::Received {
                key,
                id,
                json,
                unix_ns,
            };
            self.out.sinks.log_local(m);
        }
        use commands::Incoming;
        let t = &self.threads;
        let cmd = match msg {
            Err(e) => Err(e),
            Ok(Incoming::Goal(m)) => {
                codec::goal(&m).and_then(|c| Ok((m.id, c, codec::at_episode_s(m.at_episode_s)?)))
            }
            Ok(Incoming::Perturb(m)) => {
                codec::perturb(&m, &t.model, &t.index).map(|c| (m.id, c, None))
            }
            Ok(Incoming::Reset(m)) => codec::reset(&m, t.index.nbox(), self.scenario).map(|c| {
                if let Some(seed) = m.seed {
                    self.params.reseed(seed);
                }
                (m.id, c, None)
            }),
        };
        self.enqueue(&key, cmd).await;
    }

    /// Replies are JSON when the query says so by its encoding; without one, as the daemon's
    /// `zenoh.encoding` says (the same rule for every queryable).
    fn reply_json(&self, q: &Query) -> bool {
        match q.encoding() {
            Some(e) if *e == Encoding::APPLICATION_JSON => true,
            Some(e) if *e == Encoding::APPLICATION_PROTOBUF => false,
            _ => self.out.json(),
        }
    }

    async fn on_params(&mut self, q: &Query) {
        let json_in = q
            .encoding()
            .is_some_and(|e| *e == Encoding::APPLICATION_JSON);
        let req = match q.payload() {
            Some(p) => codec::decode::<proto::ParamsRequest>(&p.to_bytes(), json_in),
            None => Ok(proto::ParamsRequest::default()),
        };
        let reply = self.answer_params(req);
        reply_to(q, &reply, self.reply_json(q)).await;
    }

    /// Answers a params request from Zenoh or the live view: counts a refusal, records a
    /// set (accepted or refused) when recording.
    fn answer_params(&mut self, req: Result<proto::ParamsRequest, String>) -> proto::ParamsReply {
        let set = req.as_ref().map(|r| r.set.clone()).unwrap_or_default();
        let reply = self.params.answer(req, &self.queue);
        if !set.is_empty() {
            self.out.sinks.log_local(Message::Param(proto::ParamChange {
                header: None,
                set,
                ok: reply.ok,
                reason: reply.reason.clone(),
            }));
        }
        if !reply.ok {
            self.out.n_errors += 1;
        }
        reply
    }

    /// A Foxglove client's parameter request: the same validation as `params` (all or
    /// nothing); a refusal reaches the client as an error status with its reason, and the
    /// panel gets the unchanged values back.
    async fn on_viewer_params(&mut self, op: ParamOp) {
        use super::viewer::{assignment, parameters};
        match op {
            ParamOp::Get(names, r) => r.respond(parameters(&self.params.live, &names)),
            ParamOp::Set(ps, client, r) => {
                let names: Vec<String> = ps.iter().map(|p| p.name.clone()).collect();
                let req = ps
                    .iter()
                    .map(assignment)
                    .collect::<Result<Vec<String>, String>>()
                    .map(|set| proto::ParamsRequest {
                        key: String::new(),
                        set,
                    });
                let reply = self.answer_params(req);
                let now = parameters(&self.params.live, &names);
                if reply.ok {
                    if let Some(v) = &self.watch.viewer {
                        v.publish_parameters(now.clone());
                    }
                } else {
                    client.send_error(format!("parameters refused: {}", reply.reason));
                }
                r.respond(now);
            }
        }
    }

    async fn on_status(&mut self, q: &Query) {
        let json = self.reply_json(q);
        let live = &self.params.live;
        let stats = &self.threads.planner_stats;
        let mass = *stats.mass.lock().unwrap_or_else(|e| e.into_inner());
        let m = proto::Status {
            version: env!("CARGO_PKG_VERSION").into(),
            uptime_s: self.started.elapsed().as_secs_f64(),
            timing: self.timing.as_str().into(),
            planner: live.planner.kind.as_str().into(),
            scenario: self.scenario as u32,
            episodes: self.out.n_episodes,
            replans: self.threads.planner_stats.replans.load(Ordering::Relaxed),
            commands: self.queue.received,
            errors: self.out.n_errors,
            rollouts: live.planner.rollouts as u32,
            replan_hz: self.out.replan_hz,
            target_hz: crate::agent::target_hz(live),
            rollouts_now: stats.rollouts_now.load(Ordering::Relaxed) as u32,
            degraded: stats.degraded.load(Ordering::Relaxed),
            mass_estimate_kg: mass.map_or(0.0, |m| m.mean_kg),
            mass_sigma_kg: mass.map_or(0.0, |m| m.sigma_kg),
            mass_model_kg: mass.map_or(0.0, |m| m.model_kg),
            rollout_dt_s: f64::from_bits(stats.rollout_dt_bits.load(Ordering::Relaxed)),
        };
        reply_to(q, &m, json).await;
    }

    /// Stops and joins the threads, closes the recording, then drops the liveliness token.
    async fn shutdown(mut self) {
        let t = self.threads;
        t.planner_stop.store(true, Ordering::Relaxed);
        t.plant.stop.store(true, Ordering::Relaxed);
        let _ = t.planner.join();
        let _ = t.plant.handle.join();
        self.out.sinks.record = None;
        self.out.sinks.view = None;
        self.watch.stop();
        if let Some(r) = t.recorder {
            r.close();
        }
        let _ = self.inbox.alive.undeclare().await;
        tracing::info!(
            "daemon stopped after {:.1} s",
            self.started.elapsed().as_secs_f64()
        );
    }
}

/// Replies to `q` with `m`, as JSON or protobuf.
async fn reply_to<T: prost::Message + serde::Serialize>(q: &Query, m: &T, json: bool) {
    let enc = if json {
        Encoding::APPLICATION_JSON
    } else {
        Encoding::APPLICATION_PROTOBUF
    };
    let _ = q
        .reply(q.key_expr().clone(), codec::encode(m, json))
        .encoding(enc)
        .await;
}
