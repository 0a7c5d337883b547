//! `[adapt]`: the focus box weighed online from the arms' joint torques, and the rollouts'
//! model following the estimate. Off, nothing changes; on, planning is unchanged until the
//! box is first weighed confidently; a heavy box is weighed and the rollouts roll out on it.

use singulate::config::{Config, TimingMode};
use singulate::eval::lockstep::Agent;
use singulate::sim::episode::EpisodeResult;

fn cfg(sets: &[&str]) -> Config {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Config::load(None, &sets).unwrap()
}

fn episode(c: &Config, scenario: usize) -> (EpisodeResult, Agent) {
    let mut a = Agent::new(c, scenario).unwrap();
    let r = a.run_episode(TimingMode::Modeled, |_, _| {});
    (r, a)
}

#[test]
fn the_section_is_off_by_default_checked_and_out_of_the_hash_at_its_defaults() {
    let d = Config::default();
    assert!(!d.adapt.enabled);
    // Any other setting names itself in the hash (a row says how its box was weighed).
    assert_ne!(cfg(&["adapt.noise_kg=2.0"]).hash_hex(), d.hash_hex());
    assert_ne!(cfg(&["adapt.enabled=true"]).hash_hex(), d.hash_hex());
    for bad in [
        "adapt.noise_kg=0",
        "adapt.prior_sigma_frac=nan",
        "adapt.max_speed_m_s=-1",
    ] {
        let key = bad.split('=').next().unwrap();
        let e = Config::load(None, &[bad.into()]).unwrap_err();
        assert!(e.to_string().contains(key), "{bad}: {e}");
    }
    let e = Config::load(None, &["adapt.enable=true".into()]).unwrap_err();
    assert!(e.to_string().contains("adapt.enable"), "{e}");
}

/// Before the box is lifted nothing is weighed, and planning is the estimator-less planning
/// bit for bit; the row says no weighing was taken.
#[test]
fn before_the_first_weighing_planning_is_unchanged() {
    let off = cfg(&["episode.duration_s=1.5"]);
    let on = cfg(&["episode.duration_s=1.5", "adapt.enabled=true"]);
    let (a, _) = episode(&off, 0);
    let (b, _) = episode(&on, 0);
    assert_eq!(
        (a.outcome, a.replans, a.max_lift_m, a.min_goal_dist_m),
        (b.outcome, b.replans, b.max_lift_m, b.min_goal_dist_m)
    );
    assert!(a.adapt.is_none());
    let m = b.adapt.expect("adapt figures in the row");
    assert_eq!(m.weighings, 0);
    assert_eq!((m.mass_kg, m.model_kg), (0.75, 0.75));
}

/// A box 1.6 times the model's: once lifted it is weighed again and again, the estimate's
/// spread shrinks well below the prior's, and the rollouts roll out on a box of the mass the
/// estimate reached (within `update_frac`). How close the estimate comes to the true mass
/// is a measured figure (`results/adaptation/`), not asserted here.
#[test]
fn a_lifted_box_is_weighed_and_the_rollouts_follow_the_estimate() {
    let c = cfg(&[
        "episode.duration_s=12",
        "mismatch.mass_scale=[1.6, 1.6]",
        "adapt.enabled=true",
    ]);
    let (r, a) = episode(&c, 0);
    assert!(r.max_lift_m > 0.05, "the box was not lifted: {r:?}");
    let m = r.adapt.clone().unwrap();
    let nominal = c.scene.box_mass_kg;
    assert!((m.true_kg - 1.6 * nominal).abs() < 1e-9);
    assert!(m.weighings >= 20, "{m:?}");
    assert!(
        m.sigma_kg < c.adapt.prior_sigma_frac * nominal / 3.0,
        "{m:?}"
    );
    assert!(
        m.first_update_s.is_some(),
        "the rollouts' model never changed: {m:?}"
    );
    assert!(
        (m.model_kg - m.mass_kg).abs() <= c.adapt.update_frac * m.model_kg + 1e-9,
        "{m:?}"
    );
    let model = a.agent.planner.pool().nominal_model();
    let b = a.plan_scene().index.box_body[0];
    assert!((model.body_mass(b) - m.model_kg).abs() < 1e-6);
}

/// `[adapt]` set live (the `params` path hands the agent a new configuration): the
/// estimator starts, fresh, and goes when it is turned off.
#[test]
fn adapt_turns_on_and_off_live() {
    let off = cfg(&["episode.duration_s=0.5"]);
    let on = cfg(&["episode.duration_s=0.5", "adapt.enabled=true"]);
    let mut a = Agent::new(&off, 0).unwrap();
    assert!(a.agent.mass().is_none());
    a.agent.set_planner_config(&on);
    let m = a.agent.mass().expect("on after the live set");
    assert_eq!((m.weighings, m.mean_kg), (0, on.scene.box_mass_kg));
    a.agent.set_planner_config(&off);
    assert!(a.agent.mass().is_none());
    assert!(singulate::service::codec::live_settable("adapt.enabled").is_ok());
}

fn estimator(c: &Config) -> singulate::agent::MassEstimator {
    let scene = singulate::cell::scene::Scene::build(&c.scene, c.scene.timestep_s).unwrap();
    singulate::agent::mass_estimator(c, &scene).unwrap()
}

/// One weighing, worked by hand: prior 0.75 ± 0.375 kg (precision 7.111), a 2.0 kg weighing
/// at `noise_kg = 1` (the quasi-static weighing's spread) (the median of one: precision 1 / (π/2) = 0.6366), so the variance is
/// 1 / 7.748 = 0.12907 and the mean (0.75 × 7.111 + 2.0 × 0.6366) × 0.12907 = 0.85271 kg.
#[test]
fn one_weighing_moves_the_prior_by_the_worked_amount() {
    let c = cfg(&["adapt.enabled=true", "adapt.noise_kg=1"]);
    let mut e = estimator(&c);
    e.weigh(2.0);
    let v = e.view();
    assert!((v.mean_kg - 0.852_710_7).abs() < 1e-6, "{v:?}");
    assert!((v.sigma_kg - 0.129_070_05_f64.sqrt()).abs() < 1e-6, "{v:?}");
    assert_eq!(v.weighings, 1);
}

/// Hand-built weighings of a 1.2 kg box as the hold produces them: a damped bounce (±60 %,
/// period 9.8 weighings, decaying over 40) and every fifth weighing a −2 kg outlier (the pads
/// pressing down). After 200 weighings (10 s at 20 Hz) the estimate is within 3 % of 1.2 kg
/// (2.7 % low: the median is 1.191, and the prior pulls it toward 0.75) and confident;
/// the mean of the same weighings is 53 % low (0.563 kg), which is why the estimate is a
/// median.
#[test]
fn heavy_tailed_weighings_converge_to_the_known_mass() {
    // The quasi-static weighing's spread, for which these weighings were built.
    let c = cfg(&["adapt.enabled=true", "adapt.noise_kg=1"]);
    let mut e = estimator(&c);
    let truth = 1.2;
    let ys: Vec<f64> = (0..200)
        .map(|k| {
            let k = k as f64;
            if k as usize % 5 == 4 {
                -2.0
            } else {
                truth * (1.0 + 0.6 * (-k / 40.0).exp() * (std::f64::consts::TAU * k / 9.8).cos())
            }
        })
        .collect();
    for &y in &ys {
        e.weigh(y);
    }
    let v = e.view();
    assert!((v.mean_kg - truth).abs() <= 0.03 * truth, "{v:?}");
    assert!(v.sigma_kg <= c.adapt.max_sigma_frac * v.mean_kg, "{v:?}");
    let mean = ys.iter().sum::<f64>() / ys.len() as f64;
    assert!(mean < 0.6 * truth, "the outliers pull a mean down: {mean}");
}

/// `posterior_variants`: n variants sit at the posterior's quantiles (j + 0.5) / n, worked by
/// hand for the prior 0.75 ± 0.375 kg and n = 2 (Φ⁻¹(0.75) = 0.674490: 0.497066 and 1.002934
/// kg); they are asked for on the first call, not again while the estimate stays, and again
/// once a weighing moves one of them by more than `update_frac`. Off, never.
#[test]
fn posterior_variants_sit_at_the_posterior_quantiles() {
    let mut off = estimator(&cfg(&["adapt.enabled=true"]));
    assert_eq!(off.wanted_variants_kg(2), None);
    let c = cfg(&[
        "adapt.enabled=true",
        "adapt.posterior_variants=true",
        "adapt.noise_kg=1",
    ]);
    let mut e = estimator(&c);
    let kg = e.posterior_masses(2);
    assert!(
        (kg[0] - 0.497_066).abs() < 1e-6 && (kg[1] - 1.002_934).abs() < 1e-6,
        "{kg:?}"
    );
    assert_eq!(e.wanted_variants_kg(2), Some(kg.clone()));
    assert_eq!(e.wanted_variants_kg(2), None);
    assert_eq!(e.posterior_masses(1), vec![0.75]);
    // The worked weighing of 2.0 kg above: 0.852711 ± 0.359263 kg.
    e.weigh(2.0);
    let moved = e.wanted_variants_kg(2).expect("the estimate moved");
    let sd = 0.129_070_05_f64.sqrt();
    assert!(
        (moved[0] - (0.852_710_7 - 0.674_489_75 * sd)).abs() < 1e-6,
        "{moved:?}"
    );
    assert!(
        (moved[1] - (0.852_710_7 + 0.674_489_75 * sd)).abs() < 1e-6,
        "{moved:?}"
    );
    e.reset();
    assert_eq!(
        e.wanted_variants_kg(2),
        Some(kg),
        "a new episode draws from the prior again"
    );
}

/// With robust sampling and `posterior_variants`, the rollouts' variants carry the posterior's
/// masses: the estimate's quantiles (within `update_frac`) once a box 1.6 times the model's
/// has been weighed, not the bank's draws, which the variants are without it.
#[test]
fn robust_variants_follow_the_posterior() {
    let sets = [
        "episode.duration_s=12",
        "mismatch.mass_scale=[1.6, 1.6]",
        "adapt.enabled=true",
        "planner.robust.variants=3",
        // The episode this was built on: without the hold term (the default since
        // 2026-12-24), with which this box is weighed once in 12 s, and weighed
        // quasi-statically (the estimator until the same day).
        "cost.shaping.phase2_over=0",
        "adapt.dynamic=false",
        "adapt.noise_kg=1",
        "adapt.max_speed_m_s=0.05",
    ];
    let masses = |a: &Agent| -> Vec<f64> {
        let b = a.plan_scene().index.box_body[0];
        let pool = a.agent.planner.pool();
        (1..3)
            .map(|j| pool.variant_model(j).unwrap().body_mass(b))
            .collect()
    };
    let bank = cfg(&sets);
    let plain = Agent::new(&bank, 0).unwrap();
    let drawn: Vec<f64> = plain.agent.planner.pool().bank()[..2]
        .iter()
        .map(|s| s[0] * bank.scene.box_mass_kg)
        .collect();
    for (got, want) in masses(&plain).iter().zip(&drawn) {
        assert!((got - want).abs() < 1e-9, "{got} {want}");
    }
    let c = cfg(&[&sets[..], &["adapt.posterior_variants=true"]].concat());
    let (r, a) = episode(&c, 0);
    let m = r.adapt.clone().unwrap();
    // Three variants per candidate replan at a third of the rate: a few weighings in 12 s.
    assert!(m.weighings >= 3, "{m:?}");
    assert!(m.mass_kg > 1.1 * bank.scene.box_mass_kg, "{m:?}");
    let kg = masses(&a);
    let sd = m.sigma_kg * 0.674_489_75;
    for (got, want) in kg.iter().zip([m.mass_kg - sd, m.mass_kg + sd]) {
        assert!(
            (got - want).abs() <= c.adapt.update_frac * got + 1e-9,
            "{kg:?} {m:?}"
        );
    }
    for (got, want) in kg.iter().zip(&drawn) {
        assert!(
            (got - want).abs() > 1e-3,
            "the bank's draws: {kg:?} {drawn:?}"
        );
    }
}
