//! Wire messages of `proto/singulate.proto` (package `singulate.v1`) as prost types with
//! serde for the JSON encoding. Generated from the .proto by `scripts/gen-proto.py`
//! (prost derive attributes, field for field); regenerate after editing the .proto:
//! `python3 scripts/gen-proto.py > src/service/proto.rs && cargo fmt`.
#![allow(missing_docs)]

use serde::{Deserialize, Serialize};

/// Schema version carried in every header.
pub const SCHEMA_VERSION: u32 = 1;

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default)]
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

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default)]
pub struct Pose {
    #[prost(double, repeated, tag = "1")]
    pub pos: Vec<f64>,
    #[prost(double, repeated, tag = "2")]
    pub quat: Vec<f64>,
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default)]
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
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default)]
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

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default)]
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

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default)]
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

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default)]
pub struct Goal {
    #[prost(message, optional, tag = "1")]
    pub header: Option<Header>,
    #[prost(uint64, tag = "2")]
    pub id: u64,
    #[prost(double, repeated, tag = "3")]
    pub pos: Vec<f64>,
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default)]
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

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default)]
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

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default)]
pub struct ParamsRequest {
    #[prost(string, tag = "1")]
    pub key: String,
    #[prost(string, repeated, tag = "2")]
    pub set: Vec<String>,
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default)]
pub struct ParamsReply {
    #[prost(bool, tag = "1")]
    pub ok: bool,
    #[prost(string, tag = "2")]
    pub reason: String,
    #[prost(string, tag = "3")]
    pub values_toml: String,
}

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default)]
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

#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]
#[serde(default)]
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
