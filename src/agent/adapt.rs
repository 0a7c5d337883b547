//! Knowing the box one holds (`[adapt]`): an online estimate of the focus box's mass from
//! what a robot has, and the rollouts' model following it.
//!
//! The arm's joint torques are known: the impedance controller's on the plant's state as the
//! planner receives it (the low-pass filter's target, which the snapshot carries, and the
//! joints), saturation included. From them and the arm's Jacobian, the force each pad
//! exerts (`sim::controller::pad_force`, the least-squares wrench as a robot estimates it
//! from its torques). Once the box is lifted clear of where it rested and both pads are at
//! it, the pads hold it alone: the sum of their forces on it is `m (g + a)`, `a` its vertical
//! acceleration. The commanded forces are not those: part of each moves the arm itself. So
//! (`adapt.dynamic`, the default) a weighing spans the interval between two replans: the
//! pads' commanded vertical forces at its two ends averaged, less the arms' own inertial
//! forces (`M q̈`, q̈ from the two joint speeds, the joints' damping included), over `g` plus
//! the pads' mean vertical acceleration. Quasi-static weighing (`dynamic = false`, which
//! needs the pads still) takes one replan's forces over `g`; its weighings are heavy-tailed:
//! the box bounces in the clamp (a damped oscillation of about 0.45 s), and in the first
//! seconds of a hold many read negative (traced on a held 1.22 kg box: −4.6 to +4.5 kg,
//! where 8 in 10 dynamic weighings read 0.8 to 1.7). Either way the estimate is the
//! prior (a Gaussian around the model's mass, `prior_sigma_frac` of it) combined with the
//! *median* of the weighings, whose variance is π/2 · `noise_kg`² / n; a mean would follow
//! the tails (on the exact model a quasi-static mean-based filter ended 9 % low). It starts
//! over with each episode. No simulator parameter is read: the box's pose is the planner's
//! view of it (with `[estimate]`'s noise and delay), the pads' poses and targets the plant's
//! state as the planner receives it.

use crate::cell::scene::SceneIndex;
use crate::cell::{box_pos, pad_pos};
use crate::config::{AdaptConfig, ControllerConfig};
use crate::mujoco::Data;
use crate::sim::controller::{pad_force, Impedance, PadJacobian, Vec7};
use crate::sim::Snapshot;
use std::collections::VecDeque;
use std::sync::Arc;

/// Standard gravity (m/s²), as in the scene.
const G: f64 = 9.81;

/// Weighings kept for the median: the last 1024 (51 s at 20 Hz; an episode is 30 s).
const KEPT: usize = 1024;

/// One lifted observation, for the next one's dynamic weighing.
#[derive(Debug, Clone, Copy)]
struct Prev {
    t: f64,
    /// Each pad's commanded vertical force (N).
    force: [f64; 2],
    /// Each pad's vertical speed (m/s).
    vz: [f64; 2],
}

/// What the estimate is now.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MassView {
    /// The estimated mass (kg): the prior's mean until the first weighing.
    pub mean_kg: f64,
    /// Its standard deviation (kg).
    pub sigma_kg: f64,
    /// Weighings taken this episode.
    pub weighings: u32,
    /// The box mass the rollouts use now (kg).
    pub model_kg: f64,
    /// Episode time of the first change of the rollouts' model (s).
    pub first_update_s: Option<f64>,
}

/// The estimator of one episode's focus box.
#[derive(Debug, Clone)]
pub struct MassEstimator {
    cfg: AdaptConfig,
    /// A pad farther than this from the box's centre does not touch it (the box's edge).
    reach_m: f64,
    /// The plant's controller, recomputed on the planner's view for its torques.
    imp: Impedance,
    jacp: Vec<f64>,
    jacr: Vec<f64>,
    nominal_kg: f64,
    mean: f64,
    var: f64,
    weighings: u32,
    /// The last [`KEPT`] weighings (kg), and a scratch copy for their median.
    kept: VecDeque<f64>,
    scratch: Vec<f64>,
    model_kg: f64,
    first_update_s: Option<f64>,
    /// The episode time of the last observation.
    now_s: f64,
    /// The focus box's height when the episode started (the planner's view).
    rest_z: Option<f64>,
    /// The previous observation: its time and both pads' heights.
    last: Option<(f64, [f64; 2])>,
    /// With `dynamic`, the previous lifted observation's time, both pads' forces and
    /// vertical speeds, and the joint speeds (`prev_qvel`).
    prev: Option<Prev>,
    prev_qvel: Vec<f64>,
    /// Scratch: the joints' accelerations and the inertial torques `M q̈` (nv each).
    qacc: Vec<f64>,
    inertial: Vec<f64>,
    /// The robust variants' masses in use (kg; `posterior_variants`), empty: the bank's.
    variants_kg: Vec<f64>,
}

impl MassEstimator {
    /// An estimator for a box the model says weighs `nominal_kg`, the plant's controller
    /// `ctl` on the scene of `index` (`nv` dofs), boxes of edge `box_size_m`; `None` when
    /// `[adapt]` is off.
    pub fn new(
        cfg: &AdaptConfig,
        ctl: &ControllerConfig,
        index: Arc<SceneIndex>,
        nv: usize,
        nominal_kg: f64,
        box_size_m: f64,
    ) -> Option<Self> {
        cfg.enabled.then(|| {
            let sd = cfg.prior_sigma_frac * nominal_kg;
            MassEstimator {
                cfg: cfg.clone(),
                reach_m: box_size_m,
                imp: Impedance::new(ctl, index, nv),
                jacp: vec![0.0; 3 * nv],
                jacr: vec![0.0; 3 * nv],
                nominal_kg,
                mean: nominal_kg,
                var: sd * sd,
                weighings: 0,
                kept: VecDeque::with_capacity(KEPT),
                scratch: Vec::with_capacity(KEPT),
                model_kg: nominal_kg,
                first_update_s: None,
                now_s: 0.0,
                rest_z: None,
                last: None,
                prev: None,
                prev_qvel: vec![0.0; nv],
                qacc: vec![0.0; nv],
                inertial: vec![0.0; nv],
                variants_kg: Vec::new(),
            }
        })
    }

    /// Starts over (a new episode, a new box): the prior again, the model's mass in use.
    pub fn reset(&mut self) {
        let sd = self.cfg.prior_sigma_frac * self.nominal_kg;
        self.mean = self.nominal_kg;
        self.var = sd * sd;
        self.weighings = 0;
        self.kept.clear();
        self.model_kg = self.nominal_kg;
        self.first_update_s = None;
        self.rest_z = None;
        self.last = None;
        self.prev = None;
        self.variants_kg.clear();
    }

    /// The estimate now.
    pub fn view(&self) -> MassView {
        MassView {
            mean_kg: self.mean,
            sigma_kg: self.var.sqrt(),
            weighings: self.weighings,
            model_kg: self.model_kg,
            first_update_s: self.first_update_s,
        }
    }

    /// One observation: `snap` as the planner sees it and `data`, that state with
    /// `mj_forward` done (its `ctrl` is overwritten). Weighs the box when it is lifted and
    /// both pads are still; returns the weighing (kg) if one was taken.
    pub fn observe(&mut self, snap: &Snapshot, data: &mut Data, index: &SceneIndex) -> Option<f64> {
        let focus = snap.scenario.min(index.box_body.len().saturating_sub(1));
        let b = box_pos(data, index, focus);
        let rest = *self.rest_z.get_or_insert(b.z);
        self.now_s = snap.episode_s;
        let pads = [pad_pos(data, index, 0), pad_pos(data, index, 1)];
        let z = [pads[0].z, pads[1].z];
        let last = self.last.replace((snap.time_s, z));
        let (t0, z0) = last?;
        let dt = snap.time_s - t0;
        if !(1e-4..=0.5).contains(&dt) || b.z - rest < self.cfg.min_lift_m {
            self.prev = None;
            return None;
        }
        let still = (0..2).all(|a| ((z[a] - z0[a]) / dt).abs() <= self.cfg.max_speed_m_s);
        // Both pads at the box (a box falling away, or resting on one pad, is not weighed).
        let at_box = pads.iter().all(|p| (p - b).norm() <= self.reach_m);
        if !self.cfg.dynamic && (!still || !at_box) {
            return None;
        }
        self.imp.set_scenario(snap.scenario);
        self.imp.control(data, &snap.filter);
        let y = if self.cfg.dynamic {
            // Every lifted observation is the next one's start, weighed or not.
            let y = self.dynamic_weighing(snap.time_s, data, index);
            if !still || !at_box {
                return None;
            }
            y?
        } else {
            let lift: f64 = (0..2)
                .map(|a| pad_force(data, index, a, &mut self.jacp, &mut self.jacr).z)
                .sum();
            lift / G
        };
        tracing::debug!(t = snap.episode_s, y, lift_m = b.z - rest, "adapt weighing");
        if !y.is_finite() {
            return None;
        }
        self.weigh(y);
        Some(y)
    }

    /// With `dynamic`: the weighing over the interval since the previous observation, the
    /// pads' commanded vertical forces at its two ends averaged, less the arms' own inertial
    /// forces (`M q̈`, q̈ from the two joint speeds; the joints' damping included), over
    /// `g` plus the pads' mean vertical acceleration. `None` for the first observation of a
    /// run, a gap, or a fall (net vertical acceleration under g / 5).
    fn dynamic_weighing(&mut self, t: f64, data: &Data, index: &SceneIndex) -> Option<f64> {
        let prev = self.prev.take();
        let qvel = data.qvel();
        let dt = prev.map_or(0.0, |p| t - p.t);
        let spans = prev.is_some() && (1e-4..=0.5).contains(&dt);
        if spans {
            self.qacc.fill(0.0);
            for arm in &index.arms {
                for &d in &arm.dof {
                    self.qacc[d] = (qvel[d] - self.prev_qvel[d]) / dt;
                }
            }
            data.mul_m(&self.qacc, &mut self.inertial);
        }
        self.prev_qvel.copy_from_slice(qvel);
        let (ctrl, bias, passive) = (data.ctrl(), data.qfrc_bias(), data.qfrc_passive());
        let mut now = Prev {
            t,
            force: [0.0; 2],
            vz: [0.0; 2],
        };
        let (mut lift, mut acc) = (0.0, 0.0);
        for (a, arm) in index.arms.iter().enumerate() {
            let pad = PadJacobian::of(data, index, a, &mut self.jacp, &mut self.jacr);
            let tau = Vec7::from_fn(|i, _| ctrl[arm.act[i]] - bias[arm.dof[i]]);
            now.force[a] = pad.force(&tau).z;
            now.vz[a] = pad.velocity(&Vec7::from_fn(|i, _| qvel[arm.dof[i]])).z;
            if let Some(p) = prev.filter(|_| spans) {
                // Joint torques that moved the arm itself: M q̈ less the joints' damping.
                let own = Vec7::from_fn(|i, _| self.inertial[arm.dof[i]] - passive[arm.dof[i]]);
                lift += 0.5 * (now.force[a] + p.force[a]) - pad.force(&own).z;
                acc += 0.5 * (now.vz[a] - p.vz[a]) / dt;
            }
        }
        self.prev = Some(now);
        (spans && G + acc > 0.2 * G).then(|| lift / (G + acc))
    }

    /// Enters one weighing `y` (kg): the estimate becomes the prior combined with the
    /// median of the kept weighings (see the module's text).
    pub fn weigh(&mut self, y: f64) {
        if self.kept.len() == KEPT {
            self.kept.pop_front();
        }
        self.kept.push_back(y);
        self.weighings += 1;
        self.scratch.clear();
        self.scratch.extend(self.kept.iter());
        let n = self.scratch.len();
        let median = median_of(&mut self.scratch);
        let sd0 = self.cfg.prior_sigma_frac * self.nominal_kg;
        let prior = 1.0 / (sd0 * sd0);
        let data = n as f64 / (std::f64::consts::FRAC_PI_2 * self.cfg.noise_kg.powi(2));
        self.var = 1.0 / (prior + data);
        self.mean = ((self.nominal_kg * prior + median * data) * self.var)
            .clamp(0.2 * self.nominal_kg, 5.0 * self.nominal_kg);
    }

    /// The box mass the rollouts should use now, when it should change: the estimate, once
    /// it is confident (`max_sigma_frac`) and differs from the mass in use by more than
    /// `update_frac`. The caller rebuilds the rollouts' model with it.
    pub fn wanted_model_kg(&mut self) -> Option<f64> {
        let confident = self.var.sqrt() <= self.cfg.max_sigma_frac * self.mean;
        let moved = (self.mean - self.model_kg).abs() > self.cfg.update_frac * self.model_kg;
        (confident && moved).then(|| {
            self.first_update_s.get_or_insert(self.now_s);
            self.model_kg = self.mean;
            self.mean
        })
    }

    /// `n` robust variants' box masses drawn from the estimate now: its posterior's
    /// quantiles at `(j + 0.5) / n`, `mean + sigma · Φ⁻¹((j + 0.5) / n)`, within the bounds
    /// the estimate itself keeps (0.2 to 5 times the model's mass).
    pub fn posterior_masses(&self, n: usize) -> Vec<f64> {
        let sd = self.var.sqrt();
        (0..n)
            .map(|j| {
                let z = normal_quantile((j as f64 + 0.5) / n as f64);
                (self.mean + sd * z).clamp(0.2 * self.nominal_kg, 5.0 * self.nominal_kg)
            })
            .collect()
    }

    /// With `posterior_variants`, the masses `n` robust variants should have now, when they
    /// should change: the first call of an episode, and whenever one of
    /// [`MassEstimator::posterior_masses`] moved by more than `update_frac` from the mass
    /// that variant has. The caller rebuilds the variants with them.
    pub fn wanted_variants_kg(&mut self, n: usize) -> Option<Vec<f64>> {
        if !self.cfg.posterior_variants || n == 0 {
            return None;
        }
        let want = self.posterior_masses(n);
        let moved = want.len() != self.variants_kg.len()
            || want
                .iter()
                .zip(&self.variants_kg)
                .any(|(w, h)| (w - h).abs() > self.cfg.update_frac * h);
        moved.then(|| {
            self.variants_kg.clone_from(&want);
            want
        })
    }
}

/// The standard normal quantile Φ⁻¹(p) for p in (0, 1) (Acklam's rational approximation,
/// relative error below 1.2e-9).
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    const LOW: f64 = 0.02425;
    if p < LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - LOW {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// The median of `v` (reordered; the mean of the two middle values when even; `v` not
/// empty).
fn median_of(v: &mut [f64]) -> f64 {
    let n = v.len();
    let (_, hi, _) = v.select_nth_unstable_by(n / 2, f64::total_cmp);
    let hi = *hi;
    if n % 2 == 1 {
        return hi;
    }
    let lo = v[..n / 2].iter().copied().fold(f64::NEG_INFINITY, f64::max);
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::{median_of, normal_quantile};

    /// Known quantiles of the standard normal (tables to 9 digits), its symmetry, and both
    /// tails of the approximation.
    #[test]
    fn normal_quantiles_match_the_tables() {
        for (p, z) in [
            (0.5, 0.0),
            (0.75, 0.674_489_750),
            (0.975, 1.959_963_985),
            (5.0 / 6.0, 0.967_421_566),
            (0.01, -2.326_347_874),
            (0.999, 3.090_232_306),
        ] {
            assert!(
                (normal_quantile(p) - z).abs() < 1e-8,
                "{p}: {}",
                normal_quantile(p)
            );
            assert!((normal_quantile(1.0 - p) + z).abs() < 1e-8, "{p}");
        }
    }

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median_of(&mut [3.0, -1.0, 2.0]), 2.0);
        assert_eq!(median_of(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median_of(&mut [7.0]), 7.0);
    }
}

#[cfg(test)]
mod dynamic_tests {
    use super::*;
    use crate::cell::scene::Scene;
    use crate::config::Config;
    use crate::plan::POSE_DIM;
    use crate::sim::controller::current_targets;

    /// Both pads swung up and down in free air (±3 cm at 2 Hz, about 4.7 m/s² at the turns),
    /// nothing held: the quasi-static weighing reads the arms' own inertia as a load of
    /// kilograms, the dynamic one under a tenth of that (0.18 against 2.6 kg rms when
    /// written). Real physics on the project's scene, observed every 44 ms as the planner
    /// sees the plant.
    #[test]
    fn arms_swinging_in_free_air_weigh_nothing() {
        let c = Config::default();
        let scene = Scene::build(&c.scene, 0.002).unwrap();
        let (model, index) = (&scene.model, &scene.index);
        let mut d = Data::new(model).unwrap();
        crate::cell::reset_to_start(&mut d, index, 0).unwrap();
        d.forward().unwrap();
        let home = current_targets(&d, index);
        let cfg = AdaptConfig {
            enabled: true,
            dynamic: true,
            ..AdaptConfig::default()
        };
        let nv = model.nv();
        let mut est = MassEstimator::new(&cfg, &c.controller, index.clone(), nv, 0.75, 0.14)
            .expect("enabled");
        let mut imp = Impedance::new(&c.controller, index.clone(), nv);
        let (mut jp, mut jr) = (vec![0.0; 3 * nv], vec![0.0; 3 * nv]);
        let (mut dynamic, mut quasi) = (Vec::new(), Vec::new());
        for k in 0..1500 {
            let t = k as f64 * 0.002;
            let mut target = home;
            for a in 0..2 {
                target[a * POSE_DIM + 2] += 0.03 * (2.0 * std::f64::consts::PI * 2.0 * t).sin();
            }
            d.forward().unwrap();
            imp.control(&mut d, &target);
            if k % 22 == 0 && t > 1.0 {
                let lift: f64 = (0..2)
                    .map(|a| pad_force(&d, index, a, &mut jp, &mut jr).z)
                    .sum();
                quasi.push(lift / G);
                if let Some(y) = est.dynamic_weighing(t, &d, index) {
                    dynamic.push(y);
                }
            }
            d.step().unwrap();
        }
        let rms = |v: &[f64]| (v.iter().map(|y| y * y).sum::<f64>() / v.len() as f64).sqrt();
        assert!(dynamic.len() >= 20, "{}", dynamic.len());
        let (dy, qs) = (rms(&dynamic), rms(&quasi));
        assert!(
            qs > 1.0,
            "the swing loads the arms: quasi-static rms {qs} kg"
        );
        assert!(
            dy < 0.1 * qs,
            "dynamic rms {dy} kg against quasi-static {qs} kg"
        );
    }
}
