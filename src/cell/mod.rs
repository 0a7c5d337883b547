//! The depalletizing cell every task works in: two 7-DoF arms with flat pads before a layer
//! of boxes on a pallet. Its MJCF generated from `[scene]` and the indices resolved in it
//! ([`scene`]), the state accessors (box, pallet and pad poses; [`state`]) and the episode's
//! referee (the focus box to its goal, no box falls; [`referee`]). The plant (`crate::sim`)
//! simulates it; the tasks (`crate::task`) score it.

pub mod config;
pub mod referee;
pub mod scene;
pub mod state;

pub use state::*;
