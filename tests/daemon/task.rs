//! The daemon plans whichever task `episode.task` names, through the same agent as the
//! lock-step episodes: with `config/push.toml` (lock-step `modeled` timing, so the run does
//! not depend on the machine) the pushing pad heads for the focus box's top.

use crate::common::{rt, session, wait_state, Daemon};
use prost::Message;
use singulate::service::proto;
use std::time::Duration;
use zenoh::bytes::Encoding;

/// Distance of the pad of the arm at +y to the top of box 0 (box 0 stands at −y, its goal
/// 7 cm further out: that pad pushes).
fn gap(st: &proto::State) -> f64 {
    let (pad, b) = (&st.pads[1].pos, &st.boxes[0].pos);
    let top = [b[0], b[1], b[2] + 0.06];
    (0..3)
        .map(|i| (pad[i] - top[i]).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn the_daemon_plans_the_push_task_from_its_config() {
    let d = Daemon::start(
        17474,
        &[
            "--config",
            "config/push.toml",
            "--timing",
            "modeled",
            "--set",
            "episode.scenario=0",
            "--set",
            "episode.auto_reset=false",
        ],
    );
    rt().block_on(async {
        let s = session(&d).await;
        let states = s.declare_subscriber(d.key("state")).await.unwrap();
        wait_state(&states, Duration::from_secs(60), |_| true).await;
        // Virtual time runs ahead of this client: start an episode of our own and follow
        // it from its first state.
        let reset = proto::Reset {
            header: None,
            id: 77,
            scenario: Some(0),
            seed: None,
        };
        s.put(d.key("cmd/reset"), reset.encode_to_vec())
            .encoding(Encoding::APPLICATION_PROTOBUF)
            .await
            .unwrap();
        let first = wait_state(&states, Duration::from_secs(60), |st| {
            st.last_cmd_id == 77 && st.episode_s < 0.5
        })
        .await;
        assert!(
            first.goal[1] < -0.13,
            "the push goal, not the lift goal: {:?}",
            first.goal
        );
        let start_gap = gap(&first);
        let near = 2.0 / 3.0 * start_gap;
        let mut closest = start_gap;
        wait_state(&states, Duration::from_secs(300), |st| {
            closest = closest.min(gap(st));
            closest < near || st.episode_s > 8.0
        })
        .await;
        assert!(
            closest < near,
            "in 8 s the pushing pad came no closer than {closest:.3} m to the box top \
             ({start_gap:.3} m at the start)"
        );
    });
}
