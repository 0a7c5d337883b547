//! `singulate run`: the realtime plant thread, the planner thread on its rollout pool, and
//! the Zenoh I/O loop (one tokio task) that publishes state/plan/metrics/episodes and turns
//! commands into queued plant commands.

use super::{codec, zenoh_config, Keys};
use crate::agent::{hold_plan, TaskModes};
use crate::config::{Config, TimingMode};
use crate::cost::Cost;
use crate::planner::{Bounds, Planner, RolloutPool, SamplingPlanner};
use crate::plant::{
    self, Command, PlanSlot, PlantCore, PlantEvent, RealtimeOptions, Snapshot, SnapshotLink,
    Stamped,
};
use crate::proto;
use crate::scene::Scene;
use crate::spline::Plan;
use anyhow::{anyhow, Context};
use crossbeam_channel::{Receiver, Sender};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;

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
) -> anyhow::Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .context("tokio runtime")?;
    rt.block_on(daemon(
        cfg,
        timing,
        listen.to_vec(),
        connect.to_vec(),
        duration_s,
    ))
}

struct PlanInfo {
    seq: u64,
    start_s: f64,
    plan: Plan,
    best_cost: f64,
    compute_s: f64,
    rollouts: usize,
}

#[derive(Default)]
struct PlannerStats {
    replans: AtomicU64,
    steps: AtomicU64,
    latency: Mutex<Vec<f64>>,
}

fn header(seq: u64, sim_time_s: f64) -> Option<proto::Header> {
    Some(proto::Header {
        schema_version: proto::SCHEMA_VERSION,
        seq,
        stamp_unix_ns: plant::unix_ns(),
        sim_time_s,
    })
}

#[allow(clippy::too_many_arguments)]
fn planner_thread(
    cfg: Config,
    slot: Arc<PlanSlot>,
    link: SnapshotLink,
    params: Receiver<Config>,
    out: Sender<PlanInfo>,
    stop: Arc<AtomicBool>,
    stats: Arc<PlannerStats>,
    faults: Sender<String>,
    timing: TimingMode,
    lockstep: Option<Sender<f64>>,
) -> anyhow::Result<()> {
    let scene = Scene::build(&cfg.scene, cfg.planner.dt_s)?;
    // planner.workers = 0: every core, in realtime too. The 500 Hz plant thread needs ~3 %
    // of a core and preempts the rollout threads from SCHED_FIFO (plant.rt_priority); the
    // rollouts (this thread included) run at `planner.nice`. On 2 cores that doubled the
    // replan rate (docs/results.md).
    let workers = cfg.planner.effective_workers();
    crate::planner::set_thread_nice(cfg.planner.nice);
    let mut cur = cfg;
    let goal0 = crate::scene::goal_for(&cur.scene, cur.episode.scenario);
    let cost = Arc::new(Cost::for_scenario(
        &cur,
        scene.index.clone(),
        cur.episode.scenario,
        goal0,
    ));
    let pool = RolloutPool::new(&scene, &cur, workers, 512, cost)?;
    let mut planner: Option<SamplingPlanner> = None;
    let mut pool = Some(pool);
    let (mut last_t, mut last_scenario, mut last_goal) = (f64::INFINITY, usize::MAX, [f64::NAN; 3]);
    let mut task = Cost::for_scenario(&cur, scene.index.clone(), cur.episode.scenario, goal0);
    let mut scratch = crate::mujoco::Data::new(&scene.model)?;
    let mut seq = 0u64;
    let mut last_panics = 0usize;
    let mut modes = TaskModes::default();
    while !stop.load(Ordering::Relaxed) {
        let mut changed = false;
        while let Ok(c) = params.try_recv() {
            cur = c;
            changed = true;
        }
        let Some(snap) = link.latest(Duration::from_millis(100)) else {
            continue;
        };
        let p = planner.get_or_insert_with(|| {
            let plan = cur.planner.hold_plan(snap.time_s, &snap.filter);
            SamplingPlanner::new(
                &cur.planner,
                pool.take().expect("pool"),
                Bounds::for_scene(&cur.scene),
                &plan,
            )
        });
        if changed {
            p.set_config(&cur.planner);
            p.set_controller(&cur.controller);
        }
        let reset = snap.time_s < last_t || snap.scenario != last_scenario;
        snap.write_to(&mut scratch);
        scratch.kinematics();
        if reset {
            task = Cost::for_scenario(&cur, scene.index.clone(), snap.scenario, snap.goal);
            task.set_rest_from(&snap.qpos);
        }
        let switch = TaskModes::switch_phase(&mut task, &scratch);
        if reset || changed || switch || snap.goal != last_goal {
            task.set_config(&cur.cost);
            task.set_task(snap.scenario, snap.goal);
            p.set_cost(Arc::new(task.clone()));
        }
        if reset || (changed && p.plan().knots() != cur.planner.knots) {
            let plan = cur.planner.hold_plan(snap.time_s, &snap.filter);
            p.reset(&plan);
        }
        last_t = snap.time_s;
        last_scenario = snap.scenario;
        last_goal = snap.goal;
        p.set_state(&snap);
        modes.apply(&task, p, &scratch, &cur, reset);
        let t0 = Instant::now();
        let rep = p.optimize();
        if cur.fault.panic_worker {
            cur.fault.panic_worker = false;
            p.pool().inject_panic();
        }
        let panics = p.pool().panics();
        if panics > last_panics {
            let _ = faults.try_send(format!(
                "{} rollout(s) panicked (caught; the worker went on, the candidate scored as diverged)",
                panics - last_panics
            ));
            last_panics = panics;
        }
        if rep.diverged > 0 {
            tracing::debug!("{} rollouts diverged", rep.diverged);
        }
        // Fault injection: a stalled planner (sleeps in slices so shutdown stays prompt).
        let stall_until = Instant::now() + Duration::from_secs_f64(cur.fault.stall_s);
        while Instant::now() < stall_until && !stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(20).min(stall_until - Instant::now()));
        }
        let compute_s = match timing {
            // Modeled like `episode`/`bench`: the compute time of all the machine's cores.
            TimingMode::Modeled => {
                crate::agent::modeled_compute_s(&cur, p.rollouts(), cur.planner.effective_workers())
            }
            TimingMode::Measured | TimingMode::Realtime => t0.elapsed().as_secs_f64(),
        };
        seq += 1;
        slot.store(seq, snap.time_s, p.plan().clone());
        if let Some(tx) = &lockstep {
            if tx.send(compute_s).is_err() {
                break;
            }
        }
        stats.replans.fetch_add(1, Ordering::Relaxed);
        stats.steps.fetch_add(rep.steps, Ordering::Relaxed);
        if let Ok(mut l) = stats.latency.lock() {
            l.push(compute_s);
        }
        let _ = out.try_send(PlanInfo {
            seq,
            start_s: snap.time_s,
            plan: p.plan().clone(),
            best_cost: rep.best_cost,
            compute_s,
            rollouts: p.rollouts(),
        });
        link.recycle(snap);
    }
    Ok(())
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 * q).ceil() as usize).clamp(1, v.len()) - 1]
}

fn state_msg(
    s: &Snapshot,
    core_idx: &crate::scene::SceneIndex,
    seq: u64,
    uptime: f64,
    pads: &[[f64; 7]; 2],
) -> proto::State {
    let pose = |a: usize| proto::Pose {
        pos: s.qpos[a..a + 3].to_vec(),
        quat: s.qpos[a + 3..a + 7].to_vec(),
    };
    let mut q = Vec::with_capacity(14);
    let mut qd = Vec::with_capacity(14);
    for arm in &core_idx.arms {
        q.extend(arm.qpos.iter().map(|&i| s.qpos[i]));
        qd.extend(arm.dof.iter().map(|&i| s.qvel[i]));
    }
    proto::State {
        header: header(seq, s.time_s),
        tick: s.tick,
        q,
        qd,
        pads: pads
            .iter()
            .map(|p| proto::Pose {
                pos: p[..3].to_vec(),
                quat: p[3..].to_vec(),
            })
            .collect(),
        boxes: core_idx.box_qpos.iter().map(|&a| pose(a)).collect(),
        pallet: Some(pose(core_idx.pallet_qpos)),
        scenario: s.scenario as u32,
        episode_s: s.episode_s,
        outcome: s
            .outcome
            .map(|o| o.as_str().to_string())
            .unwrap_or_default(),
        plan_seq: s.plan_seq,
        plan_age_s: s.plan_age_s,
        last_cmd_id: s.last_cmd_id,
        last_cmd_applied_unix_ns: s.last_cmd_applied_unix_ns,
        goal: s.goal.to_vec(),
        wall_time_s: uptime,
    }
}

/// Pad poses (pos + quat) from a snapshot's qpos via forward kinematics on a scratch Data.
fn pad_poses(
    d: &mut crate::mujoco::Data,
    idx: &crate::scene::SceneIndex,
    s: &Snapshot,
) -> [[f64; 7]; 2] {
    d.qpos_mut().copy_from_slice(&s.qpos);
    d.kinematics();
    let mut out = [[0.0; 7]; 2];
    for a in 0..2 {
        let p = crate::sim::pad_pos(d, idx, a);
        let site = idx.arms[a].pad_site;
        let r = crate::pose::rot_from_xmat(&d.site_xmat()[9 * site..9 * site + 9]);
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&r);
        out[a] = [p.x, p.y, p.z, q.w, q.i, q.j, q.k];
    }
    out
}

async fn daemon(
    cfg: Config,
    timing: TimingMode,
    listen: Vec<String>,
    connect: Vec<String>,
    duration_s: Option<f64>,
) -> anyhow::Result<()> {
    let started = Instant::now();
    let keys = Keys::new(&cfg.zenoh.prefix);
    let zcfg = zenoh_config(&cfg, &listen, &connect)?;
    let session = zenoh::open(zcfg)
        .await
        .map_err(|e| anyhow!("opening the Zenoh session: {e}"))?;
    let json_out = cfg.zenoh.encoding == "json";
    let enc_out = if json_out {
        Encoding::APPLICATION_JSON
    } else {
        Encoding::APPLICATION_PROTOBUF
    };
    let zerr = |e: zenoh::Error| anyhow!("zenoh: {e}");

    // Plant thread.
    let core = PlantCore::new(&cfg, cfg.episode.scenario)?;
    let model = core.scene.model.clone();
    let index = core.scene.index.clone();
    let nbox = index.nbox();
    let slot = Arc::new(PlanSlot::new(hold_plan(&cfg, &core)));
    let (cmd_tx, cmd_rx) = crossbeam_channel::bounded::<Stamped>(1024);
    let (ev_tx, ev_rx) = crossbeam_channel::bounded::<PlantEvent>(4096);
    let mut tmpl = Snapshot::default();
    tmpl.fill(&core, 0);
    let planner_link = SnapshotLink::new(4, &tmpl);
    let state_link = SnapshotLink::new(4, &tmpl);
    let state_every = ((cfg.plant.rate_hz / cfg.zenoh.state_rate_hz).round() as u64).max(1);
    let (lock_tx, lock_rx) = match timing {
        TimingMode::Realtime => (None, None),
        _ => {
            let (tx, rx) = crossbeam_channel::bounded::<f64>(1);
            (Some(tx), Some(rx))
        }
    };
    let rt = plant::spawn_realtime(
        core,
        slot.clone(),
        cmd_rx,
        planner_link.clone(),
        Some(state_link.clone()),
        ev_tx,
        RealtimeOptions {
            period: Duration::from_secs_f64(1.0 / cfg.plant.rate_hz),
            spin: Duration::from_secs_f64(cfg.plant.spin_s),
            state_every,
            max_plan_age_s: cfg.plant.max_plan_age_s,
            max_ticks: None,
            auto_reset: cfg.episode.auto_reset,
            lockstep: lock_rx,
            timing: timing.as_str(),
            rt_priority: cfg.plant.rt_priority,
        },
    )?;

    // Planner thread.
    let (param_tx, param_rx) = crossbeam_channel::unbounded::<Config>();
    let (plan_tx, plan_rx) = crossbeam_channel::bounded::<PlanInfo>(64);
    let pstop = Arc::new(AtomicBool::new(false));
    let pstats = Arc::new(PlannerStats::default());
    let (fault_tx, fault_rx) = crossbeam_channel::bounded::<String>(256);
    let planner = {
        let (cfg, slot, link, stop, stats, faults) = (
            cfg.clone(),
            slot.clone(),
            planner_link.clone(),
            pstop.clone(),
            pstats.clone(),
            fault_tx,
        );
        std::thread::Builder::new()
            .name("planner".into())
            .spawn(move || {
                if let Err(e) = planner_thread(
                    cfg, slot, link, param_rx, plan_tx, stop, stats, faults, timing, lock_tx,
                ) {
                    tracing::error!("planner thread failed: {e:#}");
                }
            })?
    };

    // Zenoh declarations.
    let publisher = |key: &str| {
        session
            .declare_publisher(key.to_string())
            .encoding(enc_out.clone())
    };
    let pub_state = publisher(&keys.state).await.map_err(zerr)?;
    let pub_plan = publisher(&keys.plan).await.map_err(zerr)?;
    let pub_metrics = publisher(&keys.metrics).await.map_err(zerr)?;
    let pub_episode = publisher(&keys.episode).await.map_err(zerr)?;
    let pub_errors = publisher(&keys.errors).await.map_err(zerr)?;
    let sub_goal = session
        .declare_subscriber(keys.goal.clone())
        .await
        .map_err(zerr)?;
    let sub_perturb = session
        .declare_subscriber(keys.perturb.clone())
        .await
        .map_err(zerr)?;
    let sub_reset = session
        .declare_subscriber(keys.reset.clone())
        .await
        .map_err(zerr)?;
    let q_params = session
        .declare_queryable(keys.params.clone())
        .await
        .map_err(zerr)?;
    let q_status = session
        .declare_queryable(keys.status.clone())
        .await
        .map_err(zerr)?;
    let token = session
        .liveliness()
        .declare_token(keys.alive.clone())
        .await
        .map_err(zerr)?;
    tracing::info!(prefix = %cfg.zenoh.prefix, listen = ?listen, "singulate daemon up: plant {} Hz, planner {} N={}", cfg.plant.rate_hz, cfg.planner.kind.as_str(), cfg.planner.rollouts);

    let mut live = cfg.clone();
    let mut scratch = crate::mujoco::Data::new(&model)?;
    let mut state_tick =
        tokio::time::interval(Duration::from_secs_f64(1.0 / cfg.zenoh.state_rate_hz));
    state_tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut metrics_tick = tokio::time::interval(Duration::from_secs(1));
    let deadline = duration_s.map(|d| tokio::time::Instant::now() + Duration::from_secs_f64(d));
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        .context("SIGTERM handler")?;
    let (mut seq_state, mut seq_err, mut seq_misc) = (0u64, 0u64, 0u64);
    let (mut n_cmds, mut n_errors, mut n_episodes) = (0u64, 0u64, 0u64);
    let mut next_id: u64 = 1 << 48;
    let mut last_replans = (Instant::now(), 0u64, 0u64);
    let mut scenario = cfg.episode.scenario;

    macro_rules! report_error {
        ($key:expr, $reason:expr, $id:expr) => {{
            n_errors += 1;
            seq_err += 1;
            let reason: String = $reason;
            tracing::warn!(key = %$key, "rejected: {reason}");
            let m = proto::Error { header: header(seq_err, 0.0), key: $key.to_string(), reason, cmd_id: $id };
            let _ = pub_errors.put(codec::encode(&m, json_out)).await;
        }};
    }

    // One path for every command: count it, give it an id if it has none, queue it to the
    // plant thread (applied between physics steps), and say so if the queue is full.
    macro_rules! enqueue {
        ($key:expr, $id:expr, $cmd:expr) => {{
            n_cmds += 1;
            let id = if $id == 0 {
                next_id += 1;
                next_id
            } else {
                $id
            };
            if cmd_tx
                .try_send(Stamped {
                    id,
                    cmd: $cmd,
                    received: Instant::now(),
                })
                .is_err()
            {
                report_error!(
                    $key,
                    "command queue full (the plant is behind): command dropped".to_string(),
                    id
                );
            }
        }};
    }

    loop {
        tokio::select! {
            _ = tokio::signal::ctrl_c() => { tracing::info!("SIGINT: shutting down"); break; }
            _ = term.recv() => { tracing::info!("SIGTERM: shutting down"); break; }
            _ = async { match deadline { Some(d) => tokio::time::sleep_until(d).await, None => std::future::pending().await } } => {
                tracing::info!("--duration-s reached: shutting down"); break;
            }
            _ = state_tick.tick() => {
                if let Some(s) = state_link.latest(Duration::ZERO) {
                    scenario = s.scenario;
                    seq_state += 1;
                    let pads = pad_poses(&mut scratch, &index, &s);
                    let m = state_msg(&s, &index, seq_state, started.elapsed().as_secs_f64(), &pads);
                    state_link.recycle(s);
                    let _ = pub_state.put(codec::encode(&m, json_out)).await;
                }
                while let Ok(p) = plan_rx.try_recv() {
                    let m = proto::Plan {
                        header: header(p.seq, p.start_s), seq: p.seq, start_time_s: p.start_s,
                        knot_times: p.plan.times.clone(), knot_values: p.plan.values.clone(),
                        interpolation: format!("{:?}", p.plan.interp).to_lowercase(),
                        best_cost: p.best_cost, compute_s: p.compute_s, rollouts: p.rollouts as u32,
                    };
                    let _ = pub_plan.put(codec::encode(&m, json_out)).await;
                }
                while let Ok(f) = fault_rx.try_recv() {
                    report_error!("planner", f, 0);
                }
                while let Ok(e) = ev_rx.try_recv() {
                    match e {
                        PlantEvent::EpisodeEnd(r) => {
                            n_episodes += 1;
                            seq_misc += 1;
                            tracing::info!(scenario = r.scenario, outcome = r.outcome.as_str(), held_s = r.held_s, "episode ended");
                            let m = proto::Episode { header: header(seq_misc, 0.0), json: serde_json::to_string(&r).unwrap_or_default(), success: r.success, outcome: r.outcome.as_str().into(), scenario: r.scenario as u32 };
                            let _ = pub_episode.put(codec::encode(&m, json_out)).await;
                        }
                        PlantEvent::Fault(f) => report_error!("plant", f, 0),
                        PlantEvent::Applied { .. } => {}
                    }
                }
            }
            _ = metrics_tick.tick() => {
                let now = Instant::now();
                let replans = pstats.replans.load(Ordering::Relaxed);
                let steps = pstats.steps.load(Ordering::Relaxed);
                let dt = (now - last_replans.0).as_secs_f64().max(1e-9);
                let mut lat = std::mem::take(&mut *pstats.latency.lock().unwrap_or_else(|e| e.into_inner()));
                let st = &rt.stats;
                seq_misc += 1;
                let m = proto::Metrics {
                    header: header(seq_misc, 0.0),
                    replan_hz: (replans - last_replans.1) as f64 / dt,
                    planner_latency_p50_s: quantile(&mut lat, 0.5),
                    planner_latency_p99_s: quantile(&mut lat, 0.99),
                    tick_lateness_p50_s: st.late_p50_ns.load(Ordering::Relaxed) as f64 * 1e-9,
                    tick_lateness_p99_s: st.late_p99_ns.load(Ordering::Relaxed) as f64 * 1e-9,
                    tick_lateness_max_s: st.late_max_ns.load(Ordering::Relaxed) as f64 * 1e-9,
                    missed_ticks: st.missed.load(Ordering::Relaxed),
                    rollouts_per_s: (steps - last_replans.2) as f64 / dt,
                    faults: st.faults.load(Ordering::Relaxed),
                };
                last_replans = (now, replans, steps);
                let _ = pub_metrics.put(codec::encode(&m, json_out)).await;
            }
            r = sub_goal.recv_async() => if let Ok(s) = r {
                let json = *s.encoding() == Encoding::APPLICATION_JSON;
                match codec::decode::<proto::Goal>(&s.payload().to_bytes(), json).and_then(|m| codec::goal(&m).map(|c| (m.id, c))) {
                    Ok((id, c)) => enqueue!(keys.goal, id, c),
                    Err(e) => report_error!(keys.goal, e, 0),
                }
            },
            r = sub_perturb.recv_async() => if let Ok(s) = r {
                let json = *s.encoding() == Encoding::APPLICATION_JSON;
                match codec::decode::<proto::Perturb>(&s.payload().to_bytes(), json).and_then(|m| codec::perturb(&m, &model, &index).map(|c| (m.id, c))) {
                    Ok((id, c)) => enqueue!(keys.perturb, id, c),
                    Err(e) => report_error!(keys.perturb, e, 0),
                }
            },
            r = sub_reset.recv_async() => if let Ok(s) = r {
                let json = *s.encoding() == Encoding::APPLICATION_JSON;
                match codec::decode::<proto::Reset>(&s.payload().to_bytes(), json).and_then(|m| codec::reset(&m, nbox, scenario).map(|c| (m.id, m.seed, c))) {
                    Ok((id, seed, c)) => {
                        if let Some(seed) = seed { live.planner.seed = seed; let _ = param_tx.send(live.clone()); }
                        enqueue!(keys.reset, id, c);
                    }
                    Err(e) => report_error!(keys.reset, e, 0),
                }
            },
            r = q_params.recv_async() => if let Ok(q) = r {
                let json = q.encoding().is_some_and(|e| *e == Encoding::APPLICATION_JSON);
                let req = match q.payload() { Some(p) => codec::decode::<proto::ParamsRequest>(&p.to_bytes(), json), None => Ok(proto::ParamsRequest::default()) };
                let reply = match req {
                    Err(e) => proto::ParamsReply { ok: false, reason: e, values_toml: String::new() },
                    Ok(req) if req.set.is_empty() => match live.get(&req.key) {
                        Some(v) => proto::ParamsReply { ok: true, reason: String::new(), values_toml: if req.key.is_empty() { toml::to_string(&live).unwrap_or_default() } else { format!("{} = {}", req.key, v) } },
                        None => proto::ParamsReply { ok: false, reason: format!("unknown key `{}`", req.key), values_toml: String::new() },
                    },
                    Ok(req) => {
                        let mut next = live.clone();
                        let mut err = None;
                        if req.set.len() > 256 { err = Some(format!("{} assignments: at most 256 per request", req.set.len())); }
                        for a in req.set.iter().take(256) {
                            if err.is_some() { break; }
                            let Some((k, v)) = a.split_once('=') else { err = Some(format!("`{a}`: expected KEY=VALUE")); break; };
                            let k = k.trim();
                            if let Err(e) = codec::live_settable(k) { err = Some(e); break; }
                            match next.with(k, crate::config::parse_value(v)) { Ok(c) => next = c, Err(e) => err = Some(e.to_string()) }
                        }
                        if err.is_none() && next.planner.rollouts > 512 { err = Some("planner.rollouts above the pool capacity (512) needs a restart".into()); }
                        match err {
                            Some(e) => proto::ParamsReply { ok: false, reason: e, values_toml: String::new() },
                            None => {
                                if next.controller != live.controller { let _ = cmd_tx.try_send(Stamped { id: 0, cmd: Command::Controller(next.controller.clone()), received: Instant::now() }); }
                                if next.fault.diverge {
                                    // One-shot: the plant corrupts its state before its next step.
                                    next.fault.diverge = false;
                                    let _ = cmd_tx.try_send(Stamped { id: 0, cmd: Command::InjectDivergence, received: Instant::now() });
                                }
                                live = next.clone();
                                // panic_worker is one-shot too: the planner thread clears its copy.
                                live.fault.panic_worker = false;
                                let _ = param_tx.send(next);
                                tracing::info!("params set: {:?}", req.set);
                                proto::ParamsReply { ok: true, reason: String::new(), values_toml: req.set.join("\n") }
                            }
                        }
                    }
                };
                if !reply.ok { n_errors += 1; }
                let _ = q.reply(q.key_expr().clone(), codec::encode(&reply, json)).encoding(if json { Encoding::APPLICATION_JSON } else { Encoding::APPLICATION_PROTOBUF }).await;
            },
            r = q_status.recv_async() => if let Ok(q) = r {
                let json = q.encoding().is_some_and(|e| *e == Encoding::APPLICATION_JSON) || json_out;
                let m = proto::Status {
                    version: env!("CARGO_PKG_VERSION").into(), uptime_s: started.elapsed().as_secs_f64(), timing: timing.as_str().into(),
                    planner: live.planner.kind.as_str().into(), scenario: scenario as u32, episodes: n_episodes,
                    replans: pstats.replans.load(Ordering::Relaxed), commands: n_cmds, errors: n_errors, rollouts: live.planner.rollouts as u32,
                };
                let _ = q.reply(q.key_expr().clone(), codec::encode(&m, json)).encoding(if json { Encoding::APPLICATION_JSON } else { Encoding::APPLICATION_PROTOBUF }).await;
            },
        }
    }

    // Shutdown: stop threads, join, drop the token, close the session.
    pstop.store(true, Ordering::Relaxed);
    rt.stop.store(true, Ordering::Relaxed);
    let _ = planner.join();
    let _ = rt.handle.join();
    let _ = token.undeclare().await;
    session.close().await.map_err(zerr)?;
    tracing::info!(
        "daemon stopped after {:.1} s",
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
