//! Sampling-based MPC over spline plans, generic over the task: the noise mixture
//! ([`noise`]), Predictive Sampling, MPPI and CEM ([`planner`]) and the parallel rollout
//! pool ([`pool`]). A task enters only as a [`crate::task::RolloutCost`], a
//! [`crate::task::SamplingShape`] and proposals.

pub mod noise;
pub mod planner;
pub mod pool;

pub use planner::{
    adapt_temperature, anchor_plan, biased_mppi_weights, cost_spread, mppi_weights, ps_choice,
    Bounds, IterationReport, Planner, SamplingPlanner, MAX_PROPOSALS,
};
pub use pool::{rollout, RolloutPool, DIVERGED_COST};

use crate::config::PlannerConfig;
use crate::plan::{Plan, KNOT_DIM};

/// A plan that holds `value` from `t0_s`, with `cfg`'s knots, span and interpolation (the
/// start of every planner).
pub fn hold_plan(cfg: &PlannerConfig, t0_s: f64, value: &[f64; KNOT_DIM]) -> Plan {
    Plan::constant(t0_s, cfg.knot_span_s(), cfg.knots, cfg.interpolation, value)
}
