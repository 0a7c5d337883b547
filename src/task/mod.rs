//! The task interface between the plant and the planner, after MuJoCo MPC's `Task`: what
//! the rollouts score ([`RolloutCost`]), what changes between planning iterations on the
//! plant's state ([`Task::transition`]: stages, targets), and how the task wants this
//! iteration's candidates drawn ([`SamplingShape`], [`Task::proposals`]). The planners in
//! `crate::mpc` know nothing of any task; `crate::agent` glues the two together.
//!
//! The one task today is [`singulation`]: the paper's box singulation from a pallet layer.

pub mod push;
pub mod singulation;

use crate::config::Config;
use crate::mujoco::Data;
use crate::plan::KNOT_DIM;
use crate::sim::scene::SceneIndex;
use std::sync::Arc;

/// Something a rollout is scored with: the cost of one simulation state.
pub trait RolloutCost: Send + Sync {
    /// Cost of the state in `data` (after a step: contacts listed).
    fn eval(&self, data: &Data) -> f64;
    /// Weight of the final step relative to the others.
    fn terminal_scale(&self) -> f64;
}

/// How the task wants the next iteration's candidates sampled. The planner applies it to
/// its noise mixture; the default leaves the configured noise unchanged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SamplingShape {
    /// Scale on every noise std (1 = as configured).
    pub sigma_scale: f64,
    /// `Some(k)`: the two pads' position noise (and with `planner.couple_carry_rot` their
    /// rotation noise) is drawn as one common move `c` and one differential `d`, left =
    /// c + k d and right = c − k d (both pads carry one object).
    pub coupled_pads: Option<f64>,
    /// The task carries the object (the singulation's phase 2): for
    /// `planner.ps_margin_from`.
    pub carrying: bool,
    /// The focus box is held at the goal (the hold hysteresis): for `planner.ps_margin_from`.
    pub holding: bool,
    /// The task makes no progress (`planner.stall_s`): PS takes the plain argmax.
    pub stalled: bool,
}

impl Default for SamplingShape {
    fn default() -> Self {
        SamplingShape {
            sigma_scale: 1.0,
            coupled_pads: None,
            carrying: false,
            holding: false,
            stalled: false,
        }
    }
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
