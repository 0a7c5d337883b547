//! Sampling-based MPC over spline plans: Predictive Sampling, MPPI (fixed temperature or
//! the evolutionary temperature rule), and CEM with a diagonal refit on elites, all sharing
//! one sampler (a mixture of two Gaussians) and one parallel rollout pool.

use crate::config::{Config, PlannerConfig, PlannerKind};
use crate::controller::Pipeline;
use crate::cost::Cost;
use crate::mujoco::Data;
use crate::plant::Snapshot;
use crate::pose::{KNOT_DIM, POSE_DIM};
use crate::rng::Rng;
use crate::scene::Scene;
use crate::spline::Plan;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, RwLock};

/// Most task proposals per iteration.
pub const MAX_PROPOSALS: usize = 4;

/// Share of the differential (squeeze) noise in carry mode, see [`SamplingPlanner::set_coupled`].
pub const COUPLED_DIFFERENTIAL: f64 = 0.35;

/// Cost given to a rollout whose simulation diverged (large but finite).
pub const DIVERGED_COST: f64 = 1e6;

/// Workspace bounds of pad positions `[min, max]` per axis (m) and of rotation vector
/// components (rad): knots are clamped to them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Position lower bounds.
    pub lo: [f64; 3],
    /// Position upper bounds.
    pub hi: [f64; 3],
    /// Rotation-vector component bound.
    pub rot: f64,
}

impl Bounds {
    /// Bounds around the pallet from the scene config.
    pub fn for_scene(s: &crate::config::SceneConfig) -> Bounds {
        let c = s.pallet_pos_m;
        Bounds {
            lo: [c[0] - 0.45, c[1] - 0.6, c[2] + 0.02],
            hi: [c[0] + 0.45, c[1] + 0.6, c[2] + 0.9],
            rot: std::f64::consts::PI,
        }
    }
    /// Clamps one knot (12 values) in place.
    pub fn clamp(&self, knot: &mut [f64]) {
        for a in 0..2 {
            for i in 0..3 {
                let v = &mut knot[a * POSE_DIM + i];
                *v = v.clamp(self.lo[i], self.hi[i]);
                let r = &mut knot[a * POSE_DIM + 3 + i];
                *r = r.clamp(-self.rot, self.rot);
            }
        }
    }
}

/// What one optimization iteration did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct IterationReport {
    /// Cost of the nominal (candidate 0).
    pub nominal_cost: f64,
    /// Lowest cost among candidates.
    pub best_cost: f64,
    /// MPPI: η = Σ exp(−(Sᵢ − S_min)/λ) before normalization.
    pub eta: f64,
    /// MPPI temperature after the update.
    pub lambda: f64,
    /// Rollouts that diverged.
    pub diverged: usize,
    /// Rollout physics steps.
    pub steps: u64,
}

/// The planner interface: build (constructor), reset, set state, optimize, current plan.
pub trait Planner {
    /// Starts over from `plan` (e.g. hold the current pose).
    fn reset(&mut self, plan: &Plan);
    /// Sets the state the next iteration plans from.
    fn set_state(&mut self, state: &Snapshot);
    /// One optimization iteration (sample, roll out, update).
    fn optimize(&mut self) -> IterationReport;
    /// The current best plan.
    fn plan(&self) -> &Plan;
}

/// Something a rollout can be scored with: the rollout's cost model.
pub trait RolloutCost: Send + Sync {
    /// Cost of the state in `data` (after a step).
    fn eval(&self, data: &Data) -> f64;
    /// Weight of the final step.
    fn terminal_scale(&self) -> f64;
}

impl RolloutCost for Cost {
    fn eval(&self, data: &Data) -> f64 {
        Cost::eval(self, data)
    }
    fn terminal_scale(&self) -> f64 {
        Cost::terminal_scale(self)
    }
}

struct Job {
    state: Snapshot,
    candidates: Vec<Plan>,
    cost: Arc<dyn RolloutCost>,
    pipeline: Option<crate::config::ControllerConfig>,
}

struct Shared {
    job: RwLock<Job>,
    next: AtomicUsize,
    costs: Vec<AtomicU64>,
    diverged: AtomicUsize,
    panics: AtomicUsize,
    inject_panic: std::sync::atomic::AtomicBool,
    n: AtomicUsize,
    steps: usize,
    /// Time spent inside rollouts, summed over lanes (ns).
    busy_ns: AtomicU64,
}

struct Worker {
    handle: Option<std::thread::JoinHandle<()>>,
    go: crossbeam_channel::Sender<bool>,
}

/// One rollout lane: its own `mjData` and controller pipeline.
struct Lane {
    data: Data,
    pipe: Pipeline,
    dt: f64,
}

impl Lane {
    /// Takes candidates from the shared counter until the batch is exhausted.
    fn serve(&mut self, sh: &Shared) {
        let job = sh.job.read().unwrap_or_else(|e| e.into_inner());
        if let Some(c) = &job.pipeline {
            self.pipe.set_config(c, self.dt);
        }
        let n = sh.n.load(Ordering::Acquire);
        loop {
            let i = sh.next.fetch_add(1, Ordering::AcqRel);
            if i >= n {
                break;
            }
            // A panicking rollout must not take the pool down: catch it, score the
            // candidate as diverged, count it, keep serving.
            let inject = sh.inject_panic.swap(false, Ordering::AcqRel);
            let t0 = std::time::Instant::now();
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                if inject {
                    panic!("injected rollout-worker panic (fault.panic_worker)");
                }
                rollout(
                    &mut self.data,
                    &mut self.pipe,
                    &job.state,
                    &job.candidates[i],
                    &*job.cost,
                    sh.steps,
                )
            }));
            let c = match r {
                Ok(c) => c,
                Err(_) => {
                    sh.panics.fetch_add(1, Ordering::Relaxed);
                    self.data.reset();
                    None
                }
            };
            let c = match c {
                Some(c) if c.is_finite() => c,
                _ => {
                    sh.diverged.fetch_add(1, Ordering::Relaxed);
                    DIVERGED_COST
                }
            };
            sh.busy_ns
                .fetch_add(t0.elapsed().as_nanos() as u64, Ordering::Relaxed);
            sh.costs[i].store(c.to_bits(), Ordering::Release);
        }
    }
}

/// A rollout pool of `workers` lanes: the calling thread is lane 0 (it rolls out its share
/// instead of waiting), lanes 1.. are persistent OS threads. Each lane owns its own
/// `mjData`; the model is shared read-only.
pub struct RolloutPool {
    shared: Arc<Shared>,
    own: Lane,
    workers: Vec<Worker>,
    done_rx: crossbeam_channel::Receiver<()>,
    /// Rollout steps per candidate.
    pub horizon_steps: usize,
    /// Rollout timestep (s).
    pub dt_s: f64,
}

impl RolloutPool {
    /// Starts a pool of `workers` lanes (`workers − 1` threads) for up to
    /// `max_candidates` candidates.
    pub fn new(
        scene: &Scene,
        cfg: &Config,
        workers: usize,
        max_candidates: usize,
        cost: Arc<dyn RolloutCost>,
    ) -> crate::mujoco::MjResult<RolloutPool> {
        let pc = &cfg.planner;
        let steps = pc.horizon_steps();
        let d0 = Data::new(&scene.model)?;
        let template = Snapshot {
            qpos: d0.qpos().to_vec(),
            qvel: d0.qvel().to_vec(),
            act: d0.act().to_vec(),
            qacc_warmstart: d0.qacc_warmstart().to_vec(),
            ..Default::default()
        };
        let plan = pc.hold_plan(0.0, &[0.0; KNOT_DIM]);
        let shared = Arc::new(Shared {
            job: RwLock::new(Job {
                state: template,
                candidates: vec![plan; max_candidates],
                cost,
                pipeline: None,
            }),
            next: AtomicUsize::new(0),
            costs: (0..max_candidates).map(|_| AtomicU64::new(0)).collect(),
            diverged: AtomicUsize::new(0),
            panics: AtomicUsize::new(0),
            inject_panic: std::sync::atomic::AtomicBool::new(false),
            n: AtomicUsize::new(0),
            steps,
            busy_ns: AtomicU64::new(0),
        });
        let lane = || -> crate::mujoco::MjResult<Lane> {
            Ok(Lane {
                data: Data::new(&scene.model)?,
                pipe: Pipeline::new(
                    &cfg.controller,
                    scene.index.clone(),
                    scene.model.nv(),
                    pc.dt_s,
                ),
                dt: pc.dt_s,
            })
        };
        let own = lane()?;
        let nice = pc.nice;
        let (done_tx, done_rx) = crossbeam_channel::unbounded();
        let mut ws = Vec::new();
        for w in 1..workers.max(1) {
            let (go_tx, go_rx) = crossbeam_channel::bounded::<bool>(1);
            let mut l = lane()?;
            let sh = shared.clone();
            let done = done_tx.clone();
            let handle = std::thread::Builder::new()
                .name(format!("rollout-{w}"))
                .spawn(move || {
                    set_thread_nice(nice);
                    while let Ok(true) = go_rx.recv() {
                        l.serve(&sh);
                        let _ = done.send(());
                    }
                })
                .map_err(|e| {
                    crate::mujoco::MjError::Runtime(format!("spawn rollout worker: {e}"))
                })?;
            ws.push(Worker {
                handle: Some(handle),
                go: go_tx,
            });
        }
        Ok(RolloutPool {
            shared,
            own,
            workers: ws,
            done_rx,
            horizon_steps: steps,
            dt_s: pc.dt_s,
        })
    }

    /// Rollouts that panicked (caught; the worker went on) since the pool started.
    pub fn panics(&self) -> usize {
        self.shared.panics.load(Ordering::Relaxed)
    }

    /// Fault injection: the next rollout panics (tests of the panic handling).
    pub fn inject_panic(&self) {
        self.shared.inject_panic.store(true, Ordering::Release);
    }

    /// Time spent inside rollouts since the pool started, summed over lanes (s): against
    /// wall time × lanes it gives the share of time the lanes were busy.
    pub fn busy_s(&self) -> f64 {
        self.shared.busy_ns.load(Ordering::Relaxed) as f64 * 1e-9
    }

    /// Number of lanes (the calling thread and the worker threads).
    pub fn workers(&self) -> usize {
        self.workers.len() + 1
    }

    /// Maximum candidates per batch.
    pub fn capacity(&self) -> usize {
        self.shared.costs.len()
    }

    /// Rolls out `n` candidates prepared by `fill` from `state`; costs into `costs`.
    /// The calling thread rolls out its share. Returns the number of diverged rollouts.
    pub fn evaluate(
        &mut self,
        state: &Snapshot,
        n: usize,
        fill: impl FnOnce(&mut [Plan]),
        cost: Option<Arc<dyn RolloutCost>>,
        controller: Option<&crate::config::ControllerConfig>,
        costs: &mut [f64],
    ) -> usize {
        assert!(n <= self.capacity());
        {
            let mut job = self.shared.job.write().unwrap_or_else(|e| e.into_inner());
            job.state.assign(state);
            fill(&mut job.candidates[..n]);
            if let Some(c) = cost {
                job.cost = c;
            }
            job.pipeline = controller.cloned();
        }
        self.shared.next.store(0, Ordering::Release);
        self.shared.n.store(n, Ordering::Release);
        self.shared.diverged.store(0, Ordering::Release);
        for w in &self.workers {
            let _ = w.go.send(true);
        }
        self.own.serve(&self.shared);
        for _ in 0..self.workers.len() {
            let _ = self.done_rx.recv();
        }
        for (i, c) in costs.iter_mut().enumerate().take(n) {
            *c = f64::from_bits(self.shared.costs[i].load(Ordering::Acquire));
        }
        self.shared.diverged.load(Ordering::Acquire)
    }

    /// Reads candidate `i` of the last batch.
    pub fn with_candidate<R>(&self, i: usize, f: impl FnOnce(&Plan) -> R) -> R {
        let job = self.shared.job.read().unwrap_or_else(|e| e.into_inner());
        f(&job.candidates[i])
    }
}

impl Drop for RolloutPool {
    fn drop(&mut self) {
        for w in &self.workers {
            let _ = w.go.send(false);
        }
        for w in &mut self.workers {
            if let Some(h) = w.handle.take() {
                let _ = h.join();
            }
        }
    }
}

/// The calling thread's kernel id (priorities are per thread on Linux).
#[cfg(target_os = "linux")]
fn current_tid() -> libc::id_t {
    // SAFETY: gettid takes no arguments and cannot fail.
    unsafe { libc::syscall(libc::SYS_gettid) as libc::id_t }
}

/// Lowers the calling thread's priority to niceness `nice` (Linux: per thread). Raising
/// niceness needs no privileges; a failure is logged, never fatal.
pub fn set_thread_nice(nice: i32) {
    if nice == 0 {
        return;
    }
    #[cfg(target_os = "linux")]
    {
        // SAFETY: setpriority takes plain integers and touches no memory of ours.
        let r = unsafe { libc::setpriority(libc::PRIO_PROCESS, current_tid(), nice) };
        if r != 0 {
            tracing::warn!(
                "planner.nice = {nice}: setpriority failed ({}); rollouts keep nice 0",
                std::io::Error::last_os_error()
            );
        }
    }
}

/// One rollout: set the state, play `plan` through the controller pipeline for `steps`
/// steps, accumulate the cost. `None` if the simulation diverged.
pub fn rollout(
    data: &mut Data,
    pipe: &mut Pipeline,
    state: &Snapshot,
    plan: &Plan,
    cost: &dyn RolloutCost,
    steps: usize,
) -> Option<f64> {
    state.write_to(data);
    data.ctrl_mut().fill(0.0);
    pipe.set_scenario(state.scenario);
    pipe.sync_filter_state(&state.filter);
    let mut total = 0.0;
    for k in 0..steps {
        pipe.step(data, plan).ok()?;
        let c = cost.eval(data);
        total += if k + 1 == steps {
            c * cost.terminal_scale()
        } else {
            c
        };
    }
    Some(total)
}

/// The shared sampling planner; [`PlannerKind`] selects the update rule.
pub struct SamplingPlanner {
    cfg: PlannerConfig,
    pool: RolloutPool,
    bounds: Bounds,
    nominal: Plan,
    shifted: Plan,
    state: Snapshot,
    noise: Vec<f64>,
    wide: Vec<bool>,
    costs: Vec<f64>,
    weights: Vec<f64>,
    order: Vec<usize>,
    /// CEM: current narrow std per knot coordinate, shape `[knots * KNOT_DIM]`.
    sigma1: Vec<f64>,
    /// MPPI temperature λ.
    pub lambda: f64,
    iteration: u64,
    proposals: Vec<[f64; KNOT_DIM]>,
    coupled: bool,
    holding: bool,
    cost: Option<Arc<dyn RolloutCost>>,
    controller: Option<crate::config::ControllerConfig>,
}

impl SamplingPlanner {
    /// Builds a planner over `pool` with config `cfg`.
    pub fn new(
        cfg: &PlannerConfig,
        pool: RolloutPool,
        bounds: Bounds,
        start: &Plan,
    ) -> SamplingPlanner {
        let n = cfg.rollouts.min(pool.capacity());
        let dim = start.knots() * KNOT_DIM;
        let mut p = SamplingPlanner {
            cfg: cfg.clone(),
            pool,
            bounds,
            nominal: start.clone(),
            shifted: start.clone(),
            state: Snapshot::default(),
            noise: vec![0.0; n * dim],
            wide: vec![false; n],
            costs: vec![0.0; n],
            weights: vec![0.0; n],
            order: (0..n).collect(),
            sigma1: vec![0.0; dim],
            lambda: cfg.lambda_init,
            iteration: 0,
            proposals: Vec::with_capacity(MAX_PROPOSALS),
            coupled: false,
            holding: false,
            cost: None,
            controller: None,
        };
        p.reset_sigma();
        p
    }

    fn reset_sigma(&mut self) {
        for (i, s) in self.sigma1.iter_mut().enumerate() {
            *s = coord_sigma(&self.cfg, i % KNOT_DIM, false);
        }
    }

    /// Replaces the planner settings (live tuning); sizes beyond the pool are clamped.
    pub fn set_config(&mut self, cfg: &PlannerConfig) {
        let n = cfg.rollouts.min(self.pool.capacity());
        let dim = self.nominal.knots() * KNOT_DIM;
        self.noise.resize(n * dim, 0.0);
        self.wide.resize(n, false);
        self.costs.resize(n, 0.0);
        self.weights.resize(n, 0.0);
        self.order = (0..n).collect();
        let kind_changed = cfg.kind != self.cfg.kind;
        self.cfg = cfg.clone();
        self.lambda = self.lambda.clamp(cfg.lambda_min, cfg.lambda_max);
        if kind_changed {
            self.reset_sigma();
            self.lambda = cfg.lambda_init;
        }
    }

    /// Task proposals for the next iteration: candidates 1..=k become plans that go from
    /// the nominal's first knot straight to each proposal (no noise). They are scored like
    /// every other candidate; at most [`MAX_PROPOSALS`] and never more than N − 2.
    pub fn set_proposals(&mut self, proposals: &[[f64; KNOT_DIM]]) {
        self.proposals.clear();
        let k = proposals
            .len()
            .min(MAX_PROPOSALS)
            .min(self.costs.len().saturating_sub(2));
        self.proposals.extend_from_slice(&proposals[..k]);
    }

    /// Carry mode (`planner.couple_carry`): candidates move both pads by the same
    /// position noise. The task sets it while the box is held between the pads.
    pub fn set_coupled(&mut self, on: bool) {
        self.coupled = on;
    }

    /// Hold mode (`planner.hold_sigma_scale`): every noise std is scaled down while the
    /// task holds the box at the goal.
    pub fn set_holding(&mut self, on: bool) {
        self.holding = on;
    }

    /// Uses `cost` for the following rollouts (a new goal or new weights).
    pub fn set_cost(&mut self, cost: Arc<dyn RolloutCost>) {
        self.cost = Some(cost);
    }

    /// Uses new controller gains in the rollouts.
    pub fn set_controller(&mut self, c: &crate::config::ControllerConfig) {
        self.controller = Some(c.clone());
    }

    /// The settings in force.
    pub fn config(&self) -> &PlannerConfig {
        &self.cfg
    }

    /// Number of rollouts per iteration.
    pub fn rollouts(&self) -> usize {
        self.costs.len()
    }

    /// The rollout pool.
    pub fn pool(&self) -> &RolloutPool {
        &self.pool
    }

    /// The rollout pool, mutable (benchmarks evaluate fixed batches on it).
    pub fn pool_mut(&mut self) -> &mut RolloutPool {
        &mut self.pool
    }

    /// The CEM narrow-noise std per knot coordinate.
    pub fn sigma1(&self) -> &[f64] {
        &self.sigma1
    }

    /// Which candidates of the last iteration used the wide Gaussian.
    pub fn wide_mask(&self) -> &[bool] {
        &self.wide
    }

    /// The normalized weights of the last iteration.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Costs of the last iteration's candidates.
    pub fn costs(&self) -> &[f64] {
        &self.costs
    }

    fn sample_noise(&mut self) {
        let n = self.costs.len();
        let dim = self.nominal.knots() * KNOT_DIM;
        let mut rng = Rng::new(self.cfg.seed, self.iteration);
        let scale = if self.holding {
            self.cfg.hold_sigma_scale
        } else {
            1.0
        };
        for i in 0..n {
            let wide = i > 0 && rng.uniform() < self.cfg.p_explore;
            self.wide[i] = wide;
            // With `alternate_arms`, candidate i perturbs only arm i % 2, so each sample's
            // cost difference is credited to one arm (better credit assignment).
            let coupled = self.coupled && self.cfg.couple_carry;
            let arm_only = (self.cfg.alternate_arms && !coupled).then_some(i % 2);
            for c in 0..dim {
                let z = rng.normal();
                let s = if wide {
                    coord_sigma(&self.cfg, c % KNOT_DIM, true)
                } else {
                    self.sigma1[c]
                };
                let arm = (c % KNOT_DIM) / POSE_DIM;
                let on = i != 0 && arm_only.is_none_or(|a| a == arm);
                self.noise[i * dim + c] = if on { z * s * scale } else { 0.0 };
            }
            if coupled {
                // Both pads translate mostly together (the box is held between them): the
                // left pad's draw becomes a common move c and the right pad's a differential
                // d; left = c + k d, right = c − k d (rotations stay independent).
                for kn in 0..dim / KNOT_DIM {
                    let at = i * dim + kn * KNOT_DIM;
                    for j in 0..3 {
                        let (c, d) = (self.noise[at + j], self.noise[at + POSE_DIM + j]);
                        self.noise[at + j] = c + COUPLED_DIFFERENTIAL * d;
                        self.noise[at + POSE_DIM + j] = c - COUPLED_DIFFERENTIAL * d;
                    }
                }
            }
        }
    }
}

/// The configured std of knot coordinate `j` (0..12): position or rotation, narrow or wide.
pub fn coord_sigma(cfg: &PlannerConfig, j: usize, wide: bool) -> f64 {
    let within = j % POSE_DIM;
    let base = match (within < 3, wide) {
        (true, false) => cfg.sigma1,
        (true, true) => cfg.sigma2,
        (false, false) => cfg.sigma1_rot,
        (false, true) => cfg.sigma2_rot,
    };
    if within == 0 {
        base * cfg.sigma_x_scale
    } else {
        base
    }
}

/// MPPI weights `wᵢ ∝ exp(−(Sᵢ − S_min)/λ)`, normalized; returns η (the sum before
/// normalization).
pub fn mppi_weights(costs: &[f64], lambda: f64, weights: &mut [f64]) -> f64 {
    let smin = costs.iter().cloned().fold(f64::INFINITY, f64::min);
    let mut eta = 0.0;
    for (w, c) in weights.iter_mut().zip(costs) {
        *w = (-(c - smin) / lambda).exp();
        eta += *w;
    }
    for w in weights.iter_mut() {
        *w /= eta;
    }
    eta
}

/// The evolutionary temperature rule: η above the band → λ·decrease, below → λ·increase,
/// inside → unchanged; then clamped to [λ_min, λ_max].
pub fn adapt_temperature(cfg: &PlannerConfig, lambda: f64, eta: f64) -> f64 {
    let l = if eta > cfg.eta_max {
        lambda * cfg.lambda_decrease
    } else if eta < cfg.eta_min {
        lambda * cfg.lambda_increase
    } else {
        lambda
    };
    l.clamp(cfg.lambda_min, cfg.lambda_max)
}

impl Planner for SamplingPlanner {
    fn reset(&mut self, plan: &Plan) {
        self.nominal.assign(plan);
        self.shifted.assign(plan);
        self.lambda = self.cfg.lambda_init;
        self.reset_sigma();
    }

    fn set_state(&mut self, state: &Snapshot) {
        self.state.assign(state);
    }

    fn optimize(&mut self) -> IterationReport {
        let n = self.costs.len();
        let knots = self.nominal.knots();
        let dim = knots * KNOT_DIM;
        // Warm start: the previous plan shifted to the current time.
        self.nominal
            .shifted_into(self.state.time_s, &mut self.shifted);
        self.sample_noise();
        let (noise, bounds, base, props) =
            (&self.noise, self.bounds, &self.shifted, &self.proposals);
        let diverged = self.pool.evaluate(
            &self.state,
            n,
            |cands| {
                for (i, c) in cands.iter_mut().enumerate() {
                    c.assign(base);
                    if i >= 1 && i <= props.len() {
                        for k in 1..knots {
                            let kv = c.knot_mut(k);
                            kv.copy_from_slice(&props[i - 1]);
                            bounds.clamp(kv);
                        }
                        continue;
                    }
                    for k in 0..knots {
                        let kv = c.knot_mut(k);
                        for j in 0..KNOT_DIM {
                            kv[j] += noise[i * dim + k * KNOT_DIM + j];
                        }
                        bounds.clamp(kv);
                    }
                }
            },
            self.cost.take(),
            self.controller.take().as_ref(),
            &mut self.costs,
        );
        let best = (0..n)
            .min_by(|&a, &b| self.costs[a].total_cmp(&self.costs[b]))
            .unwrap_or(0);
        let mut report = IterationReport {
            nominal_cost: self.costs[0],
            best_cost: self.costs[best],
            eta: 0.0,
            lambda: self.lambda,
            diverged,
            steps: (n * self.pool.horizon_steps) as u64,
        };
        self.weights.fill(0.0);
        match self.cfg.kind {
            PlannerKind::Ps => {
                self.weights[best] = 1.0;
            }
            PlannerKind::Mppi | PlannerKind::MppiFixed => {
                let eta = mppi_weights(&self.costs, self.lambda, &mut self.weights);
                report.eta = eta;
                if self.cfg.kind == PlannerKind::Mppi {
                    self.lambda = adapt_temperature(&self.cfg, self.lambda, eta);
                }
                report.lambda = self.lambda;
            }
            PlannerKind::Cem => {
                let costs = &self.costs;
                self.order.sort_by(|&a, &b| costs[a].total_cmp(&costs[b]));
                let ne = ((self.cfg.elite_frac * n as f64).round() as usize).clamp(2, n);
                for &i in &self.order[..ne] {
                    self.weights[i] = 1.0 / ne as f64;
                }
            }
        }
        // New nominal = Σ wᵢ Uᵢ (candidates are base + noise, clamped).
        let w = &self.weights;
        let out = &mut self.nominal;
        out.assign(&self.shifted);
        out.values.fill(0.0);
        for i in 0..n {
            if w[i] == 0.0 {
                continue;
            }
            self.pool.with_candidate(i, |c| {
                for (o, v) in out.values.iter_mut().zip(&c.values) {
                    *o += w[i] * v;
                }
            });
        }
        if self.cfg.kind == PlannerKind::Cem {
            // Diagonal refit of Σ1 on the elites, floored at sigma_min.
            let ne = w.iter().filter(|x| **x > 0.0).count() as f64;
            for c in 0..dim {
                let mean = out.values[c];
                let mut var = 0.0;
                for i in 0..n {
                    if w[i] > 0.0 {
                        let v = self.pool.with_candidate(i, |p| p.values[c]);
                        var += (v - mean).powi(2);
                    }
                }
                self.sigma1[c] = (var / ne).sqrt().max(self.cfg.sigma_min);
            }
        }
        if self.cfg.kind == PlannerKind::Ps || !out.is_valid() {
            let b = if out.is_valid() { best } else { 0 };
            self.pool.with_candidate(b, |c| out.assign(c));
        }
        self.iteration += 1;
        self.proposals.clear();
        report
    }

    fn plan(&self) -> &Plan {
        &self.nominal
    }
}

/// A lock for sharing a planner across threads (the agent uses it from one thread).
pub type SharedPlanner = Arc<Mutex<SamplingPlanner>>;

#[cfg(test)]
mod tests {
    /// The niceness applies to the calling thread only, not to the process.
    #[cfg(target_os = "linux")]
    #[test]
    fn set_thread_nice_lowers_only_the_calling_thread() {
        fn own_nice() -> i32 {
            // SAFETY: getpriority takes plain integers.
            unsafe { libc::getpriority(libc::PRIO_PROCESS, super::current_tid()) }
        }
        let before = own_nice();
        let inside = std::thread::spawn(move || {
            super::set_thread_nice(before + 7);
            own_nice()
        })
        .join()
        .unwrap();
        assert_eq!(inside, before + 7);
        assert_eq!(own_nice(), before);
    }
}
