//! The task interface between the plant and the planner, after MuJoCo MPC's `Task`: what
//! the rollouts score ([`RolloutCost`]), what changes between planning iterations on the
//! plant's state ([`Task::transition`]: stages, targets), how the task wants this
//! iteration's candidates drawn ([`SamplingShape`], [`Task::proposals`]), the workspace the
//! plans stay in ([`Bounds`]) and the model the rollouts run on ([`RolloutModel`]). All of
//! it is numbers: the planners in `crate::mpc` know nothing of any task; `crate::agent`
//! glues the two together.
//!
//! The one task today is [`singulation`]: the paper's box singulation from a pallet layer.

pub mod push;
pub mod singulation;

use crate::cell::scene::SceneIndex;
use crate::config::{Config, ControllerConfig};
use crate::mujoco::{Data, MjResult, Model};
use crate::plan::{KNOT_DIM, POSE_DIM};
use crate::sim::controller::{Pipeline, TrackingError};
use std::sync::Arc;

/// Something a rollout is scored with: the cost of one simulation state.
pub trait RolloutCost: Send + Sync {
    /// Cost of the state in `data` (after a step: contacts listed).
    fn eval(&self, data: &Data) -> f64;
    /// Weight of the final step relative to the others.
    fn terminal_scale(&self) -> f64;
    /// Cost of the controller's tracking errors in the same step (what the state alone does
    /// not say: how far each effector is from the target it is driven to). 0 unless the
    /// task prices it.
    fn tracking(&self, _err: &[TrackingError; 2]) -> f64 {
        0.0
    }
}

/// How the task wants the next iteration's candidates sampled, in the planner's numbers.
/// The planner applies it to its noise mixture and warm start; the default leaves the
/// configured noise unchanged, applies Predictive Sampling's margin and anchors nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SamplingShape {
    /// Scale on each knot coordinate's noise std (1 = as configured).
    pub sigma_scale: [f64; KNOT_DIM],
    /// Some: the two effectors' first [`Coupling::coords`] pose coordinates are drawn as
    /// one common move and one differential.
    pub coupling: Option<Coupling>,
    /// Whether Predictive Sampling's margin (`planner.ps_margin`) applies.
    pub ps_margin: bool,
    /// The warm-start anchor's radius (m; 0: no anchor).
    pub anchor_m: f64,
}

impl Default for SamplingShape {
    fn default() -> Self {
        SamplingShape {
            sigma_scale: [1.0; KNOT_DIM],
            coupling: None,
            ps_margin: true,
            anchor_m: 0.0,
        }
    }
}

/// Two effectors' noise drawn as a common move `c` and a differential `d` on their first
/// `coords` pose coordinates: the first effector's = c + k d, the second's = c − k d.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coupling {
    /// The differential's share k.
    pub k: f64,
    /// How many of each effector's pose coordinates (from the first) are coupled.
    pub coords: usize,
}

/// Workspace bounds of effector positions `[min, max]` per axis (m) and of rotation vector
/// components (rad): the planner clamps knots to them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Position lower bounds.
    pub lo: [f64; 3],
    /// Position upper bounds.
    pub hi: [f64; 3],
    /// Rotation-vector component bound.
    pub rot: f64,
}

impl Bounds {
    /// Clamps one knot (12 values) in place.
    pub fn clamp(&self, knot: &mut [f64]) {
        for a in 0..2 {
            for i in 0..3 {
                let v = &mut knot[a * POSE_DIM + i];
                *v = v.clamp(self.lo[i], self.hi[i]);
                let r = &mut knot[a * POSE_DIM + 3 + i];
                *r = r.clamp(-self.rot, self.rot);
            }
        }
    }
}

/// The model the rollouts run on, as the task builds it: the compiled model, the controller
/// pipeline that tracks plans on it, and the model variants of robust sampling
/// (`planner.robust`).
pub trait RolloutModel {
    /// The nominal model.
    fn model(&self) -> &Arc<Model>;
    /// A controller pipeline on this model with gains `cfg`, stepping every `dt_s`.
    fn pipeline(&self, cfg: &ControllerConfig, dt_s: f64) -> Pipeline;
    /// The model with one robust-sampling draw applied: `scales` = the (mass, friction,
    /// size) scales of `planner.robust.*_scale`, on whatever the task says they scale.
    fn variant(&self, cfg: &Config, scales: [f64; 3]) -> MjResult<Arc<Model>>;
}

/// A task: its cost, its transition between planning iterations, and the sampling it
/// wants. Every method but [`Task::cost`] sees the plant's state (kinematics computed).
pub trait Task: Send {
    /// Starts over for `scenario` with `goal`, from the start state `qpos`.
    fn reset(&mut self, scenario: usize, goal: [f64; 3], qpos: &[f64]);
    /// Takes new settings (live tuning). The next [`Task::transition`] reports a change.
    fn configure(&mut self, cfg: &Config);
    /// Moves the goal.
    fn set_goal(&mut self, goal: [f64; 3]);
    /// Between planning iterations, on the plant's state: switches stages and moves
    /// targets. True when the cost changed since the last call (the planner must take
    /// [`Task::cost`] again).
    fn transition(&mut self, data: &Data) -> bool;
    /// The cost the rollouts score with, for the task's current stage.
    fn cost(&self) -> Arc<dyn RolloutCost>;
    /// How the next iteration's candidates should be drawn.
    fn sampling(&self) -> SamplingShape;
    /// The workspace the plans are clamped to.
    fn bounds(&self) -> Bounds;
    /// Ancillary proposals for the next iteration (constant 12-D targets), appended to
    /// `out`; none by default.
    fn proposals(&self, _data: &Data, _out: &mut Vec<[f64; KNOT_DIM]>) {}
    /// Where the plan's two effectors are now (the pad centres, in the plan's position
    /// coordinates), for the planner's warm-start anchor (`planner.anchor_m`); `None`
    /// when the task has no such notion (the default).
    fn effectors(&self, _data: &Data) -> Option<[[f64; 3]; 2]> {
        None
    }
    /// The task's current stage (for progress lines and traces).
    fn stage(&self) -> u8 {
        0
    }
    /// The task's telemetry terms (name, unweighted value) at the state in `data`
    /// (contacts listed), for the live view's plots and traces; none by default.
    fn telemetry(&self, _data: &Data) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
    /// The task as [`std::any::Any`], for a front end that knows which task it runs.
    fn as_any(&self) -> &dyn std::any::Any;
}

/// Builds a task for `scenario` with `goal` on the planning scene's `index`.
pub type Builder = fn(&Config, Arc<SceneIndex>, usize, [f64; 3]) -> Box<dyn Task>;

/// Every task by its `episode.task` name: a new task is a folder and one line here.
pub const TASKS: &[(&str, Builder)] = &[
    ("singulation", |c, i, s, g| {
        Box::new(singulation::SingulationTask::new(c, i, s, g))
    }),
    ("push", |c, i, s, g| {
        Box::new(push::PushTask::new(c, i, s, g))
    }),
];

/// `episode.task` names no registered task.
#[derive(Debug, Clone, thiserror::Error)]
#[error("episode.task = \"{name}\": no such task (known: {known})")]
pub struct UnknownTask {
    /// The name given.
    pub name: String,
    /// The registered names, comma-separated.
    pub known: String,
}

/// The builder of the task `cfg.episode.task` names.
pub fn builder(cfg: &Config) -> Result<Builder, UnknownTask> {
    let name = cfg.episode.task.as_str();
    match TASKS.iter().find(|(n, _)| *n == name) {
        Some((_, b)) => Ok(*b),
        None => Err(UnknownTask {
            name: name.to_string(),
            known: TASKS.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", "),
        }),
    }
}

/// The task `cfg.episode.task` names, for `scenario` with `goal` on the planning scene's
/// `index`.
pub fn build(
    cfg: &Config,
    index: Arc<SceneIndex>,
    scenario: usize,
    goal: [f64; 3],
) -> Result<Box<dyn Task>, UnknownTask> {
    Ok(builder(cfg)?(cfg, index, scenario, goal))
}
