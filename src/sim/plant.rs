//! The plant: physics at 500 Hz following the newest plan through the low-pass filter and
//! impedance controller; applies queued commands between steps; tracks the episode.
//!
//! [`PlantCore`] is the single-threaded core, also driven in lock-step by the `measured`
//! and `modeled` timing modes; `super::realtime` runs it on its own OS thread.

use super::controller::{current_targets, Pipeline, TrackingError};
use crate::cell::referee::{EpisodeTracker, Outcome};
use crate::cell::scene::{self, Scene};
use crate::cell::state;
use crate::config::{Config, ControllerConfig, SceneConfig};
use crate::mujoco::{Data, MjError, MjResult};
use crate::plan::{Plan, KNOT_DIM};
use std::time::Instant;

/// A command from outside, applied by the plant between physics steps. Serialized (JSON,
/// exact floats) in recordings, so that replay applies the very same command.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Command {
    /// New goal position of the focus box.
    Goal([f64; 3]),
    /// A world-frame wrench `[fx, fy, fz, tx, ty, tz]` on a body for a duration.
    Wrench {
        /// Body id.
        body: usize,
        /// Force (N) and torque (N m).
        wrench: [f64; 6],
        /// Duration (s).
        duration_s: f64,
    },
    /// New pose and velocity of a free body (a box or the pallet).
    BodyState {
        /// qpos address of the body's free joint.
        qpos_adr: usize,
        /// dof address of the body's free joint.
        dof_adr: usize,
        /// Position (m).
        pos: [f64; 3],
        /// Orientation quaternion (w, x, y, z), normalized by the plant.
        quat: [f64; 4],
        /// Linear velocity (m/s).
        linvel: [f64; 3],
        /// Angular velocity (rad/s).
        angvel: [f64; 3],
    },
    /// Reset to the start of a scenario.
    Reset {
        /// Focus box index.
        scenario: usize,
    },
    /// New controller gains / filter cutoff.
    Controller(ControllerConfig),
    /// Fault injection: make the state non-finite before the next step.
    InjectDivergence,
}

/// A command with the id the sender chose (echoed in `state` once applied).
#[derive(Debug, Clone)]
pub struct Stamped {
    /// Command id.
    pub id: u64,
    /// The command.
    pub cmd: Command,
    /// When it was received (for latency).
    pub received: Instant,
    /// The same instant on the wall clock (Unix ns), echoed in the state so that a client
    /// on the same host can split its latency into transport and plant parts.
    pub received_unix_ns: u64,
    /// Apply it at the first tick at which the running episode's time reaches this (s);
    /// `None`: at once. An episode reset does not cancel it.
    pub at_episode_s: Option<f64>,
}

const MAX_WRENCHES: usize = 8;

/// Events the plant reports (faults, applied commands, episode ends).
#[derive(Debug, Clone)]
pub enum PlantEvent {
    /// A fault: the plant held its last command and, for divergence, reset the episode.
    Fault(String),
    /// A command was applied at this simulation tick; latency from receipt.
    Applied {
        /// Command id.
        id: u64,
        /// Receipt → applied (s).
        latency_s: f64,
    },
    /// An episode ended.
    EpisodeEnd(Box<super::episode::EpisodeResult>),
}

/// The plant's state for one scenario: physics data, controller pipeline, episode.
pub struct PlantCore {
    /// The scene (2 ms model).
    pub scene: Scene,
    /// Simulation state.
    pub data: Data,
    /// Filter + impedance.
    pub pipe: Pipeline,
    /// Episode bookkeeping.
    pub tracker: EpisodeTracker,
    /// Configuration in force.
    pub cfg: Config,
    wrenches: [(usize, [f64; 6], f64); MAX_WRENCHES],
    nwrench: usize,
    /// Id of the last applied command (0 = none).
    pub last_cmd_id: u64,
    /// Wall clock (Unix ns) when it was applied.
    pub last_cmd_applied_unix_ns: u64,
    /// When the daemon received that command (wall clock, Unix ns).
    pub last_cmd_received_unix_ns: u64,
    /// Count of faults.
    pub faults: u64,
    /// Last tracking errors.
    pub tracking: [TrackingError; 2],
    /// This plant's `[mismatch]` draw: (mass scale, friction scale).
    pub mismatch: [f64; 2],
    /// The replanning rate the planner holds, for the episode rows (Hz; 0: N fixed). The
    /// layer that builds the agent sets it (`crate::agent::target_hz`); `planner.target_hz`
    /// until then.
    pub target_hz: f64,
}

/// The plant's model: `[scene]` with the `[plant.model]` overrides and the `[mismatch]`
/// scales drawn from `planner.seed` (the episode's seed). The rollouts keep `[scene]`.
/// Returns the scene config and the drawn (mass, friction) scales.
pub fn plant_scene(cfg: &Config) -> (SceneConfig, [f64; 2]) {
    let mut s = cfg.scene.clone();
    let m = &cfg.plant.model;
    for (over, slot) in [
        (m.box_mass_kg, &mut s.box_mass_kg),
        (m.box_friction, &mut s.box_friction),
        (m.box_size_m, &mut s.box_size_m),
        (m.pad_friction, &mut s.pad_friction),
    ] {
        if over > 0.0 {
            *slot = over;
        }
    }
    let mut rng = crate::rng::Rng::new(cfg.planner.seed ^ 0x6d69_736d_6174_6368, 0);
    let mut draw = |[lo, hi]: [f64; 2]| {
        if lo == hi {
            lo
        } else {
            lo + (hi - lo) * rng.uniform()
        }
    };
    let scales = [
        draw(cfg.mismatch.mass_scale),
        draw(cfg.mismatch.friction_scale),
    ];
    s.box_mass_kg *= scales[0];
    s.box_friction *= scales[1];
    (s, scales)
}

impl PlantCore {
    /// Builds the plant for `scenario`.
    pub fn new(cfg: &Config, scenario: usize) -> MjResult<PlantCore> {
        let (model_cfg, mismatch) = plant_scene(cfg);
        let scene = Scene::build(&model_cfg, cfg.scene.timestep_s)?;
        let data = Data::new(&scene.model)?;
        let pipe = Pipeline::new(
            &cfg.controller,
            scene.index.clone(),
            scene.model.nv(),
            cfg.scene.timestep_s,
        );
        let goal = scene::goal_for(&cfg.scene, scenario);
        let tracker = EpisodeTracker::new(&cfg.episode, scenario, goal, 0.0, 0.0);
        let mut p = PlantCore {
            scene,
            data,
            pipe,
            tracker,
            cfg: cfg.clone(),
            wrenches: [(0, [0.0; 6], 0.0); MAX_WRENCHES],
            nwrench: 0,
            last_cmd_id: 0,
            last_cmd_applied_unix_ns: 0,
            last_cmd_received_unix_ns: 0,
            faults: 0,
            tracking: Default::default(),
            mismatch,
            target_hz: cfg.planner.target_hz,
        };
        p.reset(scenario)?;
        Ok(p)
    }

    /// Resets to the start of `scenario` (time 0, filter at the current pad poses).
    pub fn reset(&mut self, scenario: usize) -> MjResult<()> {
        let nbox = self.scene.index.nbox();
        if scenario >= nbox {
            return Err(MjError::Runtime(format!(
                "scenario {scenario} out of range (layer has {nbox} boxes)"
            )));
        }
        state::reset_to_start(&mut self.data, &self.scene.index, scenario)?;
        self.pipe.set_scenario(scenario);
        let hold = current_targets(&self.data, &self.scene.index);
        self.pipe.sync_filter_state(&hold);
        let goal = scene::goal_for(&self.cfg.scene, scenario);
        let z0 = state::box_pos(&self.data, &self.scene.index, scenario).z;
        self.tracker = EpisodeTracker::new(&self.cfg.episode, scenario, goal, self.data.time(), z0);
        self.nwrench = 0;
        self.data.xfrc_applied_mut().fill(0.0);
        Ok(())
    }

    /// The episode's result so far (final once the tracker has an outcome).
    pub fn result(&self, replans: u64, timing: &str, wall_s: f64) -> super::episode::EpisodeResult {
        let t = &self.tracker;
        let dur = t.elapsed(t.last_time_s());
        let outcome = t.outcome.unwrap_or(Outcome::Timeout);
        let p = &self.cfg.planner;
        super::episode::EpisodeResult {
            scenario: t.scenario,
            seed: p.seed,
            success: outcome == Outcome::Success,
            outcome,
            reached_at_s: t.reached_at_s,
            held_s: t.held_s,
            duration_s: dur,
            replans,
            replan_hz: if dur > 0.0 { replans as f64 / dur } else { 0.0 },
            max_lift_m: t.max_lift_m,
            longest_hold_s: t.longest_hold_s,
            at_goal_end: t.at_goal,
            min_goal_dist_m: if t.min_goal_dist_m.is_finite() {
                t.min_goal_dist_m
            } else {
                0.0
            },
            start_goal_dist_m: t.start_goal_dist_m.unwrap_or(0.0),
            planner: p.kind.as_str().into(),
            rollouts: p.rollouts,
            eta: [p.eta_min, p.eta_max],
            elite_frac: p.elite_frac,
            timing: timing.into(),
            steps_per_s: self.cfg.timing.steps_per_s,
            modeled_workers: self.cfg.timing.modeled_workers,
            host_cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            mismatch: self.mismatch,
            plant_model: {
                let m = &self.cfg.plant.model;
                [m.box_mass_kg, m.box_friction, m.box_size_m, m.pad_friction]
            },
            estimate: {
                let e = &self.cfg.estimate;
                [e.pose_noise_m, e.pose_noise_rad, e.delay_s]
            },
            estimate_rate_hz: self.cfg.estimate.rate_hz,
            target_hz: self.target_hz,
            rate: None,
            realtime: None,
            robust_variants: p.robust.variants,
            robust_risk: match (p.robust.variants, p.robust.risk) {
                (0, _) => String::new(),
                (_, crate::config::Risk::Cvar) => format!("cvar{}", p.robust.alpha),
                (_, r) => r.as_str().into(),
            },
            adapt: None,
            config_hash: self.cfg.hash_hex(),
            wall_s,
        }
    }

    /// The 12-D target that holds both pads where they are now.
    pub fn hold_target(&self) -> [f64; KNOT_DIM] {
        current_targets(&self.data, &self.scene.index)
    }

    /// Applies one command (between steps).
    pub fn apply(&mut self, cmd: &Command) -> MjResult<()> {
        match cmd {
            Command::Goal(g) => self.tracker.goal = *g,
            Command::Wrench {
                body,
                wrench,
                duration_s,
            } => {
                if *body >= self.scene.model.nbody() {
                    return Err(MjError::Runtime(format!(
                        "wrench on body {body}: no such body"
                    )));
                }
                if self.nwrench == MAX_WRENCHES {
                    return Err(MjError::Runtime(format!(
                        "too many concurrent wrenches (max {MAX_WRENCHES})"
                    )));
                }
                self.wrenches[self.nwrench] = (*body, *wrench, self.data.time() + duration_s);
                self.nwrench += 1;
            }
            Command::BodyState {
                qpos_adr,
                dof_adr,
                pos,
                quat,
                linvel,
                angvel,
            } => {
                let m = &self.scene.model;
                if qpos_adr + 7 > m.nq() || dof_adr + 6 > m.nv() {
                    return Err(MjError::Runtime(format!(
                        "pose reset at qpos {qpos_adr} / dof {dof_adr}: not a free joint of this model"
                    )));
                }
                let n = quat.iter().map(|v| v * v).sum::<f64>().sqrt();
                let q = self.data.qpos_mut();
                q[*qpos_adr..qpos_adr + 3].copy_from_slice(pos);
                for i in 0..4 {
                    q[qpos_adr + 3 + i] = quat[i] / n;
                }
                let v = self.data.qvel_mut();
                v[*dof_adr..dof_adr + 3].copy_from_slice(linvel);
                v[dof_adr + 3..dof_adr + 6].copy_from_slice(angvel);
            }
            Command::Reset { scenario } => self.reset(*scenario)?,
            Command::Controller(c) => {
                self.cfg.controller = c.clone();
                self.pipe.set_config(c, self.cfg.scene.timestep_s);
            }
            Command::InjectDivergence => {
                self.data.qvel_mut()[0] = f64::NAN;
            }
        }
        Ok(())
    }

    fn apply_wrenches(&mut self) {
        let t = self.data.time();
        let mut i = 0;
        while i < self.nwrench {
            if t >= self.wrenches[i].2 {
                let (b, _, _) = self.wrenches[i];
                self.data.xfrc_applied_mut()[6 * b..6 * b + 6].fill(0.0);
                self.wrenches[i] = self.wrenches[self.nwrench - 1];
                self.nwrench -= 1;
            } else {
                i += 1;
            }
        }
        let xf = self.data.xfrc_applied_mut();
        xf.fill(0.0);
        for &(b, w, _) in &self.wrenches[..self.nwrench] {
            for j in 0..6 {
                xf[6 * b + j] += w[j];
            }
        }
    }

    /// One physics step following `plan` (or holding still if `plan` is `None`). On a
    /// simulation fault the episode ends with [`Outcome::Fault`] and the error is returned;
    /// the caller decides whether to reset.
    pub fn step(&mut self, plan: Option<&Plan>) -> Result<Option<Outcome>, String> {
        if self.nwrench > 0 || self.data.xfrc_applied().iter().any(|v| *v != 0.0) {
            self.apply_wrenches();
        }
        let r = match plan {
            Some(p) => self.pipe.step(&mut self.data, p),
            None => {
                let h = *self.pipe.filter.state();
                self.pipe.step_to(&mut self.data, &h)
            }
        };
        match r {
            Ok(e) => {
                self.tracking = e;
                Ok(self.tracker.update(&self.data, &self.scene.index))
            }
            Err(e) => {
                self.faults += 1;
                self.tracker.fault();
                Err(format!("t={:.3}s: {e}", self.tracker.last_time_s()))
            }
        }
    }
}
