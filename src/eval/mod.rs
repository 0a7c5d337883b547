//! Evaluation: lock-step episodes in `measured` and `modeled` timing ([`lockstep`]), the
//! paper's sweeps ([`bench`]), throughput ([`perf`]), rendering ([`render`]) and the
//! plant-only demo ([`demo`]).

pub mod bench;
pub mod cmaes;
pub mod demo;
pub mod lockstep;
pub mod perf;
pub mod render;
pub mod tune;
