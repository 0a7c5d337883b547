//! singulate: a simulated dual-arm robot with flat pads singulates a corner box from a
//! pallet layer, planned online by sampling-based MPC over MuJoCo rollouts.
//!
//! Data path: [`plant`] (500 Hz physics + [`controller`]) ⇄ [`planner`] (rollout pool,
//! PS/MPPI/CEM over [`spline`] plans, [`cost`] terms) ⇄ `service` (Zenoh). See
//! `docs/architecture.md`.
#![warn(missing_docs)]
// Numerical code indexes several parallel arrays by the same index; loops say it plainly.
#![allow(clippy::needless_range_loop)]

pub mod agent;
pub mod bench;
pub mod config;
pub mod controller;
pub mod cost;
pub mod demo;
pub mod episode;
pub mod mujoco;
pub mod perf;
pub mod planner;
pub mod plant;
pub mod pose;
pub mod proto;
pub mod render;
pub mod rng;
pub mod scene;
pub mod service;
pub mod sim;
pub mod spline;
