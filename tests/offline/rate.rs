//! Rate holding (`planner.target_hz`): the agent plans each iteration with the most
//! rollouts whose compute time fits the target period at some rollout step up to
//! `planner.dt_max_s`, at the finest such step. Known answers on a hand-computed timing
//! model, then lock-step episodes on a slower modeled machine.

use singulate::agent::RateHolder;
use singulate::config::{Config, TimingMode};
use singulate::eval::lockstep::{modeled_compute_s, LockStep};
use singulate::sim::episode::EpisodeResult;

/// A timing model whose numbers are easy by hand: 30 horizon steps, one worker at 1000
/// steps/s, 10 ms overhead: a replan of n rollouts takes 0.03 n + 0.01 s. The rollout step
/// is never coarsened (`dt_max_s` = `dt_s`): N alone holds the rate.
fn hand_model(target_hz: f64) -> Config {
    let mut c = Config::default();
    c.planner.horizon_s = 0.3;
    c.planner.dt_s = 0.01;
    c.planner.dt_max_s = 0.01;
    c.planner.rollouts = 13;
    c.planner.rollouts_min = 2;
    c.planner.target_hz = target_hz;
    c.planner.keep_reference_rate = false;
    c.timing.steps_per_s = 1000.0;
    c.timing.modeled_workers = 1;
    c.timing.overhead_s = 0.01;
    c.validate().unwrap();
    c
}

#[test]
fn the_most_rollouts_that_fit_the_period_known_answers() {
    // 9 Hz: 1/9 s = 0.111 s fits 0.03 n + 0.01 for n ≤ 3.37: N = 3 (0.1 s).
    let c = hand_model(9.0);
    assert!((modeled_compute_s(&c, 3) - 0.1).abs() < 1e-12);
    let mut r = RateHolder::new(&c).unwrap();
    assert_eq!(r.next_rollouts(&c, TimingMode::Modeled), 3);
    assert!(!r.view().degraded);
    // 2.5 Hz: 0.4 s fits n ≤ 13 and more: N = planner.rollouts.
    let c = hand_model(2.5);
    let mut r = RateHolder::new(&c).unwrap();
    assert_eq!(r.next_rollouts(&c, TimingMode::Modeled), 13);
    // 20 Hz: 0.05 s fits n ≤ 1.33, below rollouts_min = 2 (0.07 s, 14.3 Hz): degraded,
    // reported from the fifth iteration in a row on.
    let c = hand_model(20.0);
    let mut r = RateHolder::new(&c).unwrap();
    for i in 1..=5 {
        assert_eq!(r.next_rollouts(&c, TimingMode::Modeled), 2);
        assert_eq!(r.view().degraded, i == 5, "iteration {i}");
    }
    let v = r.view();
    assert!((v.predicted_s - 0.07).abs() < 1e-12, "{}", v.predicted_s);
    // Off: no holder.
    assert!(RateHolder::new(&hand_model(0.0)).is_none());
}

#[test]
fn measured_timing_learns_the_cost_of_a_rollout() {
    // Starts from the model (0.03 s a rollout): N = 3 at 9 Hz. One replan of 3 rollouts
    // measured at 0.2 s gives (0.2 − 0.01)/3 = 0.0633 s a rollout; the average moves a fifth
    // of the way: 0.03 + 0.2 × 0.0333 = 0.03667 s, so 0.111 s fits n ≤ 2.76: N = 2.
    let c = hand_model(9.0);
    let mut r = RateHolder::new(&c).unwrap();
    assert_eq!(r.next_rollouts(&c, TimingMode::Measured), 3);
    r.observe(&c, 3, 1, 0.2, TimingMode::Measured);
    assert_eq!(r.next_rollouts(&c, TimingMode::Measured), 2);
    // A modeled iteration teaches nothing: its time is the model's.
    let mut m = RateHolder::new(&c).unwrap();
    m.observe(&c, 3, 1, 0.2, TimingMode::Modeled);
    assert_eq!(m.next_rollouts(&c, TimingMode::Measured), 3);
}

/// [`hand_model`] with the rollout step coarsened up to 0.03 s: strides 1, 2, 3 give 30, 15
/// and 10 steps, so a replan of n rollouts takes 0.03 n, 0.015 n or 0.01 n, plus 0.01 s.
fn strided_model(target_hz: f64) -> Config {
    let mut c = hand_model(target_hz);
    c.planner.dt_max_s = 0.03;
    c.validate().unwrap();
    c
}

/// (N, stride, rollout step) of the holder's next decision for `c`.
fn decide(c: &Config, timing: TimingMode) -> (usize, usize, f64) {
    let mut r = RateHolder::new(c).unwrap();
    let n = r.next_rollouts(c, timing);
    let v = r.view();
    (n, v.stride, v.rollout_dt_s)
}

#[test]
fn a_coarser_step_before_fewer_rollouts_known_answers() {
    let c = strided_model(2.5);
    assert_eq!(c.planner.max_stride(), 3);
    assert_eq!(
        (1..=3)
            .map(|m| c.planner.horizon_steps_at(m))
            .collect::<Vec<_>>(),
        [30, 15, 10]
    );
    // 2.5 Hz (0.4 s): 13 rollouts at the configured step take 0.39 + 0.01 = 0.4 s: they fit.
    assert_eq!(decide(&c, TimingMode::Modeled), (13, 1, 0.01));
    // 4 Hz (0.25 s): 13 take 0.4 s at stride 1 and 0.205 s at stride 2.
    assert_eq!(
        decide(&strided_model(4.0), TimingMode::Modeled),
        (13, 2, 0.02)
    );
    // 5 Hz (0.2 s): 0.205 s at stride 2 misses; 0.14 s at stride 3 fits.
    assert_eq!(
        decide(&strided_model(5.0), TimingMode::Modeled),
        (13, 3, 0.03)
    );
    // 9 Hz (0.111 s): even at stride 3, 13 (0.14 s), 12 and 11 miss; 10 take 0.11 s.
    let c = strided_model(9.0);
    let mut r = RateHolder::new(&c).unwrap();
    assert_eq!(r.next_rollouts(&c, TimingMode::Modeled), 10);
    assert_eq!(r.view().stride, 3);
    assert!((r.view().predicted_s - 0.11).abs() < 1e-12);
    assert!(!r.view().degraded);
    // 50 Hz (0.02 s): rollouts_min = 2 at stride 3 takes 0.03 s: degraded from the fifth
    // iteration in a row.
    let c = strided_model(50.0);
    let mut r = RateHolder::new(&c).unwrap();
    for i in 1..=5 {
        assert_eq!(r.next_rollouts(&c, TimingMode::Modeled), 2);
        assert_eq!(
            (r.view().stride, r.view().degraded),
            (3, i == 5),
            "iteration {i}"
        );
    }
    // dt_max_s below dt_s: never coarser.
    let mut c = strided_model(5.0);
    c.planner.dt_max_s = 0.005;
    assert_eq!(c.planner.max_stride(), 1);
    assert_eq!(decide(&c, TimingMode::Modeled).1, 1);
}

#[test]
fn measured_timing_learns_per_rollout_at_any_stride() {
    // At 4 Hz the model's choice is 13 at stride 2 (0.205 s). A replan measured at exactly
    // that time teaches the per-rollout time the model already had (0.195 / 6.5 = 0.03 s at
    // stride 1): the next choice is the same.
    let c = strided_model(4.0);
    let mut r = RateHolder::new(&c).unwrap();
    assert_eq!(r.next_rollouts(&c, TimingMode::Measured), 13);
    r.observe(&c, 13, 2, 0.205, TimingMode::Measured);
    assert_eq!(r.next_rollouts(&c, TimingMode::Measured), 13);
    assert_eq!(r.view().stride, 2);
    // One measured twice as slow, 0.4 s: (0.39 / 6.5) = 0.06 s a rollout at stride 1; the
    // average moves a fifth of the way, to 0.036 s. Then 13 at stride 3 take
    // 0.01 + 0.036 × 13 / 3 = 0.166 s: they fit 0.25 s, and 0.244 s at stride 2 fits too.
    r.observe(&c, 13, 2, 0.4, TimingMode::Measured);
    assert_eq!(r.next_rollouts(&c, TimingMode::Measured), 13);
    assert_eq!(r.view().stride, 2);
    assert!((r.view().predicted_s - (0.01 + 0.036 * 6.5)).abs() < 1e-12);
}

/// The default configuration with `sets`.
fn config(sets: &[&str]) -> Config {
    let over: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Config::load(None, &over).unwrap()
}

/// A 4 s episode of scenario 0 on the default configuration with `sets`.
fn episode(sets: &[&str]) -> EpisodeResult {
    let mut over = vec!["episode.duration_s=4", "planner.workers=2"];
    over.extend_from_slice(sets);
    let cfg = config(&over);
    let mut run = LockStep::new(&cfg, 0).unwrap();
    run.reset(0, 1).unwrap();
    run.run_episode(TimingMode::Modeled, |_, _| {})
}

/// `e` without what rate holding adds to a row (its figures, its target), the wall time
/// and the hash: what must equal the same episode with N fixed.
fn without_rate_figures(mut e: EpisodeResult) -> EpisodeResult {
    e.rate = None;
    e.target_hz = 0.0;
    e.wall_s = 0.0;
    e.config_hash.clear();
    e
}

#[test]
fn on_a_slower_machine_n_falls_and_the_rate_holds() {
    // The default replans at 1/(13 × 60 / 18000 + 0.002) = 22.06 Hz. At half the speed a
    // fixed N = 13 replans at 11.5 Hz; holding 22 Hz takes N = 6 (0.042 s: 23.8 Hz).
    let fixed = episode(&[
        "timing.steps_per_s=4500",
        "planner.keep_reference_rate=false",
    ]);
    assert!(fixed.rate.is_none(), "no rate figures without rate holding");
    assert!((fixed.replan_hz - 11.54).abs() < 0.3, "{}", fixed.replan_hz);
    let floor4 = "planner.rollouts_min=4";
    let n_only = "planner.dt_max_s=0.01";
    let held = episode(&[
        "timing.steps_per_s=4500",
        "planner.target_hz=22",
        floor4,
        n_only,
    ]);
    let rate = held.rate.expect("rate holding reports its rates");
    assert_eq!(rate.rollouts_p50, 6.0);
    assert_eq!(rate.rollouts_min, 6);
    assert_eq!(rate.degraded_frac, 0.0);
    let within = (rate.replan_hz_p50 - 22.0).abs() / 22.0;
    assert!(within <= 0.10, "{} Hz against 22", rate.replan_hz_p50);
    assert!(
        (held.replan_hz - 22.0).abs() / 22.0 <= 0.10,
        "{}",
        held.replan_hz
    );
    // At a quarter of the speed even rollouts_min = 4 (0.0553 s: 18.1 Hz) misses 22 Hz.
    let slow = episode(&[
        "timing.steps_per_s=2250",
        "planner.target_hz=22",
        floor4,
        n_only,
    ]);
    let rate = slow.rate.unwrap();
    assert_eq!((rate.rollouts_p50, rate.rollouts_min), (4.0, 4));
    // All but the first four iterations (the report waits for five in a row).
    let n = slow.replans as f64;
    assert!(
        (rate.degraded_frac - (n - 4.0) / n).abs() < 1e-9,
        "{} of {n}",
        rate.degraded_frac
    );
}

#[test]
fn a_target_the_full_n_meets_changes_nothing() {
    // 22 Hz on the calibrated machine fits N = 13: the episode is the fixed-N episode.
    let fixed = episode(&["planner.keep_reference_rate=false"]);
    let held = episode(&["planner.target_hz=22"]);
    let rate = held.rate.clone().unwrap();
    assert_eq!((rate.rollouts_p50, rate.degraded_frac), (13.0, 0.0));
    assert_eq!(without_rate_figures(fixed), without_rate_figures(held));
}

#[test]
fn the_default_holds_the_reference_rate_the_full_n_there() {
    // The default's reference rate: 13 × 60 steps / (9000 × 2) + 0.002 = 0.045333 s (22.06 Hz).
    let hz = singulate::agent::target_hz(&Config::default());
    assert!(
        (hz - 1.0 / (13.0 * 60.0 / 18000.0 + 0.002)).abs() < 1e-9,
        "{hz}"
    );
    let off = config(&["planner.keep_reference_rate=false"]);
    assert_eq!(singulate::agent::target_hz(&off), 0.0);
    // The reference machine is the default [timing]: 9000 steps/s on each of 2 workers,
    // 2 ms of overhead, whatever [timing] a configuration sets.
    let r = &*singulate::agent::timing::REFERENCE;
    assert_eq!(
        (r.steps_per_s, r.modeled_workers, r.overhead_s),
        (9000.0, 2, 0.002)
    );
    let half = config(&["timing.steps_per_s=4500"]);
    assert_eq!(
        singulate::agent::timing::reference_compute_s(&half, 13),
        modeled_compute_s(&Config::default(), 13)
    );
    // On a machine modeled at half the speed, the default rolls out every 20 ms instead of
    // 10 (30 steps): N = 13 takes 13 × 30 / 9000 + 0.002 = 0.0453 s again. At a quarter,
    // every 40 ms (15 steps). Coarsening off, N alone: N = 6 (0.0453 s ≥ 6 × 60 / 9000 +
    // 0.002 = 0.042 s; 7 would take 0.0487 s) with a floor of 4; the default floor of 8
    // (0.0553 s) cannot hold it: degraded from the fifth iteration.
    for (speed, stride) in [("4500", 2), ("2250", 4)] {
        let c = config(&[&format!("timing.steps_per_s={speed}")]);
        let mut r = RateHolder::new(&c).unwrap();
        assert_eq!(r.next_rollouts(&c, TimingMode::Modeled), 13, "{speed}");
        assert_eq!(r.view().stride, stride, "{speed}");
        assert!((r.view().predicted_s - 1.0 / hz).abs() < 1e-12, "{speed}");
    }
    let slow = config(&[
        "timing.steps_per_s=4500",
        "planner.rollouts_min=4",
        "planner.dt_max_s=0.01",
    ]);
    let mut r = RateHolder::new(&slow).unwrap();
    assert_eq!(r.next_rollouts(&slow, TimingMode::Modeled), 6);
    assert_eq!(r.view().target_hz, hz);
    let slow8 = config(&["timing.steps_per_s=4500", "planner.dt_max_s=0.01"]);
    let mut r = RateHolder::new(&slow8).unwrap();
    for i in 1..=5 {
        assert_eq!(r.next_rollouts(&slow8, TimingMode::Modeled), 8);
        assert_eq!(r.view().degraded, i == 5, "iteration {i}");
    }
    // A floor above N is N: a configuration of 6 rollouts plans with 6.
    let small = config(&[
        "planner.rollouts=6",
        "timing.steps_per_s=4500",
        "planner.dt_max_s=0.01",
    ]);
    assert_eq!(
        RateHolder::new(&small)
            .unwrap()
            .next_rollouts(&small, TimingMode::Modeled),
        6
    );
    // A target in Hz takes precedence over the reference.
    let both = config(&["planner.target_hz=9"]);
    assert_eq!(singulate::agent::target_hz(&both), 9.0);
}

#[test]
fn holding_the_reference_rate_on_the_reference_machine_changes_nothing() {
    // Bit for bit: on the reference machine the full N fits the reference period exactly.
    let fixed = episode(&["planner.keep_reference_rate=false"]);
    let held = episode(&[]);
    let rate = held.rate.clone().unwrap();
    assert_eq!((rate.rollouts_p50, rate.rollouts_min), (13.0, 13));
    assert!((held.target_hz - 22.06).abs() < 0.01, "{}", held.target_hz);
    assert_eq!(without_rate_figures(fixed), without_rate_figures(held));
}

#[test]
fn on_a_slower_machine_the_step_coarsens_and_the_episode_is_that_steps() {
    // At half the speed the default holds its 22.06 Hz with N = 13 rolled out every 20 ms:
    // the episode is, bit for bit, the one of N fixed at 13 with planner.dt_s = 0.02 on
    // that machine (the same replan time, 13 × 30 / 9000 + 0.002 s).
    let held = episode(&["timing.steps_per_s=4500"]);
    let rate = held.rate.clone().expect("rate holding reports its rates");
    assert_eq!((rate.rollouts_p50, rate.rollouts_min), (13.0, 13));
    assert_eq!((rate.rollout_dt_p50_s, rate.degraded_frac), (0.02, 0.0));
    assert!(
        (rate.replan_hz_p50 - 22.06).abs() < 0.01,
        "{}",
        rate.replan_hz_p50
    );
    let coarse = episode(&[
        "timing.steps_per_s=4500",
        "planner.dt_s=0.02",
        "planner.keep_reference_rate=false",
    ]);
    assert_eq!(without_rate_figures(held), without_rate_figures(coarse));
    // At a twentieth (450 steps/s) even 8 rollouts every 40 ms take 8 × 15 / 900 + 0.002 =
    // 0.135 s: degraded, at N = 8 and the coarsest step.
    let crawl = episode(&["timing.steps_per_s=450"]);
    let rate = crawl.rate.unwrap();
    assert_eq!((rate.rollouts_p50, rate.rollout_dt_p50_s), (8.0, 0.04));
    assert!(rate.degraded_frac > 0.8, "{}", rate.degraded_frac);
}

#[test]
fn a_rollout_step_set_live_is_the_configured_step() {
    // `planner.dt_s` set live (as the daemon's params do): the pool, built at 10 ms, rolls
    // out at 20 ms from then on, bit for bit as one built at 20 ms.
    let sets = [
        "episode.duration_s=3",
        "planner.workers=2",
        "planner.keep_reference_rate=false",
        "planner.seed=1",
    ];
    let coarse = config(&[&sets[..], &["planner.dt_s=0.02"]].concat());
    let mut live = LockStep::new(&config(&sets), 0).unwrap();
    live.reset(0, 1).unwrap();
    live.agent.set_planner_config(&coarse);
    assert_eq!(live.agent.planner.pool().horizon_steps, 30);
    let a = live.run_episode(TimingMode::Modeled, |_, _| {});
    let mut built = LockStep::new(&coarse, 0).unwrap();
    built.reset(0, 1).unwrap();
    let b = built.run_episode(TimingMode::Modeled, |_, _| {});
    assert_eq!(
        (a.replans, a.max_lift_m, a.min_goal_dist_m, a.held_s),
        (b.replans, b.max_lift_m, b.min_goal_dist_m, b.held_s)
    );
}
