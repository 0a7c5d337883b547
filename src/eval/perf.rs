//! `singulate perf`: bare `mj_step` and rollout throughput measured in the same run.

use crate::cell::scene::Scene;
use crate::config::Config;
use crate::mpc::Planner;
use crate::mujoco::{Data, MjResult};
use crate::sim::controller::current_targets;
use crate::sim::{PlantCore, Snapshot};
use crate::task::singulation::Cost;
use serde::Serialize;
use std::time::Instant;

/// The contract's perf object.
#[derive(Debug, Clone, Serialize)]
pub struct PerfReport {
    /// Plain `mj_step` on the planning model (planner.dt_s), one thread, fixed controls.
    pub bare_steps_per_s: f64,
    /// Plain `mj_step` on the plant model (2 ms), one thread.
    pub bare_steps_per_s_plant_dt: f64,
    /// Rollout steps/s of a one-thread pool (controller + cost included).
    pub rollout_steps_per_s_per_worker: f64,
    /// Rollout steps/s of the full pool.
    pub rollout_steps_per_s_pool: f64,
    /// Pool rollout throughput / (bare × workers).
    pub pool_efficiency: f64,
    /// Plain `mj_step` on the planning model in `workers` threads at once, total steps/s:
    /// what the machine's cores give together (shared caches, clocks, the hypervisor).
    pub bare_steps_per_s_parallel: f64,
    /// bare_steps_per_s_parallel / (bare × workers): the machine's own scaling.
    pub machine_scaling: f64,
    /// Pool rollout throughput / bare_steps_per_s_parallel: the pool's overhead alone.
    pub pool_vs_parallel_bare: f64,
    /// Where one rollout step's time goes (µs), one thread, the hold plan from the start.
    pub step_breakdown_us: StepBreakdown,
    /// Plain `mj_step` replaying the planner's own candidates (their recorded controls, from
    /// the same start state), 1 thread: bare physics on exactly the states rollouts visit.
    pub bare_steps_per_s_same_states: f64,
    /// Rollouts of the same candidates (controller + cost), 1 thread.
    pub rollout_steps_per_s_same_states: f64,
    /// rollout_steps_per_s_same_states / bare_steps_per_s_same_states: our overhead alone.
    pub rollout_vs_bare_same_states: f64,
    /// The same-states replay in `workers` threads at once, total steps/s.
    pub bare_steps_per_s_same_states_parallel: f64,
    /// bare_steps_per_s_same_states_parallel / (bare_steps_per_s_same_states × workers):
    /// the machine's scaling on contact-rich states.
    pub machine_scaling_same_states: f64,
    /// The full pool evaluating the same candidates as one fixed batch, over and over.
    pub pool_steps_per_s_same_states: f64,
    /// pool_steps_per_s_same_states / bare_steps_per_s_same_states_parallel: the pool
    /// against the same physics in as many threads.
    pub pool_vs_parallel_bare_same_states: f64,
    /// pool_steps_per_s_same_states / (bare_steps_per_s_same_states × workers): the
    /// issue's ratio, with the baseline and the pool on the same states.
    pub pool_efficiency_fixed_batch: f64,
    /// Share of the fixed-batch wall time × lanes spent inside rollouts (the rest is
    /// waiting: the batch's tail, wake-ups, the serial part).
    pub pool_busy_fixed_batch: f64,
    /// Plain `mj_step` replaying exactly the work the full pool did while planning in the
    /// same round (every candidate of every iteration, from their recorded controls),
    /// 1 thread: the baseline on the states planning visits (contacts with the boxes
    /// included), which the still arms of `bare_steps_per_s` do not.
    pub bare_steps_per_s_planning_states: f64,
    /// The same replay in `workers` threads at once, total steps/s.
    pub bare_steps_per_s_planning_states_parallel: f64,
    /// bare_steps_per_s_planning_states_parallel / (bare_steps_per_s_planning_states ×
    /// workers): the machine's scaling on that work.
    pub machine_scaling_planning_states: f64,
    /// rollout_steps_per_s_pool / (bare_steps_per_s_planning_states × workers): the issue's
    /// ratio with the pool and its baseline on the same work.
    pub pool_efficiency_planning_states: f64,
    /// rollout_steps_per_s_pool / bare_steps_per_s_planning_states_parallel.
    pub pool_vs_parallel_bare_planning_states: f64,
    /// MuJoCo's work per step on the still arms of `bare_steps_per_s`.
    pub step_load_still_arms: StepLoad,
    /// MuJoCo's work per step on the planning work of the last round.
    pub step_load_planning_states: StepLoad,
    /// Worker threads of the pool.
    pub workers: usize,
    /// Rollouts per iteration.
    pub rollouts: usize,
    /// Steps per rollout.
    pub horizon_steps: usize,
    /// Planner iterations per second at the configured N and horizon.
    pub replans_per_s: f64,
    /// `timing.steps_per_s` that models this host: the pool's planning steps/s per worker
    /// (`--set timing.steps_per_s=… --set timing.modeled_workers=…` to model it on purpose).
    pub calibrated_steps_per_s: f64,
    /// `timing.modeled_workers` that models this host (its rollout lanes).
    pub calibrated_modeled_workers: usize,
    /// Cores of this host.
    pub host_cores: usize,
}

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

/// The report's figures: each column's median over the rounds (a ratio is the median of the
/// rounds' ratios, not the ratio of the medians).
fn report(
    cols: Columns,
    br: StepBreakdown,
    [still_load, planning_load]: [StepLoad; 2],
    cfg: &Config,
    workers: usize,
) -> PerfReport {
    let [b, bp, par, w1, wa, it, eff, scal, vs_par] = cols.general.map(|mut c| median(&mut c));
    let [same_bare, same_roll, same_par, same_ratio, same_scal, same_pool, same_pool_par, same_pool_eff, busy] =
        cols.same.map(|mut c| median(&mut c));
    let [plan_bare, plan_par, plan_eff, plan_vs_par, plan_scal] =
        cols.planning.map(|mut c| median(&mut c));
    PerfReport {
        bare_steps_per_s: b,
        bare_steps_per_s_plant_dt: bp,
        rollout_steps_per_s_per_worker: w1,
        rollout_steps_per_s_pool: wa,
        pool_efficiency: eff,
        bare_steps_per_s_parallel: par,
        machine_scaling: scal,
        pool_vs_parallel_bare: vs_par,
        step_breakdown_us: br,
        bare_steps_per_s_same_states: same_bare,
        rollout_steps_per_s_same_states: same_roll,
        rollout_vs_bare_same_states: same_ratio,
        bare_steps_per_s_same_states_parallel: same_par,
        machine_scaling_same_states: same_scal,
        pool_steps_per_s_same_states: same_pool,
        pool_vs_parallel_bare_same_states: same_pool_par,
        pool_efficiency_fixed_batch: same_pool_eff,
        pool_busy_fixed_batch: busy,
        bare_steps_per_s_planning_states: plan_bare,
        bare_steps_per_s_planning_states_parallel: plan_par,
        machine_scaling_planning_states: plan_scal,
        pool_efficiency_planning_states: plan_eff,
        pool_vs_parallel_bare_planning_states: plan_vs_par,
        step_load_still_arms: still_load,
        step_load_planning_states: planning_load,
        workers,
        rollouts: cfg.planner.rollouts,
        horizon_steps: cfg.planner.horizon_steps(),
        replans_per_s: it,
        calibrated_steps_per_s: wa / workers as f64,
        calibrated_modeled_workers: workers,
        host_cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
    }
}

/// What one round measured, each in steps (or replans) per second of wall time; `same_busy`
/// is the fixed batch's busy fraction.
struct Round {
    bare: f64,
    bare_plant_dt: f64,
    bare_parallel: f64,
    pool_one: f64,
    pool: f64,
    replans_per_s: f64,
    same_bare: f64,
    same_rollouts: f64,
    same_parallel: f64,
    same_pool: f64,
    same_busy: f64,
    planning_bare: f64,
    planning_parallel: f64,
}

/// Every round's figures, for medians over the rounds.
#[derive(Default)]
struct Columns {
    general: [Vec<f64>; 9],
    same: [Vec<f64>; 9],
    planning: [Vec<f64>; 5],
}

impl Columns {
    /// One round's figures and the ratios made of them, with `w` workers.
    fn push(&mut self, r: &Round, w: f64) {
        let general = [
            r.bare,
            r.bare_plant_dt,
            r.bare_parallel,
            r.pool_one,
            r.pool,
            r.replans_per_s,
            r.pool / (r.bare * w),
            r.bare_parallel / (r.bare * w),
            r.pool / r.bare_parallel,
        ];
        let same = [
            r.same_bare,
            r.same_rollouts,
            r.same_parallel,
            r.same_rollouts / r.same_bare,
            r.same_parallel / (r.same_bare * w),
            r.same_pool,
            r.same_pool / r.same_parallel,
            r.same_pool / (r.same_bare * w),
            r.same_busy,
        ];
        let (pb, pp) = (r.planning_bare, r.planning_parallel);
        let planning = [pb, pp, r.pool / (pb * w), r.pool / pp, pp / (pb * w)];
        for (c, v) in self.general.iter_mut().zip(general) {
            c.push(v);
        }
        for (c, v) in self.same.iter_mut().zip(same) {
            c.push(v);
        }
        for (c, v) in self.planning.iter_mut().zip(planning) {
            c.push(v);
        }
    }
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

    fn round(bare: f64, pool: f64) -> Round {
        Round {
            bare,
            bare_plant_dt: 5000.0,
            bare_parallel: 17000.0,
            pool_one: 7000.0,
            pool,
            replans_per_s: 20.0,
            same_bare: 9000.0,
            same_rollouts: 8100.0,
            same_parallel: 14400.0,
            same_pool: 12600.0,
            same_busy: 0.6,
            planning_bare: 12000.0,
            planning_parallel: 22800.0,
        }
    }

    /// The ratios on hand-picked figures, worked out by hand, with two workers.
    #[test]
    fn the_ratios_are_the_documented_ones_on_known_figures() {
        let mut cols = Columns::default();
        cols.push(&round(10000.0, 15000.0), 2.0);
        let r = report(
            cols,
            StepBreakdown::default(),
            Default::default(),
            &Config::default(),
            2,
        );
        let near = |a: f64, b: f64, what: &str| assert!((a - b).abs() < 1e-12, "{what}: {a} ≠ {b}");
        near(r.bare_steps_per_s, 10000.0, "bare");
        near(
            r.bare_steps_per_s_plant_dt,
            5000.0,
            "bare at the plant's dt",
        );
        near(r.rollout_steps_per_s_per_worker, 7000.0, "one worker");
        near(r.rollout_steps_per_s_pool, 15000.0, "pool");
        near(r.replans_per_s, 20.0, "replans");
        near(r.pool_efficiency, 0.75, "15000 / (10000 × 2)");
        near(r.machine_scaling, 0.85, "17000 / (10000 × 2)");
        near(r.pool_vs_parallel_bare, 15.0 / 17.0, "15000 / 17000");
        near(r.rollout_vs_bare_same_states, 0.9, "8100 / 9000");
        near(r.machine_scaling_same_states, 0.8, "14400 / (9000 × 2)");
        near(r.pool_vs_parallel_bare_same_states, 0.875, "12600 / 14400");
        near(r.pool_efficiency_fixed_batch, 0.7, "12600 / (9000 × 2)");
        near(r.pool_busy_fixed_batch, 0.6, "busy");
        near(
            r.pool_efficiency_planning_states,
            0.625,
            "15000 / (12000 × 2)",
        );
        near(
            r.machine_scaling_planning_states,
            0.95,
            "22800 / (12000 × 2)",
        );
        near(
            r.pool_vs_parallel_bare_planning_states,
            15.0 / 22.8,
            "15000 / 22800",
        );
        near(r.calibrated_steps_per_s, 7500.0, "15000 / 2 workers");
    }

    /// Over rounds, a ratio is the median of the rounds' ratios: efficiencies 0.75, 0.4
    /// and 0.9 give 0.75, where the medians' ratio would be 14400 / (10000 × 2) = 0.72.
    #[test]
    fn a_ratio_over_rounds_is_the_median_of_the_rounds_ratios() {
        let mut cols = Columns::default();
        for (bare, pool) in [(10000.0, 15000.0), (12000.0, 9600.0), (8000.0, 14400.0)] {
            cols.push(&round(bare, pool), 2.0);
        }
        let r = report(
            cols,
            StepBreakdown::default(),
            Default::default(),
            &Config::default(),
            2,
        );
        assert!(
            (r.pool_efficiency - 0.75).abs() < 1e-12,
            "{}",
            r.pool_efficiency
        );
        assert!((r.rollout_steps_per_s_pool - 14400.0).abs() < 1e-9);
        assert!((r.bare_steps_per_s - 10000.0).abs() < 1e-9);
    }
}
