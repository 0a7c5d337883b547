//! The dual-arm pallet scene: MJCF generated from `[scene]` config, and the index of every
//! body, geom, joint and site the controller and the cost terms need.

use crate::config::SceneConfig;
use crate::mujoco::{MjResult, Model, ObjKind};
use std::fmt::Write as _;
use std::sync::Arc;

const SCENE_TEMPLATE: &str = include_str!("../../models/scene.xml");
const ARM_TEMPLATE: &str = include_str!("../../models/arm.xml");

/// Number of joints per arm.
pub const ARM_DOF: usize = 7;
/// Arm names (prefixes): index 0 = left (stands at −y), 1 = right (stands at +y).
pub const ARMS: [&str; 2] = ["left", "right"];

fn fmt3(v: [f64; 3]) -> String {
    format!("{} {} {}", v[0], v[1], v[2])
}

/// Centre of box `k` of the layer at rest (world).
pub fn box_rest_pos(cfg: &SceneConfig, k: usize) -> [f64; 3] {
    let pitch = cfg.box_size_m + cfg.box_gap_m;
    let row = (k / cfg.layer_cols) as f64;
    let col = (k % cfg.layer_cols) as f64;
    let x = cfg.pallet_pos_m[0] + (col - (cfg.layer_cols as f64 - 1.0) / 2.0) * pitch;
    let y = cfg.pallet_pos_m[1] + (row - (cfg.layer_rows as f64 - 1.0) / 2.0) * pitch;
    // 0.5 mm above the pallet top: the boxes settle onto it in the first steps.
    let z = cfg.pallet_pos_m[2] + cfg.pallet_size_m[2] + cfg.box_size_m / 2.0 + 0.0005;
    [x, y, z]
}

/// The goal for scenario `focus` (x and y mirrored to the focus box's column and side if
/// configured).
pub fn goal_for(cfg: &SceneConfig, focus: usize) -> [f64; 3] {
    let mut g = cfg.goal_pos_m;
    let b = box_rest_pos(cfg, focus);
    for (axis, mirror) in [(0, cfg.goal_mirror_x), (1, cfg.goal_mirror_y)] {
        let centre = cfg.pallet_pos_m[axis];
        if mirror && b[axis] < centre {
            g[axis] = 2.0 * centre - g[axis];
        }
    }
    g
}

/// Generates the scene's MJCF with the given physics timestep.
pub fn mjcf(cfg: &SceneConfig, timestep_s: f64) -> String {
    mjcf_with(cfg, timestep_s, true)
}

/// Like [`mjcf`]; `detectors = false` leaves out the virtual detector spheres (for tests
/// that show they change nothing).
pub fn mjcf_with(cfg: &SceneConfig, timestep_s: f64, detectors: bool) -> String {
    let nbox = cfg.layer_rows * cfg.layer_cols;
    let h = cfg.box_size_m / 2.0;
    let mut boxes = String::new();
    for k in 0..nbox {
        let p = box_rest_pos(cfg, k);
        let shade = 0.55 + 0.1 * (k % 3) as f64;
        let _ = writeln!(
            boxes,
            "    <body name=\"box{k}\" pos=\"{}\">\n      <freejoint name=\"box{k}\"/>\n      \
             <geom name=\"box{k}\" class=\"box\" size=\"{h} {h} {h}\" mass=\"{}\" rgba=\"0.85 {shade:.2} 0.3 1\"/>\n    </body>",
            fmt3(p),
            cfg.box_mass_kg
        );
    }
    let s2 = std::f64::consts::FRAC_1_SQRT_2;
    let mut arms = String::new();
    let mut motors = String::new();
    for (i, name) in ARMS.iter().enumerate() {
        let (base, quat) = if i == 0 {
            (cfg.left_base_pos_m, format!("{s2} 0 0 {s2}"))
        } else {
            (cfg.right_base_pos_m, format!("{s2} 0 0 -{s2}"))
        };
        let arm = ARM_TEMPLATE
            .replace("{P}", &format!("{name}_"))
            .replace("{BASE_POS}", &fmt3(base))
            .replace("{BASE_QUAT}", &quat)
            .replace("{PAD_HX}", &(cfg.pad_size_m[0] / 2.0).to_string())
            .replace("{PAD_HY}", &(cfg.pad_size_m[1] / 2.0).to_string())
            .replace("{PAD_HZ}", &(cfg.pad_size_m[2] / 2.0).to_string())
            .replace("{PAD_FACE}", &cfg.pad_size_m[2].to_string());
        // Drop the template's header comment (placeholders documentation).
        let body = arm.split_once("-->").map_or(arm.as_str(), |(_, b)| b);
        for line in body
            .trim()
            .lines()
            .filter(|l| detectors || !l.contains("class=\"detector\""))
        {
            let _ = writeln!(arms, "    {line}");
        }
        const LIMITS: [f64; ARM_DOF] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];
        for (j, lim) in LIMITS.iter().enumerate() {
            let _ = writeln!(
                motors,
                "    <motor name=\"{name}_m{}\" joint=\"{name}_j{}\" ctrlrange=\"-{lim} {lim}\"/>",
                j + 1,
                j + 1
            );
        }
    }
    let ps = cfg.pallet_size_m;
    let pallet_center = [
        cfg.pallet_pos_m[0],
        cfg.pallet_pos_m[1],
        cfg.pallet_pos_m[2] + ps[2] / 2.0,
    ];
    let ped_h = cfg.pallet_pos_m[2].max(0.01) / 2.0;
    let ncon = 60 + 30 * nbox;
    SCENE_TEMPLATE
        .replace("{TIMESTEP}", &timestep_s.to_string())
        .replace("{ITERATIONS}", &cfg.solver_iterations.to_string())
        .replace("{NJMAX}", &(ncon * 5).to_string())
        .replace("{NCONMAX}", &ncon.to_string())
        .replace("{PAD_FRICTION}", &cfg.pad_friction.to_string())
        .replace("{DETECTOR_RANGE}", &cfg.detector_range_m.to_string())
        .replace("{BOX_FRICTION}", &cfg.box_friction.to_string())
        .replace(
            "{PEDESTAL_POS}",
            &fmt3([cfg.pallet_pos_m[0], cfg.pallet_pos_m[1], ped_h]),
        )
        .replace("{PEDESTAL_HALF}", &fmt3([ps[0] / 2.0, ps[1] / 2.0, ped_h]))
        .replace("{GOAL_POS}", &fmt3(cfg.goal_pos_m))
        .replace("{PALLET_POS}", &fmt3(pallet_center))
        .replace(
            "{PALLET_HALF}",
            &fmt3([ps[0] / 2.0, ps[1] / 2.0, ps[2] / 2.0]),
        )
        .replace("{PALLET_MASS}", &cfg.pallet_mass_kg.to_string())
        .replace("{BOXES}", boxes.trim_end())
        .replace("{ARMS}", arms.trim_end())
        .replace("{MOTORS}", motors.trim_end())
}

/// Per-arm indices into the model.
#[derive(Debug, Clone)]
pub struct ArmIndex {
    /// qpos addresses of the 7 joints.
    pub qpos: [usize; ARM_DOF],
    /// dof addresses of the 7 joints.
    pub dof: [usize; ARM_DOF],
    /// Actuator ids of the 7 motors.
    pub act: [usize; ARM_DOF],
    /// Torque limit of each motor (N m).
    pub torque_limit: [f64; ARM_DOF],
    /// The pad-centre site (its z axis is the pad's outward normal).
    pub pad_site: usize,
    /// The pad box geom.
    pub pad_geom: usize,
    /// The detector sphere geom (`usize::MAX` in a scene built without detectors).
    pub detector_geom: usize,
    /// The pad body.
    pub pad_body: usize,
}

/// Everything the controller and the cost terms look up, resolved once.
#[derive(Debug, Clone)]
pub struct SceneIndex {
    /// Both arms (0 = left, 1 = right).
    pub arms: [ArmIndex; 2],
    /// Body id of each box.
    pub box_body: Vec<usize>,
    /// Geom id of each box.
    pub box_geom: Vec<usize>,
    /// qpos address of each box's free joint (7 values: pos, quat).
    pub box_qpos: Vec<usize>,
    /// dof address of each box's free joint (6 values).
    pub box_dof: Vec<usize>,
    /// Pallet body, geom and free-joint addresses.
    pub pallet_body: usize,
    /// Pallet geom.
    pub pallet_geom: usize,
    /// Pallet qpos address.
    pub pallet_qpos: usize,
    /// Pallet dof address.
    pub pallet_dof: usize,
    /// Geom id → arm index for arm link geoms (not pads).
    pub geom_arm: Vec<Option<u8>>,
    /// Geom id → box index.
    pub geom_box: Vec<Option<u16>>,
    /// Mocap index of the goal marker.
    pub goal_mocap: usize,
    /// Box edge length (m).
    pub box_size_m: f64,
    /// Half the pallet's y size (m).
    pub pallet_half_y: f64,
    /// Home posture of each arm (rad), `scene.home_q_rad`.
    pub home_q: [f64; ARM_DOF],
    /// Start posture of the near arm (rad), `scene.home_q_near_rad`.
    pub home_q_near: [f64; ARM_DOF],
    /// For each box, the near arm (on its side of the layer): 0 left, 1 right.
    pub near_arm: Vec<usize>,
}

impl SceneIndex {
    /// Resolves every name in a model generated by [`mjcf`].
    pub fn new(model: &Model, cfg: &SceneConfig) -> MjResult<SceneIndex> {
        let nbox = cfg.layer_rows * cfg.layer_cols;
        let arm = |a: usize| -> MjResult<ArmIndex> {
            let n = ARMS[a];
            let mut qpos = [0; ARM_DOF];
            let mut dof = [0; ARM_DOF];
            let mut act = [0; ARM_DOF];
            let mut torque_limit = [0.0; ARM_DOF];
            for j in 0..ARM_DOF {
                let jid = model.id(ObjKind::Joint, &format!("{n}_j{}", j + 1))?;
                qpos[j] = model.jnt_qposadr(jid);
                dof[j] = model.jnt_dofadr(jid);
                act[j] = model.id(ObjKind::Actuator, &format!("{n}_m{}", j + 1))?;
                torque_limit[j] = model.actuator_ctrlrange(act[j])[1];
            }
            Ok(ArmIndex {
                qpos,
                dof,
                act,
                torque_limit,
                pad_site: model.id(ObjKind::Site, &format!("{n}_pad_site"))?,
                pad_geom: model.id(ObjKind::Geom, &format!("{n}_pad"))?,
                detector_geom: model
                    .id(ObjKind::Geom, &format!("{n}_detector"))
                    .unwrap_or(usize::MAX),
                pad_body: model.id(ObjKind::Body, &format!("{n}_pad"))?,
            })
        };
        let arms = [arm(0)?, arm(1)?];
        let mut box_body = Vec::with_capacity(nbox);
        let mut box_geom = Vec::with_capacity(nbox);
        let mut box_qpos = Vec::with_capacity(nbox);
        let mut box_dof = Vec::with_capacity(nbox);
        let mut geom_box = vec![None; model.ngeom()];
        for k in 0..nbox {
            let b = model.id(ObjKind::Body, &format!("box{k}"))?;
            let g = model.id(ObjKind::Geom, &format!("box{k}"))?;
            let j = model.id(ObjKind::Joint, &format!("box{k}"))?;
            box_body.push(b);
            box_geom.push(g);
            box_qpos.push(model.jnt_qposadr(j));
            box_dof.push(model.jnt_dofadr(j));
            geom_box[g] = Some(k as u16);
        }
        let mut geom_arm = vec![None; model.ngeom()];
        for (a, n) in ARMS.iter().enumerate() {
            for link in 0..=7 {
                let g = model.id(ObjKind::Geom, &format!("{n}_link{link}"))?;
                geom_arm[g] = Some(a as u8);
            }
        }
        let pj = model.id(ObjKind::Joint, "pallet")?;
        Ok(SceneIndex {
            arms,
            box_body,
            box_geom,
            box_qpos,
            box_dof,
            pallet_body: model.id(ObjKind::Body, "pallet")?,
            pallet_geom: model.id(ObjKind::Geom, "pallet")?,
            pallet_qpos: model.jnt_qposadr(pj),
            pallet_dof: model.jnt_dofadr(pj),
            geom_arm,
            geom_box,
            goal_mocap: 0,
            box_size_m: cfg.box_size_m,
            pallet_half_y: cfg.pallet_size_m[1] / 2.0,
            home_q: cfg.home_q_rad,
            home_q_near: cfg.home_q_near_rad,
            near_arm: (0..nbox)
                .map(|k| usize::from(box_rest_pos(cfg, k)[1] >= cfg.pallet_pos_m[1]))
                .collect(),
        })
    }

    /// The posture arm `arm` starts in (and is pulled to in the nullspace) in `scenario`.
    pub fn posture(&self, arm: usize, scenario: usize) -> &[f64; ARM_DOF] {
        if self.near_arm.get(scenario) == Some(&arm) {
            &self.home_q_near
        } else {
            &self.home_q
        }
    }

    /// Number of boxes in the layer.
    pub fn nbox(&self) -> usize {
        self.box_body.len()
    }
}

/// A compiled scene: the model and its index.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The compiled model (shared read-only).
    pub model: Arc<Model>,
    /// Resolved indices.
    pub index: Arc<SceneIndex>,
}

impl Scene {
    /// Generates and compiles the scene at `timestep_s`.
    pub fn build(cfg: &SceneConfig, timestep_s: f64) -> MjResult<Scene> {
        let model = Model::from_xml_str(&mjcf(cfg, timestep_s))?;
        let index = Arc::new(SceneIndex::new(&model, cfg)?);
        Ok(Scene { model, index })
    }
}
