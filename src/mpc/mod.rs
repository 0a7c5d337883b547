//! Sampling-based MPC over spline plans, generic over the task: the noise mixture
//! ([`noise`]), the shared sampling core ([`sampling`]), one file per update rule —
//! Predictive Sampling ([`ps`]), MPPI ([`mppi`]), CEM ([`cem`]) — the planner that holds them
//! ([`planner`]), annealed passes within one replan ([`anneal`]) and the parallel rollout
//! pool ([`pool`]). A task enters only as numbers
//! and interfaces: a [`crate::task::RolloutCost`], a [`crate::task::SamplingShape`],
//! [`Bounds`], a [`crate::task::RolloutModel`] and proposals.

pub mod anneal;
pub mod cem;
pub mod config;
pub mod mppi;
pub mod noise;
pub mod planner;
pub mod pool;
pub mod ps;
pub mod sampling;

pub use crate::task::Bounds;
pub use mppi::{adapt_temperature, biased_mppi_weights, mppi_weights};
pub use planner::{Batch, IterationReport, Next, Planner, SamplingPlanner, UpdateRule};
pub use pool::{rollout, RolloutPool, DIVERGED_COST};
pub use ps::ps_choice;
pub use sampling::{anchor_plan, cost_spread, MAX_PROPOSALS};

use crate::config::PlannerConfig;
use crate::plan::{Plan, KNOT_DIM};

/// A plan that holds `value` from `t0_s`, with `cfg`'s knots, span and interpolation (the
/// start of every planner).
pub fn hold_plan(cfg: &PlannerConfig, t0_s: f64, value: &[f64; KNOT_DIM]) -> Plan {
    Plan::constant(t0_s, cfg.knot_span_s(), cfg.knots, cfg.interpolation, value)
}
