//! A plant apart from the planner's model: `[plant.model]` changes the plant only,
//! `[mismatch]` draws per-episode scales from the seed, `[estimate]` delays and blurs what
//! the planner sees; the rows record all three.

use singulate::config::{Config, TimingMode};
use singulate::eval::lockstep::Agent;
use singulate::sim::estimate::Estimator;
use singulate::sim::plant::plant_scene;
use singulate::sim::{PlantCore, Snapshot};

fn cfg(sets: &[&str]) -> Config {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Config::load(None, &sets).unwrap()
}

#[test]
fn the_plant_model_changes_the_plant_and_not_the_rollouts() {
    let c = cfg(&["plant.model.box_mass_kg=1.5", "episode.duration_s=0.5"]);
    let agent = Agent::new(&c, 0).unwrap();
    let plant = &agent.core.scene;
    let rollouts = &agent.plan_scene;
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
    let mut e = Estimator::new(&cfg(&["estimate.delay_s=0.25"]), &idx).unwrap();
    let mut snap = Snapshot::default();
    snap.fill(&core, 0);
    let mut seen = Vec::new();
    for k in 0..=10 {
        snap.time_s = 0.1 * k as f64;
        seen.push(e.observe(&snap).time_s);
    }
    // At t = 1.0 the newest state at least 0.25 s old is the one of t = 0.7.
    assert!((seen[10] - 0.7).abs() < 1e-9, "{seen:?}");
    assert_eq!(seen[0], 0.0);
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
