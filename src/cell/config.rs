//! `[scene]` and `[episode]`: what the MJCF generator builds (boxes, pallet, arms, pads,
//! detector) and the referee's rules for an episode, with their validation.

use crate::config::check::{bad, finite3, range};
use crate::config::ConfigResult;
use serde::{Deserialize, Serialize};

/// `[scene]`: everything the MJCF generator needs.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct SceneConfig {
    pub box_size_m: f64,
    pub box_mass_kg: f64,
    pub box_friction: f64,
    pub pad_friction: f64,
    pub layer_rows: usize,
    pub layer_cols: usize,
    pub box_gap_m: f64,
    pub pallet_size_m: [f64; 3],
    pub pallet_mass_kg: f64,
    pub pallet_pos_m: [f64; 3],
    pub goal_pos_m: [f64; 3],
    pub goal_mirror_y: bool,
    pub goal_mirror_x: bool,
    pub left_base_pos_m: [f64; 3],
    pub right_base_pos_m: [f64; 3],
    pub home_q_rad: [f64; 7],
    pub home_q_near_rad: [f64; 7],
    pub pad_size_m: [f64; 3],
    pub detector_range_m: f64,
    pub timestep_s: f64,
    pub solver_iterations: u32,
}

impl SceneConfig {
    /// `[scene]`.
    pub fn validate(&self) -> ConfigResult<()> {
        range("scene.box_size_m", self.box_size_m, 0.02, 0.5)?;
        range("scene.box_mass_kg", self.box_mass_kg, 0.01, 20.0)?;
        range("scene.box_friction", self.box_friction, 0.01, 3.0)?;
        range("scene.pad_friction", self.pad_friction, 0.01, 3.0)?;
        range("scene.layer_rows", self.layer_rows as f64, 1.0, 6.0)?;
        range("scene.layer_cols", self.layer_cols as f64, 1.0, 6.0)?;
        range("scene.box_gap_m", self.box_gap_m, 0.0, 0.05)?;
        for (i, v) in self.pallet_size_m.iter().enumerate() {
            range(&format!("scene.pallet_size_m[{i}]"), *v, 0.02, 3.0)?;
        }
        range("scene.pallet_mass_kg", self.pallet_mass_kg, 0.1, 100.0)?;
        finite3("scene.pallet_pos_m", &self.pallet_pos_m)?;
        finite3("scene.goal_pos_m", &self.goal_pos_m)?;
        finite3("scene.left_base_pos_m", &self.left_base_pos_m)?;
        finite3("scene.right_base_pos_m", &self.right_base_pos_m)?;
        for (i, v) in self.home_q_rad.iter().enumerate() {
            range(&format!("scene.home_q_rad[{i}]"), *v, -3.8, 3.8)?;
        }
        for (i, v) in self.home_q_near_rad.iter().enumerate() {
            range(&format!("scene.home_q_near_rad[{i}]"), *v, -3.8, 3.8)?;
        }
        for (i, v) in self.pad_size_m.iter().enumerate() {
            range(&format!("scene.pad_size_m[{i}]"), *v, 0.002, 0.5)?;
        }
        range("scene.detector_range_m", self.detector_range_m, 0.001, 0.5)?;
        range("scene.timestep_s", self.timestep_s, 1e-4, 0.02)?;
        range(
            "scene.solver_iterations",
            self.solver_iterations as f64,
            1.0,
            200.0,
        )?;
        Ok(())
    }
}

/// `[episode]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct EpisodeConfig {
    pub duration_s: f64,
    pub goal_tolerance_m: f64,
    pub fall_height_m: f64,
    pub auto_reset: bool,
    pub scenario: usize,
    /// The task the agent plans, by its name in `crate::task::TASKS`: `singulation` (the
    /// paper's) or `push`. Left out of the hash at `singulation`.
    #[serde(default = "singulation", skip_serializing_if = "is_singulation")]
    pub task: String,
}

fn singulation() -> String {
    "singulation".into()
}

fn is_singulation(v: &String) -> bool {
    v == "singulation"
}

impl EpisodeConfig {
    /// `[episode]`; `nbox` is the layer's box count (`scene.layer_rows × layer_cols`).
    pub fn validate(&self, nbox: usize) -> ConfigResult<()> {
        range("episode.duration_s", self.duration_s, 0.01, 86400.0)?;
        range(
            "episode.goal_tolerance_m",
            self.goal_tolerance_m,
            0.001,
            1.0,
        )?;
        range("episode.fall_height_m", self.fall_height_m, -10.0, 10.0)?;
        let name_ok = |c: char| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_';
        if self.task.is_empty() || !self.task.chars().all(name_ok) {
            return Err(bad(
                "episode.task",
                &self.task,
                "must be a task's name (lower case, digits and _)",
            ));
        }
        if self.scenario >= nbox {
            return Err(bad(
                "episode.scenario",
                self.scenario,
                &format!("must be < {nbox} (boxes in the layer)"),
            ));
        }
        Ok(())
    }
}
