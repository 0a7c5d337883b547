//! Lock-step episodes: plant + planner in the contract's timing modes. `measured` and `modeled`
//! emulate asynchrony in lock-step: each replan starts from the plant's state at t, the
//! plant then advances by the replan's compute time (measured, or modeled
//! deterministically) on the previous plan, and only then switches to the new one.

use crate::agent::TaskDriver;
use crate::config::{Config, TimingMode};
use crate::mpc::{hold_plan, IterationReport, Planner, RolloutPool, SamplingPlanner};
use crate::mujoco::{Data, MjResult};
use crate::plan::{Plan, KNOT_DIM};
use crate::sim::controller::current_targets;
use crate::sim::episode::EpisodeResult;
use crate::sim::estimate::{DelayLine, Estimator};
use crate::sim::record::{EpisodeObserver, Iteration};
use crate::sim::scene::Scene;
use crate::sim::{PlantCore, Snapshot};
use crate::task::singulation::SingulationTask;
use crate::task::Task;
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
    pub plan_ends: [[f64; KNOT_DIM]; 2],
    /// Shaping phase of the task (1 drag and get under, 2 carry).
    pub phase: u8,
}

/// The modeled compute time of one replan: rollouts × robust variants × horizon steps over
/// `timing.steps_per_s` × `timing.modeled_workers`, plus the per-replan overhead. It never
/// depends on the host's cores or on `planner.workers`.
pub fn modeled_compute_s(cfg: &Config, rollouts: usize) -> f64 {
    let per = cfg.planner.robust.per_candidate();
    let steps = (rollouts * per * cfg.planner.horizon_steps()) as f64;
    let workers = cfg.timing.modeled_workers.max(1) as f64;
    steps / (cfg.timing.steps_per_s * workers) + cfg.timing.overhead_s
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
    /// The task, driven on the plant state before every replan.
    pub driver: TaskDriver<SingulationTask>,
    /// Replans in this episode.
    pub replans: u64,
    /// The plant's states `estimate.delay_s` back, pushed every tick; `None`: no delay.
    delay: Option<DelayLine>,
    /// The planner's view of the plant (`[estimate]`'s pose noise); `None`: no noise.
    estimator: Option<Estimator>,
    /// The estimated state with its kinematics, for the task's transition.
    scratch: Data,
    /// A recording of the episode (`--record DIR`).
    pub observer: Option<Box<dyn EpisodeObserver>>,
    /// Physics steps in this episode.
    ticks: u64,
}

impl Agent {
    /// Builds plant, rollout pool and planner for `scenario`.
    pub fn new(cfg: &Config, scenario: usize) -> MjResult<Agent> {
        Agent::with_threads(cfg, scenario, cfg.planner.effective_workers())
    }

    /// Like [`Agent::new`] with `threads` rollout threads; plans do not depend on the
    /// thread count, nor does the modeled compute time.
    pub fn with_threads(cfg: &Config, scenario: usize, threads: usize) -> MjResult<Agent> {
        let core = PlantCore::new(cfg, scenario)?;
        let plan_scene = Scene::build(&cfg.scene, cfg.planner.dt_s)?;
        let goal = core.tracker.goal;
        let mut task = SingulationTask::new(cfg, plan_scene.index.clone(), scenario, goal);
        task.reset(scenario, goal, core.data.qpos());
        let capacity = cfg.planner.rollouts.max(2);
        let pool = RolloutPool::new(&plan_scene, cfg, threads, capacity, task.cost())?;
        let start = hold_current_plan(cfg, &core);
        let bounds = task.bounds();
        let planner = SamplingPlanner::new(&cfg.planner, pool, bounds, &start);
        let mut snap = Snapshot::default();
        snap.fill(&core, 0);
        let estimator = Estimator::new(cfg, &plan_scene.index);
        let delay = DelayLine::start(cfg, &core);
        let scratch = Data::new(&plan_scene.model)?;
        Ok(Agent {
            delay,
            estimator,
            scratch,
            core,
            planner,
            plan_scene,
            active: start,
            snap,
            driver: TaskDriver::new(task),
            replans: 0,
            observer: None,
            ticks: 0,
        })
    }

    /// The singulation task's cost terms (for traces and tests).
    pub fn cost(&self) -> &crate::task::singulation::Cost {
        &self.driver.task.cost
    }

    /// Resets plant and planner to the start of `scenario` with planner seed `seed`.
    pub fn reset(&mut self, scenario: usize, seed: u64) -> MjResult<()> {
        self.core.cfg.planner.seed = seed;
        self.core.reset(scenario)?;
        let mut pc = self.core.cfg.planner.clone();
        pc.seed = seed;
        self.planner.set_config(&pc);
        let goal = self.core.tracker.goal;
        self.driver
            .task
            .reset(scenario, goal, self.core.data.qpos());
        self.active = hold_current_plan(&self.core.cfg, &self.core);
        self.planner.reset(&self.active);
        self.replans = 0;
        self.ticks = 0;
        self.estimator = Estimator::new(&self.core.cfg, &self.plan_scene.index);
        self.delay = DelayLine::start(&self.core.cfg, &self.core);
        Ok(())
    }

    /// One replan from the plant's state; the plant then runs the replan's compute time on
    /// the previous plan and switches to the new one. True when the episode ended.
    fn replan(&mut self, mode: TimingMode) -> (IterationReport, bool) {
        match self.delay.as_ref().and_then(|d| d.delayed()) {
            Some(late) => self.snap.assign(late),
            None => self.snap.fill(&self.core, self.ticks),
        }
        let iteration = self.planner.iteration();
        let seen = if self.delay.is_none() && self.estimator.is_none() {
            self.driver.prepare(&mut self.planner, &self.core.data);
            self.planner.set_state(&self.snap);
            &self.snap
        } else {
            // The task's transitions (phase, hold) are decided on what the planner sees.
            let seen = match &mut self.estimator {
                Some(e) => e.observe(&self.snap),
                None => &self.snap,
            };
            seen.write_to(&mut self.scratch);
            self.scratch.kinematics();
            self.driver.prepare(&mut self.planner, &self.scratch);
            self.planner.set_state(seen);
            seen
        };
        let t0 = Instant::now();
        let report = self.planner.optimize();
        let compute_s = match mode {
            TimingMode::Measured | TimingMode::Realtime => t0.elapsed().as_secs_f64(),
            TimingMode::Modeled => modeled_compute_s(&self.core.cfg, self.planner.rollouts()),
        };
        if let Some(o) = &mut self.observer {
            o.iteration(&Iteration {
                seq: self.replans + 1,
                input: seen,
                plan: self.planner.plan(),
                compute_s,
                best_cost: report.best_cost,
                rollouts: self.planner.rollouts(),
                seed: self.core.cfg.planner.seed,
                iteration,
            });
        }
        let ticks = ((compute_s / self.core.cfg.scene.timestep_s).round() as u64).max(1);
        let mut ended = false;
        for _ in 0..ticks {
            let stepped = self.core.step(Some(&self.active));
            self.ticks += 1;
            if let Some(d) = &mut self.delay {
                d.push(&self.core, self.ticks);
            }
            if let Some(o) = &mut self.observer {
                o.tick(self.ticks, self.replans, &self.core.data);
            }
            match stepped {
                Ok(Some(_)) => {
                    ended = true;
                    break;
                }
                Ok(None) => {}
                Err(e) => {
                    // The episode ends here with the `fault` outcome (never restarted).
                    tracing::warn!("plant fault: {e}; the episode ends");
                    ended = true;
                    break;
                }
            }
        }
        self.active.assign(self.planner.plan());
        self.replans += 1;
        (report, ended)
    }

    fn progress(&self, report: IterationReport) -> Progress {
        let idx = &self.core.scene.index;
        let b = crate::sim::box_pos(&self.core.data, idx, self.core.tracker.scenario);
        let mut ends = [[0.0; KNOT_DIM]; 2];
        ends[0].copy_from_slice(self.active.knot(0));
        ends[1].copy_from_slice(self.active.knot(self.active.knots() - 1));
        Progress {
            episode_s: self.core.tracker.elapsed(self.core.data.time()),
            replans: self.replans,
            report,
            goal_dist_m: (b - nalgebra::Vector3::from(self.core.tracker.goal)).norm(),
            phase: self.driver.task.stage(),
            plan_ends: ends,
        }
    }

    /// Runs one episode to its end in `measured` or `modeled` timing.
    pub fn run_episode(
        &mut self,
        mode: TimingMode,
        mut progress: impl FnMut(&Progress, &mut Data),
    ) -> EpisodeResult {
        let wall = Instant::now();
        loop {
            let (report, ended) = self.replan(mode);
            let p = self.progress(report);
            progress(&p, &mut self.core.data);
            if ended {
                break;
            }
        }
        let wall_s = wall.elapsed().as_secs_f64();
        let r = self.core.result(self.replans, mode.as_str(), wall_s);
        if let Some(mut o) = self.observer.take() {
            o.finish(&r);
        }
        r
    }
}

/// A plan that holds both pads at their current poses.
pub fn hold_current_plan(cfg: &Config, core: &PlantCore) -> Plan {
    let target = current_targets(&core.data, &core.scene.index);
    hold_plan(&cfg.planner, core.data.time(), &target)
}

/// Runs one episode of `scenario` with `seed` from a fresh agent.
pub fn run_episode(
    cfg: &Config,
    scenario: usize,
    seed: u64,
    mode: TimingMode,
    progress: impl FnMut(&Progress, &mut Data),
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
    progress: impl FnMut(&Progress, &mut Data),
) -> MjResult<EpisodeResult> {
    run_episode_observed(cfg, scenario, seed, mode, threads, None, progress)
}

/// Makes the recording of an episode (configuration with its seed, scenario, seed), if one
/// is wanted; see `singulate episode|bench --record DIR`.
pub type Observe<'a> =
    &'a (dyn Fn(&Config, usize, u64) -> anyhow::Result<Box<dyn EpisodeObserver>> + Sync);

/// [`run_episode_threads`] reporting every tick and replan to `observer`.
pub fn run_episode_observed(
    cfg: &Config,
    scenario: usize,
    seed: u64,
    mode: TimingMode,
    threads: usize,
    observer: Option<Box<dyn EpisodeObserver>>,
    progress: impl FnMut(&Progress, &mut Data),
) -> MjResult<EpisodeResult> {
    let mut c = cfg.clone();
    c.planner.seed = seed;
    let mut agent = Agent::with_threads(&c, scenario, threads)?;
    agent.reset(scenario, seed)?;
    agent.observer = observer;
    Ok(agent.run_episode(mode, progress))
}
