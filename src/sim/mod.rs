//! The simulated cell: the scene generated from `[scene]` ([`scene`]), state accessors
//! ([`state`]), the low-pass filter and Cartesian impedance controller ([`controller`]), the
//! episode's referee ([`episode`]), and the 500 Hz plant ([`plant`], [`snapshot`],
//! [`realtime`]) with its side of a recording ([`record`]), and its pictures ([`frames`]).

pub mod controller;
pub mod episode;
pub mod estimate;
pub mod frames;
pub mod plant;
pub mod realtime;
pub mod record;
pub mod scene;
pub mod snapshot;
pub mod state;

pub use plant::{Command, PlantCore, PlantEvent, Stamped};
pub use realtime::{spawn_realtime, Histogram, PlantStats, RealtimeOptions, RealtimePlant};
pub use snapshot::{unix_ns, PlanSlot, Snapshot, SnapshotLink};
pub use state::*;
