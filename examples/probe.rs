use singulate::*;
use std::sync::Arc;
fn main() {
    let sets: Vec<String> = std::env::args().skip(1).collect();
    let cfg = config::Config::load(None, &sets).unwrap();
    let core = plant::PlantCore::new(&cfg, 3).unwrap();
    let scene = scene::Scene::build(&cfg.scene, cfg.planner.dt_s).unwrap();
    let mut cost = cost::Cost::for_scenario(&cfg, scene.index.clone(), 3, core.tracker.goal);
    cost.set_rest_from(core.data.qpos());
    let mut snap = plant::Snapshot::default();
    snap.fill(&core, 0);
    let mut d = mujoco::Data::new(&scene.model).unwrap();
    let mut pipe = controller::Pipeline::new(&cfg.controller, scene.index.clone(), scene.model.nv(), cfg.planner.dt_s);
    let base = snap.filter;
    for dy in [0.0, 0.1, 0.15, 0.2, 0.25, 0.3] {
        let mut t = base;
        t[1] += dy; // left pad y toward the box
        t[2] -= dy * 0.5;
        let plan = spline::Plan::constant(0.0, 0.6, 4, config::Interpolation::Cubic, &t);
        snap.write_to(&mut d);
        pipe.sync_filter_state(&snap.filter);
        let mut tot = 0.0;
        let mut last = cost::Terms::default();
        for k in 0..60 { pipe.step(&mut d, &plan).unwrap(); let tm = cost.terms(&d); tot += cost.weighted(&tm) * if k == 59 { 3.0 } else { 1.0 }; last = tm; }
        println!("dy {dy:+.2}: total {tot:.2}  pad {:.3?}  terms {:?}", sim::pad_pos(&d, &scene.index, 0).as_slice(), last.values.iter().map(|v| (v * 100.0).round() / 100.0).collect::<Vec<_>>());
    }
    let _ = Arc::new(0);
}
