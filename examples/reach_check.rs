//! Can the right pad face up at the support point? Drives it there with the controller.
use nalgebra::Vector3;
use singulate::*;
fn main() {
    let sets: Vec<String> = std::env::args().skip(1).collect();
    let cfg = config::Config::load(None, &sets).unwrap();
    let core = plant::PlantCore::new(&cfg, 3).unwrap();
    let s = &core.scene;
    let mut d = mujoco::Data::new(&s.model).unwrap();
    d.copy_state_from(&core.data);
    d.forward().unwrap();
    let mut p = controller::Pipeline::new(&cfg.controller, s.index.clone(), s.model.nv(), 0.002);
    p.sync_filter_state(&controller::current_targets(&d, &s.index));
    for (y, z) in [(0.21, 0.63), (0.25, 0.60), (0.30, 0.60), (0.21, 0.70)] {
        let mut t = controller::current_targets(&d, &s.index);
        let n0 = pose::nominal_rotation(1) * Vector3::z();
        let r = nalgebra::Rotation3::rotation_between(&n0, &Vector3::z()).unwrap()
            * pose::nominal_rotation(1);
        pose::PadTarget::from_pose(1, Vector3::new(0.07, y, z), &r).write(&mut t[6..]);
        for _ in 0..1500 {
            p.step_to(&mut d, &t).unwrap();
        }
        let q: Vec<f64> = s.index.arms[1].qpos.iter().map(|&a| d.qpos()[a]).collect();
        println!(
            "target y {y} z {z}: pad {:.3?} normal {:.2?} q {:.2?}",
            sim::pad_pos(&d, &s.index, 1).as_slice(),
            sim::pad_normal(&d, &s.index, 1).as_slice(),
            q
        );
    }
}
