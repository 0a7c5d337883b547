//! The paper's cost terms (section II-C), each a named, weighted function of one
//! simulation state. Contacts come from the detector spheres and from `d->contact`.
//!
//! | term | formula | range | encourages |
//! |---|---|---|---|
//! | `reach_left`, `reach_right` | distance (m) from the pad centre to the nearest point of the focus box surface | ≥ 0 (m) | approaching the focus box |
//! | `bring` | ‖p_box − p_goal‖ (m) | ≥ 0 (m) | moving the focus box to the goal |
//! | `opposite_contact` | both pads sense the focus box (detector, within `contact_range_m`): ½(1 + c_l·c_r) of the contact normals; else 1 | [0, 1] | contacts on opposite faces |
//! | `surface_alignment` | both pads sense the box: mean over pads of ½(1 − n_pad·c); else 1 | [0, 1] | pads facing the contacted surfaces |
//! | `anti_parallel` | ½(1 + n_l·n_r) of the pad normals | [0, 1] | pads facing each other, even without contact |
//! | `y_difference` | min(1, max(0, y_l − y_r + 0.02) / 0.1) | [0, 1] | the left arm staying on the −y side of the right |
//! | `careful` | unintended contacts (arm link–box, pad–obstacle box: 1 each; pad–pallet: 0.5) + `obstacle_scale_per_m` × obstacle displacement + `fall_cost` × fallen boxes | ≥ 0 | not disturbing other boxes |
//! | `pallet` | `pallet_scale_per_m` × ‖pallet displacement‖ | ≥ 0 | leaving the pallet in place |
//!
//! Optional shaping (`[cost.shaping]`, not in the paper; switchable):
//!
//! | term | formula | range | encourages |
//! |---|---|---|---|
//! | `overhang` | 1 − clamp(outward travel of the focus box / `overhang_target_m`, 0, 1) | [0, 1] | dragging the box over the pallet edge towards the near arm |
//! | `under` | ‖p_near − p_support‖ / 0.2 + ½(1 − n_near·z_box) | ≥ 0 (distance-like) | the near pad below the overhanging bottom, facing up |
//! | `tilt` | 1 − cos(tilt of the box) | [0, 2] | keeping the box upright |
//! | `press` | 1 − clamp(F / `press_force_n`, 0, 1), F the far pad's normal force on the focus box | [0, 1] | pressing on the box top, so that the pad drags it (phase 1) |
//! | `grip` | 1 − clamp(min(F_l, F_r) / `grip_force_n`, 0, 1), F each pad's normal force on the focus box | [0, 1] | clamping the box harder than the model needs, a margin for a heavier box than it says (phase 2) |
//! | `centre` | Σ over pads of min(1, \|x_pad − x_box\| / half the box edge), world x (across the arms' y-z plane) | [0, 2] | the box centred between the pads, so that its weight does not turn it out of the clamp (phase 2) |
//! | `over` | ‖(p_far − p_box) along the box's top‖ / 0.2 + ½(1 + n_far·z_box), the offset in the box frame's x and y | ≥ 0 (distance-like) | the far pad over the centre of the box top, facing down (weights `over`, `phase2_over`; the height is left to `reach`) |
//!
//! The total is Σ wᵢ · termᵢ with weights from `[cost.weights]` (and the shaping weights of
//! the current phase). Outside the table, because the state alone does not hold it, the
//! rollouts add [`Cost::windup`]: `windup` (phase 1) or `phase2_windup` (phase 2) times
//! Σ over pads of max(0, position tracking error − `windup_deadzone_m`) (the last step ×
//! `terminal_scale`, as every term), the plan's anti-windup.

use crate::cell;
use crate::cell::scene::SceneIndex;
use crate::config::CostConfig;
use crate::mujoco::Data;
use crate::sim::controller::TrackingError;
use nalgebra::Vector3;
use std::sync::Arc;

/// Number of terms (nine of the paper, seven of the shaping).
pub const NTERMS: usize = 16;

/// Names of the terms, in [`Terms::values`] order.
pub const TERM_NAMES: [&str; NTERMS] = [
    "reach_left",
    "reach_right",
    "bring",
    "opposite_contact",
    "surface_alignment",
    "anti_parallel",
    "y_difference",
    "careful",
    "pallet",
    "overhang",
    "under",
    "tilt",
    "press",
    "grip",
    "centre",
    "over",
];

/// Values of every term for one state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Terms {
    /// In [`TERM_NAMES`] order.
    pub values: [f64; NTERMS],
}

impl Terms {
    /// A term by name.
    pub fn get(&self, name: &str) -> f64 {
        TERM_NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| self.values[i])
            .unwrap_or(f64::NAN)
    }
}

/// The cost function for one scenario: focus box, goal, and the rest poses it compares to.
#[derive(Debug, Clone)]
pub struct Cost {
    cfg: CostConfig,
    index: Arc<SceneIndex>,
    weights: [f64; NTERMS],
    /// Shaping phase: 1 (drag and get under) or 2 (carry).
    pub phase: u8,
    /// Near arm (on the focus box's side of the layer): 0 left, 1 right.
    pub near: usize,
    /// Sign of y pointing from the layer centre outward past the focus box.
    pub out_sign: f64,
    pallet_edge: f64,
    /// Focus box index.
    pub focus: usize,
    /// Goal of the focus box.
    pub goal: Vector3<f64>,
    rest: Vec<Vector3<f64>>,
    pallet_rest: Vector3<f64>,
    fall_height_m: f64,
}

fn weights_of(c: &CostConfig, phase: u8) -> [f64; NTERMS] {
    let w = &c.weights;
    let s = &c.shaping;
    let on = if s.enabled { 1.0 } else { 0.0 };
    let p2 = s.enabled && phase >= 2;
    [
        w.reach_left,
        w.reach_right,
        if p2 { s.phase2_bring } else { w.bring },
        w.opposite_contact,
        w.surface_alignment,
        w.anti_parallel,
        w.y_difference,
        w.careful,
        w.pallet,
        if p2 { 0.0 } else { on * s.overhang },
        on * if p2 { s.phase2_under } else { s.under },
        on * if p2 { s.phase2_tilt } else { s.tilt },
        if p2 { 0.0 } else { on * s.press },
        if p2 { on * s.phase2_grip } else { 0.0 },
        if p2 { on * s.phase2_centre } else { 0.0 },
        on * if p2 { s.phase2_over } else { s.over },
    ]
}

fn windup_weight_of(c: &CostConfig, phase: u8) -> f64 {
    let s = &c.shaping;
    match (s.enabled, phase >= 2) {
        (false, _) => 0.0,
        (true, false) => s.windup,
        (true, true) => s.phase2_windup,
    }
}

/// What the contact list says, for [`Cost::terms`].
struct Contacts {
    /// Each pad's detector normal on the focus box (the nearest in front of the pad).
    sensed: [Option<Vector3<f64>>; 2],
    /// Unintended contacts (arm–box, pad–obstacle, pad–pallet at ½).
    careless: f64,
    /// Each pad's normal force on the focus box (N), `[left, right]`.
    pad_force: [f64; 2],
}

/// Distance to the surface of a cube of half edge `half` from `local`, a point in the cube's
/// frame (0 inside).
fn box_distance(local: &Vector3<f64>, half: f64) -> f64 {
    let clamped = local.map(|v| v.clamp(-half, half));
    (local - clamped).norm()
}

impl Cost {
    /// A cost for `focus` with `goal`; rest poses are the layer's start poses.
    pub fn new(
        cfg: &CostConfig,
        index: Arc<SceneIndex>,
        rest: Vec<Vector3<f64>>,
        pallet_rest: Vector3<f64>,
        fall_height_m: f64,
        focus: usize,
        goal: [f64; 3],
    ) -> Cost {
        let mut c = Cost {
            cfg: cfg.clone(),
            weights: weights_of(cfg, 1),
            phase: 1,
            near: 1,
            out_sign: 1.0,
            pallet_edge: 0.0,
            index,
            focus,
            goal: Vector3::from(goal),
            rest,
            pallet_rest,
            fall_height_m,
        };
        c.set_task(focus, goal);
        c
    }

    /// Takes the rest poses (obstacle boxes, pallet) from a start state's `qpos`.
    pub fn set_rest_from(&mut self, qpos: &[f64]) {
        for k in 0..self.index.nbox() {
            let a = self.index.box_qpos[k];
            self.rest[k] = Vector3::new(qpos[a], qpos[a + 1], qpos[a + 2]);
        }
        let a = self.index.pallet_qpos;
        self.pallet_rest = Vector3::new(qpos[a], qpos[a + 1], qpos[a + 2]);
    }

    /// Sets the shaping phase (1 or 2) and its weights.
    pub fn set_phase(&mut self, phase: u8) {
        self.phase = phase;
        self.weights = weights_of(&self.cfg, phase);
    }

    /// The focus box's start height (m).
    pub fn rest_height(&self) -> f64 {
        self.rest[self.focus].z
    }

    /// Outward travel of the focus box since the start (m), less [`Cost::ledge_shift`]: the
    /// travel that the phase switch measures.
    pub fn travel(&self, data: &Data) -> f64 {
        self.raw_travel(data) - self.ledge_shift()
    }

    /// Distance from the focus box's centre to the goal (m).
    pub fn goal_distance(&self, data: &Data) -> f64 {
        (cell::box_pos(data, &self.index, self.focus) - self.goal).norm()
    }

    /// Outward travel of the focus box since the start (m).
    fn raw_travel(&self, data: &Data) -> f64 {
        (cell::box_pos(data, &self.index, self.focus) - self.rest[self.focus]).y * self.out_sign
    }

    /// How much further inside the pallet edge the focus box's outer face starts than on the
    /// layer the travel thresholds were set on (`cost.shaping.ledge_ref_m`); 0 within 1 µm,
    /// so that on that layer the travel is the raw travel bit for bit. Without it a smaller
    /// box would switch to the carry before it overhung the edge enough for the near pad to
    /// get under it.
    pub fn ledge_shift(&self) -> f64 {
        let outer = self.rest[self.focus].y * self.out_sign + self.index.box_size_m / 2.0;
        let shift = (self.pallet_edge * self.out_sign - outer) - self.cfg.shaping.ledge_ref_m;
        if shift.abs() < 1e-6 {
            0.0
        } else {
            shift
        }
    }

    /// The near pad's support point: below the overhanging bottom of the focus box,
    /// shifted outward to clear the pallet (in phase 2 with
    /// `cost.shaping.phase2_support_centre`, back under the centre once the box is lifted
    /// 2–5 cm); `cost.shaping.under_gap_m` below it while
    /// dragging (phase 1), touching it while carrying (phase 2).
    pub fn support_point(&self, data: &Data) -> Vector3<f64> {
        let b = cell::box_pos(data, &self.index, self.focus);
        let q = cell::box_quat(data, &self.index, self.focus);
        let h = self.index.box_size_m / 2.0;
        let pad_half = 0.05;
        let mut y = (self.pallet_edge + self.out_sign * (pad_half + 0.005)) - b.y;
        if self.phase >= 2 && self.cfg.shaping.phase2_support_centre {
            // Lifted clear of the pallet: blend towards under the centre (2 cm → 5 cm).
            let lift = b.z - self.rest_height();
            y *= 1.0 - ((lift - 0.02) / 0.03).clamp(0.0, 1.0);
        }
        // In the box frame: below the bottom face, shifted outward in y to clear the pallet.
        // Below the bottom while dragging; touching it while carrying.
        let wait = if self.phase >= 2 {
            0.0
        } else {
            self.cfg.shaping.under_gap_m
        };
        let gap = wait + 0.005; // + half the pad's thickness
        let local = Vector3::new(0.0, (q.inverse() * Vector3::new(0.0, y, 0.0)).y, -h - gap);
        b + q * local
    }

    /// The shaping parameters in force.
    pub fn shaping(&self) -> &crate::config::ShapingConfig {
        &self.cfg.shaping
    }

    /// The scene's index (bodies, geoms, sites).
    pub fn index(&self) -> &SceneIndex {
        &self.index
    }

    /// Replaces weights and parameters (live tuning).
    pub fn set_config(&mut self, cfg: &CostConfig) {
        self.cfg = cfg.clone();
        self.weights = weights_of(cfg, self.phase);
    }

    /// Sets the focus box and goal (scenario change or a new goal).
    pub fn set_task(&mut self, focus: usize, goal: [f64; 3]) {
        self.focus = focus;
        self.goal = Vector3::from(goal);
        let centre = self.pallet_rest.y;
        self.out_sign = if self.rest[focus].y >= centre {
            1.0
        } else {
            -1.0
        };
        self.near = if self.out_sign > 0.0 { 1 } else { 0 };
        let ps = self.index.pallet_half_y;
        self.pallet_edge = centre + self.out_sign * ps;
    }

    /// The wind-up cost of one step's tracking errors: the phase's weight times the sum over
    /// the pads of how far each is from its target beyond `cost.shaping.windup_deadzone_m`
    /// (0 when the weight is).
    pub fn windup(&self, err: &[TrackingError; 2]) -> f64 {
        let w = windup_weight_of(&self.cfg, self.phase);
        if w == 0.0 {
            return 0.0;
        }
        let dz = self.cfg.shaping.windup_deadzone_m;
        w * err.iter().map(|e| (e.pos_m - dz).max(0.0)).sum::<f64>()
    }

    /// Weight of the last rollout step relative to the others.
    pub fn terminal_scale(&self) -> f64 {
        self.cfg.terminal_scale
    }

    /// Evaluates every term on the state in `data` (after a step: contacts listed).
    pub fn terms(&self, data: &Data) -> Terms {
        let idx = &*self.index;
        let half = idx.box_size_m / 2.0;
        let b = cell::box_pos(data, idx, self.focus);
        let bq = cell::box_quat(data, idx, self.focus);
        let pads = [cell::pad_pos(data, idx, 0), cell::pad_pos(data, idx, 1)];
        let normals = [
            cell::pad_normal(data, idx, 0),
            cell::pad_normal(data, idx, 1),
        ];
        let mut v = [0.0; NTERMS];
        // Both pads in the focus box's frame (reach, and `over` for the far pad).
        let local = pads.map(|p| bq.inverse() * (p - b));
        v[0] = box_distance(&local[0], half);
        v[1] = box_distance(&local[1], half);
        v[2] = (b - self.goal).norm();

        let Contacts {
            sensed,
            careless,
            pad_force,
        } = self.contacts(data, &normals);
        v[3] = match sensed {
            [Some(l), Some(r)] => 0.5 * (1.0 + l.dot(&r)),
            _ => 1.0,
        };
        v[4] = match sensed {
            [Some(l), Some(r)] => 0.25 * ((1.0 - normals[0].dot(&l)) + (1.0 - normals[1].dot(&r))),
            _ => 1.0,
        };
        v[5] = 0.5 * (1.0 + normals[0].dot(&normals[1]));
        v[6] = ((pads[0].y - pads[1].y + 0.02).max(0.0) / 0.1).min(1.0);
        let mut displaced = 0.0;
        let mut fallen = 0.0;
        for k in 0..idx.nbox() {
            let p = cell::box_pos(data, idx, k);
            if p.z < self.fall_height_m {
                fallen += 1.0;
            }
            if k != self.focus {
                displaced += (p - self.rest[k]).norm();
            }
        }
        v[7] = careless + self.cfg.obstacle_scale_per_m * displaced + self.cfg.fall_cost * fallen;
        v[8] =
            self.cfg.pallet_scale_per_m * (cell::pallet_pos(data, idx) - self.pallet_rest).norm();
        if self.cfg.shaping.enabled {
            let s = &self.cfg.shaping;
            // Rewarded from the start, up to the same overhang over the edge on any layer.
            let target = (s.overhang_target_m + self.ledge_shift()).max(1e-6);
            v[9] = 1.0 - (self.raw_travel(data) / target).clamp(0.0, 1.0);
            let zb = bq * Vector3::z();
            let d = (pads[self.near] - self.support_point(data)).norm();
            v[10] = d / 0.2 + 0.5 * (1.0 - normals[self.near].dot(&zb));
            v[11] = 1.0 - zb.z;
            let far = 1 - self.near;
            v[12] = 1.0 - (pad_force[far] / s.press_force_n).clamp(0.0, 1.0);
            let clamp = pad_force[0].min(pad_force[1]);
            v[13] = 1.0 - (clamp / s.grip_force_n).clamp(0.0, 1.0);
            v[14] = pads
                .iter()
                .map(|p| ((p.x - b.x).abs() / half).min(1.0))
                .sum();
            v[15] = local[far].xy().norm() / 0.2 + 0.5 * (1.0 + normals[far].dot(&zb));
        }
        Terms { values: v }
    }

    /// One pass over the contact list: what each pad's detector senses of the focus box,
    /// the unintended touches, and each pad's normal force on the focus box.
    fn contacts(&self, data: &Data, normals: &[Vector3<f64>; 2]) -> Contacts {
        let idx = &*self.index;
        let focus_geom = idx.box_geom[self.focus];
        let mut sensed: [Option<Vector3<f64>>; 2] = [None, None];
        let mut sensed_dist = [f64::INFINITY; 2];
        let mut careless = 0.0;
        let forces_on = self.cfg.shaping.enabled;
        let mut pad_force = [0.0; 2];
        for i in 0..data.ncon() {
            let c = data.contact(i);
            for a in 0..2 {
                let arm = &idx.arms[a];
                let (is_det, other, sign) = if c.geom1 == arm.detector_geom {
                    (true, c.geom2, 1.0)
                } else if c.geom2 == arm.detector_geom {
                    (true, c.geom1, -1.0)
                } else {
                    (false, 0, 0.0)
                };
                if is_det && other == focus_geom && c.dist < self.cfg.contact_range_m {
                    let n = Vector3::new(c.normal[0], c.normal[1], c.normal[2]) * sign;
                    // A semi-sphere: only what lies in front of the pad counts.
                    if n.dot(&normals[a]) > 0.0 && c.dist < sensed_dist[a] {
                        sensed[a] = Some(n);
                        sensed_dist[a] = c.dist;
                    }
                }
                if c.excluded {
                    continue;
                }
                let other = if c.geom1 == arm.pad_geom {
                    Some(c.geom2)
                } else if c.geom2 == arm.pad_geom {
                    Some(c.geom1)
                } else {
                    None
                };
                if let Some(o) = other {
                    if o == idx.pallet_geom {
                        careless += 0.5;
                    } else if o == focus_geom {
                        if forces_on {
                            pad_force[a] += data.contact_normal_force(i);
                        }
                    } else if idx.geom_box[o].is_some() {
                        careless += 1.0;
                    }
                }
            }
            if !c.excluded {
                let (g1, g2) = (c.geom1, c.geom2);
                let arm_box = |ga: usize, gb: usize| {
                    idx.geom_arm[ga].is_some()
                        && idx.geom_box[gb].is_some()
                        && !(gb == focus_geom && self.cfg.careful_allow_arm_focus_contact)
                };
                if arm_box(g1, g2) || arm_box(g2, g1) {
                    careless += 1.0;
                }
            }
        }
        Contacts {
            sensed,
            careless,
            pad_force,
        }
    }

    /// Σ wᵢ · termᵢ.
    pub fn weighted(&self, t: &Terms) -> f64 {
        t.values.iter().zip(&self.weights).map(|(v, w)| v * w).sum()
    }

    /// The weighted cost of the state in `data`.
    pub fn eval(&self, data: &Data) -> f64 {
        self.weighted(&self.terms(data))
    }
}

impl Cost {
    /// The cost for a scenario from the full config: rest poses from the scene layout.
    pub fn for_scenario(
        cfg: &crate::config::Config,
        index: Arc<SceneIndex>,
        focus: usize,
        goal: [f64; 3],
    ) -> Cost {
        let s = &cfg.scene;
        let rest = (0..s.layer_rows * s.layer_cols)
            .map(|k| Vector3::from(crate::cell::scene::box_rest_pos(s, k)))
            .collect();
        let pallet = Vector3::new(
            s.pallet_pos_m[0],
            s.pallet_pos_m[1],
            s.pallet_pos_m[2] + s.pallet_size_m[2] / 2.0,
        );
        Cost::new(
            &cfg.cost,
            index,
            rest,
            pallet,
            cfg.episode.fall_height_m,
            focus,
            goal,
        )
    }
}
