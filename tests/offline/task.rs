//! The singulation task's bookkeeping on hand-built states: the episode referee's outcomes
//! and times, the phase switch and hold hysteresis, the proposals' bounded steps, the
//! modeled compute time, and a lock-step plant fault.

use nalgebra::Vector3;
use singulate::config::{Config, TimingMode};
use singulate::eval::bench;
use singulate::eval::lockstep::{modeled_compute_s, Agent};
use singulate::plan::{KNOT_DIM, POSE_DIM};
use singulate::sim::controller::current_targets;
use singulate::sim::episode::{EpisodeResult, Outcome};
use singulate::sim::PlantCore;
use singulate::task::singulation::phases::{
    hold_hysteresis, resting, should_return, switch_ready, Stall, SwitchState,
};
use singulate::task::singulation::{proposals, SingulationTask};

/// Plays a hand-built trajectory of box positions through the plant's referee: `at(t)`
/// gives (box index, position) moves for time t; steps of `dt` from 0 to the episode's end.
fn referee(at: impl Fn(f64) -> Vec<(usize, [f64; 3])>, dt: f64) -> EpisodeResult {
    let cfg = Config::default();
    let mut core = PlantCore::new(&cfg, 0).unwrap();
    let idx = core.scene.index.clone();
    let mut t = 0.0;
    while core.tracker.outcome.is_none() {
        t += dt;
        core.data.set_time(t);
        for (k, p) in at(t) {
            let a = idx.box_qpos[k];
            core.data.qpos_mut()[a..a + 3].copy_from_slice(&p);
        }
        core.tracker.update(&core.data, &idx);
    }
    core.result(0, "modeled", 0.0)
}

fn goal_and_start() -> ([f64; 3], [f64; 3]) {
    let cfg = Config::default();
    let goal = singulate::cell::scene::goal_for(&cfg.scene, 0);
    let core = PlantCore::new(&cfg, 0).unwrap();
    let b = singulate::cell::box_pos(&core.data, &core.scene.index, 0);
    (goal, [b.x, b.y, b.z])
}

#[test]
fn referee_success_reach_and_hold_times() {
    let (goal, start) = goal_and_start();
    // At the goal from t = 2 s to the end (30 s): AR 2 s, AH 28 s, one unbroken hold.
    let r = referee(
        |t| vec![(0, if t >= 2.0 - 1e-9 { goal } else { start })],
        0.01,
    );
    assert_eq!(r.outcome, Outcome::Success);
    assert!((r.reached_at_s.unwrap() - 2.0).abs() < 0.011, "{r:?}");
    assert!((r.held_s - 28.0).abs() < 0.03, "{r:?}");
    assert!((r.longest_hold_s - 28.0).abs() < 0.03, "{r:?}");
    assert!(r.at_goal_end);
}

#[test]
fn a_one_tick_touch_counts_for_s_but_not_for_s_hold5_or_s_end() {
    let (goal, start) = goal_and_start();
    let touch = referee(
        |t| vec![(0, if (t - 3.0).abs() < 0.005 { goal } else { start })],
        0.01,
    );
    assert_eq!(touch.outcome, Outcome::Success);
    assert!(
        touch.longest_hold_s < 0.05 && !touch.at_goal_end,
        "{touch:?}"
    );
    // Two holds of 4 s with a break between: 8 s held, but never 5 s without a break.
    let broken = referee(
        |t| {
            let at = (2.0..6.0).contains(&t) || (7.0..11.0).contains(&t);
            vec![(0, if at { goal } else { start })]
        },
        0.01,
    );
    assert!((broken.held_s - 8.0).abs() < 0.05, "{broken:?}");
    assert!((broken.longest_hold_s - 4.0).abs() < 0.05, "{broken:?}");
    let full = referee(|_| vec![(0, goal)], 0.01);
    let s = bench::summarize(&[touch, broken, full]);
    assert!((s.s - 100.0).abs() < 1e-9);
    assert!((s.s_hold5 - 100.0 / 3.0).abs() < 1e-9, "{s:?}");
    assert!((s.s_end - 100.0 / 3.0).abs() < 1e-9, "{s:?}");
    let [lo, hi] = s.s_ci95;
    assert!(
        lo > 40.0 && lo < 50.0 && hi == 100.0,
        "Wilson 3/3: {lo}–{hi}"
    );
}

#[test]
fn referee_falls_and_timeout() {
    let (goal, start) = goal_and_start();
    let low = [start[0], start[1], -1.0];
    // The focus box drops below the fall height at 4 s, after reaching the goal.
    let r = referee(
        |t| {
            vec![(
                0,
                if t < 2.0 {
                    goal
                } else if t < 4.0 {
                    start
                } else {
                    low
                },
            )]
        },
        0.01,
    );
    assert_eq!(r.outcome, Outcome::FocusFell);
    assert!(!r.success && r.duration_s < 4.1, "{r:?}");
    // Another box falls.
    let cfg = Config::default();
    let other = singulate::cell::scene::box_rest_pos(&cfg.scene, 2);
    let r = referee(
        |t| {
            vec![(
                2,
                if t < 1.0 {
                    other
                } else {
                    [other[0], other[1], -1.0]
                },
            )]
        },
        0.01,
    );
    assert_eq!(r.outcome, Outcome::OtherFell);
    // Never at the goal: a time-out, AR null.
    let r = referee(|_| vec![(0, start)], 0.05);
    assert_eq!(r.outcome, Outcome::Timeout);
    assert!(r.reached_at_s.is_none() && r.held_s == 0.0);
    assert!((r.duration_s - 30.0).abs() < 0.06);
}

#[test]
fn a_lockstep_plant_fault_ends_the_episode_with_the_fault_outcome() {
    let cfg = Config::load(None, &["episode.duration_s=3".into()]).unwrap();
    let mut agent = Agent::new(&cfg, 1).unwrap();
    agent.reset(1, 1001).unwrap();
    let mut calls = 0;
    let r = agent.run_episode(TimingMode::Modeled, |p, data| {
        calls += 1;
        if p.episode_s > 1.0 && calls < 1000 {
            data.qvel_mut()[0] = f64::NAN; // the simulation diverges at the next step
            calls = 1000;
        }
    });
    assert_eq!(r.outcome, Outcome::Fault, "{r:?}");
    assert!(!r.success);
    assert!(
        r.duration_s > 1.0 && r.duration_s < 1.5,
        "ended at the fault, not restarted: {r:?}"
    );
}

fn sw(travel: f64, near_off: f64, far_above: f64, far_side: f64) -> SwitchState {
    let b = Vector3::new(0.0, 0.1, 0.9);
    let support = Vector3::new(0.0, 0.15, 0.8);
    SwitchState {
        travel_m: travel,
        near_pad: support + Vector3::new(0.0, near_off, 0.0),
        support,
        far_pad: b + Vector3::new(far_side, 0.0, 0.07 + far_above),
        box_pos: b,
        half_m: 0.07,
    }
}

#[test]
fn the_phase_switch_needs_travel_the_near_pad_under_and_the_far_pad_on_top() {
    let s = Config::default().cost.shaping;
    let (tr, un) = (s.switch_travel_m, s.switch_under_m);
    assert!(switch_ready(&sw(tr, 0.0, 0.01, 0.0), &s));
    assert!(switch_ready(&sw(tr + 0.05, un * 0.99, 0.029, 0.069), &s));
    // Each condition alone blocks it.
    assert!(!switch_ready(&sw(tr - 1e-3, 0.0, 0.01, 0.0), &s), "travel");
    assert!(!switch_ready(&sw(tr, un * 1.01, 0.01, 0.0), &s), "near pad");
    assert!(
        !switch_ready(&sw(tr, 0.0, 0.031, 0.0), &s),
        "far pad too high"
    );
    assert!(
        !switch_ready(&sw(tr, 0.0, 0.01, 0.071), &s),
        "far pad off the top"
    );
}

#[test]
fn the_hold_hysteresis_enters_at_the_tolerance_and_leaves_at_twice_it() {
    let tol = 0.05;
    assert!(hold_hysteresis(0.05, false, tol));
    assert!(!hold_hysteresis(0.06, false, tol), "not yet held");
    assert!(hold_hysteresis(0.06, true, tol), "still held");
    assert!(hold_hysteresis(0.10, true, tol));
    assert!(
        !hold_hysteresis(0.101, true, tol),
        "released beyond 2 × tolerance"
    );
}

/// Every proposal moves each pad by at most the bounded step from where it is: 5 cm and
/// 0.3 rad for the targets, 10 cm for the carry move.
#[test]
fn proposals_are_bounded_steps_from_the_current_pads() {
    let cfg = Config::default();
    for scenario in 0..4 {
        let core = PlantCore::new(&cfg, scenario).unwrap();
        let idx = core.scene.index.clone();
        let goal = core.tracker.goal;
        let mut task = SingulationTask::new(&cfg, idx.clone(), scenario, goal);
        let current = current_targets(&core.data, &idx);
        for phase in [1, 2] {
            task.cost.set_phase(phase);
            let mut out = Vec::new();
            proposals::proposals(&task.cost, &core.data, &mut out);
            assert_eq!(out.len(), if phase == 1 { 2 } else { 3 });
            for (i, t) in out.iter().enumerate() {
                let max_step = if phase == 2 && i == 2 { 0.1 } else { 0.05 };
                for a in 0..2 {
                    let at = a * POSE_DIM;
                    let d = (Vector3::from_column_slice(&t[at..at + 3])
                        - Vector3::from_column_slice(&current[at..at + 3]))
                    .norm();
                    assert!(
                        d <= max_step + 1e-9,
                        "s{scenario} p{phase} #{i} arm {a}: {d}"
                    );
                    let r = |v: &[f64; KNOT_DIM]| {
                        singulate::plan::pose::PadTarget::from_slice(&v[at..at + 6]).rotation(a)
                    };
                    let turn = nalgebra::UnitQuaternion::from_rotation_matrix(
                        &(r(t) * r(&current).inverse()),
                    )
                    .angle();
                    assert!(
                        turn <= 0.3 + 1e-6,
                        "s{scenario} p{phase} #{i} arm {a}: {turn} rad"
                    );
                }
            }
        }
        // Without shaping there are none.
        let mut off = cfg.clone();
        off.cost.shaping.enabled = false;
        let t = SingulationTask::new(&off, idx, scenario, goal);
        let mut out = Vec::new();
        proposals::proposals(&t.cost, &core.data, &mut out);
        assert!(out.is_empty());
    }
}

/// Travel counts from the calibrated ledge: on the shipped layer it is the raw outward travel
/// bit for bit; on a layer of 10 cm boxes, whose outer faces start 4 cm further inside the
/// pallet edge, it counts 4 cm less, so the phase switch waits for the same overhang.
#[test]
fn travel_counts_from_the_calibrated_ledge() {
    for (size, shift) in [(0.14, 0.0), (0.10, 0.04)] {
        let mut cfg = Config::default();
        cfg.scene.box_size_m = size;
        for scenario in 0..4 {
            let mut core = PlantCore::new(&cfg, scenario).unwrap();
            let idx = core.scene.index.clone();
            let goal = core.tracker.goal;
            let task = SingulationTask::new(&cfg, idx.clone(), scenario, goal);
            let s = task.cost.ledge_shift();
            assert!((s - shift).abs() < 1e-9, "size {size} s{scenario}: {s}");
            if shift == 0.0 {
                assert_eq!(s, 0.0);
            }
            // Drag the focus box 6 cm outward (away from the layer centre).
            let a = idx.box_qpos[scenario];
            let out = core.data.qpos()[a + 1].signum();
            core.data.qpos_mut()[a + 1] += 0.06 * out;
            let travel = task.cost.travel(&core.data);
            assert!(
                (travel - (0.06 - shift)).abs() < 1e-9,
                "size {size} s{scenario}: {travel}"
            );
        }
    }
}

/// The return to phase 1 (`cost.shaping.phase_return`): only in phase 2, only when switched
/// on, and only while the focus box rests on the pallet again.
#[test]
fn the_phase_returns_only_when_the_box_rests_on_the_pallet_again() {
    let s = Config::default().cost.shaping;
    assert!(resting(0.004, 0.0, &s));
    assert!(!resting(0.02, 0.0, &s), "lifted");
    assert!(!resting(-0.02, 0.0, &s), "fallen below the pallet top");
    assert!(!resting(0.0, s.switch_travel_m, &s), "over the edge");
    assert!(
        !resting(0.0, 0.6 * s.switch_travel_m, &s),
        "within the hysteresis"
    );
    assert!(resting(0.0, 0.4 * s.switch_travel_m, &s));
    let mut cfg = Config::default();
    let mut core = PlantCore::new(&cfg, 1).unwrap();
    let idx = core.scene.index.clone();
    let goal = core.tracker.goal;
    for on in [false, true] {
        cfg.cost.shaping.phase_return = on;
        let mut task = SingulationTask::new(&cfg, idx.clone(), 1, goal);
        // At the start the box rests where it stood.
        assert!(!should_return(&task.cost, &core.data), "phase 1 stays");
        task.cost.set_phase(2);
        assert_eq!(should_return(&task.cost, &core.data), on);
        // Lifted 5 cm, it is carried: no return.
        let a = idx.box_qpos[1];
        core.data.qpos_mut()[a + 2] += 0.05;
        assert!(!should_return(&task.cost, &core.data));
        core.data.qpos_mut()[a + 2] -= 0.05;
    }
}

#[test]
fn modeled_compute_time_follows_the_reference_machine_not_the_host() {
    let mut cfg = Config::default();
    // By hand, from config/default.toml: 39 rollouts x 60 steps (0.6 s at 10 ms) over
    // 9000 steps/s x 2 modeled workers, plus 2 ms: 2340 / 18000 + 0.002 = 0.132 s.
    let expect = 0.132;
    assert!((modeled_compute_s(&cfg, 39) - expect).abs() < 1e-12);
    let at_w0 = modeled_compute_s(&cfg, 39);
    for w in [0, 1, 4, 64] {
        cfg.planner.workers = w;
        assert_eq!(modeled_compute_s(&cfg, 39), at_w0, "planner.workers = {w}");
    }
    // Four modeled workers: 2340 / 36000 + 0.002 = 0.067 s.
    cfg.timing.modeled_workers = 4;
    assert!((modeled_compute_s(&cfg, 39) - 0.067).abs() < 1e-12);
    assert!(modeled_compute_s(&cfg, 78) > modeled_compute_s(&cfg, 39));
}

#[test]
fn the_stall_detector_fires_after_its_time_without_progress_and_clears_on_progress() {
    let mut st = Stall::new(5.0);
    // The clock starts at the first measure (plant time need not start at 0).
    st.update(100.0, Some(0.0));
    st.update(105.0, Some(0.004)); // 4 mm: not progress
    assert!(!st.stalled, "exactly 5 s is not more than 5 s");
    st.update(105.1, Some(0.004));
    assert!(st.stalled, "5.1 s with less than 5 mm of drag");
    st.update(105.2, Some(0.006)); // 6 mm past the best: progress
    assert!(!st.stalled);
    st.update(110.0, Some(0.010)); // 4 mm past that best
    assert!(!st.stalled);
    st.update(110.3, Some(0.010));
    assert!(st.stalled);
    // Out of phase 1 there is no measure: never stalled, and the clock starts again.
    st.update(111.0, None);
    assert!(!st.stalled);
    st.update(112.0, Some(0.0));
    st.update(116.9, Some(0.0));
    assert!(!st.stalled);
    st.update(117.1, Some(0.0));
    assert!(st.stalled);
    // after_s 0 never stalls.
    let mut off = Stall::new(0.0);
    off.update(0.0, Some(0.0));
    off.update(1e4, Some(0.0));
    assert!(!off.stalled);
}

/// `planner.stall_carry`: in phase 2 the stall clock runs on the focus box's approach to the
/// goal, never while it is held; off, phase 2 never stalls. The phase change restarts it.
#[test]
fn stall_carry_measures_the_approach_to_the_goal_and_not_the_hold() {
    use singulate::task::Task;
    for on in [false, true] {
        let mut cfg = Config::default();
        cfg.planner.task.stall_s = 5.0;
        cfg.planner.task.stall_sigma_scale = 2.0;
        cfg.planner.task.stall_carry = on;
        let mut core = PlantCore::new(&cfg, 0).unwrap();
        let idx = core.scene.index.clone();
        let goal = core.tracker.goal;
        let mut task = SingulationTask::new(&cfg, idx.clone(), 0, goal);
        let a = idx.box_qpos[0];
        core.data.qpos_mut()[a + 2] += 0.05; // lifted: carried, so no return to phase 1
        task.cost.set_phase(2);
        let start: [f64; 3] = core.data.qpos()[a..a + 3].try_into().unwrap();
        let mut at = |task: &mut SingulationTask, t: f64, pos: Option<[f64; 3]>| {
            core.data.set_time(t);
            if let Some(p) = pos {
                core.data.qpos_mut()[a..a + 3].copy_from_slice(&p);
            }
            task.transition(&core.data);
            assert_eq!(task.cost.phase, 2);
            task.sampling_state()
        };
        let toward = |m: f64| {
            let (s, g) = (Vector3::from(start), Vector3::from(goal));
            let p = s + (g - s).normalize() * m;
            [p.x, p.y, p.z]
        };
        assert!(!at(&mut task, 1.0, None).stalled);
        assert!(!at(&mut task, 6.0, Some(toward(0.004))).stalled, "5 s");
        let s = at(&mut task, 6.2, None);
        assert_eq!(
            s.stalled, on,
            "5.2 s carried 4 mm closer (stall_carry {on})"
        );
        assert_eq!(s.sigma_scale, if on { 2.0 } else { 1.0 });
        assert!(!at(&mut task, 6.3, Some(toward(0.010))).stalled, "progress");
        // At the goal it is held: no stall however long it stays.
        assert!(!at(&mut task, 7.0, Some(goal)).stalled);
        let s = at(&mut task, 20.0, None);
        assert!(s.holding && !s.stalled);
    }
}

/// `cost.shaping.windup`: the phase's weight times each pad's tracking error beyond the dead
/// zone, summed over the pads (known answers; 0 when off or without shaping), and every
/// rollout step adds exactly that: a plan the arms follow costs nothing more, one they lag
/// behind costs the sum of its steps' wind-up.
#[test]
fn windup_prices_the_tracking_error_beyond_the_dead_zone_and_the_rollout_adds_it() {
    use singulate::mpc::rollout;
    use singulate::mujoco::Data;
    use singulate::plan::Plan;
    use singulate::sim::controller::{Pipeline, TrackingError};
    use singulate::sim::Snapshot;
    use singulate::task::singulation::Cost;
    let mut cfg = Config::default();
    cfg.cost.shaping.windup = 20.0;
    cfg.cost.shaping.phase2_windup = 5.0;
    cfg.cost.shaping.windup_deadzone_m = 0.06;
    let core = PlantCore::new(&cfg, 3).unwrap();
    let idx = core.scene.index.clone();
    let mut cost = Cost::for_scenario(&cfg, idx.clone(), 3, core.tracker.goal);
    let err = |l: f64, r: f64| {
        [
            TrackingError {
                pos_m: l,
                rot_rad: 0.3,
            },
            TrackingError {
                pos_m: r,
                rot_rad: 0.0,
            },
        ]
    };
    let near = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(near(cost.windup(&err(0.16, 0.03)), 2.0), "20 x 0.10");
    assert!(
        near(cost.windup(&err(0.16, 0.11)), 3.0),
        "20 x (0.10 + 0.05)"
    );
    assert_eq!(cost.windup(&err(0.06, 0.0)), 0.0, "inside the dead zone");
    cost.set_phase(2);
    assert!(
        near(cost.windup(&err(0.16, 0.03)), 0.5),
        "phase 2: 5 x 0.10"
    );
    cost.set_phase(1);
    let mut off = cfg.cost.clone();
    off.shaping.windup = 0.0;
    cost.set_config(&off);
    assert_eq!(cost.windup(&err(0.5, 0.5)), 0.0, "windup 0");
    let mut plain = cfg.cost.clone();
    plain.shaping.enabled = false;
    cost.set_config(&plain);
    assert_eq!(cost.windup(&err(0.5, 0.5)), 0.0, "shaping off");

    // Rollouts from the start state: the plan holding the current targets, and one with the
    // left pad's target 30 cm further in -y (the arm lags it for most of 0.4 s).
    let mut state = Snapshot::default();
    state.fill(&core, 0);
    let hold = current_targets(&core.data, &idx);
    let mut away = hold;
    away[1] -= 0.3;
    let model = core.scene.model.clone();
    let mut data = Data::new(&model).unwrap();
    let nv = model.nv();
    let mut pipe = Pipeline::new(&cfg.controller, idx.clone(), nv, model.timestep_s());
    let steps = (0.4 / model.timestep_s()).round() as usize;
    let mut total = |cost: &Cost, target: &[f64; KNOT_DIM]| {
        let plan = Plan::constant(0.0, 1.0, 3, cfg.planner.interpolation, target);
        rollout(&mut data, &mut pipe, &state, &plan, cost, steps).unwrap()
    };
    let mut on = Cost::for_scenario(&cfg, idx.clone(), 3, core.tracker.goal);
    on.set_rest_from(core.data.qpos());
    let mut without = on.clone();
    without.set_config(&off);
    assert_eq!(
        total(&on, &hold),
        total(&without, &hold),
        "a plan it follows"
    );
    let extra = total(&on, &away) - total(&without, &away);
    // The same steps by hand: the wind-up of each step's tracking errors.
    let mut d = Data::new(&model).unwrap();
    let mut p = Pipeline::new(&cfg.controller, idx.clone(), nv, model.timestep_s());
    state.write_to(&mut d);
    d.ctrl_mut().fill(0.0);
    p.set_scenario(state.scenario);
    p.sync_filter_state(&state.filter);
    let plan = Plan::constant(0.0, 1.0, 3, cfg.planner.interpolation, &away);
    let mut expected = 0.0;
    for k in 0..steps {
        let e = p.step(&mut d, &plan).unwrap();
        let scale = if k + 1 == steps {
            on.terminal_scale()
        } else {
            1.0
        };
        expected += on.windup(&e) * scale;
    }
    assert!(expected > 1.0, "the arm lags a 30 cm step: {expected}");
    assert!(
        (extra - expected).abs() < 1e-6 * expected,
        "{extra} against {expected}"
    );
}
