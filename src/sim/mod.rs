//! The plant that simulates the cell (`crate::cell`): the low-pass filter and Cartesian
//! impedance controller ([`controller`]), the 500 Hz plant ([`plant`], [`snapshot`],
//! [`realtime`]), the planner's delayed, noisy view of the boxes ([`estimate`]), the
//! episode's result record ([`episode`]), its side of a recording ([`record`]) and its
//! pictures ([`frames`]).

pub mod config;
pub mod controller;
pub mod episode;
pub mod estimate;
pub mod frames;
pub mod plant;
pub mod realtime;
pub mod record;
pub mod snapshot;

pub use plant::{Command, PlantCore, PlantEvent, Stamped};
pub use realtime::{spawn_realtime, Histogram, PlantStats, RealtimeOptions, RealtimePlant};
pub use snapshot::{unix_ns, PlanSlot, Snapshot, SnapshotLink};
