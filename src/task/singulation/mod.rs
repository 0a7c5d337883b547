//! The paper's task: singulate the focus box from a pallet layer and hold it at the goal.
//!
//! - [`terms`]: the nine cost terms of the paper and our switchable shaping terms;
//! - [`phases`]: the phase switch (drag and get under → carry) and the hold hysteresis;
//! - [`proposals`]: the ancillary proposals computed from the plant's state;
//! - [`planning`]: the numbers the generic planner gets from the task's state (the sampling
//!   shape, the workspace bounds, the robust model variants);
//! - [`SingulationTask`]: all of them behind [`crate::task::Task`], with the sampling shape
//!   the task asks for (coupled pads while carrying, smaller noise while holding).
//!
//! The episode's referee (success, falls, AR, AH) is `crate::cell::referee`: the plant ends
//! episodes on its own clock, whatever the planner thinks.

pub mod config;
pub mod phases;
pub mod planning;
pub mod proposals;
pub mod terms;

pub use planning::{workspace_bounds, SamplingState};
pub use terms::{Cost, Terms, NTERMS, TERM_NAMES};

use super::{Bounds, RolloutCost, SamplingShape, Task};
use crate::cell::scene::SceneIndex;
use crate::config::{Config, PlannerConfig};
use crate::mujoco::Data;
use crate::plan::KNOT_DIM;
use crate::sim::controller::TrackingError;
use std::sync::Arc;

/// Share of the differential (squeeze) noise while carrying (see
/// [`SamplingState::coupled_pads`]).
pub const COUPLED_DIFFERENTIAL: f64 = 0.35;

impl RolloutCost for Cost {
    fn eval(&self, data: &Data) -> f64 {
        Cost::eval(self, data)
    }
    fn terminal_scale(&self) -> f64 {
        Cost::terminal_scale(self)
    }
    fn tracking(&self, err: &[TrackingError; 2]) -> f64 {
        self.windup(err)
    }
}

/// The singulation task's state between planning iterations.
#[derive(Debug, Clone)]
pub struct SingulationTask {
    /// The cost terms at the current phase.
    pub cost: Cost,
    holding: bool,
    fresh: bool,
    changed: bool,
    goal_tolerance_m: f64,
    stall: phases::Stall,
    /// The `planner.*` keys: the task's own (`planner.task`: coupling, hold and stall
    /// scales) and those [`SamplingState::shape`] reads. Read here, never copied.
    planner: PlannerConfig,
    bounds: Bounds,
}

impl SingulationTask {
    /// The task for `scenario` with `goal`, rest poses from the scene layout.
    pub fn new(cfg: &Config, index: Arc<SceneIndex>, scenario: usize, goal: [f64; 3]) -> Self {
        let mut t = SingulationTask {
            cost: Cost::for_scenario(cfg, index, scenario, goal),
            holding: false,
            fresh: true,
            changed: true,
            goal_tolerance_m: 0.0,
            stall: phases::Stall::default(),
            planner: cfg.planner.clone(),
            bounds: workspace_bounds(&cfg.scene),
        };
        t.take_flags(cfg);
        t
    }

    fn take_flags(&mut self, cfg: &Config) {
        self.goal_tolerance_m = cfg.episode.goal_tolerance_m;
        self.stall.after_s = cfg.planner.task.stall_s;
        self.planner = cfg.planner.clone();
        self.bounds = workspace_bounds(&cfg.scene);
    }

    /// The sampling state after the last transition, in the task's words.
    pub fn sampling_state(&self) -> SamplingState {
        SamplingState {
            sigma_scale: if self.holding {
                self.planner.task.hold_sigma_scale
            } else if self.stall.stalled {
                self.planner.task.stall_sigma_scale
            } else {
                1.0
            },
            coupled_pads: (self.cost.phase >= 2 && self.planner.task.couple_carry)
                .then_some(COUPLED_DIFFERENTIAL),
            carrying: self.cost.phase >= 2,
            holding: self.holding,
            stalled: self.stall.stalled,
        }
    }

    /// Whether the focus box counts as held at the goal (after the last transition).
    pub fn holding(&self) -> bool {
        self.holding
    }
}

impl Task for SingulationTask {
    fn reset(&mut self, scenario: usize, goal: [f64; 3], qpos: &[f64]) {
        self.cost.set_phase(1);
        self.cost.set_rest_from(qpos);
        self.cost.set_task(scenario, goal);
        self.holding = false;
        self.fresh = true;
        self.changed = true;
        self.stall.restart();
    }

    fn configure(&mut self, cfg: &Config) {
        self.cost.set_config(&cfg.cost);
        self.take_flags(cfg);
        self.changed = true;
    }

    fn set_goal(&mut self, goal: [f64; 3]) {
        let focus = self.cost.focus;
        self.cost.set_task(focus, goal);
        self.changed = true;
    }

    fn transition(&mut self, data: &Data) -> bool {
        let phase = self.cost.phase;
        if phases::should_switch(&self.cost, data) {
            self.cost.set_phase(2);
            tracing::debug!(t = data.time(), "shaping: phase 2 (carry)");
            self.changed = true;
        } else if phases::should_return(&self.cost, data) {
            self.cost.set_phase(1);
            tracing::debug!(
                t = data.time(),
                "shaping: back to phase 1 (the box rests again)"
            );
            self.changed = true;
        }
        let tol = self.goal_tolerance_m;
        let was_holding = self.holding;
        self.holding = !self.fresh && phases::holding(&self.cost, data, self.holding, tol);
        if self.cost.phase != phase {
            self.stall.restart(); // another stage measures another progress
        }
        let progress = match self.cost.phase {
            1 => Some(self.cost.travel(data)),
            _ if self.planner.task.stall_carry && !was_holding && !self.holding => {
                Some(-self.cost.goal_distance(data))
            }
            _ => None,
        };
        self.stall.update(data.time(), progress);
        self.fresh = false;
        std::mem::take(&mut self.changed)
    }

    fn cost(&self) -> Arc<dyn RolloutCost> {
        Arc::new(self.cost.clone())
    }

    fn sampling(&self) -> SamplingShape {
        self.sampling_state().shape(&self.planner)
    }

    fn bounds(&self) -> Bounds {
        self.bounds
    }

    fn proposals(&self, data: &Data, out: &mut Vec<[f64; KNOT_DIM]>) {
        if self.planner.proposals {
            proposals::proposals(&self.cost, data, out);
        }
    }

    fn effectors(&self, data: &Data) -> Option<[[f64; 3]; 2]> {
        let idx = self.cost.index();
        let p = |a: usize| crate::cell::pad_pos(data, idx, a).into();
        Some([p(0), p(1)])
    }

    fn stage(&self) -> u8 {
        self.cost.phase
    }

    fn telemetry(&self, data: &Data) -> Vec<(&'static str, f64)> {
        let t = self.cost.terms(data);
        TERM_NAMES.iter().copied().zip(t.values).collect()
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}
