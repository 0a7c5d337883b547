//! A plant apart from the planner's model: `[plant.model]` changes the plant only,
//! `[mismatch]` draws per-episode scales from the seed, `[estimate]` delays and blurs what
//! the planner sees; the rows record all three.

use singulate::config::{Config, TimingMode};
use singulate::eval::lockstep::Agent;
use singulate::sim::estimate::{DelayLine, Estimator};
use singulate::sim::plant::plant_scene;
use singulate::sim::record::{EpisodeObserver, Iteration};
use singulate::sim::{PlantCore, Snapshot};
use std::sync::{Arc, Mutex};

fn cfg(sets: &[&str]) -> Config {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Config::load(None, &sets).unwrap()
}

#[test]
fn the_plant_model_changes_the_plant_and_not_the_rollouts() {
    let c = cfg(&["plant.model.box_mass_kg=1.5", "episode.duration_s=0.5"]);
    let agent = Agent::new(&c, 0).unwrap();
    let plant = &agent.core.scene;
    let rollouts = agent.plan_scene();
    let b = plant.index.box_body[0];
    assert!((plant.model.body_mass(b) - 1.5).abs() < 1e-9);
    assert!(
        (rollouts.model.body_mass(rollouts.index.box_body[0]) - c.scene.box_mass_kg).abs() < 1e-9
    );
    let bad = Config::load(None, &["plant.model.box_mass_kg=-1".into()]).unwrap_err();
    assert!(bad.to_string().contains("plant.model.box_mass_kg"), "{bad}");
}

#[test]
fn mismatch_scales_are_drawn_from_the_seed_within_their_ranges() {
    let draw = |seed: u64| {
        let seed = format!("planner.seed={seed}");
        plant_scene(&cfg(&[
            "mismatch.mass_scale=[0.5, 2.0]",
            "mismatch.friction_scale=[0.8, 1.2]",
            &seed,
        ]))
        .1
    };
    let a = draw(1);
    assert_eq!(a, draw(1), "the same seed, the same plant");
    assert_ne!(a, draw(2));
    for s in 0..50 {
        let [m, f] = draw(s);
        assert!(
            (0.5..=2.0).contains(&m) && (0.8..=1.2).contains(&f),
            "{m} {f}"
        );
    }
    let (off, scales) = plant_scene(&Config::default());
    assert_eq!(scales, [1.0, 1.0]);
    assert_eq!(off, Config::default().scene, "[1, 1] changes nothing");
    // The row records the draw.
    let c = cfg(&["mismatch.mass_scale=[2.0, 2.0]", "episode.duration_s=0.3"]);
    let mut agent = Agent::new(&c, 0).unwrap();
    agent.reset(0, 3).unwrap();
    let r = agent.run_episode(TimingMode::Modeled, |_, _| {});
    assert_eq!(r.mismatch, [2.0, 1.0]);
}

#[test]
fn the_estimate_is_delayed_and_noisy_as_configured() {
    let core = PlantCore::new(&Config::default(), 0).unwrap();
    let idx = core.scene.index.clone();
    assert!(
        Estimator::new(&Config::default(), &idx).is_none(),
        "exact by default"
    );
    assert!(DelayLine::new(&Config::default()).is_none());
    let mut d = DelayLine::new(&cfg(&["estimate.delay_s=0.25"])).unwrap();
    assert!(d.delayed().is_none());
    let mut snap = Snapshot::default();
    snap.fill(&core, 0);
    let mut seen = Vec::new();
    for k in 0..=10 {
        snap.time_s = 0.1 * k as f64;
        d.push_snapshot(&snap);
        seen.push(d.delayed().unwrap().time_s);
    }
    // At t = 1.0 the newest state at least 0.25 s old is the one of t = 0.7.
    assert!((seen[10] - 0.7).abs() < 1e-9, "{seen:?}");
    assert_eq!(seen[0], 0.0);
    // Time going back (an episode reset) forgets the past.
    snap.time_s = 0.05;
    d.push_snapshot(&snap);
    assert_eq!(d.delayed().unwrap().time_s, 0.05);
    let sigma = 0.01;
    let mut e = Estimator::new(&cfg(&["estimate.pose_noise_m=0.01"]), &idx).unwrap();
    let a = idx.box_qpos[0];
    let (mut sum, mut sq, n) = (0.0, 0.0, 2000);
    for _ in 0..n {
        let d = e.observe(&snap).qpos[a] - snap.qpos[a];
        sum += d;
        sq += d * d;
    }
    let (mean, sd) = (sum / n as f64, (sq / n as f64).sqrt());
    assert!(
        mean.abs() < 0.1 * sigma && (sd - sigma).abs() < 0.1 * sigma,
        "{mean} {sd}"
    );
}

/// `estimate.rate_hz`: between frames the planner sees the last frame's box poses.
#[test]
fn box_poses_are_measured_at_the_configured_rate() {
    let core = PlantCore::new(&Config::default(), 0).unwrap();
    let idx = core.scene.index.clone();
    let mut e = Estimator::new(
        &cfg(&["estimate.rate_hz=10", "estimate.pose_noise_m=0.01"]),
        &idx,
    )
    .unwrap();
    let a = idx.box_qpos[0];
    let mut snap = Snapshot::default();
    snap.fill(&core, 0);
    let mut seen = Vec::new();
    for k in 0..=7 {
        snap.time_s = 0.06 * k as f64;
        seen.push(e.observe(&snap).qpos[a]);
    }
    // Observed every 60 ms, frames every 100 ms: t = 0 and 0.06 fall in frame 0, 0.12 and
    // 0.18 in frame 1, 0.24 in frame 2, 0.30 and 0.36 in frame 3, 0.42 in frame 4.
    assert_eq!(seen[0], seen[1]);
    assert_eq!(seen[2], seen[3]);
    assert_eq!(seen[5], seen[6]);
    for (x, y) in [(1, 2), (3, 4), (4, 5), (6, 7)] {
        assert_ne!(seen[x], seen[y], "{x} {y}: {seen:?}");
    }
    // An episode reset (time going back) inside the held frame's interval measures anew.
    snap.time_s = 0.45;
    let before = e.observe(&snap).qpos[a];
    snap.time_s = 0.41;
    assert_ne!(e.observe(&snap).qpos[a], before);
    // A frame holds the pose it measured, not the one the box has moved to.
    snap.time_s = 0.62;
    let first = e.observe(&snap).qpos[a];
    snap.qpos[a] += 0.1;
    snap.time_s = 0.66;
    assert_eq!(e.observe(&snap).qpos[a], first);
    let bad = Config::load(None, &["estimate.rate_hz=-1".into()]).unwrap_err();
    assert!(bad.to_string().contains("estimate.rate_hz"), "{bad}");
}

/// Records, at every replan, how old the state the planner planned from was.
struct Ages {
    now: f64,
    ages: Arc<Mutex<Vec<f64>>>,
}

impl EpisodeObserver for Ages {
    fn tick(&mut self, _: u64, _: u64, data: &singulate::mujoco::Data) {
        self.now = data.time();
    }
    fn iteration(&mut self, it: &Iteration<'_>) {
        self.ages.lock().unwrap().push(self.now - it.input.time_s);
    }
    fn finish(&mut self, _: &singulate::sim::episode::EpisodeResult) {}
}

/// The planner sees the state exactly `estimate.delay_s` late, at the plant's 2 ms
/// resolution, whatever its replan period (21.8 Hz here, 46 ms: a delay over the replans'
/// states alone would be 46 ms).
#[test]
fn a_lockstep_planner_sees_the_state_exactly_the_delay_late() {
    let ages = |sets: &[&str]| {
        let mut sets = sets.to_vec();
        // A replan takes 46 ms of modeled time, longer than the 20 ms delay.
        sets.extend([
            "episode.duration_s=0.5",
            "planner.rollouts=13",
            "timing.steps_per_s=9000",
        ]);
        let mut agent = Agent::new(&cfg(&sets), 0).unwrap();
        agent.reset(0, 1).unwrap();
        let out = Arc::new(Mutex::new(Vec::new()));
        agent.observer = Some(Box::new(Ages {
            now: 0.0,
            ages: out.clone(),
        }));
        agent.run_episode(TimingMode::Modeled, |_, _| {});
        let v = out.lock().unwrap().clone();
        v
    };
    let late = ages(&["estimate.delay_s=0.02"]);
    assert!(late.len() > 5, "{late:?}");
    // The first replan, at t = 0, has no older state to see.
    assert_eq!(late[0], 0.0);
    for a in &late[1..] {
        assert!((a - 0.02).abs() < 1e-6, "{late:?}");
    }
    let exact = ages(&[]);
    assert!(exact.iter().all(|a| a.abs() < 1e-9), "{exact:?}");
}

/// A lock-step episode plans from the estimate and runs (and records its settings).
#[test]
fn an_episode_plans_from_a_delayed_noisy_estimate() {
    let c = cfg(&[
        "estimate.pose_noise_m=0.005",
        "estimate.pose_noise_rad=0.02",
        "estimate.delay_s=0.05",
        "episode.duration_s=0.6",
    ]);
    let mut agent = Agent::new(&c, 2).unwrap();
    agent.reset(2, 11).unwrap();
    let r = agent.run_episode(TimingMode::Modeled, |_, _| {});
    assert!(r.replans > 2, "{r:?}");
    assert_eq!(r.estimate, [0.005, 0.02, 0.05]);
}

#[test]
fn robust_aggregation_on_hand_built_costs() {
    use singulate::config::Risk;
    use singulate::mpc::pool::aggregate;
    let a = |r: Risk, alpha: f64| aggregate(r, alpha, &mut [1.0, 5.0, 3.0, 9.0]);
    assert_eq!(a(Risk::Mean, 0.5), 4.5);
    assert_eq!(a(Risk::Worst, 0.5), 9.0);
    assert_eq!(a(Risk::Cvar, 0.5), 7.0, "the mean of the worst two");
    assert_eq!(a(Risk::Cvar, 0.25), 9.0, "the worst one");
    assert_eq!(a(Risk::Cvar, 0.3), 7.0, "ceil(0.3 x 4) = 2");
    assert_eq!(a(Risk::Cvar, 1.0), 4.5, "alpha 1 is the mean");
    assert_eq!(aggregate(Risk::Cvar, 0.5, &mut [2.0]), 2.0);
}

#[test]
fn the_variant_bank_is_seeded_and_within_its_ranges() {
    use singulate::mpc::pool::variant_bank;
    let c = cfg(&[
        "planner.robust.variants=3",
        "planner.robust.bank=4",
        "planner.robust.mass_scale=[0.5, 2.0]",
        "planner.robust.friction_scale=[0.7, 1.3]",
        "planner.robust.size_scale=[0.9, 1.0]",
    ]);
    let b = variant_bank(&c.planner.robust, 1);
    assert_eq!(b.len(), 4 * 2);
    assert_eq!(b, variant_bank(&c.planner.robust, 1));
    assert_ne!(b, variant_bank(&c.planner.robust, 2));
    for [m, f, s] in &b {
        assert!((0.5..=2.0).contains(m) && (0.7..=1.3).contains(f) && (0.9..=1.0).contains(s));
    }
    assert!(
        variant_bank(&cfg(&[]).planner.robust, 1).is_empty(),
        "off by default"
    );
    for (set, key) in [
        ("planner.robust.alpha=0", "planner.robust.alpha"),
        (
            "planner.robust.size_scale=[1.0, 1.2]",
            "planner.robust.size_scale[1]",
        ),
        (
            "planner.robust.mass_scale=[2.0, 1.0]",
            "planner.robust.mass_scale[1]",
        ),
        ("planner.robust.variants=40", "planner.robust.variants"),
        ("planner.robust.risk=\"median\"", "risk"),
    ] {
        let e = Config::load(None, &[set.into()]).unwrap_err().to_string();
        assert!(e.contains(key), "{set}: {e}");
    }
}

/// A box sliding outward on the pallet: its friction and mass change where it stops, so the
/// variants' costs differ.
fn sliding_state(c: &Config) -> (PlantCore, Snapshot) {
    let core = PlantCore::new(c, 0).unwrap();
    let mut st = Snapshot::default();
    st.fill(&core, 0);
    let idx = &core.scene.index;
    let m = &core.scene.model;
    let j = m.body_jntadr(idx.box_body[0]).unwrap();
    let dof = m.jnt_dofadr(j);
    st.qvel[dof + 1] = 0.6;
    (core, st)
}

#[test]
fn a_robust_candidate_costs_the_aggregate_of_its_variants_rolled_out_alone() {
    use singulate::cell::scene::{goal_for, Scene};
    use singulate::mpc::RolloutPool;
    use singulate::task::{singulation::SingulationTask, Task};
    let c = cfg(&[
        "planner.robust.variants=3",
        "planner.robust.risk=\"worst\"",
        "planner.robust.friction_scale=[0.3, 1.5]",
        "planner.robust.mass_scale=[0.5, 2.0]",
    ]);
    let (core, st) = sliding_state(&c);
    let scene = Scene::build(&c.scene, c.planner.dt_s).unwrap();
    let task = SingulationTask::new(&c, scene.index.clone(), 0, goal_for(&c.scene, 0));
    let plan = singulate::eval::lockstep::hold_current_plan(&c, &core);
    let mut pool = RolloutPool::new(&scene, &c, 2, 4, task.cost()).unwrap();
    assert_eq!((pool.capacity(), pool.variants()), (4, 3));
    let scales = pool.choose_variants(5);
    assert_eq!(scales.len(), 3);
    assert_eq!(scales[0], [1.0; 3], "the nominal model is always a variant");
    assert_eq!(scales, pool.choose_variants(5), "seeded by the iteration");
    let mut robust = [0.0; 2];
    pool.evaluate(
        &st,
        2,
        |cs| cs.iter_mut().for_each(|p| p.assign(&plan)),
        None,
        None,
        &mut robust,
    );
    // Each variant on its own, robust sampling off.
    let mut off = c.clone();
    off.planner.robust.variants = 0;
    let alone: Vec<f64> = scales
        .iter()
        .map(|[m, f, s]| {
            let mut sc = c.scene.clone();
            (sc.box_mass_kg, sc.box_friction, sc.box_size_m) =
                (sc.box_mass_kg * m, sc.box_friction * f, sc.box_size_m * s);
            let v = Scene::build(&sc, c.planner.dt_s).unwrap();
            let mut p = RolloutPool::new(&v, &off, 1, 2, task.cost()).unwrap();
            let mut out = [0.0; 1];
            p.evaluate(&st, 1, |cs| cs[0].assign(&plan), None, None, &mut out);
            out[0]
        })
        .collect();
    let worst = alone.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(robust, [worst, worst], "variants {scales:?} cost {alone:?}");
    assert!(
        alone.iter().any(|a| *a != alone[0]),
        "the variants must differ: {alone:?}"
    );
    // Modeled timing counts every variant's rollouts.
    let ml = singulate::eval::lockstep::modeled_compute_s;
    assert_eq!(ml(&c, 13), ml(&off, 39));
}

#[test]
fn a_robust_episode_runs_and_its_row_says_so() {
    let c = cfg(&[
        "planner.robust.variants=2",
        "planner.robust.risk=\"cvar\"",
        "planner.rollouts=8",
        "episode.duration_s=0.3",
    ]);
    let r =
        singulate::eval::lockstep::run_episode(&c, 1, 7, TimingMode::Modeled, |_, _| {}).unwrap();
    assert_eq!((r.robust_variants, r.robust_risk.as_str()), (2, "cvar0.5"));
    assert!(r.replans > 0);
    let plain_cfg = cfg(&["planner.rollouts=8", "episode.duration_s=0.3"]);
    let plain =
        singulate::eval::lockstep::run_episode(&plain_cfg, 1, 7, TimingMode::Modeled, |_, _| {})
            .unwrap();
    assert_eq!((plain.robust_variants, plain.robust_risk.as_str()), (0, ""));
    assert!(
        r.replans < plain.replans,
        "two variants make each replan slower in modeled time"
    );
}

/// Robust sampling over variants equal to the nominal model, on a modeled machine as much
/// faster as it has variants, is the nominal planner: the mean of identical costs is the
/// cost, and the replans fall at the same times. The episode's plant ends bit for bit where
/// the nominal one does.
#[test]
fn identical_variants_at_matched_compute_reproduce_the_nominal_episode() {
    let base = ["planner.rollouts=8", "episode.duration_s=1.0"];
    let steps = Config::default().timing.steps_per_s;
    let run = |c: &Config| {
        let mut agent = Agent::new(c, 2).unwrap();
        agent.reset(2, 11).unwrap();
        let r = agent.run_episode(TimingMode::Modeled, |_, _| {});
        (r, agent.core.data.qpos().to_vec())
    };
    let (nominal, q_nominal) = run(&cfg(&base));
    let twice = format!("timing.steps_per_s={}", 2.0 * steps);
    let mut sets = base.to_vec();
    sets.extend([
        "planner.robust.variants=2",
        "planner.robust.mass_scale=[1.0,1.0]",
        "planner.robust.friction_scale=[1.0,1.0]",
        twice.as_str(),
    ]);
    let (robust, q_robust) = run(&cfg(&sets));
    assert_eq!(robust.robust_variants, 2);
    assert_eq!(robust.replans, nominal.replans);
    assert_eq!(
        q_robust, q_nominal,
        "the plant diverged from the nominal episode"
    );
    // With real variants the plans differ (the aggregate is not the nominal cost).
    let mut sets = base.to_vec();
    sets.extend(["planner.robust.variants=2", twice.as_str()]);
    let (_, q_varied) = run(&cfg(&sets));
    assert_ne!(q_varied, q_nominal);
}

/// The daemon's plant thread hands its planner the state `estimate.delay_s` late too: in
/// lock-step, at each plan boundary, the snapshot it publishes is 20 ms older than the plant.
#[test]
fn the_plant_thread_publishes_the_delayed_state() {
    use singulate::plan::{Interpolation, Plan};
    use singulate::sim::{spawn_realtime, PlanSlot, RealtimeOptions, SnapshotLink};
    use std::time::Duration;
    let c = cfg(&["estimate.delay_s=0.02"]);
    let core = PlantCore::new(&c, 0).unwrap();
    let mut tmpl = Snapshot::default();
    tmpl.fill(&core, 0);
    let hold = Plan::constant(0.0, 1.0, 2, Interpolation::Zero, &tmpl.filter);
    let slot = Arc::new(PlanSlot::new(hold));
    let (_cmd_tx, cmd_rx) = crossbeam_channel::bounded(4);
    let (ev_tx, _ev_rx) = crossbeam_channel::bounded(64);
    let (step_tx, step_rx) = crossbeam_channel::bounded(1);
    let link = SnapshotLink::new(4, &tmpl);
    let rt = spawn_realtime(
        core,
        slot,
        cmd_rx,
        link.clone(),
        None,
        ev_tx,
        RealtimeOptions {
            period: Duration::from_millis(2),
            spin: Duration::ZERO,
            state_every: 1000,
            max_plan_age_s: f64::INFINITY,
            max_ticks: Some(200),
            auto_reset: false,
            lockstep: Some(step_rx),
            timing: "modeled",
            rt_priority: 0,
            record: None,
        },
    )
    .unwrap();
    let mut times = Vec::new();
    for _ in 0..4 {
        let s = link.latest(Duration::from_secs(10)).expect("a snapshot");
        times.push(s.time_s);
        link.recycle(s);
        step_tx.send(0.05).unwrap();
    }
    rt.stop.store(true, std::sync::atomic::Ordering::Relaxed);
    drop(step_tx);
    let _ = rt.handle.join();
    // Boundaries at 0, 50, 100, 150 ms; the planner sees 0 (nothing older), 30, 80, 130 ms.
    assert_eq!(times[0], 0.0);
    for (k, t) in times.iter().enumerate().skip(1) {
        assert!((t - (0.05 * k as f64 - 0.02)).abs() < 1e-6, "{times:?}");
    }
}
