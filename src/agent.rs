//! The agent: plant + planner in the contract's timing modes. `measured` and `modeled`
//! emulate asynchrony in lock-step: each replan starts from the plant's state at t, the
//! plant then advances by the replan's compute time (measured, or modeled
//! deterministically) on the previous plan, and only then switches to the new one.

use crate::config::{Config, TimingMode};
use crate::controller::current_targets;
use crate::cost::Cost;
use crate::episode::EpisodeResult;
use crate::mujoco::MjResult;
use crate::planner::{Bounds, IterationReport, Planner, RolloutPool, SamplingPlanner};
use crate::plant::{PlantCore, Snapshot};
use crate::scene::Scene;
use crate::spline::Plan;
use std::sync::Arc;
use std::time::Instant;

/// Progress of a running episode (for progress lines).
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// Episode time (s).
    pub episode_s: f64,
    /// Replans so far.
    pub replans: u64,
    /// Last iteration.
    pub report: IterationReport,
    /// Focus-box distance to the goal (m).
    pub goal_dist_m: f64,
    /// First and last knot of the plan now in use.
    pub plan_ends: [[f64; crate::pose::KNOT_DIM]; 2],
    /// Shaping phase of the task (1 drag and get under, 2 carry).
    pub phase: u8,
}

/// The modeled compute time of one replan: rollouts × horizon steps over
/// `timing.steps_per_s` × workers, plus the per-replan overhead.
pub fn modeled_compute_s(cfg: &Config, rollouts: usize, workers: usize) -> f64 {
    let steps = (rollouts * cfg.planner.horizon_steps()) as f64;
    steps / (cfg.timing.steps_per_s * workers.max(1) as f64) + cfg.timing.overhead_s
}

/// The task's modes on the planner, decided on the plant state before each replan; shared
/// by the lock-step agent and the daemon so that both plan the same way.
#[derive(Debug, Default, Clone, Copy)]
pub struct TaskModes {
    holding: bool,
}

impl TaskModes {
    /// The shaping phase switch (1 → 2) on the plant state; true when it switched, and the
    /// caller hands the planner the new cost.
    pub fn switch_phase(task: &mut Cost, data: &crate::mujoco::Data) -> bool {
        let switch = task.should_switch(data);
        if switch {
            task.set_phase(2);
            tracing::debug!(t = data.time(), "shaping: phase 2 (carry)");
        }
        switch
    }

    /// Sets carry mode (phase 2), hold mode (the box at the goal, with hysteresis) and the
    /// task's proposals. `fresh` (a new episode) clears the hold.
    pub fn apply(
        &mut self,
        task: &Cost,
        planner: &mut SamplingPlanner,
        data: &crate::mujoco::Data,
        cfg: &Config,
        fresh: bool,
    ) {
        planner.set_coupled(task.phase >= 2);
        self.holding = !fresh && task.holding(data, self.holding, cfg.episode.goal_tolerance_m);
        planner.set_holding(self.holding);
        if cfg.planner.proposals {
            planner.set_proposals(&task.proposals(data));
        }
    }
}

/// Plant and planner for lock-step episodes.
pub struct Agent {
    /// The plant core (2 ms physics).
    pub core: PlantCore,
    /// The planner.
    pub planner: SamplingPlanner,
    /// The planning scene (rollout timestep).
    pub plan_scene: Scene,
    /// The plan the plant is following.
    pub active: Plan,
    snap: Snapshot,
    /// The cost of the current task (phase switching is decided on the plant state).
    pub cost: Cost,
    /// Replans in this episode.
    pub replans: u64,
    workers: usize,
}

impl Agent {
    /// Builds plant, rollout pool and planner for `scenario`.
    pub fn new(cfg: &Config, scenario: usize) -> MjResult<Agent> {
        Agent::with_threads(cfg, scenario, cfg.planner.effective_workers())
    }

    /// Like [`Agent::new`] with `threads` rollout threads; the modeled compute time still
    /// uses the configured worker count, and plans do not depend on the thread count.
    pub fn with_threads(cfg: &Config, scenario: usize, threads: usize) -> MjResult<Agent> {
        let core = PlantCore::new(cfg, scenario)?;
        let plan_scene = Scene::build(&cfg.scene, cfg.planner.dt_s)?;
        let workers = cfg.planner.effective_workers();
        let mut cost =
            Cost::for_scenario(cfg, plan_scene.index.clone(), scenario, core.tracker.goal);
        cost.set_rest_from(core.data.qpos());
        let pool = RolloutPool::new(
            &plan_scene,
            cfg,
            threads,
            cfg.planner.rollouts.max(2),
            Arc::new(cost.clone()),
        )?;
        let hold = hold_plan(cfg, &core);
        let planner =
            SamplingPlanner::new(&cfg.planner, pool, Bounds::for_scene(&cfg.scene), &hold);
        let mut snap = Snapshot::default();
        snap.fill(&core, 0);
        Ok(Agent {
            core,
            planner,
            plan_scene,
            active: hold,
            snap,
            cost,
            replans: 0,
            workers,
        })
    }

    /// Resets plant and planner to the start of `scenario` with planner seed `seed`.
    pub fn reset(&mut self, scenario: usize, seed: u64) -> MjResult<()> {
        self.core.cfg.planner.seed = seed;
        self.core.reset(scenario)?;
        let mut pc = self.core.cfg.planner.clone();
        pc.seed = seed;
        self.planner.set_config(&pc);
        let mut cost = Cost::for_scenario(
            &self.core.cfg,
            self.plan_scene.index.clone(),
            scenario,
            self.core.tracker.goal,
        );
        cost.set_rest_from(self.core.data.qpos());
        self.planner.set_cost(Arc::new(cost.clone()));
        self.cost = cost;
        self.active = hold_plan(&self.core.cfg, &self.core);
        self.planner.reset(&self.active);
        self.replans = 0;
        Ok(())
    }

    /// Runs one episode to its end in `measured` or `modeled` timing.
    pub fn run_episode(
        &mut self,
        mode: TimingMode,
        mut progress: impl FnMut(&Progress, &mut crate::mujoco::Data),
    ) -> EpisodeResult {
        let wall = Instant::now();
        let dt = self.core.cfg.scene.timestep_s;
        let n = self.planner.rollouts();
        let mut modes = TaskModes::default();
        loop {
            if TaskModes::switch_phase(&mut self.cost, &self.core.data) {
                self.planner.set_cost(Arc::new(self.cost.clone()));
            }
            self.snap.fill(&self.core, 0);
            self.planner.set_state(&self.snap);
            modes.apply(
                &self.cost,
                &mut self.planner,
                &self.core.data,
                &self.core.cfg,
                false,
            );
            let t0 = Instant::now();
            let report = self.planner.optimize();
            let compute_s = match mode {
                TimingMode::Measured | TimingMode::Realtime => t0.elapsed().as_secs_f64(),
                TimingMode::Modeled => modeled_compute_s(&self.core.cfg, n, self.workers),
            };
            let ticks = ((compute_s / dt).round() as u64).max(1);
            let mut ended = false;
            for _ in 0..ticks {
                match self.core.step(Some(&self.active)) {
                    Ok(Some(_)) => {
                        ended = true;
                        break;
                    }
                    Ok(None) => {}
                    Err(e) => {
                        tracing::warn!("plant fault: {e}");
                    }
                }
            }
            self.active.assign(self.planner.plan());
            self.replans += 1;
            let b = crate::sim::box_pos(
                &self.core.data,
                &self.core.scene.index,
                self.core.tracker.scenario,
            );
            let p = Progress {
                episode_s: self.core.tracker.elapsed(self.core.data.time()),
                replans: self.replans,
                report,
                goal_dist_m: (b - nalgebra::Vector3::from(self.core.tracker.goal)).norm(),
                phase: self.cost.phase,
                plan_ends: {
                    let mut e = [[0.0; crate::pose::KNOT_DIM]; 2];
                    e[0].copy_from_slice(self.active.knot(0));
                    e[1].copy_from_slice(self.active.knot(self.active.knots() - 1));
                    e
                },
            };
            progress(&p, &mut self.core.data);
            if ended {
                break;
            }
        }
        self.core
            .result(self.replans, mode.as_str(), wall.elapsed().as_secs_f64())
    }
}

/// A plan that holds both pads at their current poses.
pub fn hold_plan(cfg: &Config, core: &PlantCore) -> Plan {
    let hold = current_targets(&core.data, &core.scene.index);
    cfg.planner.hold_plan(core.data.time(), &hold)
}

/// Runs one episode of `scenario` with `seed` from a fresh agent.
pub fn run_episode(
    cfg: &Config,
    scenario: usize,
    seed: u64,
    mode: TimingMode,
    progress: impl FnMut(&Progress, &mut crate::mujoco::Data),
) -> MjResult<EpisodeResult> {
    run_episode_threads(
        cfg,
        scenario,
        seed,
        mode,
        cfg.planner.effective_workers(),
        progress,
    )
}

/// [`run_episode`] with an explicit rollout thread count.
pub fn run_episode_threads(
    cfg: &Config,
    scenario: usize,
    seed: u64,
    mode: TimingMode,
    threads: usize,
    progress: impl FnMut(&Progress, &mut crate::mujoco::Data),
) -> MjResult<EpisodeResult> {
    let mut c = cfg.clone();
    c.planner.seed = seed;
    let mut agent = Agent::with_threads(&c, scenario, threads)?;
    agent.reset(scenario, seed)?;
    Ok(agent.run_episode(mode, progress))
}
