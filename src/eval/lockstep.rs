//! Lock-step episodes: plant + planner in the contract's timing modes. `measured` and `modeled`
//! emulate asynchrony in lock-step: each replan starts from the plant's state at t, the
//! plant then advances by the replan's compute time (measured, or modeled
//! deterministically) on the previous plan, and only then switches to the new one.

use crate::agent::{Agent as Planning, AgentResult};
use crate::cell::scene::Scene;
use crate::config::{Config, TimingMode};
use crate::mpc::{IterationReport, Planner};
use crate::mujoco::{Data, MjResult};
use crate::plan::{Plan, KNOT_DIM};
use crate::sim::episode::{AdaptFigures, EpisodeResult, RateFigures};
use crate::sim::estimate::DelayLine;
use crate::sim::record::{EpisodeObserver, Iteration};
use crate::sim::{PlantCore, Snapshot};
use std::time::Instant;

pub use crate::agent::{hold_current_plan, modeled_compute_s};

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
    /// The task's stage (the singulation's shaping phase: 1 drag and get under, 2 carry).
    pub phase: u8,
}

/// The plant and the agent in lock-step: the episode runner of `episode` and `bench`.
pub struct LockStep {
    /// The plant core (2 ms physics).
    pub core: PlantCore,
    /// The agent: task, planning scene, rollout pool and planner.
    pub agent: Planning,
    /// The plan the plant is following.
    pub active: Plan,
    snap: Snapshot,
    /// Replans in this episode.
    pub replans: u64,
    /// The plant's states `estimate.delay_s` back, pushed every tick; `None`: no delay.
    delay: Option<DelayLine>,
    /// A recording of the episode (`--record DIR`).
    pub observer: Option<Box<dyn EpisodeObserver>>,
    /// Physics steps in this episode.
    ticks: u64,
    /// Rate holding's iterations in this episode.
    rate_log: RateLog,
    /// `[adapt]`'s estimate (kg) when the box had been held [`HELD_MARKS_S`] s.
    held_marks: [Option<f64>; 3],
}

/// The held times (s) at which the rows record `[adapt]`'s estimate.
pub const HELD_MARKS_S: [f64; 3] = [1.0, 2.0, 5.0];

/// Each iteration's period and N under rate holding, for [`RateFigures`].
#[derive(Debug, Default)]
struct RateLog {
    periods: Vec<f64>,
    rollouts: Vec<usize>,
    /// The rollout step of each iteration (s).
    dts: Vec<f64>,
    degraded: usize,
}

/// The lock-step runner's earlier name.
pub type Agent = LockStep;

impl LockStep {
    /// Builds plant, rollout pool and planner for `scenario`.
    pub fn new(cfg: &Config, scenario: usize) -> AgentResult<LockStep> {
        LockStep::with_threads(cfg, scenario, cfg.planner.effective_workers())
    }

    /// Like [`LockStep::new`] with `threads` rollout threads; plans do not depend on the
    /// thread count, nor does the modeled compute time.
    pub fn with_threads(cfg: &Config, scenario: usize, threads: usize) -> AgentResult<LockStep> {
        let mut core = PlantCore::new(cfg, scenario)?;
        core.target_hz = crate::agent::target_hz(cfg);
        let goal = core.tracker.goal;
        let start = hold_current_plan(cfg, &core);
        let capacity = cfg.planner.rollouts.max(2);
        let mut agent = Planning::new(cfg, scenario, goal, threads, capacity, &start)?;
        agent.reset_task(scenario, goal, core.data.qpos());
        let mut snap = Snapshot::default();
        snap.fill(&core, 0);
        let delay = DelayLine::start(cfg, &core);
        Ok(LockStep {
            delay,
            core,
            agent,
            active: start,
            snap,
            replans: 0,
            observer: None,
            ticks: 0,
            rate_log: RateLog::default(),
            held_marks: [None; 3],
        })
    }

    /// The planning scene (rollout timestep).
    pub fn plan_scene(&self) -> &Scene {
        &self.agent.scene
    }

    /// The singulation task's cost terms (for traces and tests); `None` for another task.
    pub fn cost(&self) -> Option<&crate::task::singulation::Cost> {
        let task = self.agent.task.as_any();
        task.downcast_ref::<crate::task::singulation::SingulationTask>()
            .map(|t| &t.cost)
    }

    /// Resets plant and planner to the start of `scenario` with planner seed `seed`.
    pub fn reset(&mut self, scenario: usize, seed: u64) -> MjResult<()> {
        self.core.cfg.planner.seed = seed;
        self.core.reset(scenario)?;
        self.agent.set_planner_config(&self.core.cfg);
        let goal = self.core.tracker.goal;
        self.agent.reset_task(scenario, goal, self.core.data.qpos());
        self.active = hold_current_plan(&self.core.cfg, &self.core);
        self.agent.restart_plan(&self.active);
        self.replans = 0;
        self.ticks = 0;
        self.rate_log = RateLog::default();
        self.held_marks = [None; 3];
        self.delay = DelayLine::start(&self.core.cfg, &self.core);
        Ok(())
    }

    /// One replan from the plant's state; the plant then runs the replan's compute time on
    /// the previous plan and switches to the new one. True when the episode ended.
    fn replan(&mut self, mode: TimingMode) -> (IterationReport, bool) {
        let plant = match self.delay.as_ref().and_then(|d| d.delayed()) {
            Some(late) => {
                self.snap.assign(late);
                None
            }
            None => {
                self.snap.fill(&self.core, self.ticks);
                Some(&self.core.data)
            }
        };
        let r = self.agent.replan(&self.snap, plant, mode);
        if let Some(o) = &mut self.observer {
            o.iteration(&Iteration {
                seq: self.replans + 1,
                input: self.agent.seen(),
                plan: self.agent.planner.plan(),
                compute_s: r.compute_s,
                best_cost: r.report.best_cost,
                rollouts: self.agent.planner.rollouts(),
                stride: self.agent.planner.pool().stride(),
                seed: self.core.cfg.planner.seed,
                iteration: r.iteration,
            });
        }
        if let Some(v) = self.agent.rate() {
            self.rate_log.periods.push(r.compute_s);
            self.rate_log.rollouts.push(v.rollouts);
            self.rate_log.dts.push(v.rollout_dt_s);
            self.rate_log.degraded += v.degraded as usize;
        }
        let ended = self.run_plant(r.compute_s);
        self.mark_held();
        self.active.assign(self.agent.planner.plan());
        self.replans += 1;
        (r.report, ended)
    }

    /// Records `[adapt]`'s estimate at the first replan after each of [`HELD_MARKS_S`].
    fn mark_held(&mut self) {
        let Some(m) = self.agent.mass() else { return };
        let held = self.core.tracker.held_s;
        for (mark, at) in self.held_marks.iter_mut().zip(HELD_MARKS_S) {
            if mark.is_none() && held >= at {
                *mark = Some(m.mean_kg);
            }
        }
    }

    /// The plant runs `compute_s` on the active plan; true when the episode ended.
    fn run_plant(&mut self, compute_s: f64) -> bool {
        let ticks = ((compute_s / self.core.cfg.scene.timestep_s).round() as u64).max(1);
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
                Ok(Some(_)) => return true,
                Ok(None) => {}
                Err(e) => {
                    // The episode ends here with the `fault` outcome (never restarted).
                    tracing::warn!("plant fault: {e}; the episode ends");
                    return true;
                }
            }
        }
        false
    }

    fn progress(&self, report: IterationReport) -> Progress {
        let idx = &self.core.scene.index;
        let b = crate::cell::box_pos(&self.core.data, idx, self.core.tracker.scenario);
        let mut ends = [[0.0; KNOT_DIM]; 2];
        ends[0].copy_from_slice(self.active.knot(0));
        ends[1].copy_from_slice(self.active.knot(self.active.knots() - 1));
        Progress {
            episode_s: self.core.tracker.elapsed(self.core.data.time()),
            replans: self.replans,
            report,
            goal_dist_m: (b - nalgebra::Vector3::from(self.core.tracker.goal)).norm(),
            phase: self.agent.task.stage(),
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
        let mut r = self.core.result(self.replans, mode.as_str(), wall_s);
        let log = std::mem::take(&mut self.rate_log);
        r.rate = RateFigures::of(&log.periods, &log.rollouts, &log.dts, log.degraded);
        r.adapt = self.agent.mass().map(|m| AdaptFigures {
            mass_kg: m.mean_kg,
            sigma_kg: m.sigma_kg,
            weighings: m.weighings,
            model_kg: m.model_kg,
            first_update_s: m.first_update_s,
            held_kg: self.held_marks,
            true_kg: crate::sim::plant::plant_scene(&self.core.cfg).0.box_mass_kg,
        });
        if let Some(mut o) = self.observer.take() {
            o.finish(&r);
        }
        r
    }
}

/// Runs one episode of `scenario` with `seed` from a fresh agent.
pub fn run_episode(
    cfg: &Config,
    scenario: usize,
    seed: u64,
    mode: TimingMode,
    progress: impl FnMut(&Progress, &mut Data),
) -> AgentResult<EpisodeResult> {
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
) -> AgentResult<EpisodeResult> {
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
) -> AgentResult<EpisodeResult> {
    let mut c = cfg.clone();
    c.planner.seed = seed;
    let mut agent = LockStep::with_threads(&c, scenario, threads)?;
    agent.reset(scenario, seed)?;
    agent.observer = observer;
    Ok(agent.run_episode(mode, progress))
}
