//! The wire contract of `proto/singulate.proto`: the protobuf bytes and the JSON of a few
//! messages with known values are pinned literally (recorded from the types that the removed
//! `scripts/gen-proto.py` generated, before `build.rs` generated them), as are the JSON
//! defaults, strict decoding, the field lists and the FileDescriptorSet recordings embed.

use prost::Message;
use singulate::service::codec;
use singulate::service::proto::{self, Fields};
use singulate::service::record::{CHANNELS, FDSET};

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn header() -> Option<proto::Header> {
    Some(proto::Header {
        schema_version: proto::SCHEMA_VERSION,
        seq: 300,
        stamp_unix_ns: 1_700_000_000_123_456_789,
        sim_time_s: 1.25,
    })
}

fn status() -> proto::Status {
    proto::Status {
        version: "0.1.0".into(),
        uptime_s: 12.5,
        timing: "modeled".into(),
        planner: "cem".into(),
        scenario: 3,
        episodes: 7,
        replans: 1234,
        commands: 0,
        errors: 2,
        rollouts: 64,
        ..Default::default()
    }
}

fn goal() -> proto::Goal {
    proto::Goal {
        header: header(),
        id: 42,
        pos: vec![0.5, -0.25, 1.0],
        at_episode_s: None,
    }
}

fn reset() -> proto::Reset {
    proto::Reset {
        header: None,
        id: 9,
        scenario: Some(0),
        seed: None,
    }
}

fn state() -> proto::State {
    proto::State {
        header: header(),
        tick: 5,
        q: vec![0.1, 0.2],
        pads: vec![proto::Pose {
            pos: vec![1.0, 2.0, 3.0],
            quat: vec![1.0, 0.0, 0.0, 0.0],
        }],
        pallet: Some(proto::Pose::default()),
        outcome: "success".into(),
        goal: vec![0.0, 0.0, 0.5],
        last_cmd_received_unix_ns: 1,
        ..Default::default()
    }
}

/// Asserts the protobuf bytes (hex) and the JSON of `m`, and that both decode back to it.
fn pin<M>(m: &M, pb: &str, json: &str)
where
    M: Message
        + Default
        + PartialEq
        + std::fmt::Debug
        + serde::Serialize
        + serde::de::DeserializeOwned,
{
    assert_eq!(hex(&m.encode_to_vec()), pb, "protobuf of {m:?}");
    assert_eq!(serde_json::to_string(m).unwrap(), json, "JSON of {m:?}");
    assert_eq!(&M::decode(m.encode_to_vec().as_slice()).unwrap(), m);
    assert_eq!(&serde_json::from_str::<M>(json).unwrap(), m);
}

#[test]
fn encodings_are_pinned() {
    pin(
        &status(),
        concat!(
            "0a05302e312e301100000000000029401a076d6f64656c6564220363656d2803300738d209480250",
            "40",
        ),
        "{\"version\":\"0.1.0\",\"uptime_s\":12.5,\"timing\":\"modeled\",\"planner\":\"cem\",\"scenario\":3,\"episodes\":7,\"replans\":1234,\"commands\":0,\"errors\":2,\"rollouts\":64,\"replan_hz\":0.0,\"target_hz\":0.0,\"rollouts_now\":0,\"degraded\":false,\"mass_estimate_kg\":0.0,\"mass_sigma_kg\":0.0,\"mass_model_kg\":0.0,\"rollout_dt_s\":0.0}",
    );
    pin(
        &goal(),
        concat!(
            "0a18080110ac0218959a97ece39fe7cb1721000000000000f43f102a1a18000000000000e03f0000",
            "00000000d0bf000000000000f03f",
        ),
        "{\"header\":{\"schema_version\":1,\"seq\":300,\"stamp_unix_ns\":1700000000123456789,\"sim_time_s\":1.25},\"id\":42,\"pos\":[0.5,-0.25,1.0],\"at_episode_s\":null}",
    );
    pin(
        &reset(),
        "10091800",
        "{\"header\":null,\"id\":9,\"scenario\":0,\"seed\":null}",
    );
    pin(
        &state(),
        concat!(
            "0a18080110ac0218959a97ece39fe7cb1721000000000000f43f10051a109a9999999999b93f9a99",
            "99999999c93f2a3c0a18000000000000f03f00000000000000400000000000000840122000000000",
            "0000f03f0000000000000000000000000000000000000000000000003a005207737563636573737a",
            "1800000000000000000000000000000000000000000000e03f880101",
        ),
        "{\"header\":{\"schema_version\":1,\"seq\":300,\"stamp_unix_ns\":1700000000123456789,\"sim_time_s\":1.25},\"tick\":5,\"q\":[0.1,0.2],\"qd\":[],\"pads\":[{\"pos\":[1.0,2.0,3.0],\"quat\":[1.0,0.0,0.0,0.0]}],\"boxes\":[],\"pallet\":{\"pos\":[],\"quat\":[]},\"scenario\":0,\"episode_s\":0.0,\"outcome\":\"success\",\"plan_seq\":0,\"plan_age_s\":0.0,\"last_cmd_id\":0,\"last_cmd_applied_unix_ns\":0,\"goal\":[0.0,0.0,0.5],\"wall_time_s\":0.0,\"last_cmd_received_unix_ns\":1}",
    );
    pin(
        &proto::Reset::default(),
        "",
        "{\"header\":null,\"id\":0,\"scenario\":null,\"seed\":null}",
    );
    pin(
        &proto::State::default(),
        "",
        "{\"header\":null,\"tick\":0,\"q\":[],\"qd\":[],\"pads\":[],\"boxes\":[],\"pallet\":null,\"scenario\":0,\"episode_s\":0.0,\"outcome\":\"\",\"plan_seq\":0,\"plan_age_s\":0.0,\"last_cmd_id\":0,\"last_cmd_applied_unix_ns\":0,\"goal\":[],\"wall_time_s\":0.0,\"last_cmd_received_unix_ns\":0}",
    );
}

#[test]
fn json_defaults_and_strictness() {
    // Absent fields take their defaults, explicit nulls too for optional ones.
    let r: proto::Reset = codec::decode(br#"{"id":3,"seed":null}"#, true).unwrap();
    assert_eq!(
        r,
        proto::Reset {
            id: 3,
            ..Default::default()
        }
    );
    let r: proto::Reset = codec::decode(br#"{"scenario":2}"#, true).unwrap();
    assert_eq!(r.scenario, Some(2));
    let g: proto::Goal = codec::decode(br#"{"header":{"seq":4},"pos":[1,2,3]}"#, true).unwrap();
    assert_eq!(g.header.unwrap().seq, 4);
    assert_eq!(g.pos, vec![1.0, 2.0, 3.0]);
    // Unknown fields are refused, in JSON (by name) and in protobuf (by number).
    let e = codec::decode::<proto::Goal>(br#"{"id":1,"posn":[0,0,0]}"#, true).unwrap_err();
    assert!(e.contains("unknown field `posn`"), "{e}");
    let e = codec::decode::<proto::Goal>(&[0x10, 0x01, 0x48, 0x01], false).unwrap_err();
    assert_eq!(
        e,
        "invalid protobuf: unknown field number 9; the message has header = 1, id = 2, pos = 3, at_episode_s = 4"
    );
}

#[test]
fn field_lists_match_the_descriptor_set() {
    assert_eq!(
        proto::Reset::FIELDS,
        &[(1, "header"), (2, "id"), (3, "scenario"), (4, "seed")]
    );
    assert_eq!(proto::ParamsRequest::FIELDS, &[(1, "key"), (2, "set")]);
    let fds = prost_types::FileDescriptorSet::decode(FDSET).unwrap();
    assert_eq!(fds.file.len(), 1);
    let file = &fds.file[0];
    assert_eq!(
        (file.name(), file.package(), file.syntax()),
        ("singulate.proto", "singulate.v1", "proto3")
    );
    let fields_of = |name: &str| -> Vec<(u32, String)> {
        let m = file.message_type.iter().find(|m| m.name() == name).unwrap();
        m.field
            .iter()
            .map(|f| (f.number() as u32, f.name().to_string()))
            .collect()
    };
    fn list<M: Fields>() -> Vec<(u32, String)> {
        M::FIELDS.iter().map(|(t, n)| (*t, n.to_string())).collect()
    }
    assert_eq!(fields_of("Goal"), list::<proto::Goal>());
    assert_eq!(fields_of("Status"), list::<proto::Status>());
    assert_eq!(fields_of("Iteration"), list::<proto::Iteration>());
    for (_, ty) in CHANNELS {
        assert!(file.message_type.iter().any(|m| m.name() == *ty), "{ty}");
    }
}

/// 64-bit FNV-1a.
fn fnv(b: &[u8]) -> u64 {
    b.iter().fold(0xcbf2_9ce4_8422_2325, |h, x| {
        (h ^ *x as u64).wrapping_mul(0x100_0000_01b3)
    })
}

/// The embedded schema changes only on purpose: the descriptor set, in canonical encoding,
/// hashes to the pinned value. It was the hand-encoded set of `scripts/gen-proto.py` (removed)
/// until `Status` gained `replan_hz`, `target_hz`, `rollouts_now` and `degraded` (fields
/// 11-14, rate holding) `Goal` its `at_episode_s` (4, scheduled goals), and `Plan` and `Status` the mass
/// estimate of `[adapt]` (Plan 10-12, Status 15-17), and the rollout step of rate holding
/// (Plan 13 `rollout_stride`, Status 18 `rollout_dt_s`); a recording made before reads the
/// same, the new fields absent.
#[test]
fn descriptor_set_is_pinned() {
    let fds = prost_types::FileDescriptorSet::decode(FDSET).unwrap();
    assert!(fds.file.iter().all(|f| f.source_code_info.is_none()));
    assert_eq!(fnv(&fds.encode_to_vec()), FDSET_FNV, "{fds:#?}");
}

/// FNV-1a of the descriptor set, re-encoded canonically.
const FDSET_FNV: u64 = 0x58db_90e1_2d64_9b11;
