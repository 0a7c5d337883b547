//! Wire messages of `proto/singulate.proto` (package `singulate.v1`) as prost types with
//! serde for the JSON encoding (proto field names; absent fields take their defaults;
//! unknown fields are refused). `build.rs` generates them at build time from the .proto
//! (prost-build and `protoc`), with the [`Fields`] impl of every message.
#![allow(missing_docs)]

/// Schema version carried in every header.
pub const SCHEMA_VERSION: u32 = 1;

/// The fields a message has (tag and name), for strict decoding: a payload with any
/// other field is refused, naming it.
pub trait Fields {
    /// (tag, name) of every field.
    const FIELDS: &'static [(u32, &'static str)];
}

include!(concat!(env!("OUT_DIR"), "/singulate.v1.rs"));
include!(concat!(env!("OUT_DIR"), "/fields.rs"));
