//! Micro-benches: spline sampling, cost evaluation, one rollout, one planner iteration at
//! N = 13, 39, 78 (real MuJoCo). Run: `cargo bench --bench planning`. Each figure is the
//! median of 7 rounds of about 0.3 s; the planner iterations are also given as a ratio to
//! N one-by-one rollouts measured in the same run (the pool's parallel speed-up).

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
use std::time::Instant;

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

/// Median seconds per call of `f` over 7 rounds of about 0.3 s each.
fn measure(name: &str, mut f: impl FnMut()) -> f64 {
    let t0 = Instant::now();
    let mut calls = 0u64;
    while t0.elapsed().as_secs_f64() < 0.1 {
        f();
        calls += 1;
    }
    let per_round = ((calls as f64 * 3.0) as u64).max(1);
    let mut rounds: Vec<f64> = (0..7)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..per_round {
                f();
            }
            t.elapsed().as_secs_f64() / per_round as f64
        })
        .collect();
    rounds.sort_by(f64::total_cmp);
    let s = rounds[3];
    println!(
        "{name:<28} {:>12.3} µs/call  ({per_round} calls a round)",
        s * 1e6
    );
    s
}

fn main() {
    let (cfg, core, scene, snap, cost) = setup();
    let plan = singulate::eval::lockstep::hold_current_plan(&cfg, &core);
    let mut out = [0.0; KNOT_DIM];
    let mut t = 0.0;
    measure("spline_eval_cubic", || {
        t = (t + 0.0137) % 0.6;
        plan.eval(black_box(t), &mut out);
        black_box(out[0]);
    });
    let mut d = Data::new(&scene.model).unwrap();
    snap.write_to(&mut d);
    d.forward().unwrap();
    measure("cost_terms", || {
        black_box(cost.eval(&d));
    });
    let mut pipe = Pipeline::new(
        &cfg.controller,
        scene.index.clone(),
        scene.model.nv(),
        cfg.planner.dt_s,
    );
    let one = measure("rollout_60_steps", || {
        black_box(rollout(
            &mut d,
            &mut pipe,
            &snap,
            &plan,
            &cost,
            cfg.planner.horizon_steps(),
        ));
    });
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
        let it = measure(&format!("planner_iteration/{n}"), || {
            black_box(p.optimize());
        });
        println!(
            "{:<28} {:>12.2} × N rollouts one by one ({} workers)",
            "",
            it / (one * n as f64),
            pc.planner.effective_workers()
        );
    }
}
