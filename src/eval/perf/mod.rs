//! `singulate perf`: bare `mj_step` and rollout throughput measured in the same run.

mod report;
pub use report::PerfReport;
use report::{report, Columns, Round};

use crate::cell::scene::Scene;
use crate::config::Config;
use crate::mpc::Planner;
use crate::mujoco::{Data, MjResult};
use crate::sim::controller::current_targets;
use crate::sim::{PlantCore, Snapshot};
use crate::task::singulation::Cost;
use serde::Serialize;
use std::time::Instant;

/// The task every figure is measured on: scenario 0 with its default goal.
fn task_cost(scene: &Scene, cfg: &Config) -> Cost {
    Cost::for_scenario(
        cfg,
        scene.index.clone(),
        0,
        crate::cell::scene::goal_for(&cfg.scene, 0),
    )
}

/// What MuJoCo had to do per step, averaged over a set of steps (counted outside the
/// timed passes).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct StepLoad {
    /// Contacts detected (detector-sphere pairs included; they never reach the solver).
    pub ncon: f64,
    /// Constraint rows the solver handled.
    pub nefc: f64,
    /// Solver iterations.
    pub solver_iter: f64,
}

impl StepLoad {
    fn add(&mut self, d: &Data) {
        self.ncon += d.ncon() as f64;
        self.nefc += d.nefc() as f64;
        self.solver_iter += d.solver_iter() as f64;
    }

    fn mean(mut self, n: u64) -> StepLoad {
        let k = 1.0 / n.max(1) as f64;
        self.ncon *= k;
        self.nefc *= k;
        self.solver_iter *= k;
        self
    }
}

/// The rollouts' controller pipeline (filter + impedance) at the planning timestep.
fn pipeline(scene: &Scene, cfg: &Config) -> crate::sim::controller::Pipeline {
    crate::sim::controller::Pipeline::new(
        &cfg.controller,
        scene.index.clone(),
        scene.model.nv(),
        cfg.planner.dt_s,
    )
}

/// Mean time per rollout step of each part (µs).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct StepBreakdown {
    /// `mj_step1`.
    pub step1: f64,
    /// Plan sampling, low-pass filter and impedance controller.
    pub control: f64,
    /// `mj_step2`.
    pub step2: f64,
    /// The cost terms.
    pub cost: f64,
    /// Plain `mj_step` on the same states, for comparison.
    pub mj_step: f64,
}

fn breakdown(
    scene: &Scene,
    cfg: &Config,
    start: &Snapshot,
    seconds: f64,
) -> MjResult<StepBreakdown> {
    let cost = task_cost(scene, cfg);
    let plan = crate::mpc::hold_plan(&cfg.planner, start.time_s, &start.filter);
    let mut pipe = pipeline(scene, cfg);
    let mut d = Data::new(&scene.model)?;
    let mut b = StepBreakdown::default();
    let mut n = 0u64;
    let mut target = [0.0; crate::plan::pose::KNOT_DIM];
    let t0 = Instant::now();
    let mut sink = 0.0;
    while t0.elapsed().as_secs_f64() < seconds {
        start.write_to(&mut d);
        pipe.sync_filter_state(&start.filter);
        for _ in 0..cfg.planner.horizon_steps() {
            let a = Instant::now();
            d.step1();
            let bb = Instant::now();
            plan.eval(d.time(), &mut target);
            let t = *pipe.filter.update(&target);
            pipe.impedance.control(&mut d, &t);
            let c = Instant::now();
            d.step2()?;
            let e = Instant::now();
            sink += cost.eval(&d);
            let f = Instant::now();
            b.step1 += (bb - a).as_secs_f64();
            b.control += (c - bb).as_secs_f64();
            b.step2 += (e - c).as_secs_f64();
            b.cost += (f - e).as_secs_f64();
            n += 1;
        }
        // The same states again with plain mj_step and the controls just computed held.
        start.write_to(&mut d);
        let a = Instant::now();
        for _ in 0..cfg.planner.horizon_steps() {
            d.step()?;
        }
        b.mj_step += a.elapsed().as_secs_f64();
    }
    std::hint::black_box(sink);
    let k = 1e6 / n as f64;
    b.step1 *= k;
    b.control *= k;
    b.step2 *= k;
    b.cost *= k;
    b.mj_step *= k;
    Ok(b)
}

/// `mjData` at `start` with gravity-compensating torques held fixed: the arms stay
/// roughly where they are.
fn still_arms(scene: &Scene, start: &Snapshot) -> MjResult<Data> {
    let mut d = Data::new(&scene.model)?;
    start.write_to(&mut d);
    d.forward()?;
    let bias: Vec<f64> = d.qfrc_bias().to_vec();
    for arm in &scene.index.arms {
        for j in 0..7 {
            d.ctrl_mut()[arm.act[j]] = bias[arm.dof[j]];
        }
    }
    Ok(d)
}

fn bare(scene: &Scene, start: &Snapshot, seconds: f64) -> MjResult<f64> {
    let mut d = still_arms(scene, start)?;
    let t0 = Instant::now();
    let mut n = 0u64;
    while t0.elapsed().as_secs_f64() < seconds {
        for _ in 0..100 {
            if d.step().is_err() {
                start.write_to(&mut d);
            }
        }
        n += 100;
        if d.time() - start.time_s > 0.6 {
            start.write_to(&mut d);
        }
    }
    Ok(n as f64 / t0.elapsed().as_secs_f64())
}

/// [`StepLoad`] of the [`bare`] baseline over its 0.6 s stretch.
fn bare_load(scene: &Scene, start: &Snapshot) -> MjResult<StepLoad> {
    let mut d = still_arms(scene, start)?;
    let (mut load, mut n) = (StepLoad::default(), 0u64);
    while d.time() - start.time_s <= 0.6 {
        d.step()?;
        load.add(&d);
        n += 1;
    }
    Ok(load.mean(n))
}

/// The candidates of a pool's last iteration and their recorded controls: rolled out
/// again (controller + cost) or replayed with plain `mj_step`, so both run on exactly the
/// states rollouts visit.
struct SameStates {
    plans: Vec<crate::plan::spline::Plan>,
    rec: Recorded,
    cost: Cost,
    data: Data,
    pipe: crate::sim::controller::Pipeline,
}

/// Recorded controls of `n` candidates × `steps` steps × `nu` actuators.
struct Recorded {
    ctrls: Vec<f64>,
    load: StepLoad,
    n: usize,
    steps: usize,
    nu: usize,
}

impl Recorded {
    /// Plays each plan through the controller pipeline from `start` (untimed) and keeps
    /// the controls of every step, so [`Recorded::replay`] runs plain `mj_step` on exactly
    /// the states those rollouts visited.
    fn from_plans(
        scene: &Scene,
        cfg: &Config,
        start: &Snapshot,
        plans: &[crate::plan::spline::Plan],
    ) -> MjResult<Recorded> {
        let steps = cfg.planner.horizon_steps();
        let mut data = Data::new(&scene.model)?;
        let mut pipe = pipeline(scene, cfg);
        let nu = data.ctrl().len();
        let n = plans.len();
        let mut ctrls = vec![0.0; n * steps * nu];
        let (mut load, mut count) = (StepLoad::default(), 0u64);
        for (i, p) in plans.iter().enumerate() {
            start.write_to(&mut data);
            data.ctrl_mut().fill(0.0);
            pipe.sync_filter_state(&start.filter);
            for k in 0..steps {
                if pipe.step(&mut data, p).is_err() {
                    break;
                }
                load.add(&data);
                count += 1;
                ctrls[(i * steps + k) * nu..][..nu].copy_from_slice(data.ctrl());
            }
        }
        Ok(Recorded {
            ctrls,
            load: load.mean(count),
            n,
            steps,
            nu,
        })
    }

    /// Candidate `i` from `start` on `d` with plain `mj_step` and its recorded controls
    /// (stops early where the simulation diverged).
    fn replay_one(&self, d: &mut Data, start: &Snapshot, i: usize) {
        start.write_to(d);
        for k in 0..self.steps {
            d.ctrl_mut()
                .copy_from_slice(&self.ctrls[(i * self.steps + k) * self.nu..][..self.nu]);
            if d.step().is_err() {
                break;
            }
        }
    }

    /// Plain `mj_step` from the recorded controls on `d`, for at least `seconds`; steps/s.
    fn replay(&self, d: &mut Data, start: &Snapshot, seconds: f64) -> f64 {
        let t0 = Instant::now();
        let mut count = 0u64;
        while t0.elapsed().as_secs_f64() < seconds || count == 0 {
            for i in 0..self.n {
                self.replay_one(d, start, i);
            }
            count += (self.n * self.steps) as u64;
        }
        count as f64 / t0.elapsed().as_secs_f64()
    }

    /// [`Recorded::replay`] in `threads` threads at once, each on its own `mjData`;
    /// total steps/s.
    fn replay_parallel(
        &self,
        scene: &Scene,
        start: &Snapshot,
        threads: usize,
        seconds: f64,
    ) -> MjResult<f64> {
        in_threads(threads, || {
            let mut d = Data::new(&scene.model)?;
            Ok(self.replay(&mut d, start, seconds))
        })
    }
}

impl SameStates {
    fn new(scene: &Scene, cfg: &Config, start: &Snapshot, probe: &PoolProbe) -> MjResult<Self> {
        let n = probe.agent.planner.rollouts();
        let plans: Vec<crate::plan::spline::Plan> = (0..n)
            .map(|i| probe.agent.planner.pool().with_candidate(i, |c| c.clone()))
            .collect();
        let rec = Recorded::from_plans(scene, cfg, start, &plans)?;
        let data = Data::new(&scene.model)?;
        let pipe = pipeline(scene, cfg);
        Ok(SameStates {
            plans,
            rec,
            cost: task_cost(scene, cfg),
            data,
            pipe,
        })
    }

    /// Rollouts of the candidates, 1 thread, for at least `seconds`; steps/s.
    fn rollouts(&mut self, start: &Snapshot, seconds: f64) -> f64 {
        let t0 = Instant::now();
        let (mut n, mut sink) = (0u64, 0.0);
        while t0.elapsed().as_secs_f64() < seconds || n == 0 {
            for p in &self.plans {
                sink += crate::mpc::rollout(
                    &mut self.data,
                    &mut self.pipe,
                    start,
                    p,
                    &self.cost,
                    self.rec.steps,
                )
                .unwrap_or(0.0);
            }
            n += (self.rec.n * self.rec.steps) as u64;
        }
        std::hint::black_box(sink);
        n as f64 / t0.elapsed().as_secs_f64()
    }
}

/// `threads` copies of [`bare`] at once; total steps/s.
fn bare_parallel(scene: &Scene, start: &Snapshot, threads: usize, seconds: f64) -> MjResult<f64> {
    in_threads(threads, || bare(scene, start, seconds))
}

/// Runs `f` in `threads` threads at once and sums what they return (steps/s).
fn in_threads(threads: usize, f: impl Fn() -> MjResult<f64> + Sync) -> MjResult<f64> {
    std::thread::scope(|s| {
        let hs: Vec<_> = (0..threads).map(|_| s.spawn(&f)).collect();
        let mut total = 0.0;
        for h in hs {
            total += h
                .join()
                .map_err(|_| crate::mujoco::MjError::Runtime("perf thread panicked".into()))??;
        }
        Ok(total)
    })
}

/// A planner on a pool of `threads` lanes, timed in slices.
struct PoolProbe {
    agent: crate::agent::Agent,
}

impl PoolProbe {
    /// The pool evaluating the fixed batch `plans` from `start` over and over, for at least
    /// `seconds`; rollout steps/s and the share of lane time spent inside rollouts.
    fn fixed_batch(
        &mut self,
        start: &Snapshot,
        plans: &[crate::plan::spline::Plan],
        seconds: f64,
    ) -> (f64, f64) {
        let n = plans.len();
        let steps = self.agent.planner.pool().horizon_steps;
        let mut costs = vec![0.0; n];
        let busy0 = self.agent.planner.pool().busy_s();
        let t0 = Instant::now();
        let mut count = 0u64;
        while t0.elapsed().as_secs_f64() < seconds || count == 0 {
            self.agent.planner.pool_mut().evaluate(
                start,
                n,
                |c| {
                    for (c, p) in c.iter_mut().zip(plans) {
                        c.assign(p);
                    }
                },
                None,
                None,
                &mut costs,
            );
            count += (n * steps) as u64;
        }
        let el = t0.elapsed().as_secs_f64();
        let lanes = self.agent.planner.pool().workers() as f64;
        let busy = (self.agent.planner.pool().busy_s() - busy0) / (el * lanes);
        (count as f64 / el, busy)
    }

    fn new(cfg: &Config, start: &Snapshot, threads: usize) -> crate::agent::AgentResult<PoolProbe> {
        let plan = crate::mpc::hold_plan(&cfg.planner, start.time_s, &start.filter);
        let goal = crate::cell::scene::goal_for(&cfg.scene, 0);
        let cap = cfg.planner.rollouts;
        let mut agent = crate::agent::Agent::new(cfg, 0, goal, threads, cap, &plan)?;
        agent.planner.set_state(start);
        Ok(PoolProbe { agent })
    }

    /// Rollout steps/s and iterations/s over at least `seconds` and 3 iterations. With
    /// `record`, every candidate the pool evaluated is copied into it between iterations
    /// (the copying is left out of the time).
    fn rate(
        &mut self,
        seconds: f64,
        mut record: Option<&mut Vec<crate::plan::spline::Plan>>,
    ) -> (f64, f64) {
        let n = self.agent.planner.rollouts();
        let mut copying = 0.0;
        let t0 = Instant::now();
        let mut steps = 0u64;
        let mut iters = 0u64;
        while t0.elapsed().as_secs_f64() - copying < seconds || iters < 3 {
            steps += self.agent.planner.optimize().steps;
            iters += 1;
            if let Some(plans) = record.as_deref_mut() {
                let c0 = Instant::now();
                for i in 0..n {
                    plans.push(self.agent.planner.pool().with_candidate(i, |c| c.clone()));
                }
                copying += c0.elapsed().as_secs_f64();
            }
        }
        let el = t0.elapsed().as_secs_f64() - copying;
        (steps as f64 / el, iters as f64 / el)
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Rounds of interleaved measurement: this machine's speed drifts by 10–20 % within a
/// minute, so every figure is measured in short slices taken in turn, and each ratio is
/// the median of the per-round ratios.
const ROUNDS: usize = 7;

/// The state every figure starts from: scenario 0 at rest, the filter at the pads' poses.
fn start_snapshot(core: &PlantCore) -> Snapshot {
    let mut start = Snapshot::default();
    start.fill(core, 0);
    start.filter = current_targets(&core.data, &core.scene.index);
    start
}

/// Measures everything in one run, about `seconds` per figure.
pub fn measure(cfg: &Config, seconds: f64) -> crate::agent::AgentResult<PerfReport> {
    measure_rounds(&nominal_only(cfg), seconds, ROUNDS)
}

/// Throughput is measured on the nominal model: with `planner.robust` every candidate
/// would be K rollouts, and the bare-step baselines run one model.
fn nominal_only(cfg: &Config) -> Config {
    if cfg.planner.robust.variants > 0 {
        tracing::warn!("perf: planner.robust.variants ignored (throughput of the nominal model)");
    }
    let mut c = cfg.clone();
    c.planner.robust.variants = 0;
    c
}

/// [`measure`] in `rounds` interleaved rounds.
fn measure_rounds(
    cfg: &Config,
    seconds: f64,
    rounds: usize,
) -> crate::agent::AgentResult<PerfReport> {
    let core = PlantCore::new(cfg, 0)?;
    let start = start_snapshot(&core);
    let plan_scene = Scene::build(&cfg.scene, cfg.planner.dt_s)?;
    let workers = cfg.planner.effective_workers();
    let slice = (seconds / rounds as f64).max(0.2);
    let mut one = PoolProbe::new(cfg, &start, 1)?;
    let mut all = PoolProbe::new(cfg, &start, workers)?;
    // The same-states figures replay the full pool's candidates after one warm-up slice.
    all.rate(slice, None);
    let mut same = SameStates::new(&plan_scene, cfg, &start, &all)?;
    let mut scratch = Data::new(&plan_scene.model)?;
    let mut cols = Columns::default();
    let mut planning_load = StepLoad::default();
    for _ in 0..rounds.max(1) {
        let sb = same.rec.replay(&mut scratch, &start, slice);
        let sr = same.rollouts(&start, slice);
        let sp = same
            .rec
            .replay_parallel(&plan_scene, &start, workers, slice)?;
        let (sa, busy) = all.fixed_batch(&start, &same.plans, slice);
        let b = bare(&plan_scene, &start, slice)?;
        let bp = bare(&core.scene, &start, slice)?;
        let par = bare_parallel(&plan_scene, &start, workers, slice)?;
        let (w1, _) = one.rate(slice, None);
        let mut worked = Vec::new();
        let (wa, it) = all.rate(slice, Some(&mut worked));
        // Plain mj_step on exactly the work the pool just did while planning: every
        // candidate of every iteration, once, 1 thread and `workers` threads at once.
        let did = Recorded::from_plans(&plan_scene, cfg, &start, &worked)?;
        let pb = did.replay(&mut scratch, &start, 0.0);
        let pp = did.replay_parallel(&plan_scene, &start, workers, 0.0)?;
        planning_load = did.load;
        cols.push(
            &Round {
                bare: b,
                bare_plant_dt: bp,
                bare_parallel: par,
                pool_one: w1,
                pool: wa,
                replans_per_s: it,
                same_bare: sb,
                same_rollouts: sr,
                same_parallel: sp,
                same_pool: sa,
                same_busy: busy,
                planning_bare: pb,
                planning_parallel: pp,
            },
            workers as f64,
        );
    }
    let br = breakdown(&plan_scene, cfg, &start, slice)?;
    let loads = [bare_load(&plan_scene, &start)?, planning_load];
    Ok(report(cols, br, loads, cfg, workers))
}

/// What `singulate perf --export DIR` wrote.
#[derive(Debug, Clone, Serialize)]
pub struct ExportReport {
    /// Our replans per second at the configured N and horizon (the pool, every worker).
    pub ours_replans_per_s: f64,
    /// Rollouts in the exported iteration.
    pub rollouts: usize,
    /// Steps per rollout.
    pub horizon_steps: usize,
    /// Rollout lanes of our pool.
    pub workers: usize,
    /// The directory written.
    pub dir: String,
}

/// Writes one planning iteration's rollouts for a peer to replay: `scene.xml` (the
/// planning model) and `rollouts.json` (the start state and every rollout's per-step
/// controls, which the controller computed, shape `[rollouts][steps][nu]`). Also measures
/// our replan rate on the same start for about `seconds`.
pub fn export(cfg: &Config, seconds: f64, dir: &std::path::Path) -> anyhow::Result<ExportReport> {
    let cfg = &nominal_only(cfg);
    let core = PlantCore::new(cfg, 0)?;
    let start = start_snapshot(&core);
    let plan_scene = Scene::build(&cfg.scene, cfg.planner.dt_s)?;
    let workers = cfg.planner.effective_workers();
    let mut all = PoolProbe::new(cfg, &start, workers)?;
    all.rate(seconds.min(1.0), None); // warm up: the work of a planner in its stride
    let (_, ours) = all.rate(seconds, None);
    let mut worked = Vec::new();
    all.rate(0.0, Some(&mut worked));
    let n = all.agent.planner.rollouts();
    let last = &worked[worked.len() - n..];
    let rec = Recorded::from_plans(&plan_scene, cfg, &start, last)?;
    std::fs::create_dir_all(dir)?;
    let xml = crate::cell::scene::mjcf(&cfg.scene, cfg.planner.dt_s);
    std::fs::write(dir.join("scene.xml"), xml)?;
    let out = serde_json::json!({
        "rollouts": n,
        "steps": rec.steps,
        "nu": rec.nu,
        "time": start.time_s,
        "qpos": start.qpos,
        "qvel": start.qvel,
        "act": start.act,
        "ctrl": rec.ctrls,
        "ours_replans_per_s": ours,
        "workers": workers,
    });
    std::fs::write(dir.join("rollouts.json"), serde_json::to_vec(&out)?)?;
    Ok(ExportReport {
        ours_replans_per_s: ours,
        rollouts: n,
        horizon_steps: rec.steps,
        workers,
        dir: dir.display().to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The baseline is only fair if plain `mj_step` on the recorded controls visits the
    /// states the rollout visited: the same final state, bit for bit.
    #[test]
    fn replay_of_recorded_controls_visits_the_rollout_states() {
        let cfg = Config::default();
        let start = start_snapshot(&PlantCore::new(&cfg, 0).unwrap());
        let scene = Scene::build(&cfg.scene, cfg.planner.dt_s).unwrap();
        let mut probe = PoolProbe::new(&cfg, &start, 1).unwrap();
        let mut plans = Vec::new();
        probe.rate(0.0, Some(&mut plans));
        assert_eq!(
            plans.len(),
            3 * cfg.planner.rollouts,
            "3 iterations recorded"
        );
        let rec = Recorded::from_plans(&scene, &cfg, &start, &plans).unwrap();
        assert!(rec.load.nefc > 0.0 && rec.load.solver_iter >= 1.0);
        let mut pipe = pipeline(&scene, &cfg);
        let (mut a, mut b) = (
            Data::new(&scene.model).unwrap(),
            Data::new(&scene.model).unwrap(),
        );
        // The last candidate of the last iteration: noisy, after the planner moved.
        let i = plans.len() - 1;
        let cost = task_cost(&scene, &cfg);
        crate::mpc::rollout(&mut a, &mut pipe, &start, &plans[i], &cost, rec.steps).unwrap();
        rec.replay_one(&mut b, &start, i);
        // Every step replayed (replay_one stops early where a step fails).
        assert_eq!(a.time(), b.time());
        assert_eq!(a.qpos(), b.qpos());
        assert_eq!(a.qvel(), b.qvel());
        assert!(a.time() > start.time_s);
    }

    /// One round of the whole measurement: every figure finite and positive, the ratios
    /// consistent with the figures they are made of.
    #[test]
    fn one_round_reports_consistent_figures() {
        let cfg = Config::default();
        let r = measure_rounds(&cfg, 0.0, 1).unwrap();
        let v = serde_json::to_value(&r).unwrap();
        for (k, x) in v.as_object().unwrap() {
            if let Some(x) = x.as_f64() {
                assert!(x.is_finite() && x > 0.0, "{k} = {x}");
            }
        }
        assert_eq!(r.rollouts, cfg.planner.rollouts);
        assert!(r.step_load_still_arms.nefc > 0.0);
    }
}
