//! Strict decoding and consistent encodings against a JSON daemon on loopback: unknown
//! fields refused with the field named (JSON and protobuf), replies in JSON for every
//! queryable, unknown keys apart from keys that cannot change live, and a quiet CLI.

use crate::common;
use crate::common::OutputWithin;

use crate::common::{rt, session, wait_error, wait_state, Daemon};
use prost::Message;
use singulate::service::proto;
use std::process::Command;
use std::time::Duration;
use zenoh::bytes::Encoding;

/// One query; the reply's encoding and payload.
async fn ask(
    s: &zenoh::Session,
    key: &str,
    body: Option<(&[u8], Encoding)>,
) -> (Encoding, Vec<u8>) {
    let mut g = s.get(key).timeout(Duration::from_secs(5));
    if let Some((b, e)) = body {
        g = g.payload(b.to_vec()).encoding(e);
    }
    let r = g.await.unwrap().recv_async().await.unwrap();
    let sample = r.result().unwrap();
    (
        sample.encoding().clone(),
        sample.payload().to_bytes().to_vec(),
    )
}

fn json(payload: &[u8]) -> serde_json::Value {
    serde_json::from_slice(payload).expect("a JSON reply")
}

#[test]
fn unknown_fields_keys_and_encodings_under_json() {
    let d = Daemon::start(17466, &["--set", "zenoh.encoding=\"json\""]);
    rt().block_on(async {
        let s = session(&d).await;
        let states = s.declare_subscriber(d.key("state")).await.unwrap();
        let errors = s.declare_subscriber(d.key("errors")).await.unwrap();
        // The daemon is up once it publishes (JSON) state.
        let first = tokio::time::timeout(Duration::from_secs(10), states.recv_async()).await;
        assert!(json(&first.unwrap().unwrap().payload().to_bytes())["tick"].is_number());
        // Undeclared once read: an undrained subscriber's queue fills at 100 Hz and then
        // stalls the session's replies.
        states.undeclare().await.unwrap();
        let (params, status) = (d.key("params"), d.key("status"));
        // Every queryable answers JSON when the query carries no encoding.
        let (enc, st) = ask(&s, &status, None).await;
        assert_eq!(enc, Encoding::APPLICATION_JSON);
        assert_eq!(json(&st)["timing"], "realtime");
        let (enc, all) = ask(&s, &params, None).await;
        assert_eq!(enc, Encoding::APPLICATION_JSON);
        assert_eq!(json(&all)["ok"], true);
        // A JSON body in a shape the API does not have: refused, the field named, the
        // message's fields listed; nothing set.
        let body: &[u8] = br#"{"planner.rollouts": -5}"#;
        let (_, r) = ask(&s, &params, Some((body, Encoding::APPLICATION_JSON))).await;
        let r = json(&r);
        let why = r["reason"].as_str().unwrap();
        assert_eq!(r["ok"], false, "{r}");
        assert!(
            why.contains("planner.rollouts") && why.contains("`set`"),
            "{why}"
        );
        // Unknown key versus a key that cannot change live.
        let set = |kv: &str| format!(r#"{{"set": ["{kv}"]}}"#);
        let (_, r) = ask(
            &s,
            &params,
            Some((set("no.such.key=1").as_bytes(), Encoding::APPLICATION_JSON)),
        )
        .await;
        let why = json(&r)["reason"].as_str().unwrap().to_string();
        assert!(why.contains("unknown key `no.such.key`"), "{why}");
        let (_, r) = ask(
            &s,
            &params,
            Some((
                set("scene.box_size_m=0.2").as_bytes(),
                Encoding::APPLICATION_JSON,
            )),
        )
        .await;
        let why = json(&r)["reason"].as_str().unwrap().to_string();
        assert!(
            why.contains("cannot be changed live") && !why.contains("unknown"),
            "{why}"
        );
        // A request that gets and sets at once is refused, not half done: the value it
        // would set (21) is not the one in force after it (the default, 13).
        let both: &[u8] = br#"{"key": "planner.rollouts", "set": ["planner.rollouts=21"]}"#;
        let (_, r) = ask(&s, &params, Some((both, Encoding::APPLICATION_JSON))).await;
        assert_eq!(json(&r)["ok"], false);
        let (_, r) = ask(
            &s,
            &params,
            Some((
                br#"{"key": "planner.rollouts"}"#,
                Encoding::APPLICATION_JSON,
            )),
        )
        .await;
        assert_eq!(json(&r)["values_toml"], "planner.rollouts = 13");
        // A protobuf query gets a protobuf reply.
        let req = proto::ParamsRequest {
            key: "planner.rollouts".into(),
            set: vec![],
        };
        let (enc, r) = ask(
            &s,
            &params,
            Some((&req.encode_to_vec(), Encoding::APPLICATION_PROTOBUF)),
        )
        .await;
        assert_eq!(enc, Encoding::APPLICATION_PROTOBUF);
        assert!(proto::ParamsReply::decode(&*r).unwrap().ok);
        // Commands: an unknown JSON field, and an unknown protobuf field number.
        s.put(
            d.key("cmd/goal"),
            br#"{"pos": [0, 0.3, 0.9], "speed": 1}"#.to_vec(),
        )
        .encoding(Encoding::APPLICATION_JSON)
        .await
        .unwrap();
        let why = wait_error(&errors, Duration::from_secs(5), "speed").await;
        assert!(why.contains("`pos`"), "lists the fields: {why}");
        let mut extra = proto::Goal {
            header: None,
            id: 5,
            pos: vec![0.0, 0.3, 0.9],
            at_episode_s: None,
        }
        .encode_to_vec();
        extra.extend([9 << 3, 1]); // field 9, varint 1
        s.put(d.key("cmd/goal"), extra)
            .encoding(Encoding::APPLICATION_PROTOBUF)
            .await
            .unwrap();
        let why = wait_error(&errors, Duration::from_secs(5), "unknown field number 9").await;
        assert!(why.contains("pos = 3"), "{why}");
        s.close().await.unwrap();
    });
}

#[test]
fn the_client_prints_only_its_answer_and_one_line_when_it_fails() {
    let d = Daemon::start(17467, &[]);
    rt().block_on(async {
        let s = session(&d).await;
        let states = s.declare_subscriber(d.key("state")).await.unwrap();
        wait_state(&states, Duration::from_secs(10), |_| true).await;
        s.close().await.unwrap();
    });
    let client = |endpoint: &str| {
        Command::new(env!("CARGO_BIN_EXE_singulate"))
            .args(["client", "status", "--connect", endpoint])
            .args(["--set", &format!("zenoh.prefix=\"{}\"", d.prefix)])
            .output_within()
    };
    let ok = client(&d.endpoint);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(
        ok.stderr.is_empty(),
        "stderr: {}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&ok.stdout).unwrap();
    assert_eq!(v["timing"], "realtime");
    let bad = client("tcp/127.0.0.1:17499");
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(
        err.contains("tcp/127.0.0.1:17499"),
        "names the endpoint: {err}"
    );
}

/// The same checks with the eclipse-zenoh Python client, as a new user would try them:
/// JSON replies from every queryable, the unknown field named, unknown key apart from
/// not-live key, a refused command's error naming its field, and the daemon still applying
/// the next valid command.
#[test]
fn the_python_client_gets_the_same_strict_answers() {
    let d = Daemon::start(17468, &["--set", "zenoh.encoding=\"json\""]);
    rt().block_on(async {
        session(&d).await.close().await.unwrap(); // waits until alive
    });
    let v = common::python_probe(&["strict", "--connect", &d.endpoint, "--prefix", &d.prefix]);
    assert_eq!(v["status"], "json");
    assert_eq!(v["params"], "json");
    let named = |k: &str, what: &str| {
        let why = v[k].as_str().unwrap_or_default();
        assert!(why.contains(what), "{k}: {why}");
    };
    named("unknown_field", "unknown field `planner.rollouts`");
    named("unknown_key", "unknown key `no.such.key`");
    named("not_live", "cannot be changed live");
    named("unknown_command_field", "unknown field `speed`");
    assert_eq!(v["valid_after"], true);
}
