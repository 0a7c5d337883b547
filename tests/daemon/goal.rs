//! A goal sent by a client moves the box: the daemon in lock-step `modeled` timing (virtual
//! time, so the episode does not depend on how fast this machine is) carries the focus box
//! to the default goal; a new goal the client scheduled for a later episode time then
//! applies at that tick, and the box ends up near it.

use crate::common::{rt, session, wait_state, Daemon};
use prost::Message;
use singulate::service::proto;
use std::time::Duration;
use zenoh::bytes::Encoding;

/// Scenario and planner seed of an episode that reaches the default goal early (see
/// results/default/README.md); the rest of the config is the shipped default.
const SCENARIO: usize = 3;
const SEED: u64 = 3008;

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn a_client_goal_moves_the_box_to_it() {
    let scenario = format!("episode.scenario={SCENARIO}");
    let seed = format!("planner.seed={SEED}");
    let d = Daemon::start(
        17471,
        &[
            "--timing",
            "modeled",
            "--set",
            &scenario,
            "--set",
            &seed,
            "--set",
            "episode.auto_reset=false",
            "--duration-s",
            "600",
        ],
    );
    let tol = singulate::config::Config::default()
        .episode
        .goal_tolerance_m;
    // Phase 2's goal, sent before the episode gets there and applied at its episode time:
    // 8 cm along x from the default goal, towards the middle of the layer (the default goal
    // lies in the focus box's own column); the box must be carried at least 3 cm further
    // than the default goal's tolerance (5 cm). Scheduled, it lands at the same tick however
    // fast this machine relays it, so the episode is the same on every run.
    const AT_S: f64 = 14.0;
    let cfg = singulate::config::Config::default();
    let default_goal = singulate::cell::scene::goal_for(&cfg.scene, SCENARIO);
    let side = singulate::cell::scene::box_rest_pos(&cfg.scene, SCENARIO)[0].signum();
    let new_goal = vec![
        default_goal[0] - 0.08 * side,
        default_goal[1],
        default_goal[2],
    ];
    rt().block_on(async {
        let s = session(&d).await;
        let states = s.declare_subscriber(d.key("state")).await.unwrap();
        let g = proto::Goal {
            header: None,
            id: 7,
            pos: new_goal.clone(),
            at_episode_s: Some(AT_S),
        };
        s.put(d.key("cmd/goal"), g.encode_to_vec())
            .encoding(Encoding::APPLICATION_PROTOBUF)
            .await
            .unwrap();
        // Phase 1: the default goal is reached and held before the new one applies
        // (virtual time; generous wall deadlines).
        let st = wait_state(&states, Duration::from_secs(400), |st| {
            dist(&st.boxes[SCENARIO].pos, &st.goal) < tol || st.last_cmd_id == 7
        })
        .await;
        assert_eq!(st.goal, default_goal.to_vec(), "the new goal applied early");
        assert!(
            st.episode_s < AT_S - 1.5,
            "the default goal was reached only at {:.1} s (box at {:?})",
            st.episode_s,
            st.boxes[SCENARIO].pos
        );
        let reached_s = st.episode_s;
        let st = wait_state(&states, Duration::from_secs(400), |st| {
            st.episode_s >= AT_S - 0.1 || st.last_cmd_id == 7
        })
        .await;
        assert!(
            dist(&st.boxes[SCENARIO].pos, &default_goal) < tol,
            "the box was not held at the default goal {default_goal:?} (box at {:?})",
            st.boxes[SCENARIO].pos
        );
        // Applied at its episode time, never before it. (The plant applies it at the tick;
        // in lock-step timing states are published on the wall clock, so the first one that
        // shows it may be a few ticks of virtual time later.)
        let st = wait_state(&states, Duration::from_secs(120), |st| st.last_cmd_id == 7).await;
        assert_eq!(st.goal, new_goal, "the new goal is echoed in state");
        let applied_s = st.episode_s;
        assert!(
            (AT_S..AT_S + 0.25).contains(&applied_s),
            "scheduled for {AT_S} s, first seen applied at {applied_s} s"
        );
        let at_send = st.boxes[SCENARIO].pos.clone();
        let st = wait_state(&states, Duration::from_secs(400), |st| {
            dist(&st.boxes[SCENARIO].pos, &new_goal) < tol || st.episode_s > 29.5
        })
        .await;
        let box_pos = st.boxes[SCENARIO].pos.clone();
        assert!(
            dist(&box_pos, &new_goal) < tol,
            "box at {box_pos:?} not within {tol} m of the new goal {new_goal:?} by {:.1} s \
             (default goal reached at {reached_s:.1} s, new goal applied at {applied_s:.1} s)",
            st.episode_s
        );
        let moved = dist(&box_pos, &at_send);
        assert!(moved > 0.03, "the box moved only {moved:.3} m");
        eprintln!(
            "default goal reached at {reached_s:.1} s, new goal applied at {applied_s:.3} s, \
             reached at {:.1} s (episode time), the box moved {moved:.3} m",
            st.episode_s
        );
        s.close().await.unwrap();
    });
}
