use singulate::*;
fn main() {
    let cfg = config::Config::default();
    let core = plant::PlantCore::new(&cfg, 3).unwrap();
    let mut snap = plant::Snapshot::default();
    snap.fill(&core, 0);
    for dt in [0.002, 0.005, 0.01] {
        let scene = scene::Scene::build(&cfg.scene, dt).unwrap();
        let mut d = mujoco::Data::new(&scene.model).unwrap();
        let mut pipe = controller::Pipeline::new(&cfg.controller, scene.index.clone(), scene.model.nv(), dt);
        let mut t = snap.filter;
        t[1] += 0.1; t[7] -= 0.1; t[2] -= 0.05;
        let plan = spline::Plan::constant(0.0, 0.6, 4, config::Interpolation::Cubic, &t);
        snap.write_to(&mut d);
        pipe.sync_filter_state(&snap.filter);
        let steps = (0.6 / dt) as usize;
        let mut traj = vec![];
        for k in 0..steps { pipe.step(&mut d, &plan).unwrap(); if (k + 1) % (steps / 6) == 0 { traj.push(format!("{:.3}/{:.3}", sim::pad_pos(&d, &scene.index, 0).y, sim::pad_pos(&d, &scene.index, 1).y)); } }
        println!("dt {dt}: {}", traj.join(" "));
    }
}
