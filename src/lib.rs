//! singulate: a simulated dual-arm robot with flat pads singulates a corner box from a
//! pallet layer, planned online by sampling-based MPC over MuJoCo rollouts.
//!
//! One folder per layer, each using only the layers listed before it:
//! - [`mujoco`] (the FFI and its safe wrappers) and [`os`] (thread scheduling): the only
//!   code that calls C or the kernel directly;
//! - [`plan`]: pad poses and spline plans; [`rng`]: the seeded generator; [`config`]: the
//!   TOML configuration;
//! - [`cell`]: the cell every task works in (arms, pads, the pallet layer): its generated
//!   scene, state accessors and the episode's referee;
//! - [`sim`]: the filter and impedance controller, the 500 Hz plant, the estimate;
//! - [`task`]: the task trait and the singulation task (cost terms, phases, proposals);
//! - [`mpc`]: PS, MPPI and CEM over a parallel rollout pool, generic over the task;
//! - [`agent`]: the glue that drives a task for a planner;
//! - [`eval`]: lock-step episodes, benches, perf, rendering; [`service`]: the Zenoh daemon
//!   and clients.
//!
//! Data path: plant ⇄ planner ⇄ transport; see `docs/architecture.md`.
#![warn(missing_docs)]
// Numerical code indexes several parallel arrays by the same index; loops say it plainly.
#![allow(clippy::needless_range_loop)]

pub mod agent;
pub mod cell;
pub mod config;
pub mod eval;
pub mod mpc;
pub mod mujoco;
pub mod os;
pub mod plan;
pub mod rng;
pub mod service;
pub mod sim;
pub mod task;
