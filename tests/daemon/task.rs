//! The daemon plans whichever task `episode.task` names, through the same agent as the
//! lock-step episodes: with `config/push.toml` (lock-step `modeled` timing, so the run does
//! not depend on the machine) the pushing pad heads for the focus box's top.

use crate::common::{rt, session, wait_state, Daemon};
use std::time::Duration;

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
        // Box 0 stands at −y, its goal 7 cm further out: the pad of the arm at +y pushes.
        let gap = |st: &singulate::service::proto::State| {
            let (pad, b) = (&st.pads[1].pos, &st.boxes[0].pos);
            let top = [b[0], b[1], b[2] + 0.06];
            (0..3).map(|i| (pad[i] - top[i]).powi(2)).sum::<f64>().sqrt()
        };
        let first = wait_state(&states, Duration::from_secs(60), |_| true).await;
        assert!(first.goal[1] < -0.13, "the push goal, not the lift goal: {:?}", first.goal);
        let start_gap = gap(&first);
        let near = 2.0 / 3.0 * start_gap;
        let st = wait_state(&states, Duration::from_secs(300), |st| {
            gap(st) < near || st.episode_s > 8.0
        })
        .await;
        assert!(
            gap(&st) < near,
            "after {:.1} s the pushing pad is {:.3} m from the box top ({start_gap:.3} m at the start)",
            st.episode_s,
            gap(&st)
        );
    });
}
