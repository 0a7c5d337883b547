//! The agent: one task, one planning scene, one rollout pool and one planner, built once
//! and driven by every front end (MuJoCo MPC's `agent.cc`). The lock-step episodes
//! (`crate::eval::lockstep`), the throughput probes (`crate::eval::perf`) and the daemon's
//! planner thread (`crate::service::planner`) all plan through [`Agent::replan`], so they
//! plan alike: the planner's view of the plant ([`Agent::observe`], `[estimate]`'s pose
//! noise), the task's transition on it, the planning iteration and its compute time
//! ([`timing`]) are written here once.

pub mod adapt;
pub mod config;
pub mod rate;
pub mod timing;

pub use adapt::{MassEstimator, MassView};
pub use rate::{target_hz, RateHolder, RateView};
pub use timing::{hold_current_plan, modeled_compute_at, modeled_compute_s};

use crate::cell::scene::Scene;
use crate::config::{Config, TimingMode};
use crate::mpc::{IterationReport, Planner, RolloutPool, SamplingPlanner};
use crate::mujoco::{Data, MjError, MjResult, Model};
use crate::plan::{Plan, KNOT_DIM};
use crate::sim::estimate::Estimator;
use crate::sim::Snapshot;
use crate::task::{RolloutModel, Task, UnknownTask};
use std::sync::Arc;
use std::time::Instant;

/// Why an agent could not be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AgentError {
    /// The planning scene or a rollout's `mjData`.
    #[error(transparent)]
    Mujoco(#[from] MjError),
    /// `episode.task` names no registered task.
    #[error(transparent)]
    Task(#[from] UnknownTask),
}

/// Result alias of the agent layer.
pub type AgentResult<T> = Result<T, AgentError>;

/// What one planning iteration did.
#[derive(Debug, Clone, Copy)]
pub struct Replanned {
    /// The planner's report.
    pub report: IterationReport,
    /// Compute time of the iteration (measured, or modeled by [`modeled_compute_s`], s).
    pub compute_s: f64,
    /// The planner's iteration counter before it (the iteration's noise stream).
    pub iteration: u64,
}

/// A task, its planning scene, the rollout pool and the planner over it.
pub struct Agent {
    /// The configuration in force (the planner's seed included).
    pub cfg: Config,
    /// The planning scene (the rollout timestep `planner.dt_s`).
    pub scene: Scene,
    /// The task, transitioned on the plant's state before every iteration.
    pub task: Box<dyn Task>,
    /// The planner.
    pub planner: SamplingPlanner,
    proposals: Vec<[f64; KNOT_DIM]>,
    /// The planner's view of the plant (`[estimate]`'s pose noise); `None`: no noise.
    estimator: Option<Estimator>,
    /// What the planner saw at its last iteration.
    seen: Snapshot,
    /// The seen state with its kinematics, for the task's transition.
    scratch: Data,
    /// The seen state with contacts, for the task's telemetry.
    probe: Data,
    /// `planner.target_hz` > 0: chooses each iteration's N.
    rate: Option<RateHolder>,
    /// `[adapt]`: the focus box's estimated mass, which the rollouts' model follows.
    adapt: Option<MassEstimator>,
    /// N and the rollout stride for the next iterations regardless of rate holding (a
    /// replay of the recorded ones).
    pinned: Option<(usize, usize)>,
}

impl Agent {
    /// Builds the task registered under `episode.task` for `scenario` and `goal`, a pool of
    /// `threads` rollout threads for batches of up to `capacity` candidates, and a planner
    /// that starts from `start`.
    pub fn new(
        cfg: &Config,
        scenario: usize,
        goal: [f64; 3],
        threads: usize,
        capacity: usize,
        start: &Plan,
    ) -> AgentResult<Agent> {
        let scene = Scene::build(&cfg.scene, cfg.planner.dt_s)?;
        let task = crate::task::build(cfg, scene.index.clone(), scenario, goal)?;
        let pool = RolloutPool::new(&scene, cfg, threads, capacity, task.cost())?;
        let planner = SamplingPlanner::new(&cfg.planner, pool, task.bounds(), start);
        Ok(Agent {
            estimator: Estimator::new(cfg, &scene.index),
            seen: Snapshot::default(),
            scratch: Data::new(&scene.model)?,
            probe: Data::new(&scene.model)?,
            proposals: Vec::with_capacity(crate::mpc::MAX_PROPOSALS),
            rate: RateHolder::new(cfg),
            adapt: mass_estimator(cfg, &scene),
            pinned: None,
            cfg: cfg.clone(),
            scene,
            task,
            planner,
        })
    }

    /// Takes `cfg`'s planner settings (a new seed, live tuning); the task keeps its own.
    pub fn set_planner_config(&mut self, cfg: &Config) {
        self.planner.set_config(&cfg.planner);
        self.rate = RateHolder::new(cfg);
        if cfg.adapt != self.cfg.adapt {
            // `[adapt]` set live: a fresh estimate, and the rollouts on the model's box.
            if self.adapt.is_some() {
                self.planner.set_rollout_model(self.scene.model.clone());
                self.planner.pool_mut().set_variant_models(None);
            }
            self.adapt = mass_estimator(cfg, &self.scene);
        }
        self.cfg = cfg.clone();
    }

    /// Plans the next iterations with `(n, stride)`: `n` candidates rolled out at the step
    /// `planner.dt_s` × `stride`, whatever rate holding would choose (`None`: rate holding,
    /// or `planner.rollouts` at `planner.dt_s`, decides again). A replay of a recording pins
    /// each iteration to the N and stride it was recorded with: a realtime or measured
    /// recording's came from the wall clock, which a replay cannot re-measure.
    pub fn pin_rollouts(&mut self, pinned: Option<(usize, usize)>) {
        self.pinned = pinned;
    }

    /// Rate holding's last decision (`None`: `planner.target_hz` is 0, N is fixed).
    pub fn rate(&self) -> Option<RateView> {
        self.rate.as_ref().map(RateHolder::view)
    }

    /// Starts an episode of `scenario` with `goal` from the plant's start positions `qpos`:
    /// the task starts over and the planner's view gets a fresh noise stream, seeded by the
    /// configuration in force. The planner keeps its plan (see [`Agent::restart_plan`]).
    pub fn reset_task(&mut self, scenario: usize, goal: [f64; 3], qpos: &[f64]) {
        self.task.reset(scenario, goal, qpos);
        self.estimator = Estimator::new(&self.cfg, &self.scene.index);
        if let Some(a) = &mut self.adapt {
            if a.view().model_kg != self.cfg.scene.box_mass_kg {
                self.planner.set_rollout_model(self.scene.model.clone());
            }
            a.reset();
        }
    }

    /// `[adapt]`'s estimate of the focus box's mass (`None`: off).
    pub fn mass(&self) -> Option<MassView> {
        self.adapt.as_ref().map(MassEstimator::view)
    }

    /// The planner starts over from `plan` (its warm start, temperature and CEM variances).
    pub fn restart_plan(&mut self, plan: &Plan) {
        self.planner.reset(plan);
    }

    /// What the planner sees of `snap`: `snap` itself, or its copy with `[estimate]`'s
    /// pose noise. Kept until the next call ([`Agent::seen`]).
    pub fn observe(&mut self, snap: &Snapshot) -> &Snapshot {
        match &mut self.estimator {
            Some(e) => self.seen.assign(e.observe(snap)),
            None => self.seen.assign(snap),
        }
        &self.seen
    }

    /// What the planner saw at its last [`Agent::observe`].
    pub fn seen(&self) -> &Snapshot {
        &self.seen
    }

    /// One planning iteration from the plant's state `snap` (what the plant holds now, or
    /// `estimate.delay_s` ago): the planner's view of it ([`Agent::observe`]), the task's
    /// transition and sampling wishes on that view, then the planner's step. `plant`, when
    /// given and the planner sees the exact state, is the plant's own `Data` for the
    /// transition (its kinematics as the plant left them); otherwise the view's kinematics
    /// are computed here.
    pub fn replan(
        &mut self,
        snap: &Snapshot,
        plant: Option<&Data>,
        timing: TimingMode,
    ) -> Replanned {
        self.observe(snap);
        let stride = if let Some((n, stride)) = self.pinned {
            self.planner.set_rollouts(n);
            stride
        } else if let Some(r) = &mut self.rate {
            let n = r.next_rollouts(&self.cfg, timing);
            self.planner.set_rollouts(n);
            r.view().stride
        } else {
            1
        };
        self.planner.pool_mut().set_stride(stride);
        let stride = self.planner.pool().stride();
        let exact = self.estimator.is_none();
        let data = match plant {
            Some(data) if exact => data,
            _ => {
                self.seen.write_to(&mut self.scratch);
                self.scratch.kinematics();
                &self.scratch
            }
        };
        if let Some(a) = &mut self.adapt {
            self.seen.write_to(&mut self.probe);
            if self.probe.forward().is_ok() {
                a.observe(&self.seen, &mut self.probe, &self.scene.index);
            }
            if let Some(kg) = a.wanted_model_kg() {
                let scale = kg / self.cfg.scene.box_mass_kg;
                match self.scene.variant(&self.cfg, [scale, 1.0, 1.0]) {
                    Ok(m) => self.planner.set_rollout_model(m),
                    Err(e) => tracing::warn!("adapt: cannot build the {kg:.2} kg model: {e}"),
                }
            }
            let pool = self.planner.pool_mut();
            if let Some(kgs) = a.wanted_variants_kg(pool.variants() - 1) {
                match posterior_variants(&self.scene, &self.cfg, pool.bank(), &kgs) {
                    Ok(models) => pool.set_variant_models(Some(models)),
                    Err(e) => tracing::warn!("adapt: cannot build the posterior variants: {e}"),
                }
            }
        }
        prepare(
            &mut *self.task,
            &mut self.planner,
            &mut self.proposals,
            data,
        );
        self.planner.set_state(&self.seen);
        let iteration = self.planner.iteration();
        let t0 = Instant::now();
        let report = self.planner.optimize();
        let compute_s = match timing {
            TimingMode::Measured | TimingMode::Realtime => t0.elapsed().as_secs_f64(),
            TimingMode::Modeled => modeled_compute_at(&self.cfg, self.planner.rollouts(), stride),
        };
        if let (Some(r), None) = (&mut self.rate, self.pinned) {
            r.observe(
                &self.cfg,
                self.planner.rollouts(),
                stride,
                compute_s,
                timing,
            );
        }
        Replanned {
            report,
            compute_s,
            iteration,
        }
    }

    /// The task's telemetry terms (name, value) at the state the planner last saw, contacts
    /// included; empty if the state does not simulate.
    pub fn telemetry(&mut self) -> Vec<(&'static str, f64)> {
        self.seen.write_to(&mut self.probe);
        match self.probe.forward() {
            Ok(()) => self.task.telemetry(&self.probe),
            Err(_) => Vec::new(),
        }
    }

    /// nq, nv, na of the planning model (what an input snapshot must match).
    pub fn sizes(&self) -> (usize, usize, usize) {
        let m = &self.scene.model;
        (m.nq(), m.nv(), m.na())
    }
}

/// `[adapt]`'s estimator for `cfg` on `scene` (`None` when off).
pub fn mass_estimator(cfg: &Config, scene: &Scene) -> Option<MassEstimator> {
    MassEstimator::new(
        &cfg.adapt,
        &cfg.controller,
        scene.index.clone(),
        scene.model.nv(),
        cfg.scene.box_mass_kg,
        cfg.scene.box_size_m,
    )
}

/// `[adapt]`'s posterior variants: robust variant j with the box mass `kgs[j]` and the
/// friction and size scales of the bank's variant j.
fn posterior_variants(
    scene: &Scene,
    cfg: &Config,
    bank: &[[f64; 3]],
    kgs: &[f64],
) -> MjResult<Vec<Arc<Model>>> {
    kgs.iter()
        .zip(bank)
        .map(|(kg, [_, f, sz])| scene.variant(cfg, [kg / cfg.scene.box_mass_kg, *f, *sz]))
        .collect()
}

/// Runs the task's transition on `data` (kinematics computed) and hands the planner the
/// task's cost (when it changed), sampling shape, effector anchor and proposals.
fn prepare(
    task: &mut dyn Task,
    planner: &mut SamplingPlanner,
    proposals: &mut Vec<[f64; KNOT_DIM]>,
    data: &Data,
) {
    if task.transition(data) {
        planner.set_cost(task.cost());
    }
    planner.set_sampling(task.sampling());
    planner.set_anchor(task.effectors(data));
    proposals.clear();
    task.proposals(data, proposals);
    planner.set_proposals(proposals);
}
