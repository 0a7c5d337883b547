//! Criterion benches: spline sampling, cost evaluation, one rollout, one planner iteration
//! at N = 13, 39, 78 (real MuJoCo). Run: `cargo bench --bench planning`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use singulate::cell::scene::Scene;
use singulate::config::Config;
use singulate::mpc::{rollout, Planner, RolloutPool, SamplingPlanner};
use singulate::mujoco::Data;
use singulate::plan::pose::KNOT_DIM;
use singulate::sim::controller::Pipeline;
use singulate::sim::{PlantCore, Snapshot};
use singulate::task::singulation::{workspace_bounds, Cost};
use std::hint::black_box;
use std::sync::Arc;

fn setup() -> (Config, PlantCore, Scene, Snapshot, Cost) {
    let cfg = Config::default();
    let core = PlantCore::new(&cfg, 3).unwrap();
    let scene = Scene::build(&cfg.scene, cfg.planner.dt_s).unwrap();
    let mut snap = Snapshot::default();
    snap.fill(&core, 0);
    let mut cost = Cost::for_scenario(&cfg, scene.index.clone(), 3, core.tracker.goal);
    cost.set_rest_from(core.data.qpos());
    (cfg, core, scene, snap, cost)
}

fn benches(c: &mut Criterion) {
    let (cfg, core, scene, snap, cost) = setup();
    let plan = singulate::eval::lockstep::hold_current_plan(&cfg, &core);
    c.bench_function("spline_eval_cubic", |b| {
        let mut out = [0.0; KNOT_DIM];
        let mut t = 0.0;
        b.iter(|| {
            t = (t + 0.0137) % 0.6;
            plan.eval(black_box(t), &mut out);
            black_box(out[0])
        })
    });
    let mut d = Data::new(&scene.model).unwrap();
    snap.write_to(&mut d);
    d.forward().unwrap();
    c.bench_function("cost_terms", |b| b.iter(|| black_box(cost.eval(&d))));
    let mut pipe = Pipeline::new(
        &cfg.controller,
        scene.index.clone(),
        scene.model.nv(),
        cfg.planner.dt_s,
    );
    c.bench_function("rollout_60_steps", |b| {
        b.iter(|| {
            black_box(rollout(
                &mut d,
                &mut pipe,
                &snap,
                &plan,
                &cost,
                cfg.planner.horizon_steps(),
            ))
        })
    });
    let mut g = c.benchmark_group("planner_iteration");
    g.sample_size(10);
    for n in [13usize, 39, 78] {
        let mut pc = cfg.clone();
        pc.planner.rollouts = n;
        let pool = RolloutPool::new(
            &scene,
            &pc,
            pc.planner.effective_workers(),
            n,
            Arc::new(cost.clone()),
        )
        .unwrap();
        let mut p = SamplingPlanner::new(&pc.planner, pool, workspace_bounds(&pc.scene), &plan);
        p.set_state(&snap);
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| black_box(p.optimize()))
        });
    }
    g.finish();
}

criterion_group!(planning, benches);
criterion_main!(planning);
