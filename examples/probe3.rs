use singulate::*;
use singulate::planner::Planner;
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
    let pool = planner::RolloutPool::new(&scene, &cfg, 2, cfg.planner.rollouts, Arc::new(cost)).unwrap();
    let hold = agent::hold_plan(&cfg, &core);
    let mut p = planner::SamplingPlanner::new(&cfg.planner, pool, planner::Bounds::for_scene(&cfg.scene), &hold);
    p.set_state(&snap);
    for i in 0..40 {
        let r = p.optimize();
        if i % 4 == 0 { println!("it {i}: nominal {:.2} best {:.2} eta {:.2} lambda {:.3}  knot3 L {:.3?}", r.nominal_cost, r.best_cost, r.eta, r.lambda, &p.plan().knot(3)[..3]); }
    }
}
