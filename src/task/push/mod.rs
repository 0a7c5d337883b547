//! A second, minimal task on the same cell: push the focus box along the pallet (its goal is
//! the episode's goal, `config/push.toml` puts it 7 cm out from the box's rest position on
//! the pallet top) with one pad pressing on its top, the others left where they stand. It
//! exists to show the seams: it has its own cost terms, runs through the same agent, bench
//! and daemon path as the singulation, and needs nothing of the planners but this folder
//! and one line in [`crate::task::build`]. Its weights are fixed here (it has no keys).

use super::{Bounds, RolloutCost, SamplingShape, Task};
use crate::cell::scene::SceneIndex;
use crate::cell::{box_pos, pad_pos};
use crate::config::Config;
use crate::mujoco::Data;
use nalgebra::Vector3;
use std::sync::Arc;

/// The push task's telemetry terms, in the order [`PushCost::terms`] gives them.
pub const TERM_NAMES: [&str; 4] = ["goal", "reach", "idle", "careful"];

/// Weights of [`TERM_NAMES`]: the box to its goal dominates once the pad is on the box.
const WEIGHTS: [f64; 4] = [20.0, 5.0, 1.0, 10.0];
/// How far below the box's top face the pushing pad aims (m): it presses, so that
/// friction carries the box along.
const PRESS_M: f64 = 0.01;

/// The push task's cost: the focus box to the goal, the pushing pad pressed onto the box's
/// top, the other pad at its start, and the other boxes at rest.
#[derive(Debug, Clone)]
pub struct PushCost {
    index: Arc<SceneIndex>,
    /// The focus box.
    pub focus: usize,
    /// The focus box's goal (world).
    pub goal: [f64; 3],
    /// The pad that pushes (the arm on the far side from the goal).
    pub pusher: usize,
    /// Every box's rest position, from the episode's start state.
    rest: Vec<Vector3<f64>>,
    /// The pads' start positions.
    pad_rest: [Vector3<f64>; 2],
}

impl PushCost {
    /// Unweighted terms (see [`TERM_NAMES`]) at the state in `data` (kinematics computed).
    pub fn terms(&self, data: &Data) -> [f64; 4] {
        let idx = &self.index;
        let b = box_pos(data, idx, self.focus);
        let goal = (b - Vector3::from(self.goal)).norm();
        let top = b + Vector3::new(0.0, 0.0, idx.box_size_m / 2.0 - PRESS_M);
        let reach = (pad_pos(data, idx, self.pusher) - top).norm();
        let other = 1 - self.pusher;
        let idle = (pad_pos(data, idx, other) - self.pad_rest[other]).norm();
        let careful = (0..self.rest.len())
            .filter(|&k| k != self.focus)
            .map(|k| (box_pos(data, idx, k) - self.rest[k]).norm())
            .sum();
        [goal, reach, idle, careful]
    }
}

impl RolloutCost for PushCost {
    fn eval(&self, data: &Data) -> f64 {
        let t = self.terms(data);
        WEIGHTS.iter().zip(t).map(|(w, v)| w * v).sum()
    }
    fn terminal_scale(&self) -> f64 {
        1.0
    }
}

/// The push task's state between planning iterations.
#[derive(Debug, Clone)]
pub struct PushTask {
    /// The cost terms.
    pub cost: PushCost,
    bounds: Bounds,
    changed: bool,
    /// No transition since the last reset (the pads' start positions are still to take).
    fresh: bool,
}

impl PushTask {
    /// The task for `scenario` with `goal`; the rest poses come with [`Task::reset`].
    pub fn new(cfg: &Config, index: Arc<SceneIndex>, scenario: usize, goal: [f64; 3]) -> Self {
        let nbox = index.box_body.len();
        // The pads stay within 45 cm of the pallet's centre line in x, 60 cm in y, and
        // between 2 and 40 cm above its bottom (the pushing happens on the layer's top).
        let c = cfg.scene.pallet_pos_m;
        let bounds = Bounds {
            lo: [c[0] - 0.45, c[1] - 0.6, c[2] + 0.02],
            hi: [c[0] + 0.45, c[1] + 0.6, c[2] + 0.4],
            rot: std::f64::consts::PI,
        };
        let mut t = PushTask {
            cost: PushCost {
                index,
                focus: scenario,
                goal,
                pusher: 0,
                rest: vec![Vector3::zeros(); nbox],
                pad_rest: [Vector3::zeros(); 2],
            },
            bounds,
            changed: true,
            fresh: true,
        };
        t.choose_pusher();
        t
    }

    /// The pusher is the arm on the other side of the box from the goal (arm 0 stands at
    /// −y, arm 1 at +y).
    fn choose_pusher(&mut self) {
        let c = &mut self.cost;
        let out = c.goal[1] - c.rest[c.focus].y;
        c.pusher = if out >= 0.0 { 0 } else { 1 };
    }
}

impl Task for PushTask {
    fn reset(&mut self, scenario: usize, goal: [f64; 3], qpos: &[f64]) {
        let c = &mut self.cost;
        for (k, r) in c.rest.iter_mut().enumerate() {
            let a = c.index.box_qpos[k];
            *r = Vector3::new(qpos[a], qpos[a + 1], qpos[a + 2]);
        }
        c.focus = scenario;
        c.goal = goal;
        self.changed = true;
        self.fresh = true;
        self.choose_pusher();
    }

    fn configure(&mut self, _cfg: &Config) {
        self.changed = true;
    }

    fn set_goal(&mut self, goal: [f64; 3]) {
        self.cost.goal = goal;
        self.choose_pusher();
        self.changed = true;
    }

    fn transition(&mut self, data: &Data) -> bool {
        if std::mem::take(&mut self.fresh) {
            // The pads' start positions: where they stand when the episode begins.
            for a in 0..2 {
                self.cost.pad_rest[a] = pad_pos(data, &self.cost.index, a);
            }
        }
        std::mem::take(&mut self.changed)
    }

    fn cost(&self) -> Arc<dyn RolloutCost> {
        Arc::new(self.cost.clone())
    }

    fn sampling(&self) -> SamplingShape {
        SamplingShape::default()
    }

    fn bounds(&self) -> Bounds {
        self.bounds
    }

    fn effectors(&self, data: &Data) -> Option<[[f64; 3]; 2]> {
        let p = |a: usize| pad_pos(data, &self.cost.index, a).into();
        Some([p(0), p(1)])
    }

    fn telemetry(&self, data: &Data) -> Vec<(&'static str, f64)> {
        TERM_NAMES
            .iter()
            .copied()
            .zip(self.cost.terms(data))
            .collect()
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}
