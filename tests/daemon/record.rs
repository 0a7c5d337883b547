//! Recording and replay: a realtime daemon recorded to MCAP (`run --record`) is read by the
//! reference Python MCAP reader with only the schemas embedded in the file; `singulate
//! replay` re-simulates its plant bit for bit and re-runs its planner to the recorded plan;
//! replay notices a recording that was tampered with; bad files get clear errors.

use crate::common;
use crate::common::OutputWithin;

use crate::common::{rt, session, wait_state, Daemon};
use prost::Message;
use singulate::service::proto;
use singulate::service::replay::{replay_plant, Recording};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// Whether `v` has the field `key`, and it is null (absent from the JSON is not null: a
/// renamed field must fail the check).
fn null_field(v: &serde_json::Value, key: &str) -> bool {
    v.get(key).is_some_and(serde_json::Value::is_null)
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("singulate-rec-{}-{name}", std::process::id()))
}

fn replay(args: &[&str]) -> (bool, serde_json::Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_singulate"))
        .arg("replay")
        .args(args)
        .output_within();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    // What a replay that succeeded prints on stdout is JSON (a render prints nothing there);
    // only a failed one may print something else.
    let v = match serde_json::from_str(&stdout) {
        Ok(v) => v,
        Err(e) if out.status.success() && !stdout.trim().is_empty() => {
            panic!("replay printed something other than JSON ({e}): {stdout}")
        }
        Err(_) => serde_json::Value::Null,
    };
    (
        out.status.success(),
        v,
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// A realtime daemon, recorded while it takes a goal, a wrench on a box and a live
/// parameter change, then stopped with SIGINT.
fn record_a_run(path: &Path) {
    let file = path.display().to_string();
    let d = Daemon::start(17481, &["--record", &file]);
    rt().block_on(async {
        let s = session(&d).await;
        let states = s.declare_subscriber(d.key("state")).await.unwrap();
        wait_state(&states, Duration::from_secs(10), |st| st.tick > 250).await;
        let goal = proto::Goal {
            id: 71,
            pos: vec![0.02, 0.3, 0.95],
            ..Default::default()
        };
        s.put(d.key("cmd/goal"), goal.encode_to_vec())
            .await
            .unwrap();
        wait_state(&states, Duration::from_secs(3), |st| st.last_cmd_id == 71).await;
        let push = proto::Perturb {
            id: 72,
            body: "box0".into(),
            force: vec![3.0, 0.0, 0.0],
            duration_s: 0.2,
            ..Default::default()
        };
        s.put(d.key("cmd/perturb"), push.encode_to_vec())
            .await
            .unwrap();
        wait_state(&states, Duration::from_secs(3), |st| st.last_cmd_id == 72).await;
        let set = proto::ParamsRequest {
            key: String::new(),
            set: vec!["controller.filter_cutoff_hz=4.0".into()],
        };
        let r = s
            .get(d.key("params"))
            .payload(set.encode_to_vec())
            .encoding(zenoh::bytes::Encoding::APPLICATION_PROTOBUF)
            .timeout(Duration::from_secs(5))
            .await
            .unwrap();
        let reply = r.recv_async().await.unwrap();
        let reply = proto::ParamsReply::decode(&*reply.result().unwrap().payload().to_bytes());
        assert!(reply.unwrap().ok, "the live set was refused");
        let now = wait_state(&states, Duration::from_secs(3), |_| true)
            .await
            .tick;
        wait_state(&states, Duration::from_secs(10), |st| st.tick > now + 1000).await;
        s.close().await.unwrap();
    });
    assert!(d.interrupt().success());
}

#[test]
fn a_realtime_recording_replays_bit_for_bit_and_reads_in_any_mcap_tool() {
    let path = tmp("run.mcap");
    record_a_run(&path);
    // The replays take the machine too (after the daemon, which held it while it ran).
    let _machine = crate::common::exclusive();
    let file = path.display().to_string();

    // The reference reader decodes every channel from the embedded schemas; every channel
    // is declared, and every one that had something to say holds messages.
    let v = common::python_json("tests/python/read_mcap.py", &[&file]);
    let declared = v["channels"].to_string();
    for (topic, _) in singulate::service::record::CHANNELS {
        assert!(
            declared.contains(&format!("\"{topic}\"")),
            "{topic} not declared: {v}"
        );
    }
    for topic in [
        "/recording",
        "/plant/states",
        "/planner/iterations",
        "/commands/received",
        "/commands/applied",
        "/params",
        "/metrics",
        "/scene",
        "/plots/planner",
    ] {
        assert!(v["counts"][topic].as_u64().unwrap_or(0) > 0, "{topic}: {v}");
    }
    assert_eq!(v["first_tick"], 1, "{v}");
    assert_eq!(
        v["scene_entities"],
        serde_json::json!(["cell", "goal", "plan"]),
        "{v}"
    );
    assert_eq!(v["dropped"], serde_json::json!([0, 0]), "{v}");
    assert!(v["iterations_with_input"].as_u64().unwrap() > 5, "{v}");
    // The goal, the wrench and the controller change, as the plant applied them.
    let applied = v["applied"].to_string();
    for what in ["Goal", "Wrench", "Controller"] {
        assert!(applied.contains(what), "{what} not applied: {applied}");
    }

    // The plant, re-simulated from the recorded plans and commands: every state identical.
    let (ok, rep, err) = replay(&[&file]);
    assert!(ok, "{rep} {err}");
    assert!(null_field(&rep, "divergence"), "{rep}");
    assert!(null_field(&rep, "stopped"), "{rep}");
    assert!(rep["ticks"].as_u64().unwrap() > 1200, "{rep}");
    assert!(rep["commands"].as_u64().unwrap() >= 3, "{rep}");
    assert!(rep["plans"].as_u64().unwrap() > 5, "{rep}");

    // The planner re-run to the iteration nearest 2.5 s: the recorded plan exactly.
    let (ok, rep, err) = replay(&[&file, "--replan", "2.5"]);
    assert!(ok, "{rep} {err}");
    assert_eq!(rep["identical"], true, "{rep}");
    assert!(null_field(&rep, "first_different"), "{rep}");
    assert!((rep["time_s"].as_f64().unwrap() - 2.5).abs() < 0.5, "{rep}");

    // The comparison has teeth: without the wrench, the replayed boxes part from the
    // recorded ones.
    let mut rec = Recording::read(&path).unwrap();
    rec.applied.retain(|c| !c.command_json.contains("Wrench"));
    let rep = replay_plant(&rec).unwrap();
    let d = rep
        .divergence
        .expect("a replay without the wrench diverges");
    assert!(d.field == "qpos" || d.field == "qvel", "{d:?}");
    // A hand-edited recording is an error, not a panic: a short batch, a wrench on a body
    // the model lacks, a plan without knots.
    let mut bad = Recording::read(&path).unwrap();
    bad.states[0].qpos.pop();
    let e = replay_plant(&bad).unwrap_err().to_string();
    assert!(e.contains("state batch at tick 1"), "{e}");
    let mut bad = Recording::read(&path).unwrap();
    let w = bad
        .applied
        .iter_mut()
        .find(|c| c.command_json.contains("Wrench"))
        .unwrap();
    w.command_json = w
        .command_json
        .replacen("\"body\":", "\"body\":99999,\"was\":", 1);
    assert!(replay_plant(&bad).is_ok_and(|r| r.divergence.is_some()));
    let mut bad = Recording::read(&path).unwrap();
    bad.iterations[0].plan.as_mut().unwrap().knot_times.clear();
    let e = replay_plant(&bad).unwrap_err().to_string();
    assert!(e.contains("do not make a plan"), "{e}");
    let _ = std::fs::remove_file(&path);
}

#[test]
fn a_lock_step_episode_recording_replays_bit_for_bit() {
    let _machine = crate::common::exclusive();
    let dir = tmp("episodes");
    let out = Command::new(env!("CARGO_BIN_EXE_singulate"))
        .args([
            "episode",
            "--scenario",
            "1",
            "--seed",
            "5",
            "--timing",
            "modeled",
        ])
        .args([
            "--set",
            "episode.duration_s=2.0",
            "--record",
            &dir.display().to_string(),
        ])
        .output_within();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let file = dir.join("scenario1_seed5.mcap").display().to_string();
    let (ok, rep, err) = replay(&[&file]);
    assert!(ok, "{rep} {err}");
    assert!(null_field(&rep, "divergence"), "{rep}");
    // 2 s at 500 Hz (the last replan's ticks may run past the end by less than one replan).
    let ticks = rep["ticks"].as_u64().unwrap();
    assert!((1000..=1100).contains(&ticks), "{rep}");
    assert!(rep["plans"].as_u64().unwrap() > 5, "{rep}");
    let v = common::python_json("tests/python/read_mcap.py", &[&file]);
    assert_eq!(v["counts"]["/episodes"], 1, "{v}");
    // Rendered from the recorded states: one segment (no reset), frames every 0.2 s.
    let frames = dir.join("frames");
    let fr = frames.display().to_string();
    let (ok, seg, err) = replay(&[&file, "--render", &fr]);
    assert!(ok, "{err}");
    // One segment: stdout is a single JSON line (two would not parse as one value).
    assert!(seg.is_object(), "{seg}");
    assert!(seg["end_s"].as_f64().unwrap() >= 1.99, "{seg}");
    let (ok, _, err) = replay(&[&file, "--render", &fr, "--segment", "0", "--to", "1.0"]);
    assert!(ok, "{err}");
    let n = std::fs::read_dir(&frames).unwrap().count();
    // frame_0000..frame_0005 at 0, 0.2, ..., 1.0 s and strip.png (the last may fall just past 1.0).
    assert!((6..=7).contains(&n), "{n} files");
    assert!(frames.join("strip.png").exists());
    let (ok, _, err) = replay(&[&file, "--render", &fr, "--segment", "3"]);
    assert!(!ok && err.contains("segment 3"), "{err}");
    // Re-running its planner is the episode itself: the answer says how.
    let (ok, _, err) = replay(&[&file, "--replan", "1.0"]);
    assert!(
        !ok && err.contains("singulate episode --scenario 1 --seed 5"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A realtime daemon holding a rate (`planner.target_hz`) chooses each iteration's N and
/// rollout step from the wall clock; its recording replans to the recorded plan because the
/// replay takes the N and step each iteration was recorded with, not the ones its own
/// timing model would choose (here made to choose the full `planner.rollouts` at
/// `planner.dt_s` by a modeled machine 100 times as fast). At 60 Hz the full N at 10 ms
/// (780 steps in 16.7 ms) is beyond this machine, so the recording has coarser steps.
#[test]
fn a_rate_holding_recording_replans_with_the_recorded_rollouts() {
    let path = tmp("rate.mcap");
    let file = path.display().to_string();
    let d = Daemon::start(17486, &["--record", &file, "--set", "planner.target_hz=60"]);
    rt().block_on(async {
        let s = session(&d).await;
        let states = s.declare_subscriber(d.key("state")).await.unwrap();
        wait_state(&states, Duration::from_secs(20), |st| st.tick > 1500).await;
        s.close().await.unwrap();
    });
    assert!(d.interrupt().success());
    let _machine = crate::common::exclusive();
    let mut rec = Recording::read(&path).unwrap();
    let full = rec.cfg.planner.rollouts as u32;
    let chosen: Vec<(u32, u32)> = rec
        .iterations
        .iter()
        .filter_map(|it| it.plan.as_ref().map(|p| (p.rollouts, p.rollout_stride)))
        .collect();
    assert!(
        chosen.iter().any(|&(n, m)| n > 0 && (n < full || m > 1)),
        "rate holding never left N = {full} at planner.dt_s: {chosen:?}"
    );
    assert!(
        chosen.iter().any(|&(_, m)| m > 1),
        "no coarser rollout step recorded: {chosen:?}"
    );
    rec.cfg.timing.steps_per_s *= 100.0;
    let t = rec
        .iterations
        .last()
        .unwrap()
        .input
        .as_ref()
        .unwrap()
        .time_s;
    let rep = singulate::service::replay::replay_planner(&rec, t).unwrap();
    assert!(rep.identical, "{rep:?}");
    let _ = std::fs::remove_file(&path);
}

#[test]
fn bad_recordings_and_paths_get_clear_errors() {
    // Every `singulate` this test runs holds the machine (the daemon below takes it itself).
    let machine = crate::common::exclusive();
    // Not MCAP at all.
    let (ok, _, err) = replay(&["Cargo.toml"]);
    assert!(!ok && err.contains("not an MCAP file"), "{err}");
    // Missing.
    let (ok, _, err) = replay(&["/nonexistent/run.mcap"]);
    assert!(!ok && err.contains("/nonexistent/run.mcap"), "{err}");
    // A valid MCAP file from elsewhere.
    let foreign = tmp("foreign.mcap");
    {
        let f = std::io::BufWriter::new(std::fs::File::create(&foreign).unwrap());
        let mut w = mcap::Writer::new(f).unwrap();
        let ch = w
            .add_channel(0, "/chatter", "json", &Default::default())
            .unwrap();
        let h = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 1,
            log_time: 1,
            publish_time: 1,
        };
        w.write_to_known_channel(&h, b"{}").unwrap();
        w.finish().unwrap();
    }
    let (ok, _, err) = replay(&[&foreign.display().to_string()]);
    assert!(!ok && err.contains("not a singulate recording"), "{err}");
    // A recording cut short, as by a crash: named as truncated.
    let short = tmp("short.mcap");
    let full = tmp("full.mcap");
    drop(machine);
    let d = Daemon::start(17482, &["--record", &full.display().to_string()]);
    rt().block_on(async {
        let s = session(&d).await;
        let states = s.declare_subscriber(d.key("state")).await.unwrap();
        wait_state(&states, Duration::from_secs(10), |st| st.tick > 500).await;
        s.close().await.unwrap();
    });
    assert!(d.interrupt().success());
    let _machine = crate::common::exclusive();
    let bytes = std::fs::read(&full).unwrap();
    std::fs::write(&short, &bytes[..bytes.len() / 2]).unwrap();
    let (ok, _, err) = replay(&[&short.display().to_string()]);
    assert!(!ok && err.contains("truncated"), "{err}");
    // A recording the daemon cannot create: it says so and does not start.
    let out = Command::new(env!("CARGO_BIN_EXE_singulate"))
        .args([
            "run",
            "--duration-s",
            "5",
            "--record",
            "/nonexistent/dir/run.mcap",
        ])
        .args(["--listen", "tcp/127.0.0.1:17483"])
        .output_within();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("/nonexistent/dir/run.mcap"), "{err}");
    for p in [foreign, short, full] {
        let _ = std::fs::remove_file(p);
    }
}
