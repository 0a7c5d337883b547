//! `singulate perf`: bare `mj_step` and rollout throughput measured in the same run.

use crate::config::Config;
use crate::controller::current_targets;
use crate::cost::Cost;
use crate::mujoco::{Data, MjResult};
use crate::planner::{Bounds, Planner, RolloutPool, SamplingPlanner};
use crate::plant::{PlantCore, Snapshot};
use crate::scene::Scene;
use serde::Serialize;
use std::sync::Arc;
use std::time::Instant;

/// The contract's perf object.
#[derive(Debug, Clone, Serialize)]
pub struct PerfReport {
    /// Plain `mj_step` on the planning model (planner.dt_s), one thread, fixed controls.
    pub bare_steps_per_s: f64,
    /// Plain `mj_step` on the plant model (2 ms), one thread.
    pub bare_steps_per_s_plant_dt: f64,
    /// Rollout steps/s of a one-thread pool (controller + cost included).
    pub rollout_steps_per_s_per_worker: f64,
    /// Rollout steps/s of the full pool.
    pub rollout_steps_per_s_pool: f64,
    /// Pool rollout throughput / (bare × workers).
    pub pool_efficiency: f64,
    /// Worker threads of the pool.
    pub workers: usize,
    /// Rollouts per iteration.
    pub rollouts: usize,
    /// Steps per rollout.
    pub horizon_steps: usize,
    /// Planner iterations per second at the configured N and horizon.
    pub replans_per_s: f64,
}

fn bare(scene: &Scene, start: &Snapshot, seconds: f64) -> MjResult<f64> {
    let mut d = Data::new(&scene.model)?;
    start.write_to(&mut d);
    d.forward()?;
    // Hold gravity-compensating torques fixed: the arms stay roughly where they are.
    let bias: Vec<f64> = d.qfrc_bias().to_vec();
    for arm in &scene.index.arms {
        for j in 0..7 {
            d.ctrl_mut()[arm.act[j]] = bias[arm.dof[j]];
        }
    }
    let t0 = Instant::now();
    let mut n = 0u64;
    while t0.elapsed().as_secs_f64() < seconds {
        for _ in 0..100 {
            if d.step().is_err() {
                start.write_to(&mut d);
            }
        }
        n += 100;
        if d.time() - start.time_s > 0.6 {
            start.write_to(&mut d);
        }
    }
    Ok(n as f64 / t0.elapsed().as_secs_f64())
}

fn pool_rate(
    scene: &Scene,
    cfg: &Config,
    start: &Snapshot,
    threads: usize,
    seconds: f64,
) -> MjResult<(f64, f64)> {
    let cost = Arc::new(Cost::for_scenario(
        cfg,
        scene.index.clone(),
        0,
        crate::scene::goal_for(&cfg.scene, 0),
    ));
    let pool = RolloutPool::new(scene, cfg, threads, cfg.planner.rollouts, cost)?;
    let plan = cfg.planner.hold_plan(start.time_s, &start.filter);
    let mut p = SamplingPlanner::new(&cfg.planner, pool, Bounds::for_scene(&cfg.scene), &plan);
    p.set_state(start);
    let t0 = Instant::now();
    let mut steps = 0u64;
    let mut iters = 0u64;
    while t0.elapsed().as_secs_f64() < seconds || iters < 3 {
        steps += p.optimize().steps;
        iters += 1;
    }
    let el = t0.elapsed().as_secs_f64();
    Ok((steps as f64 / el, iters as f64 / el))
}

/// Measures everything in one run, `seconds` per figure.
pub fn measure(cfg: &Config, seconds: f64) -> MjResult<PerfReport> {
    let core = PlantCore::new(cfg, 0)?;
    let mut start = Snapshot::default();
    start.fill(&core, 0);
    start.filter = current_targets(&core.data, &core.scene.index);
    let plan_scene = Scene::build(&cfg.scene, cfg.planner.dt_s)?;
    let workers = cfg.planner.effective_workers();
    let bare_plan = bare(&plan_scene, &start, seconds)?;
    let bare_plant = bare(&core.scene, &start, seconds)?;
    let (one, _) = pool_rate(&plan_scene, cfg, &start, 1, seconds)?;
    let (all, replans) = pool_rate(&plan_scene, cfg, &start, workers, seconds)?;
    Ok(PerfReport {
        bare_steps_per_s: bare_plan,
        bare_steps_per_s_plant_dt: bare_plant,
        rollout_steps_per_s_per_worker: one,
        rollout_steps_per_s_pool: all,
        pool_efficiency: all / (bare_plan * workers as f64),
        workers,
        rollouts: cfg.planner.rollouts,
        horizon_steps: cfg.planner.horizon_steps(),
        replans_per_s: replans,
    })
}
