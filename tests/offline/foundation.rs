//! Foundation: the scene, the controller, detector spheres and the plant, on real MuJoCo.
#![allow(clippy::needless_range_loop)]

use singulate::cell;
use singulate::cell::scene::{self, Scene, SceneIndex};
use singulate::config::Config;
use singulate::mujoco::{Data, Model};
use singulate::plan::pose::{PadTarget, KNOT_DIM, POSE_DIM};
use singulate::plan::spline::Plan;
use singulate::sim::controller::{current_targets, Pipeline};
use std::f64::consts::FRAC_PI_2;

fn start(cfg: &Config) -> (Scene, Data, Pipeline) {
    let s = Scene::build(&cfg.scene, cfg.scene.timestep_s).expect("scene builds");
    let mut d = Data::new(&s.model).unwrap();
    cell::reset_to_start(&mut d, &s.index, 0).unwrap();
    // Each arm in its scenario-0 posture (the near arm below the layer facing up, the far
    // arm above it facing down), which is also its nullspace posture.
    d.forward().unwrap();
    let mut p = Pipeline::new(
        &cfg.controller,
        s.index.clone(),
        s.model.nv(),
        cfg.scene.timestep_s,
    );
    p.sync_filter_state(&current_targets(&d, &s.index));
    (s, d, p)
}

#[test]
fn scene_loads_from_default_and_changed_config() {
    let cfg = Config::default();
    let s = Scene::build(&cfg.scene, 0.002).unwrap();
    assert_eq!(s.index.nbox(), 4);
    assert_eq!(s.model.nu(), 14);
    let cfg = Config::load(
        None,
        &[
            "scene.box_size_m=0.12".into(),
            "scene.layer_rows=3".into(),
            "scene.layer_cols=2".into(),
        ],
    )
    .unwrap();
    let s = Scene::build(&cfg.scene, 0.002).unwrap();
    assert_eq!(s.index.nbox(), 6);
    let mut d = Data::new(&s.model).unwrap();
    cell::reset_to_start(&mut d, &s.index, 0).unwrap();
    let p0 = cell::box_pos(&d, &s.index, 0);
    let p1 = cell::box_pos(&d, &s.index, 1);
    assert!(
        ((p1 - p0).norm() - 0.121).abs() < 1e-9,
        "pitch = size + gap"
    );
}

#[test]
fn each_scenario_goal_lies_on_its_focus_box_side_and_column() {
    let cfg = Config::default();
    let centre = cfg.scene.pallet_pos_m;
    for k in 0..4 {
        let b = scene::box_rest_pos(&cfg.scene, k);
        let g = scene::goal_for(&cfg.scene, k);
        // Default: goal_mirror_x and goal_mirror_y, with the goal's x at the column's centre.
        assert!(
            (g[0] - b[0]).abs() < 1e-9,
            "scenario {k}: goal x {} box x {}",
            g[0],
            b[0]
        );
        assert!(
            (g[1] - centre[1]) * (b[1] - centre[1]) > 0.0
                && (g[1] - centre[1]).abs() > (b[1] - centre[1]).abs(),
            "scenario {k}: goal y {} is not outward of box y {}",
            g[1],
            b[1]
        );
        assert_eq!(g[2], cfg.scene.goal_pos_m[2]);
    }
    // Without mirroring the goal is the configured point for every scenario.
    let mut s = cfg.scene.clone();
    s.goal_mirror_x = false;
    s.goal_mirror_y = false;
    for k in 0..4 {
        assert_eq!(scene::goal_for(&s, k), s.goal_pos_m);
    }
}

#[test]
fn broken_model_and_bad_config_name_the_problem() {
    let e = Model::from_xml_str("<mujoco><worldbody><geom type='box'/></worldbody>").unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("MuJoCo could not load"), "{msg}");
    assert!(
        msg.to_lowercase().contains("xml") || msg.contains("line"),
        "MuJoCo's own message: {msg}"
    );
    let e = Model::from_xml_str(
        "<mujoco><worldbody><geom type='box' size='-1 1 1'/></worldbody></mujoco>",
    );
    assert!(e.is_err());
    let e = Model::from_xml_file(std::path::Path::new("/nonexistent/scene.xml")).unwrap_err();
    assert!(e.to_string().contains("could not load"), "{e}");
    let e = Config::load(None, &["scene.box_size_m=-0.1".into()]).unwrap_err();
    assert!(e.to_string().contains("scene.box_size_m"), "{e}");
    let e = Config::load(None, &["scene.layer_rows=0".into()]).unwrap_err();
    assert!(e.to_string().contains("scene.layer_rows"), "{e}");
}

#[test]
fn written_mjcf_loads_from_disk() {
    let cfg = Config::default();
    let dir = std::env::temp_dir().join(format!("singulate-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("scene.xml");
    std::fs::write(&f, scene::mjcf(&cfg.scene, 0.002)).unwrap();
    let m = Model::from_xml_file(&f).unwrap();
    assert_eq!(m.nu(), 14);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn boxes_rest_still_with_arms_holding_home() {
    let cfg = Config::default();
    let (s, mut d, mut p) = start(&cfg);
    let home = current_targets(&d, &s.index);
    // Let the 0.5 mm drop onto the pallet settle, then measure 10 s.
    for _ in 0..100 {
        p.step_to(&mut d, &home).unwrap();
    }
    let p0: Vec<_> = (0..4).map(|k| cell::box_pos(&d, &s.index, k)).collect();
    let mut worst: f64 = 0.0;
    for _ in 0..5000 {
        p.step_to(&mut d, &home).unwrap();
        for k in 0..4 {
            worst = worst.max((cell::box_pos(&d, &s.index, k) - p0[k]).norm());
        }
    }
    assert!(worst < 0.002, "a box moved {worst} m");
}

fn pad_errors(d: &Data, idx: &SceneIndex, target: &[f64; KNOT_DIM]) -> [(f64, f64); 2] {
    let now = current_targets(d, idx);
    let mut out = [(0.0, 0.0); 2];
    for a in 0..2 {
        let t = PadTarget::from_slice(&target[a * POSE_DIM..]);
        let c = PadTarget::from_slice(&now[a * POSE_DIM..]);
        let rerr = (t.rotation(a) * c.rotation(a).inverse()).angle();
        out[a] = ((t.pos_m - c.pos_m).norm(), rerr);
    }
    out
}

#[test]
fn controller_tracks_a_10cm_step_within_5mm_and_3deg_in_1_5s() {
    let cfg = Config::default();
    for (dir, label) in [
        ([0.0, 0.0, 0.1], "up"),
        ([0.1, 0.0, 0.0], "sideways"),
        ([0.0, 0.0, -0.1], "down"),
    ] {
        let (s, mut d, mut p) = start(&cfg);
        let mut target = current_targets(&d, &s.index);
        for a in 0..2 {
            for i in 0..3 {
                target[a * POSE_DIM + i] += dir[i];
            }
        }
        let mut max_tau_ratio: f64 = 0.0;
        let mut settled_at = None;
        for step in 0..1500 {
            p.step_to(&mut d, &target).unwrap();
            for arm in &s.index.arms {
                for j in 0..7 {
                    max_tau_ratio =
                        max_tau_ratio.max(d.ctrl()[arm.act[j]].abs() / arm.torque_limit[j]);
                }
            }
            let e = pad_errors(&d, &s.index, &target);
            let ok = e
                .iter()
                .all(|(pe, re)| *pe < 0.005 && *re < 3f64.to_radians());
            if ok && settled_at.is_none() && step as f64 * 0.002 <= 1.5 {
                settled_at = Some(step);
            }
        }
        assert!(
            settled_at.is_some(),
            "{label}: not within 5 mm / 3° by 1.5 s: {:?}",
            pad_errors(&d, &s.index, &target)
        );
        // ... and holds it for the remaining time.
        let e = pad_errors(&d, &s.index, &target);
        assert!(
            e.iter()
                .all(|(pe, re)| *pe < 0.005 && *re < 3f64.to_radians()),
            "{label}: drifted {e:?}"
        );
        assert!(max_tau_ratio <= 1.0 + 1e-12, "{label}: torque over limit");
    }
}

/// Target with the right pad (arm 1) 3 cm above the top face of box 3, facing down.
fn above_box_target(d: &Data, idx: &SceneIndex, gap_m: f64) -> [f64; KNOT_DIM] {
    let mut t = current_targets(d, idx);
    let b = cell::box_pos(d, idx, 3);
    let top = b.z + idx.box_size_m / 2.0;
    let pad = PadTarget {
        pos_m: nalgebra::Vector3::new(b.x, b.y, top + gap_m),
        rotvec: nalgebra::Vector3::new(FRAC_PI_2, 0.0, 0.0),
    };
    pad.write(&mut t[POSE_DIM..]);
    t
}

#[test]
fn detector_lists_a_contact_with_the_right_normal_and_no_force() {
    let cfg = Config::default();
    let (s, mut d, mut p) = start(&cfg);
    let target = above_box_target(&d, &s.index, 0.03);
    for _ in 0..1500 {
        p.step_to(&mut d, &target).unwrap();
    }
    let det = s.index.arms[1].detector_geom;
    let box3 = s.index.box_geom[3];
    let mut found = None;
    for i in 0..d.ncon() {
        let c = d.contact(i);
        if (c.geom1 == det && c.geom2 == box3) || (c.geom2 == det && c.geom1 == box3) {
            found = Some((i, c));
        }
    }
    let (i, c) = found.expect("detector contact with box 3 listed");
    assert!(
        c.excluded,
        "detector contact must be excluded from the solver"
    );
    assert!(c.efc_address.is_none());
    assert_eq!(d.contact_normal_force(i), 0.0);
    assert!(
        c.dist > 0.015 && c.dist < 0.045,
        "pad–box distance {}",
        c.dist
    );
    let sign = if c.geom1 == det { 1.0 } else { -1.0 };
    assert!(
        sign * c.normal[2] < -0.99,
        "normal from pad into box points down: {:?}",
        c.normal
    );
}

#[test]
fn detectors_do_not_change_the_trajectory() {
    let cfg = Config::default();
    let with = Scene::build(&cfg.scene, 0.002).unwrap();
    let without_m = Model::from_xml_str(&scene::mjcf_with(&cfg.scene, 0.002, false)).unwrap();
    let without_i = std::sync::Arc::new(SceneIndex::new(&without_m, &cfg.scene).unwrap());
    let run = |m: &std::sync::Arc<Model>, idx: &std::sync::Arc<SceneIndex>| {
        let mut d = Data::new(m).unwrap();
        cell::reset_to_start(&mut d, idx, 0).unwrap();
        let mut p = Pipeline::new(&cfg.controller, idx.clone(), m.nv(), 0.002);
        p.sync_filter_state(&current_targets(&d, idx));
        let t = above_box_target(&d, idx, -0.01); // press 1 cm into the top: real contact
        let plan = Plan::constant(0.0, 1.0, 2, singulate::config::Interpolation::Linear, &t);
        for _ in 0..750 {
            p.step(&mut d, &plan).unwrap();
        }
        d.qpos().to_vec()
    };
    let a = run(&with.model, &with.index);
    let b = run(&without_m, &without_i);
    assert_eq!(a, b, "bit-identical with and without detectors");
}

#[test]
fn a_model_at_another_timestep_steps_the_same_data_and_a_foreign_one_is_refused() {
    let cfg = Config::default();
    let fine = Scene::build(&cfg.scene, 0.01).unwrap();
    let coarse_built = Scene::build(&cfg.scene, 0.02).unwrap();
    let coarse = fine.model.with_timestep(0.02).unwrap();
    assert_eq!((fine.model.timestep_s(), coarse.timestep_s()), (0.01, 0.02));
    assert!(fine.model.same_layout(&coarse));
    // 50 steps of 20 ms on data made for the 10 ms model, switched to its copy, are the
    // steps of the scene built at 20 ms.
    let run = |m: &std::sync::Arc<Model>, step_with: &std::sync::Arc<Model>| {
        let mut d = Data::new(m).unwrap();
        cell::reset_to_start(&mut d, &fine.index, 0).unwrap();
        d.use_model(step_with).unwrap();
        for _ in 0..50 {
            d.step().unwrap();
        }
        (d.time(), d.qpos().to_vec())
    };
    let (t, q) = run(&fine.model, &coarse);
    assert!((t - 1.0).abs() < 1e-9, "{t}");
    assert_eq!((t, q), run(&coarse_built.model, &coarse_built.model));
    // A scene of another size (a 3 x 2 layer) is refused, and the data keeps its model.
    let mut other = cfg.scene.clone();
    other.layer_rows = 3;
    let big = Scene::build(&other, 0.01).unwrap();
    let mut d = Data::new(&fine.model).unwrap();
    let e = d.use_model(&big.model).unwrap_err().to_string();
    assert!(e.contains("sizes differ"), "{e}");
    assert!(std::sync::Arc::ptr_eq(d.model(), &fine.model));
    // A timestep that is not a positive number is refused, naming it.
    let e = fine.model.with_timestep(f64::NAN).unwrap_err().to_string();
    assert!(e.contains("finite and positive, not NaN"), "{e}");
}

/// The plant's rule for following a plan: fresh enough, and not from before the latest
/// episode reset, even when the new episode's clock has reached the old plan's time (the
/// case a rule by plan time alone got wrong).
#[test]
fn the_plant_follows_fresh_plans_of_the_current_episode_only() {
    use singulate::sim::realtime::follows;
    assert!(follows(5, None, 0.1, 1.0));
    assert!(follows(5, None, -1e-10, 1.0), "a plan stamped this tick");
    assert!(!follows(5, None, 1.5, 1.0), "older than max_plan_age_s");
    assert!(
        !follows(5, None, -0.5, 1.0),
        "ahead of the clock: before a reset"
    );
    assert!(
        !follows(7, Some(7), 0.1, 1.0),
        "the plan in use at the reset"
    );
    assert!(!follows(3, Some(7), 0.1, 1.0), "an earlier one");
    assert!(
        follows(8, Some(7), 0.1, 1.0),
        "the new episode's first plan"
    );
}
