//! The pose-tracking pipeline shared by the plant and every rollout: a first-order
//! low-pass filter on the 12-D pad targets and a Cartesian impedance controller per arm,
//! τ = Jᵀ(K e − D J q̇) + N(k_ns (q_home − q) − d_ns q̇) + qfrc_bias, saturated.

use crate::cell::scene::{ArmIndex, SceneIndex, ARM_DOF};
use crate::config::ControllerConfig;
use crate::mujoco::Data;
use crate::plan::pose::{rot_from_xmat, rotation_error, PadTarget, KNOT_DIM, POSE_DIM};
use crate::plan::spline::Plan;
use nalgebra::{SMatrix, SVector, Vector3};
use std::sync::Arc;

/// First-order low-pass filter `y ← y + α (u − y)`, `α = dt / (τ + dt)`, `τ = 1/(2π f_c)`.
#[derive(Debug, Clone, PartialEq)]
pub struct LowPass {
    alpha: f64,
    state: [f64; KNOT_DIM],
}

impl LowPass {
    /// A filter with cutoff `cutoff_hz` updated every `dt_s`, state zero.
    pub fn new(cutoff_hz: f64, dt_s: f64) -> LowPass {
        let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff_hz);
        LowPass {
            alpha: dt_s / (tau + dt_s),
            state: [0.0; KNOT_DIM],
        }
    }
    /// Re-targets the filter to a new update period keeping its cutoff and state.
    pub fn with_dt(&self, cutoff_hz: f64, dt_s: f64) -> LowPass {
        let mut f = LowPass::new(cutoff_hz, dt_s);
        f.state = self.state;
        f
    }
    /// The filter coefficient α.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }
    /// Sets the state (e.g. to the current pad poses at reset).
    pub fn reset(&mut self, v: &[f64; KNOT_DIM]) {
        self.state = *v;
    }
    /// One update; returns the filtered value.
    pub fn update(&mut self, u: &[f64; KNOT_DIM]) -> &[f64; KNOT_DIM] {
        for (y, x) in self.state.iter_mut().zip(u) {
            *y += self.alpha * (x - *y);
        }
        &self.state
    }
    /// The current filtered value.
    pub fn state(&self) -> &[f64; KNOT_DIM] {
        &self.state
    }
}

type Jac = SMatrix<f64, 6, ARM_DOF>;
/// One arm's joint vector (torques, speeds).
pub type Vec7 = SVector<f64, ARM_DOF>;

/// Arm `arm`'s 6×7 pad-site Jacobian (translation rows, then rotation) at the state in `data`;
/// `jacp`/`jacr` are 3·nv scratch buffers.
fn arm_jacobian(data: &Data, arm: &ArmIndex, jacp: &mut [f64], jacr: &mut [f64]) -> Jac {
    let nv = jacp.len() / 3;
    data.jac_site(arm.pad_site, jacp, jacr);
    let mut j = Jac::zeros();
    for (c, &dof) in arm.dof.iter().enumerate() {
        for r in 0..3 {
            j[(r, c)] = jacp[r * nv + dof];
            j[(r + 3, c)] = jacr[r * nv + dof];
        }
    }
    j
}

/// Cartesian impedance controller for both arms. Holds its Jacobian buffers, so a
/// control step allocates nothing.
#[derive(Debug, Clone)]
pub struct Impedance {
    cfg: ControllerConfig,
    index: Arc<SceneIndex>,
    jacp: Vec<f64>,
    jacr: Vec<f64>,
    scenario: usize,
}

/// Per-arm diagnostics of the last control step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrackingError {
    /// Position error norm (m).
    pub pos_m: f64,
    /// Orientation error angle (rad).
    pub rot_rad: f64,
}

impl Impedance {
    /// A controller for the scene, gains from config.
    pub fn new(cfg: &ControllerConfig, index: Arc<SceneIndex>, nv: usize) -> Impedance {
        Impedance {
            cfg: cfg.clone(),
            index,
            jacp: vec![0.0; 3 * nv],
            jacr: vec![0.0; 3 * nv],
            scenario: 0,
        }
    }

    /// Sets the scenario, which selects each arm's nullspace posture.
    pub fn set_scenario(&mut self, scenario: usize) {
        self.scenario = scenario;
    }

    /// Replaces the gains (live tuning).
    pub fn set_config(&mut self, cfg: &ControllerConfig) {
        self.cfg = cfg.clone();
    }

    /// Computes both arms' torques for `target` (12 values) into `d->ctrl`.
    /// Needs positions, Jacobians and `qfrc_bias` of the current state, i.e. call after
    /// `mj_step1` (or `mj_forward`). Returns the tracking errors.
    pub fn control(&mut self, data: &mut Data, target: &[f64; KNOT_DIM]) -> [TrackingError; 2] {
        let mut err = [TrackingError::default(); 2];
        for a in 0..2 {
            let arm = &self.index.arms[a];
            let t = PadTarget::from_slice(&target[a * POSE_DIM..(a + 1) * POSE_DIM]);
            let j = arm_jacobian(data, arm, &mut self.jacp, &mut self.jacr);
            let qpos = data.qpos();
            let qvel = data.qvel();
            let q = Vec7::from_fn(|i, _| qpos[arm.qpos[i]]);
            let qd = Vec7::from_fn(|i, _| qvel[arm.dof[i]]);
            let sp = &data.site_xpos()[3 * arm.pad_site..3 * arm.pad_site + 3];
            let pos = Vector3::new(sp[0], sp[1], sp[2]);
            let rot = rot_from_xmat(&data.site_xmat()[9 * arm.pad_site..9 * arm.pad_site + 9]);
            let ep = t.pos_m - pos;
            let er = rotation_error(&t.rotation(a), &rot);
            err[a] = TrackingError {
                pos_m: ep.norm(),
                rot_rad: er.norm(),
            };
            let twist = j * qd;
            let k = &self.cfg;
            let mut f = SVector::<f64, 6>::zeros();
            for r in 0..3 {
                f[r] = k.stiffness_pos * ep[r] - k.damping_pos * twist[r];
                f[r + 3] = k.stiffness_rot * er[r] - k.damping_rot * twist[r + 3];
            }
            let mut tau = j.transpose() * f;
            // Nullspace posture: N = I − Jᵀ (J⁺)ᵀ with a damped pseudo-inverse J⁺.
            let jjt = j * j.transpose() + SMatrix::<f64, 6, 6>::identity() * 1e-4;
            if let Some(inv) = jjt.try_inverse() {
                let jpinv = j.transpose() * inv; // 7×6
                let n = SMatrix::<f64, ARM_DOF, ARM_DOF>::identity()
                    - j.transpose() * jpinv.transpose();
                let home = Vec7::from_column_slice(self.index.posture(a, self.scenario));
                let posture = (home - q) * k.nullspace_stiffness - qd * k.nullspace_damping;
                tau += n * posture;
            }
            let bias = data.qfrc_bias();
            let mut out = [0.0; ARM_DOF];
            for i in 0..ARM_DOF {
                let lim = arm.torque_limit[i].min(k.torque_limits[i]);
                let v = tau[i] + bias[arm.dof[i]];
                out[i] = if v.is_finite() {
                    v.clamp(-lim, lim)
                } else {
                    0.0
                };
            }
            let ctrl = data.ctrl_mut();
            for i in 0..ARM_DOF {
                ctrl[arm.act[i]] = out[i];
            }
        }
        err
    }
}

/// The force arm `a`'s pad exerts on what it touches (N, world frame), from the joint
/// torques in `data.ctrl` less `qfrc_bias`: the least-squares wrench `w` with `Jᵀ w = τ − b`
/// at the pad site, as a robot estimates its end-effector wrench from joint torques (the
/// torques' saturation included, the nullspace posture projected out). Quasi-static: the
/// arm's own acceleration is not accounted for. Needs `mj_forward`'s Jacobian and bias;
/// `jacp`/`jacr` are 3·nv buffers.
pub fn pad_force(
    data: &Data,
    index: &SceneIndex,
    a: usize,
    jacp: &mut [f64],
    jacr: &mut [f64],
) -> Vector3<f64> {
    let (ctrl, bias) = (data.ctrl(), data.qfrc_bias());
    let arm = &index.arms[a];
    let tau = Vec7::from_fn(|i, _| ctrl[arm.act[i]] - bias[arm.dof[i]]);
    PadJacobian::of(data, index, a, jacp, jacr).force(&tau)
}

/// Arm `a`'s pad Jacobian at one state, with what a robot derives from it: the force at the
/// pad for given joint torques (see [`pad_force`]) and the pad's velocity for given joint
/// speeds. Built once, it serves several torque vectors at the cost of one inversion.
pub struct PadJacobian {
    j: Jac,
    /// `(J Jᵀ)⁻¹` (regularised), `None` if singular.
    inv: Option<SMatrix<f64, 6, 6>>,
}

impl PadJacobian {
    /// The Jacobian of arm `a`'s pad at the state in `data` (after `mj_forward`);
    /// `jacp`/`jacr` are 3·nv buffers.
    pub fn of(
        data: &Data,
        index: &SceneIndex,
        a: usize,
        jacp: &mut [f64],
        jacr: &mut [f64],
    ) -> PadJacobian {
        let j = arm_jacobian(data, &index.arms[a], jacp, jacr);
        let inv = (j * j.transpose() + SMatrix::<f64, 6, 6>::identity() * 1e-8).try_inverse();
        PadJacobian { j, inv }
    }

    /// The least-squares force `w` with `Jᵀ w = τ` (N; zero if `J` is singular).
    pub fn force(&self, tau: &Vec7) -> Vector3<f64> {
        match &self.inv {
            Some(inv) => {
                let w = inv * (self.j * tau);
                Vector3::new(w[0], w[1], w[2])
            }
            None => Vector3::zeros(),
        }
    }

    /// The pad's linear velocity `J_p q̇` (m/s) for the arm's joint speeds `qd`.
    pub fn velocity(&self, qd: &Vec7) -> Vector3<f64> {
        let v = self.j * qd;
        Vector3::new(v[0], v[1], v[2])
    }
}

/// Reads both pads' current poses as a 12-value target (what "hold still" means).
pub fn current_targets(data: &Data, index: &SceneIndex) -> [f64; KNOT_DIM] {
    let mut out = [0.0; KNOT_DIM];
    for a in 0..2 {
        let s = index.arms[a].pad_site;
        let sp = &data.site_xpos()[3 * s..3 * s + 3];
        let rot = rot_from_xmat(&data.site_xmat()[9 * s..9 * s + 9]);
        let t = PadTarget::from_pose(a, Vector3::new(sp[0], sp[1], sp[2]), &rot);
        t.write(&mut out[a * POSE_DIM..(a + 1) * POSE_DIM]);
    }
    out
}

/// Plan sampling + low-pass filter + impedance: the one pipeline used by the plant and
/// by every rollout, so the planner predicts exactly what the plant will do.
#[derive(Debug, Clone)]
pub struct Pipeline {
    /// The low-pass filter (its state is part of the system state).
    pub filter: LowPass,
    /// The impedance controller.
    pub impedance: Impedance,
    cutoff_hz: f64,
    scratch: [f64; KNOT_DIM],
}

impl Pipeline {
    /// A pipeline whose filter updates every `dt_s`.
    pub fn new(cfg: &ControllerConfig, index: Arc<SceneIndex>, nv: usize, dt_s: f64) -> Pipeline {
        Pipeline {
            filter: LowPass::new(cfg.filter_cutoff_hz, dt_s),
            impedance: Impedance::new(cfg, index, nv),
            cutoff_hz: cfg.filter_cutoff_hz,
            scratch: [0.0; KNOT_DIM],
        }
    }

    /// Sets the scenario (selects the nullspace postures).
    pub fn set_scenario(&mut self, scenario: usize) {
        self.impedance.set_scenario(scenario);
    }

    /// Copies the filter state from another pipeline (possibly at another dt).
    pub fn sync_filter_state(&mut self, state: &[f64; KNOT_DIM]) {
        self.filter.reset(state);
    }

    /// Updates the filter every `dt_s` from now on (its cutoff and state kept).
    pub fn set_dt(&mut self, dt_s: f64) {
        self.filter = self.filter.with_dt(self.cutoff_hz, dt_s);
    }

    /// Replaces gains and cutoff, keeping the filter state.
    pub fn set_config(&mut self, cfg: &ControllerConfig, dt_s: f64) {
        self.filter = self.filter.with_dt(cfg.filter_cutoff_hz, dt_s);
        self.cutoff_hz = cfg.filter_cutoff_hz;
        self.impedance.set_config(cfg);
    }

    /// One physics step following `plan` at the data's current time:
    /// `mj_step1`, sample, filter, impedance → ctrl, `mj_step2`.
    pub fn step(
        &mut self,
        data: &mut Data,
        plan: &Plan,
    ) -> crate::mujoco::MjResult<[TrackingError; 2]> {
        data.step1();
        plan.eval(data.time(), &mut self.scratch);
        let target = *self.filter.update(&self.scratch);
        let e = self.impedance.control(data, &target);
        data.step2()?;
        Ok(e)
    }

    /// Like [`Pipeline::step`] but tracking a fixed target (no plan).
    pub fn step_to(
        &mut self,
        data: &mut Data,
        target: &[f64; KNOT_DIM],
    ) -> crate::mujoco::MjResult<[TrackingError; 2]> {
        data.step1();
        let t = *self.filter.update(target);
        let e = self.impedance.control(data, &t);
        data.step2()?;
        Ok(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn low_pass_converges_with_time_constant() {
        let mut f = LowPass::new(1.0, 0.002);
        let u = [1.0; KNOT_DIM];
        let tau = 1.0 / (2.0 * std::f64::consts::PI);
        let steps = (tau / 0.002).round() as usize;
        for _ in 0..steps {
            f.update(&u);
        }
        // After one time constant a first-order filter reaches 1 - 1/e ≈ 0.632.
        assert!((f.state()[0] - 0.632).abs() < 0.01, "{}", f.state()[0]);
    }

    /// `pad_force` recovers a known force: torques `bias + Jᵀ (f, 0)` at some posture give
    /// back `f` (and the other arm, with bias torques only, nothing).
    #[test]
    fn pad_force_recovers_a_known_force_from_the_torques() {
        let cfg = crate::config::Config::default();
        let scene = crate::cell::scene::Scene::build(&cfg.scene, 0.002).unwrap();
        let mut d = Data::new(&scene.model).unwrap();
        crate::cell::reset_to_start(&mut d, &scene.index, 0).unwrap();
        d.forward().unwrap();
        let nv = scene.model.nv();
        let (mut jp, mut jr) = (vec![0.0; 3 * nv], vec![0.0; 3 * nv]);
        let f = Vector3::new(1.5, -2.0, 7.25);
        let arm = &scene.index.arms[0];
        d.jac_site(arm.pad_site, &mut jp, &mut jr);
        let bias = d.qfrc_bias().to_vec();
        for (i, &dof) in arm.dof.iter().enumerate() {
            let jt_f: f64 = (0..3).map(|r| jp[r * nv + dof] * f[r]).sum();
            d.ctrl_mut()[arm.act[i]] = bias[dof] + jt_f;
        }
        let other = &scene.index.arms[1];
        for (i, &dof) in other.dof.iter().enumerate() {
            d.ctrl_mut()[other.act[i]] = bias[dof];
        }
        let got = pad_force(&d, &scene.index, 0, &mut jp, &mut jr);
        assert!((got - f).norm() < 1e-5, "{got:?}");
        assert!(pad_force(&d, &scene.index, 1, &mut jp, &mut jr).norm() < 1e-6);
    }
}
