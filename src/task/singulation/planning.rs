//! What the singulation hands the generic planner, in numbers: the sampling shape its
//! phase, hold and stall call for ([`SamplingState::shape`], from the `planner.*` keys the
//! task reads: `carry_*`, `couple_carry_rot`, `ps_margin_from`, `anchor_from`, `anchor_m`,
//! `stall_anchor_m`), the workspace around the pallet ([`workspace_bounds`]) and the robust
//! model variants of the focus box's mass, friction and size (`RolloutModel for Scene`).

use crate::cell::scene::Scene;
use crate::config::{Config, ControllerConfig, MarginFrom, PlannerConfig, SceneConfig};
use crate::mujoco::{MjResult, Model};
use crate::plan::POSE_DIM;
use crate::sim::controller::Pipeline;
use crate::task::{Bounds, Coupling, RolloutModel, SamplingShape};
use std::sync::Arc;

/// The singulation's sampling state, in its own words: what [`SamplingState::shape`] turns
/// into the planner's numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SamplingState {
    /// Scale on every noise std (the hold's `hold_sigma_scale`, stall mode's
    /// `stall_sigma_scale`; 1 = as configured).
    pub sigma_scale: f64,
    /// `Some(k)`: the two pads' position noise (and with `planner.couple_carry_rot` their
    /// rotation noise) is drawn as one common move `c` and one differential `d`, left =
    /// c + k d and right = c − k d (both pads carry one box).
    pub coupled_pads: Option<f64>,
    /// The box is carried (phase 2): `planner.carry_*`, and for `planner.ps_margin_from`
    /// and `planner.anchor_from`.
    pub carrying: bool,
    /// The focus box is held at the goal (the hold hysteresis): for
    /// `planner.ps_margin_from` and `planner.anchor_from`.
    pub holding: bool,
    /// The task makes no progress (`planner.stall_s`): PS takes the plain argmax, and the
    /// anchor's radius is `planner.stall_anchor_m` when that is set.
    pub stalled: bool,
}

impl Default for SamplingState {
    fn default() -> Self {
        SamplingState {
            sigma_scale: 1.0,
            coupled_pads: None,
            carrying: false,
            holding: false,
            stalled: false,
        }
    }
}

impl SamplingState {
    /// Whether the task has reached the stage `from` (`planner.ps_margin_from`,
    /// `planner.anchor_from`).
    pub fn reached(&self, from: MarginFrom) -> bool {
        match from {
            MarginFrom::Start => true,
            MarginFrom::Carry => self.carrying || self.holding,
            MarginFrom::Hold => self.holding,
        }
    }

    /// The planner's numbers under `cfg`:
    /// - the std scale per knot coordinate: `sigma_scale`, and while carrying times
    ///   `planner.carry_rot_scale` on rotations and `planner.carry_x_scale` on x;
    /// - the pads' coupling with `coupled_pads`: positions, and rotations too with
    ///   `planner.couple_carry_rot`;
    /// - PS's margin from the stage `planner.ps_margin_from` on, never while stalled;
    /// - the anchor's radius: `planner.stall_anchor_m` while stalled if > 0, else
    ///   `planner.anchor_m` from the stage `planner.anchor_from` on, else 0.
    pub fn shape(&self, cfg: &PlannerConfig) -> SamplingShape {
        let sigma_scale = std::array::from_fn(|j| match (self.carrying, j % POSE_DIM) {
            (true, 3..) => self.sigma_scale * cfg.task.carry_rot_scale,
            (true, 0) => self.sigma_scale * cfg.task.carry_x_scale,
            _ => self.sigma_scale,
        });
        let coords = if cfg.task.couple_carry_rot {
            POSE_DIM
        } else {
            3
        };
        let anchor_m = if self.stalled && cfg.task.stall_anchor_m > 0.0 {
            cfg.task.stall_anchor_m
        } else if self.reached(cfg.anchor_from) {
            cfg.anchor_m
        } else {
            0.0
        };
        SamplingShape {
            sigma_scale,
            coupling: self.coupled_pads.map(|k| Coupling { k, coords }),
            ps_margin: self.reached(cfg.ps_margin_from) && !self.stalled,
            anchor_m,
        }
    }
}

/// The pads' workspace: around the pallet of the scene config.
pub fn workspace_bounds(s: &SceneConfig) -> Bounds {
    let c = s.pallet_pos_m;
    Bounds {
        lo: [c[0] - 0.45, c[1] - 0.6, c[2] + 0.02],
        hi: [c[0] + 0.45, c[1] + 0.6, c[2] + 0.9],
        rot: std::f64::consts::PI,
    }
}

/// The pallet scene as the rollouts' model; a robust variant rebuilds `cfg.scene` with the
/// boxes' mass, friction and size scaled (compiled anew, so the variant's inertias and
/// layout are what the scene would be with those values).
impl RolloutModel for Scene {
    fn model(&self) -> &Arc<Model> {
        &self.model
    }

    fn pipeline(&self, cfg: &ControllerConfig, dt_s: f64) -> Pipeline {
        Pipeline::new(cfg, self.index.clone(), self.model.nv(), dt_s)
    }

    fn variant(&self, cfg: &Config, [m, f, sz]: [f64; 3]) -> MjResult<Arc<Model>> {
        let mut sc = cfg.scene.clone();
        sc.box_mass_kg *= m;
        sc.box_friction *= f;
        sc.box_size_m *= sz;
        Ok(Scene::build(&sc, cfg.planner.dt_s)?.model)
    }
}
