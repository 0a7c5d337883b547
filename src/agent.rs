//! The agent: the glue between a task and a planner (MuJoCo MPC's agent). Before every
//! planning iteration it runs the task's transition on the plant's state and hands the
//! planner what the task asks for: its cost when it changed, the sampling shape and the
//! proposals. The lock-step episodes (`crate::eval::lockstep`) and the daemon's planner
//! thread (`crate::service`) both plan through [`TaskDriver::prepare`], so they plan alike.

use crate::mpc::SamplingPlanner;
use crate::mujoco::Data;
use crate::plan::KNOT_DIM;
use crate::task::Task;

/// Drives task `T` for a planner; owns the task's state between iterations.
pub struct TaskDriver<T: Task> {
    /// The task.
    pub task: T,
    proposals: Vec<[f64; KNOT_DIM]>,
}

impl<T: Task> TaskDriver<T> {
    /// A driver for `task`.
    pub fn new(task: T) -> Self {
        TaskDriver {
            task,
            proposals: Vec::with_capacity(crate::mpc::MAX_PROPOSALS),
        }
    }

    /// Runs the task's transition on the plant state in `data` (kinematics computed) and
    /// sets the planner's cost (when it changed), sampling shape, effector anchor and
    /// proposals for the next iteration.
    pub fn prepare(&mut self, planner: &mut SamplingPlanner, data: &Data) {
        if self.task.transition(data) {
            planner.set_cost(self.task.cost());
        }
        planner.set_sampling(self.task.sampling());
        planner.set_anchor(self.task.effectors(data));
        self.proposals.clear();
        self.task.proposals(data, &mut self.proposals);
        planner.set_proposals(&self.proposals);
    }
}
