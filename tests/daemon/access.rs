//! Access control with Zenoh's own mechanisms (user/password authentication + ACL): a
//! `viewer` reads state but cannot move the robot; an `operator` can.

use crate::common::{assert_put_refused, rt, session_as, wait_state, Daemon};
use prost::Message;
use singulate::service::proto;
use std::time::Duration;

#[test]
fn a_viewer_cannot_send_commands_but_an_operator_can() {
    let d = Daemon::start(17484, &["--set", "zenoh.config=\"config/zenoh-acl.json5\""]);
    rt().block_on(async {
        let viewer = session_as(&d, Some(("viewer", "viewer-secret"))).await;
        let operator = session_as(&d, Some(("operator", "operator-secret"))).await;
        let vstates = viewer.declare_subscriber(d.key("state")).await.unwrap();
        // The viewer reads state.
        let st = wait_state(&vstates, Duration::from_secs(10), |_| true).await;
        assert!(st.tick > 0);
        // The viewer's goal is dropped by the daemon's ACL: it is never received or applied.
        let g = proto::Goal {
            header: None,
            id: 77,
            pos: vec![0.0, 0.3, 1.0],
            at_episode_s: None,
        };
        let goal = ("cmd/goal", g.encode_to_vec());
        assert_put_refused(
            &viewer,
            &vstates,
            &d,
            goal,
            "the viewer moved the goal",
            |st| st.last_cmd_id == 77 || st.goal == vec![0.0, 0.3, 1.0],
        )
        .await;
        // The operator's goal goes through, and the viewer's never shows.
        let g = proto::Goal {
            header: None,
            id: 78,
            pos: vec![0.0, 0.25, 0.95],
            at_episode_s: None,
        };
        operator
            .put(d.key("cmd/goal"), g.encode_to_vec())
            .await
            .unwrap();
        wait_state(&vstates, Duration::from_secs(20), |st| {
            assert_ne!(st.last_cmd_id, 77, "the viewer moved the goal");
            st.last_cmd_id == 78 && st.goal == vec![0.0, 0.25, 0.95]
        })
        .await;
        viewer.close().await.unwrap();
        operator.close().await.unwrap();
    });
}
