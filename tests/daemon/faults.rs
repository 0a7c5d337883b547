//! Faults in the loop: a stalled planner, a diverged simulation, a panicking rollout worker.
//! Each test asserts the daemon reports the fault on `errors` and keeps publishing state.

use crate::common;

use crate::common::{next_error, rt, session, still_publishing, wait_error, wait_state, Daemon};
use prost::Message;
use singulate::service::proto;
use std::time::Duration;

async fn set(s: &zenoh::Session, d: &Daemon, kv: &str) {
    let req = proto::ParamsRequest {
        key: String::new(),
        set: vec![kv.into()],
    };
    let rep: proto::ParamsReply =
        common::query(s, &d.key("params"), Some(req.encode_to_vec())).await;
    assert!(rep.ok, "{kv}: {}", rep.reason);
}

#[test]
fn a_stalled_planner_leaves_the_plant_holding_and_is_reported() {
    let d = Daemon::start(
        17471,
        &[
            "--set",
            "plant.max_plan_age_s=1.0",
            "--set",
            "planner.rollouts=8",
        ],
    );
    rt().block_on(async {
        let s = session(&d).await;
        let states = s.declare_subscriber(d.key("state")).await.unwrap();
        let errors = s.declare_subscriber(d.key("errors")).await.unwrap();
        let episodes = s.declare_subscriber(d.key("episode")).await.unwrap();
        wait_state(&states, Duration::from_secs(10), |st| st.plan_seq > 2).await;
        // A stale report from start-up (a slow first replan) must not stand in for the stall's.
        while let Ok(Some(_)) = errors.try_recv() {}
        set(&s, &d, "fault.stall_s=3.0").await;
        // Skips the reports of an episode reset (a plan predating it is held too, for that
        // reason): the stall's own report names the age bound.
        let stale = next_error(&errors, Duration::from_secs(5), "max_plan_age_s").await;
        if stale.is_none() {
            // An episode that ended in the one second before the age report: say which.
            let mut ended = Vec::new();
            while let Ok(Some(e)) = episodes.try_recv() {
                let e = proto::Episode::decode(&*e.payload().to_bytes()).unwrap_or_default();
                ended.push(format!(
                    "{} (scenario {}): {}",
                    e.outcome, e.scenario, e.json
                ));
            }
            panic!("no stale-plan report within 5 s; episodes ended: {ended:?}");
        }
        assert!(stale.unwrap().contains("holding the pads still"));
        episodes.undeclare().await.unwrap();
        // The plant keeps stepping and publishing on the old plan / the hold: the plan in
        // use grows older than the bound, and the plant's tick keeps rising.
        wait_state(&states, Duration::from_secs(5), |st| st.plan_age_s > 1.0).await;
        still_publishing(&states).await;
        set(&s, &d, "fault.stall_s=0").await;
        wait_error(&errors, Duration::from_secs(10), "following plans again").await;
        s.close().await.unwrap();
    });
}

#[test]
fn a_diverged_simulation_resets_the_episode_and_is_reported() {
    let d = Daemon::start(17472, &[]);
    rt().block_on(async {
        let s = session(&d).await;
        let states = s.declare_subscriber(d.key("state")).await.unwrap();
        let errors = s.declare_subscriber(d.key("errors")).await.unwrap();
        let before = wait_state(&states, Duration::from_secs(10), |st| st.episode_s > 1.0).await;
        set(&s, &d, "fault.diverge=true").await;
        let why = wait_error(&errors, Duration::from_secs(5), "episode reset").await;
        assert!(
            why.contains("diverged") || why.contains("bad qvel"),
            "{why}"
        );
        let after = wait_state(&states, Duration::from_secs(3), |st| {
            st.episode_s < before.episode_s
        })
        .await;
        assert!(after.q.iter().all(|v| v.is_finite()));
        still_publishing(&states).await;
        s.close().await.unwrap();
    });
}

#[test]
fn a_panicking_rollout_worker_is_caught_and_reported() {
    let d = Daemon::start(17473, &[]);
    rt().block_on(async {
        let s = session(&d).await;
        let states = s.declare_subscriber(d.key("state")).await.unwrap();
        let errors = s.declare_subscriber(d.key("errors")).await.unwrap();
        let st0 = wait_state(&states, Duration::from_secs(10), |st| st.plan_seq > 1).await;
        set(&s, &d, "fault.panic_worker=true").await;
        wait_error(&errors, Duration::from_secs(5), "panicked").await;
        // Planning goes on: new plans keep arriving.
        wait_state(&states, Duration::from_secs(5), |st| {
            st.plan_seq > st0.plan_seq + 5
        })
        .await;
        still_publishing(&states).await;
        s.close().await.unwrap();
    });
}
