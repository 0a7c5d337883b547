//! A goal sent by a client moves the box: the daemon in lock-step `modeled` timing (virtual
//! time, so the episode does not depend on how fast this machine is) carries the focus box
//! to the default goal, a client then sends a new goal, and the box ends up near it.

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
    rt().block_on(async {
        let s = session(&d).await;
        let states = s.declare_subscriber(d.key("state")).await.unwrap();
        // Phase 1: the default goal is reached (virtual time; generous wall deadline).
        let st = wait_state(&states, Duration::from_secs(400), |st| {
            dist(&st.boxes[SCENARIO].pos, &st.goal) < tol || st.episode_s > 29.0
        })
        .await;
        let old_goal = st.goal.clone();
        assert!(
            dist(&st.boxes[SCENARIO].pos, &old_goal) < tol,
            "the default goal {old_goal:?} was not reached in the episode (box at {:?})",
            st.boxes[SCENARIO].pos
        );
        let reached_s = st.episode_s;
        // Let the hold settle (the box enters the tolerance still moving).
        let st = wait_state(&states, Duration::from_secs(120), |st| {
            st.episode_s >= reached_s + 1.5
        })
        .await;
        assert!(
            dist(&st.boxes[SCENARIO].pos, &old_goal) < tol,
            "the box was not held at the default goal {old_goal:?} (box at {:?})",
            st.boxes[SCENARIO].pos
        );
        // Phase 2: a new goal 8 cm along x from where the box is now, towards the middle of
        // the layer (the default goal lies in the focus box's own column); to get within
        // the tolerance (5 cm) of it the box must be carried at least 3 cm further.
        let at_send = st.boxes[SCENARIO].pos.clone();
        let cfg = singulate::config::Config::default();
        let side = singulate::cell::scene::box_rest_pos(&cfg.scene, SCENARIO)[0].signum();
        let new_goal = vec![at_send[0] - 0.08 * side, at_send[1], at_send[2]];
        let g = proto::Goal {
            header: None,
            id: 7,
            pos: new_goal.clone(),
        };
        s.put(d.key("cmd/goal"), g.encode_to_vec())
            .encoding(Encoding::APPLICATION_PROTOBUF)
            .await
            .unwrap();
        let st = wait_state(&states, Duration::from_secs(60), |st| st.last_cmd_id == 7).await;
        assert_eq!(st.goal, new_goal, "the new goal is echoed in state");
        let applied_s = st.episode_s;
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
            "default goal reached at {reached_s:.1} s, new goal applied at {applied_s:.1} s, \
             reached at {:.1} s (episode time), the box moved {moved:.3} m",
            st.episode_s
        );
        s.close().await.unwrap();
    });
}
