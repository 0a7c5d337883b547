//! Drives one pad with the controller (from the scenario's start) to a position, facing up
//! or down, and prints where it got and the arm's joints: a check that a pose is reachable
//! and a way to find start postures.
//! Usage: cargo run --release --example reach_check -- SCENARIO ARM X Y Z NZ [KEY=VALUE...]
use nalgebra::Vector3;
use singulate::cell;
use singulate::plan::pose;
use singulate::sim::{controller, plant};
use singulate::{config, mujoco};
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 6 {
        eprintln!("usage: reach_check SCENARIO ARM X Y Z NZ [KEY=VALUE...]");
        std::process::exit(2);
    }
    let num = |i: usize| -> f64 { args[i].parse().expect("a number") };
    let (scenario, arm) = (num(0) as usize, num(1) as usize);
    let (target, nz) = (Vector3::new(num(2), num(3), num(4)), num(5));
    let cfg = config::Config::load(None, &args[6..]).unwrap();
    let core = plant::PlantCore::new(&cfg, scenario).unwrap();
    let s = &core.scene;
    let mut d = mujoco::Data::new(&s.model).unwrap();
    d.copy_state_from(&core.data);
    d.forward().unwrap();
    let mut p = controller::Pipeline::new(&cfg.controller, s.index.clone(), s.model.nv(), 0.002);
    p.set_scenario(scenario);
    p.sync_filter_state(&controller::current_targets(&d, &s.index));
    let mut t = controller::current_targets(&d, &s.index);
    let n0 = pose::nominal_rotation(arm) * Vector3::z();
    let r = nalgebra::Rotation3::rotation_between(&n0, &(Vector3::z() * nz)).unwrap_or_else(|| {
        nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    }) * pose::nominal_rotation(arm);
    pose::PadTarget::from_pose(arm, target, &r).write(&mut t[6 * arm..6 * arm + 6]);
    for _ in 0..2500 {
        p.step_to(&mut d, &t).unwrap();
    }
    let q: Vec<f64> = s.index.arms[arm]
        .qpos
        .iter()
        .map(|&a| d.qpos()[a])
        .collect();
    println!(
        "pad {:.3?} normal {:.2?}\nq [{}]",
        cell::pad_pos(&d, &s.index, arm).as_slice(),
        cell::pad_normal(&d, &s.index, arm).as_slice(),
        q.iter()
            .map(|v| format!("{v:.3}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
}
