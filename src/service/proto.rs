//! Wire messages of `proto/singulate.proto` (package `singulate.v1`) as prost types with
//! serde for the JSON encoding. Generated from the .proto by `scripts/gen-proto.py`
//! (prost derive attributes, field for field); regenerate after editing the .proto:
//! `python3 scripts/gen-proto.py > src/service/proto.rs && cargo fmt`.
#![allow(missing_docs)]

use serde::{Deserialize, Serialize};

/// Schema version carried in every header.
pub const SCHEMA_VERSION: u32 = 1;

/// The fields a message has (tag and name), for strict decoding: a payload with any
/// other field is refused, naming it.
pub trait Fields {
    /// (tag, name) of every field.
    const FIELDS: &'static [(u32, &'static str)];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Header {
    #[prost(uint32, tag = "1")]
    pub schema_version: u32,
    #[prost(uint64, tag = "2")]
    pub seq: u64,
    #[prost(uint64, tag = "3")]
    pub stamp_unix_ns: u64,
    #[prost(double, tag = "4")]
    pub sim_time_s: f64,
}

impl Fields for Header {
    const FIELDS: &'static [(u32, &'static str)] = &[
        (1, "schema_version"),
        (2, "seq"),
        (3, "stamp_unix_ns"),
        (4, "sim_time_s"),
    ];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Pose {
    #[prost(double, repeated, tag = "1")]
    pub pos: Vec<f64>,
    #[prost(double, repeated, tag = "2")]
    pub quat: Vec<f64>,
}

impl Fields for Pose {
    const FIELDS: &'static [(u32, &'static str)] = &[(1, "pos"), (2, "quat")];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct State {
    #[prost(message, optional, tag = "1")]
    pub header: Option<Header>,
    #[prost(uint64, tag = "2")]
    pub tick: u64,
    #[prost(double, repeated, tag = "3")]
    pub q: Vec<f64>,
    #[prost(double, repeated, tag = "4")]
    pub qd: Vec<f64>,
    #[prost(message, repeated, tag = "5")]
    pub pads: Vec<Pose>,
    #[prost(message, repeated, tag = "6")]
    pub boxes: Vec<Pose>,
    #[prost(message, optional, tag = "7")]
    pub pallet: Option<Pose>,
    #[prost(uint32, tag = "8")]
    pub scenario: u32,
    #[prost(double, tag = "9")]
    pub episode_s: f64,
    #[prost(string, tag = "10")]
    pub outcome: String,
    #[prost(uint64, tag = "11")]
    pub plan_seq: u64,
    #[prost(double, tag = "12")]
    pub plan_age_s: f64,
    #[prost(uint64, tag = "13")]
    pub last_cmd_id: u64,
    #[prost(uint64, tag = "14")]
    pub last_cmd_applied_unix_ns: u64,
    #[prost(double, repeated, tag = "15")]
    pub goal: Vec<f64>,
    #[prost(double, tag = "16")]
    pub wall_time_s: f64,
    #[prost(uint64, tag = "17")]
    pub last_cmd_received_unix_ns: u64,
}

impl Fields for State {
    const FIELDS: &'static [(u32, &'static str)] = &[
        (1, "header"),
        (2, "tick"),
        (3, "q"),
        (4, "qd"),
        (5, "pads"),
        (6, "boxes"),
        (7, "pallet"),
        (8, "scenario"),
        (9, "episode_s"),
        (10, "outcome"),
        (11, "plan_seq"),
        (12, "plan_age_s"),
        (13, "last_cmd_id"),
        (14, "last_cmd_applied_unix_ns"),
        (15, "goal"),
        (16, "wall_time_s"),
        (17, "last_cmd_received_unix_ns"),
    ];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Plan {
    #[prost(message, optional, tag = "1")]
    pub header: Option<Header>,
    #[prost(uint64, tag = "2")]
    pub seq: u64,
    #[prost(double, tag = "3")]
    pub start_time_s: f64,
    #[prost(double, repeated, tag = "4")]
    pub knot_times: Vec<f64>,
    #[prost(double, repeated, tag = "5")]
    pub knot_values: Vec<f64>,
    #[prost(string, tag = "6")]
    pub interpolation: String,
    #[prost(double, tag = "7")]
    pub best_cost: f64,
    #[prost(double, tag = "8")]
    pub compute_s: f64,
    #[prost(uint32, tag = "9")]
    pub rollouts: u32,
}

impl Fields for Plan {
    const FIELDS: &'static [(u32, &'static str)] = &[
        (1, "header"),
        (2, "seq"),
        (3, "start_time_s"),
        (4, "knot_times"),
        (5, "knot_values"),
        (6, "interpolation"),
        (7, "best_cost"),
        (8, "compute_s"),
        (9, "rollouts"),
    ];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Metrics {
    #[prost(message, optional, tag = "1")]
    pub header: Option<Header>,
    #[prost(double, tag = "2")]
    pub replan_hz: f64,
    #[prost(double, tag = "3")]
    pub planner_latency_p50_s: f64,
    #[prost(double, tag = "4")]
    pub planner_latency_p99_s: f64,
    #[prost(double, tag = "5")]
    pub tick_lateness_p50_s: f64,
    #[prost(double, tag = "6")]
    pub tick_lateness_p99_s: f64,
    #[prost(double, tag = "7")]
    pub tick_lateness_max_s: f64,
    #[prost(uint64, tag = "8")]
    pub missed_ticks: u64,
    #[prost(double, tag = "9")]
    pub rollouts_per_s: f64,
    #[prost(uint64, tag = "10")]
    pub faults: u64,
}

impl Fields for Metrics {
    const FIELDS: &'static [(u32, &'static str)] = &[
        (1, "header"),
        (2, "replan_hz"),
        (3, "planner_latency_p50_s"),
        (4, "planner_latency_p99_s"),
        (5, "tick_lateness_p50_s"),
        (6, "tick_lateness_p99_s"),
        (7, "tick_lateness_max_s"),
        (8, "missed_ticks"),
        (9, "rollouts_per_s"),
        (10, "faults"),
    ];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Episode {
    #[prost(message, optional, tag = "1")]
    pub header: Option<Header>,
    #[prost(string, tag = "2")]
    pub json: String,
    #[prost(bool, tag = "3")]
    pub success: bool,
    #[prost(string, tag = "4")]
    pub outcome: String,
    #[prost(uint32, tag = "5")]
    pub scenario: u32,
}

impl Fields for Episode {
    const FIELDS: &'static [(u32, &'static str)] = &[
        (1, "header"),
        (2, "json"),
        (3, "success"),
        (4, "outcome"),
        (5, "scenario"),
    ];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Goal {
    #[prost(message, optional, tag = "1")]
    pub header: Option<Header>,
    #[prost(uint64, tag = "2")]
    pub id: u64,
    #[prost(double, repeated, tag = "3")]
    pub pos: Vec<f64>,
}

impl Fields for Goal {
    const FIELDS: &'static [(u32, &'static str)] = &[(1, "header"), (2, "id"), (3, "pos")];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Perturb {
    #[prost(message, optional, tag = "1")]
    pub header: Option<Header>,
    #[prost(uint64, tag = "2")]
    pub id: u64,
    #[prost(string, tag = "3")]
    pub body: String,
    #[prost(double, repeated, tag = "4")]
    pub force: Vec<f64>,
    #[prost(double, repeated, tag = "5")]
    pub torque: Vec<f64>,
    #[prost(double, tag = "6")]
    pub duration_s: f64,
    #[prost(double, repeated, tag = "7")]
    pub pos: Vec<f64>,
    #[prost(double, repeated, tag = "8")]
    pub quat: Vec<f64>,
    #[prost(double, repeated, tag = "9")]
    pub linvel: Vec<f64>,
    #[prost(double, repeated, tag = "10")]
    pub angvel: Vec<f64>,
}

impl Fields for Perturb {
    const FIELDS: &'static [(u32, &'static str)] = &[
        (1, "header"),
        (2, "id"),
        (3, "body"),
        (4, "force"),
        (5, "torque"),
        (6, "duration_s"),
        (7, "pos"),
        (8, "quat"),
        (9, "linvel"),
        (10, "angvel"),
    ];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Reset {
    #[prost(message, optional, tag = "1")]
    pub header: Option<Header>,
    #[prost(uint64, tag = "2")]
    pub id: u64,
    #[prost(uint32, optional, tag = "3")]
    pub scenario: Option<u32>,
    #[prost(uint64, optional, tag = "4")]
    pub seed: Option<u64>,
}

impl Fields for Reset {
    const FIELDS: &'static [(u32, &'static str)] =
        &[(1, "header"), (2, "id"), (3, "scenario"), (4, "seed")];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ParamsRequest {
    #[prost(string, tag = "1")]
    pub key: String,
    #[prost(string, repeated, tag = "2")]
    pub set: Vec<String>,
}

impl Fields for ParamsRequest {
    const FIELDS: &'static [(u32, &'static str)] = &[(1, "key"), (2, "set")];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ParamsReply {
    #[prost(bool, tag = "1")]
    pub ok: bool,
    #[prost(string, tag = "2")]
    pub reason: String,
    #[prost(string, tag = "3")]
    pub values_toml: String,
}

impl Fields for ParamsReply {
    const FIELDS: &'static [(u32, &'static str)] = &[(1, "ok"), (2, "reason"), (3, "values_toml")];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Status {
    #[prost(string, tag = "1")]
    pub version: String,
    #[prost(double, tag = "2")]
    pub uptime_s: f64,
    #[prost(string, tag = "3")]
    pub timing: String,
    #[prost(string, tag = "4")]
    pub planner: String,
    #[prost(uint32, tag = "5")]
    pub scenario: u32,
    #[prost(uint64, tag = "6")]
    pub episodes: u64,
    #[prost(uint64, tag = "7")]
    pub replans: u64,
    #[prost(uint64, tag = "8")]
    pub commands: u64,
    #[prost(uint64, tag = "9")]
    pub errors: u64,
    #[prost(uint32, tag = "10")]
    pub rollouts: u32,
}

impl Fields for Status {
    const FIELDS: &'static [(u32, &'static str)] = &[
        (1, "version"),
        (2, "uptime_s"),
        (3, "timing"),
        (4, "planner"),
        (5, "scenario"),
        (6, "episodes"),
        (7, "replans"),
        (8, "commands"),
        (9, "errors"),
        (10, "rollouts"),
    ];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Error {
    #[prost(message, optional, tag = "1")]
    pub header: Option<Header>,
    #[prost(string, tag = "2")]
    pub key: String,
    #[prost(string, tag = "3")]
    pub reason: String,
    #[prost(uint64, tag = "4")]
    pub cmd_id: u64,
}

impl Fields for Error {
    const FIELDS: &'static [(u32, &'static str)] =
        &[(1, "header"), (2, "key"), (3, "reason"), (4, "cmd_id")];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecordingInfo {
    #[prost(message, optional, tag = "1")]
    pub header: Option<Header>,
    #[prost(string, tag = "2")]
    pub config_toml: String,
    #[prost(string, tag = "3")]
    pub timing: String,
    #[prost(string, tag = "4")]
    pub version: String,
    #[prost(uint32, tag = "5")]
    pub nq: u32,
    #[prost(uint32, tag = "6")]
    pub nv: u32,
    #[prost(uint32, tag = "7")]
    pub scenario: u32,
    #[prost(uint64, tag = "8")]
    pub dropped_ticks: u64,
    #[prost(uint64, tag = "9")]
    pub dropped_records: u64,
    #[prost(bool, tag = "10")]
    pub last: bool,
    #[prost(string, tag = "11")]
    pub source: String,
    #[prost(uint64, tag = "12")]
    pub dropped_commands: u64,
}

impl Fields for RecordingInfo {
    const FIELDS: &'static [(u32, &'static str)] = &[
        (1, "header"),
        (2, "config_toml"),
        (3, "timing"),
        (4, "version"),
        (5, "nq"),
        (6, "nv"),
        (7, "scenario"),
        (8, "dropped_ticks"),
        (9, "dropped_records"),
        (10, "last"),
        (11, "source"),
        (12, "dropped_commands"),
    ];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StateBatch {
    #[prost(message, optional, tag = "1")]
    pub header: Option<Header>,
    #[prost(uint64, tag = "2")]
    pub first_tick: u64,
    #[prost(uint32, tag = "3")]
    pub nq: u32,
    #[prost(uint32, tag = "4")]
    pub nv: u32,
    #[prost(uint64, repeated, tag = "5")]
    pub plan_seq: Vec<u64>,
    #[prost(double, repeated, tag = "6")]
    pub time_s: Vec<f64>,
    #[prost(double, repeated, tag = "7")]
    pub qpos: Vec<f64>,
    #[prost(double, repeated, tag = "8")]
    pub qvel: Vec<f64>,
    #[prost(uint64, tag = "9")]
    pub dropped_before: u64,
}

impl Fields for StateBatch {
    const FIELDS: &'static [(u32, &'static str)] = &[
        (1, "header"),
        (2, "first_tick"),
        (3, "nq"),
        (4, "nv"),
        (5, "plan_seq"),
        (6, "time_s"),
        (7, "qpos"),
        (8, "qvel"),
        (9, "dropped_before"),
    ];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CommandRecord {
    #[prost(message, optional, tag = "1")]
    pub header: Option<Header>,
    #[prost(uint64, tag = "2")]
    pub id: u64,
    #[prost(string, tag = "3")]
    pub key: String,
    #[prost(uint64, tag = "4")]
    pub tick: u64,
    #[prost(string, tag = "5")]
    pub command_json: String,
    #[prost(bool, tag = "6")]
    pub applied: bool,
    #[prost(string, tag = "7")]
    pub error: String,
    #[prost(uint64, tag = "8")]
    pub unix_ns: u64,
}

impl Fields for CommandRecord {
    const FIELDS: &'static [(u32, &'static str)] = &[
        (1, "header"),
        (2, "id"),
        (3, "key"),
        (4, "tick"),
        (5, "command_json"),
        (6, "applied"),
        (7, "error"),
        (8, "unix_ns"),
    ];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerInput {
    #[prost(uint64, tag = "1")]
    pub tick: u64,
    #[prost(double, tag = "2")]
    pub time_s: f64,
    #[prost(double, repeated, tag = "3")]
    pub qpos: Vec<f64>,
    #[prost(double, repeated, tag = "4")]
    pub qvel: Vec<f64>,
    #[prost(double, repeated, tag = "5")]
    pub act: Vec<f64>,
    #[prost(double, repeated, tag = "6")]
    pub qacc_warmstart: Vec<f64>,
    #[prost(double, repeated, tag = "7")]
    pub filter: Vec<f64>,
    #[prost(uint32, tag = "8")]
    pub scenario: u32,
    #[prost(double, repeated, tag = "9")]
    pub goal: Vec<f64>,
    #[prost(uint64, tag = "10")]
    pub plan_seq: u64,
    #[prost(double, tag = "11")]
    pub plan_age_s: f64,
    #[prost(double, tag = "12")]
    pub episode_s: f64,
    #[prost(string, tag = "13")]
    pub outcome: String,
}

impl Fields for PlannerInput {
    const FIELDS: &'static [(u32, &'static str)] = &[
        (1, "tick"),
        (2, "time_s"),
        (3, "qpos"),
        (4, "qvel"),
        (5, "act"),
        (6, "qacc_warmstart"),
        (7, "filter"),
        (8, "scenario"),
        (9, "goal"),
        (10, "plan_seq"),
        (11, "plan_age_s"),
        (12, "episode_s"),
        (13, "outcome"),
    ];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Iteration {
    #[prost(message, optional, tag = "1")]
    pub header: Option<Header>,
    #[prost(uint64, tag = "2")]
    pub seq: u64,
    #[prost(message, optional, tag = "3")]
    pub input: Option<PlannerInput>,
    #[prost(message, optional, tag = "4")]
    pub plan: Option<Plan>,
    #[prost(uint64, tag = "5")]
    pub seed: u64,
    #[prost(uint64, tag = "6")]
    pub iteration: u64,
    #[prost(string, tag = "7")]
    pub config_toml: String,
}

impl Fields for Iteration {
    const FIELDS: &'static [(u32, &'static str)] = &[
        (1, "header"),
        (2, "seq"),
        (3, "input"),
        (4, "plan"),
        (5, "seed"),
        (6, "iteration"),
        (7, "config_toml"),
    ];
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ParamChange {
    #[prost(message, optional, tag = "1")]
    pub header: Option<Header>,
    #[prost(string, repeated, tag = "2")]
    pub set: Vec<String>,
    #[prost(bool, tag = "3")]
    pub ok: bool,
    #[prost(string, tag = "4")]
    pub reason: String,
}

impl Fields for ParamChange {
    const FIELDS: &'static [(u32, &'static str)] =
        &[(1, "header"), (2, "set"), (3, "ok"), (4, "reason")];
}
