//! `[controller]`, `[plant]`, `[plant.model]`, `[mismatch]` and `[estimate]`: the
//! impedance controller, the plant thread and its model, the per-episode model mismatch, and
//! the planner's view of the state, with their validation.

use crate::config::check::{bad, range};
use crate::config::ConfigResult;
use serde::{Deserialize, Serialize};

/// `[controller]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ControllerConfig {
    pub stiffness_pos: f64,
    pub damping_pos: f64,
    pub stiffness_rot: f64,
    pub damping_rot: f64,
    pub nullspace_stiffness: f64,
    pub nullspace_damping: f64,
    pub torque_limits: [f64; 7],
    pub filter_cutoff_hz: f64,
}

/// `[plant]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct PlantConfig {
    pub rate_hz: f64,
    pub spin_s: f64,
    pub max_plan_age_s: f64,
    /// SCHED_FIFO priority (1–99) of the realtime plant thread; 0 = the normal scheduler.
    pub rt_priority: i32,
    /// Realtime: lock the process's memory (`mlockall`) when the plant thread starts, where
    /// the memory-lock limit allows (not written at false).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub lock_memory: bool,
    /// The plant's model where it differs from the planner's.
    pub model: PlantModelConfig,
}

/// `[plant.model]`: overrides of the plant's model only (0 = as `[scene]`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct PlantModelConfig {
    pub box_mass_kg: f64,
    pub box_friction: f64,
    pub box_size_m: f64,
    pub pad_friction: f64,
}

/// `[mismatch]`: per-episode scales of the plant's model, `[lo, hi]` each.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct MismatchConfig {
    pub mass_scale: [f64; 2],
    pub friction_scale: [f64; 2],
}

/// `[estimate]`: the planner's view of the plant state.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct EstimateConfig {
    pub pose_noise_m: f64,
    pub pose_noise_rad: f64,
    pub delay_s: f64,
    pub rate_hz: f64,
}

impl ControllerConfig {
    /// `[controller]`.
    pub fn validate(&self) -> ConfigResult<()> {
        range("controller.stiffness_pos", self.stiffness_pos, 0.0, 1e5)?;
        range("controller.damping_pos", self.damping_pos, 0.0, 1e4)?;
        range("controller.stiffness_rot", self.stiffness_rot, 0.0, 1e4)?;
        range("controller.damping_rot", self.damping_rot, 0.0, 1e3)?;
        range(
            "controller.nullspace_stiffness",
            self.nullspace_stiffness,
            0.0,
            1e3,
        )?;
        range(
            "controller.nullspace_damping",
            self.nullspace_damping,
            0.0,
            1e3,
        )?;
        for (i, v) in self.torque_limits.iter().enumerate() {
            range(&format!("controller.torque_limits[{i}]"), *v, 0.0, 1000.0)?;
        }
        range(
            "controller.filter_cutoff_hz",
            self.filter_cutoff_hz,
            0.01,
            1000.0,
        )?;
        Ok(())
    }
}

impl PlantConfig {
    /// `[plant]`, then `[plant.model]`.
    pub fn validate(&self) -> ConfigResult<()> {
        range("plant.rate_hz", self.rate_hz, 1.0, 5000.0)?;
        range("plant.spin_s", self.spin_s, 0.0, 0.01)?;
        range("plant.rt_priority", self.rt_priority as f64, 0.0, 99.0)?;
        range("plant.max_plan_age_s", self.max_plan_age_s, 0.001, 1e6)?;
        self.model.validate()
    }
}

impl PlantModelConfig {
    /// `[plant.model]`: each override 0 or in its `[scene]` range.
    fn validate(&self) -> ConfigResult<()> {
        for (k, v, lo, hi) in [
            ("box_mass_kg", self.box_mass_kg, 0.01, 20.0),
            ("box_friction", self.box_friction, 0.01, 3.0),
            ("box_size_m", self.box_size_m, 0.02, 0.5),
            ("pad_friction", self.pad_friction, 0.01, 3.0),
        ] {
            if v != 0.0 {
                let key = format!("plant.model.{k}");
                range(&key, v, lo, hi).map_err(|_| {
                    bad(
                        &key,
                        v,
                        &format!("must be 0 (as [scene]) or in [{lo}, {hi}]"),
                    )
                })?;
            }
        }
        Ok(())
    }
}

impl MismatchConfig {
    /// `[mismatch]`: each `[lo, hi]` with 0.1 <= lo <= hi <= 10.
    pub fn validate(&self) -> ConfigResult<()> {
        for (k, [lo, hi]) in [
            ("mass_scale", self.mass_scale),
            ("friction_scale", self.friction_scale),
        ] {
            let key = format!("mismatch.{k}");
            range(&key, lo, 0.1, 10.0)?;
            range(&key, hi, lo, 10.0)?;
        }
        Ok(())
    }
}

impl EstimateConfig {
    /// `[estimate]`.
    pub fn validate(&self) -> ConfigResult<()> {
        range("estimate.pose_noise_m", self.pose_noise_m, 0.0, 0.1)?;
        range("estimate.pose_noise_rad", self.pose_noise_rad, 0.0, 1.0)?;
        range("estimate.delay_s", self.delay_s, 0.0, 1.0)?;
        range("estimate.rate_hz", self.rate_hz, 0.0, 1000.0)
    }
}
