//! The timing model of a replan and the plan every episode starts from: what the lock-step
//! episodes and the daemon's planner thread share so that `modeled` timing is the same
//! everywhere and never depends on the host.

use crate::config::{Config, TimingConfig};
use crate::mpc::hold_plan;
use crate::plan::Plan;
use crate::sim::controller::current_targets;
use crate::sim::PlantCore;

/// The modeled compute time of one replan: rollouts × robust variants × horizon steps over
/// `timing.steps_per_s` × `timing.modeled_workers`, plus the per-replan overhead. It never
/// depends on the host's cores or on `planner.workers`.
pub fn modeled_compute_s(cfg: &Config, rollouts: usize) -> f64 {
    compute_s_on(cfg, &cfg.timing, rollouts, 1)
}

/// [`modeled_compute_s`] with the rollouts stepping `planner.dt_s` × `stride` (fewer steps
/// over the same horizon; rate holding's coarser step).
pub fn modeled_compute_at(cfg: &Config, rollouts: usize, stride: usize) -> f64 {
    compute_s_on(cfg, &cfg.timing, rollouts, stride)
}

/// [`modeled_compute_at`] on the machine `timing` describes.
fn compute_s_on(cfg: &Config, timing: &TimingConfig, rollouts: usize, stride: usize) -> f64 {
    let per = cfg.planner.robust.per_candidate();
    let steps = (rollouts * per * cfg.planner.horizon_steps_at(stride)) as f64;
    let workers = timing.modeled_workers.max(1) as f64;
    steps / (timing.steps_per_s * workers) + timing.overhead_s
}

/// The modeled reference machine: the embedded default `[timing]` (a 2-core host at the
/// calibrated rollout speed), read once. `planner.keep_reference_rate` holds the rate a
/// configuration replans at on it, whatever machine `[timing]` (or the wall clock) describes.
pub static REFERENCE: std::sync::LazyLock<TimingConfig> =
    std::sync::LazyLock::new(|| Config::default().timing);

/// One replan's modeled compute time at `rollouts` on the [`REFERENCE`] machine.
pub fn reference_compute_s(cfg: &Config, rollouts: usize) -> f64 {
    compute_s_on(cfg, &REFERENCE, rollouts, 1)
}

/// A plan that holds both effectors at their current poses.
pub fn hold_current_plan(cfg: &Config, core: &PlantCore) -> Plan {
    let target = current_targets(&core.data, &core.scene.index);
    hold_plan(&cfg.planner, core.data.time(), &target)
}
