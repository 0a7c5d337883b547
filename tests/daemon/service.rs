//! The daemon over a real Zenoh session on loopback: each test starts `singulate run` on its
//! own port and waits on conditions with deadlines (no fixed sleeps).

use crate::common;

use crate::common::{rt, session, still_publishing, wait_state, Daemon};
use prost::Message;
use singulate::service::proto;
use std::process::Command;
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;

#[test]
fn state_and_plan_streams_goal_and_perturbations() {
    let d = Daemon::start(17461, &[]);
    rt().block_on(async {
        let s = session(&d).await;
        let states = s.declare_subscriber(d.key("state")).await.unwrap();
        let plans = s.declare_subscriber(d.key("plan")).await.unwrap();
        // State at the configured rate: 100 Hz against the plant's 500 Hz is a publication
        // every 5 plant ticks, on the daemon's own clocks (the median step over 50).
        wait_state(&states, Duration::from_secs(10), |_| true).await;
        let step = common::median_tick_step(&states, 50).await;
        assert!(
            (4..=6).contains(&step),
            "a state every {step} plant ticks (expected 5)"
        );
        // Plans on every replan.
        let p = tokio::time::timeout(Duration::from_secs(5), plans.recv_async())
            .await
            .expect("a plan")
            .unwrap();
        let plan = proto::Plan::decode(&*p.payload().to_bytes()).unwrap();
        assert_eq!(plan.knot_values.len(), plan.knot_times.len() * 12);
        assert!(plan.rollouts >= 2 && plan.compute_s > 0.0);
        // Read once: undeclared, so its queue does not fill while the rest runs.
        plans.undeclare().await.unwrap();

        // A goal changes the planner's goal, echoed in state.
        let g = proto::Goal {
            header: None,
            id: 42,
            pos: vec![0.05, 0.30, 0.95],
            at_episode_s: None,
        };
        s.put(d.key("cmd/goal"), g.encode_to_vec())
            .encoding(Encoding::APPLICATION_PROTOBUF)
            .await
            .unwrap();
        let st = wait_state(&states, Duration::from_secs(3), |st| st.last_cmd_id == 42).await;
        assert_eq!(st.goal, vec![0.05, 0.30, 0.95]);

        // Impulses (wrenches) are applied within a few ticks of their receipt, on the
        // daemon's own clock (received → applied, both stamped by the daemon): the median
        // over 20 commands, so that one late wake-up of a loaded machine does not decide.
        let mut lat = Vec::new();
        for id in 100..120u64 {
            let sent = singulate::sim::unix_ns();
            let w = proto::Perturb {
                id,
                body: "box0".into(),
                force: vec![0.0, 0.0, 0.5],
                duration_s: 0.002,
                ..Default::default()
            };
            s.put(d.key("cmd/perturb"), w.encode_to_vec())
                .await
                .unwrap();
            let st = wait_state(&states, Duration::from_secs(3), |st| st.last_cmd_id == id).await;
            let (rx, applied) = (st.last_cmd_received_unix_ns, st.last_cmd_applied_unix_ns);
            assert!(
                sent <= rx && rx <= applied,
                "sent {sent}, received {rx}, applied {applied}: out of order"
            );
            lat.push((applied - rx) as f64 * 1e-9);
        }
        lat.sort_by(f64::total_cmp);
        let median = lat[lat.len() / 2];
        assert!(
            median < 0.010,
            "received → applied median {median:.4} s over 20 (5 ticks allowed): {lat:?}"
        );

        // A mid-air pose reset of the focus box (JSON, as from a script): the box is lifted
        // from where it rested (measured before) to 1.3 m, and from there it can only fall
        // onto the layer (its top is a box height above the rest) or stay: never above 1.3 m.
        let before = wait_state(&states, Duration::from_secs(3), |_| true).await;
        let z0 = before.boxes[3].pos[2];
        let json = serde_json::json!({"id": 44, "body": "box3", "pos": [0.0, 0.0, 1.3]});
        s.put(d.key("cmd/perturb"), serde_json::to_vec(&json).unwrap())
            .encoding(Encoding::APPLICATION_JSON)
            .await
            .unwrap();
        let st = wait_state(&states, Duration::from_secs(3), |st| st.last_cmd_id == 44).await;
        let z = st.boxes[3].pos[2];
        let size = singulate::config::Config::default().scene.box_size_m;
        assert!(
            z > z0 + size / 2.0 && z <= 1.3 + 1e-9,
            "box3 rested at {z0:.3} m, released at 1.3 m, seen at {z:.3} m"
        );
        s.close().await.unwrap();
    });
}

#[test]
fn params_round_trip_and_bad_values_change_nothing() {
    let d = Daemon::start(17462, &[]);
    rt().block_on(async {
        let s = session(&d).await;
        let ask = |req: proto::ParamsRequest| {
            let s = &s;
            let key = d.key("params");
            async move {
                let r = s
                    .get(&key)
                    .payload(req.encode_to_vec())
                    .timeout(Duration::from_secs(5))
                    .await
                    .unwrap();
                let rep = r.recv_async().await.unwrap();
                proto::ParamsReply::decode(&*rep.result().unwrap().payload().to_bytes()).unwrap()
            }
        };
        let r = ask(proto::ParamsRequest {
            key: "cost.weights.bring".into(),
            set: vec![],
        })
        .await;
        assert!(r.ok);
        assert_eq!(r.values_toml, "cost.weights.bring = 5.0");
        let r = ask(proto::ParamsRequest {
            key: String::new(),
            set: vec!["cost.weights.bring=7.5".into(), "planner.eta_max=12".into()],
        })
        .await;
        assert!(r.ok, "{}", r.reason);
        let r = ask(proto::ParamsRequest {
            key: "cost.weights.bring".into(),
            set: vec![],
        })
        .await;
        assert_eq!(r.values_toml, "cost.weights.bring = 7.5");
        for bad in [
            "planner.rollouts=1",
            "cost.weights.nope=1",
            "scene.box_size_m=0.2",
            "planner.eta_min=nan",
            "no-equals-sign",
        ] {
            let r = ask(proto::ParamsRequest {
                key: String::new(),
                set: vec!["cost.weights.bring=9".into(), bad.into()],
            })
            .await;
            assert!(!r.ok, "{bad} accepted");
            assert!(!r.reason.is_empty(), "{bad}: no reason");
        }
        let r = ask(proto::ParamsRequest {
            key: "cost.weights.bring".into(),
            set: vec![],
        })
        .await;
        assert_eq!(
            r.values_toml, "cost.weights.bring = 7.5",
            "rejected requests change nothing (atomic)"
        );
        let r = ask(proto::ParamsRequest {
            key: "cost.weights.nope".into(),
            set: vec![],
        })
        .await;
        assert!(!r.ok && r.reason.contains("cost.weights.nope"));
        // JSON works too.
        let q = s
            .get(d.key("params"))
            .payload(br#"{"key":"planner.eta_max"}"#.to_vec())
            .encoding(Encoding::APPLICATION_JSON)
            .timeout(Duration::from_secs(5))
            .await
            .unwrap();
        let rep = q.recv_async().await.unwrap();
        let v: serde_json::Value =
            serde_json::from_slice(&rep.result().unwrap().payload().to_bytes()).unwrap();
        assert_eq!(v["values_toml"], "planner.eta_max = 12.0");
        // Status.
        let st: proto::Status = common::query(&s, &d.key("status"), None).await;
        assert_eq!(st.timing, "realtime");
        assert!(st.errors >= 5);
        s.close().await.unwrap();
    });
}

#[test]
fn malformed_payloads_are_reported_and_the_daemon_keeps_publishing() {
    let d = Daemon::start(17463, &[]);
    rt().block_on(async {
        let s = session(&d).await;
        let states = s.declare_subscriber(d.key("state")).await.unwrap();
        let errors = s.declare_subscriber(d.key("errors")).await.unwrap();
        wait_state(&states, Duration::from_secs(10), |_| true).await;
        let huge = proto::Goal {
            header: None,
            id: 1,
            pos: vec![0.0; 100_000],
            at_episode_s: None,
        }
        .encode_to_vec();
        let nan_goal = proto::Goal {
            header: None,
            id: 2,
            pos: vec![f64::NAN, 0.0, 1.0],
            at_episode_s: None,
        }
        .encode_to_vec();
        let bad_body = proto::Perturb {
            id: 3,
            body: "nonexistent".into(),
            force: vec![1.0, 0.0, 0.0],
            duration_s: 0.1,
            ..Default::default()
        }
        .encode_to_vec();
        let huge_force = proto::Perturb {
            id: 4,
            body: "box0".into(),
            force: vec![1e9, 0.0, 0.0],
            duration_s: 0.1,
            ..Default::default()
        }
        .encode_to_vec();
        let bad_scenario = proto::Reset {
            header: None,
            id: 5,
            scenario: Some(99),
            seed: None,
        }
        .encode_to_vec();
        let cases: Vec<(&str, Vec<u8>, Encoding)> = vec![
            (
                "cmd/goal",
                vec![0xff, 0x13, 0x37, 0x00, 0x42],
                Encoding::APPLICATION_PROTOBUF,
            ),
            (
                "cmd/goal",
                b"{\"pos\": \"three\"}".to_vec(),
                Encoding::APPLICATION_JSON,
            ),
            ("cmd/goal", nan_goal, Encoding::APPLICATION_PROTOBUF),
            ("cmd/goal", huge, Encoding::APPLICATION_PROTOBUF),
            (
                "cmd/goal",
                b"{\"pos\": [1, 2]}".to_vec(),
                Encoding::APPLICATION_JSON,
            ),
            ("cmd/perturb", bad_body, Encoding::APPLICATION_PROTOBUF),
            ("cmd/perturb", huge_force, Encoding::APPLICATION_PROTOBUF),
            (
                "cmd/perturb",
                b"not json".to_vec(),
                Encoding::APPLICATION_JSON,
            ),
            ("cmd/reset", bad_scenario, Encoding::APPLICATION_PROTOBUF),
            (
                "cmd/reset",
                vec![0x08, 0x96],
                Encoding::APPLICATION_PROTOBUF,
            ),
        ];
        let n = cases.len();
        for (k, p, e) in cases {
            s.put(d.key(k), p).encoding(e).await.unwrap();
        }
        let mut reasons = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(5);
        while reasons.len() < n {
            let left = deadline.saturating_duration_since(Instant::now());
            let e = tokio::time::timeout(left, errors.recv_async())
                .await
                .expect("an error per bad command")
                .unwrap();
            let m = proto::Error::decode(&*e.payload().to_bytes()).unwrap();
            assert!(!m.reason.is_empty());
            // The planner's own reports (rate holding degraded on a busy machine) are not
            // answers to these commands.
            if m.key == "planner" {
                continue;
            }
            reasons.push(format!("{}: {}", m.key, m.reason));
        }
        assert!(reasons.iter().any(|r| r.contains("limit")), "{reasons:?}");
        assert!(
            reasons.iter().any(|r| r.contains("nonexistent")),
            "{reasons:?}"
        );
        // Still publishing after the bad input (its counters rise).
        still_publishing(&states).await;
        s.close().await.unwrap();
    });
}

#[test]
fn sigterm_stops_the_daemon_cleanly_and_the_token_goes() {
    let mut d = Daemon::start(17464, &[]);
    let pid = d.child.id();
    rt().block_on(async {
        let s = session(&d).await;
        let alive = s
            .liveliness()
            .declare_subscriber(d.key("alive"))
            .await
            .unwrap();
        unsafe_free_kill(pid);
        let t0 = Instant::now();
        let exit = loop {
            if let Some(st) = d.child.try_wait().unwrap() {
                break st;
            }
            // A deadline, not a latency bound: how fast it stops is a figure to measure
            // over repeats on a quiet machine, not to assert on one sample here.
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "not stopped within 10 s of SIGTERM"
            );
            tokio::time::sleep(Duration::from_millis(10)).await;
        };
        assert!(exit.success(), "clean exit: {exit:?}");
        eprintln!("stopped {:?} after SIGTERM", t0.elapsed());
        // The token's removal is delivered as a DELETE sample.
        let sample = tokio::time::timeout(Duration::from_secs(3), alive.recv_async())
            .await
            .expect("token removal")
            .unwrap();
        assert_eq!(sample.kind(), zenoh::sample::SampleKind::Delete);
        s.close().await.unwrap();
    });
}

fn unsafe_free_kill(pid: u32) {
    let st = Command::new("kill")
        .args(["-TERM", &pid.to_string()])
        .status()
        .unwrap();
    assert!(st.success());
}

#[test]
fn python_example_runs_against_the_daemon() {
    let has_zenoh = {
        let _machine = crate::common::exclusive();
        common::output_within(
            Command::new("python3").args(["-c", "import zenoh"]),
            common::SCRIPT_DEADLINE,
        )
        .status
        .success()
    };
    if !has_zenoh {
        panic!("python3 with eclipse-zenoh is required (scripts/setup-debian.sh installs it)");
    }
    // The plain daemon (protobuf, its default), as the README runs it.
    let d = Daemon::start(17465, &[]);
    rt().block_on(async {
        let s = session(&d).await; // waits until alive
        s.close().await.unwrap();
    });
    let out = common::output_within(
        Command::new("python3").args([
            "examples/python/client.py",
            "--connect",
            &d.endpoint,
            "--prefix",
            &d.prefix,
            "--count",
            "10",
        ]),
        common::SCRIPT_DEADLINE,
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "python client failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("\"ok\": true"), "{stdout}");
}

#[test]
fn episode_records_count_the_episode_s_replans() {
    // Short episodes: each ends with a record on `episode`, whose replans are the plans the
    // planner published during that episode (the plant thread counts them from the plans'
    // sequence numbers), labelled with the daemon's timing mode.
    for (port, timing) in [(17466, "realtime"), (17467, "modeled")] {
        let d = Daemon::start(
            port,
            &["--timing", timing, "--set", "episode.duration_s=1.5"],
        );
        rt().block_on(async {
            let s = session(&d).await;
            let eps = s.declare_subscriber(d.key("episode")).await.unwrap();
            for k in 0..2 {
                let m = tokio::time::timeout(Duration::from_secs(60), eps.recv_async())
                    .await
                    .expect("an episode record")
                    .unwrap();
                let e = proto::Episode::decode(&*m.payload().to_bytes()).unwrap();
                let v: serde_json::Value = serde_json::from_str(&e.json).unwrap();
                let replans = v["replans"].as_u64().unwrap();
                assert!(
                    replans >= 1,
                    "{timing} episode {k}: {replans} replans in {}",
                    e.json
                );
                assert!(v["replan_hz"].as_f64().unwrap() > 0.0, "{}", e.json);
                assert_eq!(v["timing"], timing, "{}", e.json);
                assert_eq!(e.outcome, "timeout");
            }
            s.close().await.unwrap();
        });
    }
}
