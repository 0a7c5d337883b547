//! singulate: a simulated dual-arm robot with flat pads singulates a corner box from a
//! pallet layer, planned online by sampling-based MPC over MuJoCo rollouts.
//!
//! Data path: [`plant`] (500 Hz physics + [`controller`]) ⇄ [`planner`] (rollout pool,
//! PS/MPPI/CEM over [`spline`] plans, [`cost`] terms) ⇄ `service` (Zenoh). See
//! `docs/architecture.md`.
#![warn(missing_docs)]

pub mod config;
pub mod controller;
pub mod mujoco;
pub mod pose;
pub mod scene;
pub mod sim;
pub mod plant;
pub mod episode;
pub mod cost;
pub mod planner;
pub mod rng;
pub mod agent;
pub mod bench;
pub mod demo;
pub mod perf;
pub mod proto;
pub mod render;
pub mod service;
pub mod spline;
