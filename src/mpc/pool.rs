//! The rollout pool: one lane per worker thread, each with its own `mjData` and controller
//! pipeline over the shared read-only model; the calling thread is lane 0. A batch of
//! candidate plans is rolled out from one plant snapshot and scored by the task's cost.

use crate::config::{Config, ControllerConfig};
use crate::mpc::config::horizon_steps_over;
use crate::mujoco::{Data, MjError, MjResult, Model};
use crate::plan::{Plan, KNOT_DIM};
use crate::sim::controller::Pipeline;
use crate::sim::snapshot::Snapshot;
use crate::task::{RolloutCost, RolloutModel};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, RwLock};

/// Cost given to a rollout whose simulation diverged (large but finite).
pub const DIVERGED_COST: f64 = 1e6;

struct Job {
    /// Lane model (0: nominal, 1..: the variant bank) of each variant slot.
    slots: Vec<usize>,
    state: Snapshot,
    candidates: Vec<Plan>,
    cost: Arc<dyn RolloutCost>,
    pipeline: Option<ControllerConfig>,
    /// The nominal model the lanes roll out on, and its generation: a lane whose data was
    /// made for an older one remakes it before its next rollout.
    nominal: (u64, Arc<Model>),
    /// The rollout step as a multiple of `planner.dt_s` ([`RolloutPool::set_stride`]).
    stride: usize,
    /// The model each lane model (0: the nominal, 1..: the variant bank) steps with at
    /// `stride`: itself at 1, its copy at the coarser timestep otherwise.
    stepping: Vec<Arc<Model>>,
    /// Rollout steps per candidate at `stride`.
    steps: usize,
    /// The rollout step at stride 1 (s): `planner.dt_s`.
    dt: f64,
}

struct Shared {
    job: RwLock<Job>,
    next: AtomicUsize,
    costs: Vec<AtomicU64>,
    diverged: AtomicUsize,
    panics: AtomicUsize,
    inject_panic: AtomicBool,
    n: AtomicUsize,
    /// Time spent inside rollouts, summed over lanes (ns).
    busy_ns: AtomicU64,
}

struct Worker {
    handle: Option<std::thread::JoinHandle<()>>,
    go: crossbeam_channel::Sender<bool>,
}

/// One rollout lane: its own `mjData` (one per model: the nominal, then the robust
/// variants) and controller pipeline.
struct Lane {
    data: Vec<Data>,
    pipe: Pipeline,
    /// The step `pipe`'s filter is set for (s).
    dt: f64,
    /// The generation of the nominal model `data[0]` was made for.
    nominal: u64,
}

impl Lane {
    /// Takes candidates from the shared counter until the batch is exhausted.
    fn serve(&mut self, sh: &Shared) {
        let job = sh.job.read().unwrap_or_else(|e| e.into_inner());
        let dt = job.dt * job.stride as f64;
        if let Some(c) = &job.pipeline {
            self.pipe.set_config(c, dt);
            self.dt = dt;
        } else if self.dt != dt {
            self.pipe.set_dt(dt);
            self.dt = dt;
        }
        if job.nominal.0 != self.nominal {
            match Data::new(&job.nominal.1) {
                Ok(d) => {
                    self.data[0] = d;
                    self.nominal = job.nominal.0;
                }
                // Out of memory for one mjData: keep rolling out on the model it has.
                Err(e) => tracing::warn!("rollout lane keeps its model: {e}"),
            }
        }
        for (d, m) in self.data.iter_mut().zip(&job.stepping) {
            // The stepping models are the lane's own at another timestep: the same layout.
            if let Err(e) = d.use_model(m) {
                tracing::warn!("rollout lane keeps its timestep: {e}");
            }
        }
        let n = sh.n.load(Ordering::Acquire);
        let k = job.slots.len();
        loop {
            let i = sh.next.fetch_add(1, Ordering::AcqRel);
            if i >= n * k {
                break;
            }
            // Work item i: candidate i / k on variant slot i % k.
            let data = &mut self.data[job.slots[i % k]];
            // A panicking rollout must not take the pool down: catch it, score the
            // candidate as diverged, count it, keep serving.
            let inject = sh.inject_panic.swap(false, Ordering::AcqRel);
            let t0 = std::time::Instant::now();
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                if inject {
                    panic!("injected rollout-worker panic (fault.panic_worker)");
                }
                rollout(
                    data,
                    &mut self.pipe,
                    &job.state,
                    &job.candidates[i / k],
                    &*job.cost,
                    job.steps,
                )
            }));
            let c = match r {
                Ok(c) => c,
                Err(_) => {
                    sh.panics.fetch_add(1, Ordering::Relaxed);
                    data.reset();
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
    /// Rollout steps per candidate (at the current stride).
    pub horizon_steps: usize,
    /// Rollout timestep at stride 1 (s): `planner.dt_s`.
    pub dt_s: f64,
    horizon_s: f64,
    /// The lane models at stride 1 (0: the nominal, 1..: the variant bank).
    base: Vec<Arc<Model>>,
    /// Their copies at the strides used so far (stride, models); cleared with a new nominal.
    coarse: Vec<(usize, Vec<Arc<Model>>)>,
    stride: usize,
    robust: crate::config::RobustConfig,
    /// The variant bank's (mass, friction, size) scales; empty when robust sampling is off.
    bank: Vec<[f64; 3]>,
    /// The bank's models at `dt_s` (what `base[1..]` holds unless variants are set).
    bank_models: Vec<Arc<Model>>,
    /// Variants set by [`RolloutPool::set_variant_models`] roll out in place of the bank's
    /// first ones, every iteration, instead of a per-iteration choice from the bank.
    set_variants: bool,
    seed: u64,
    item_costs: Vec<f64>,
}

/// The robust variant bank: `bank × (variants − 1)` (mass, friction, size) scales drawn
/// uniformly from the ranges with `seed` (empty when off).
pub fn variant_bank(r: &crate::config::RobustConfig, seed: u64) -> Vec<[f64; 3]> {
    let drawn = r.variants.saturating_sub(1) * r.bank;
    let mut rng = crate::rng::Rng::new(seed ^ 0x726f_6275_7374, 0);
    let mut draw = |[lo, hi]: [f64; 2]| lo + (hi - lo) * rng.uniform();
    (0..drawn)
        .map(|_| {
            [
                draw(r.mass_scale),
                draw(r.friction_scale),
                draw(r.size_scale),
            ]
        })
        .collect()
}

/// Aggregates one candidate's costs over its variants by `risk` (`costs` is reordered).
pub fn aggregate(risk: crate::config::Risk, alpha: f64, costs: &mut [f64]) -> f64 {
    use crate::config::Risk;
    let k = costs.len().max(1);
    match risk {
        Risk::Mean => costs.iter().sum::<f64>() / k as f64,
        Risk::Worst => costs.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        Risk::Cvar => {
            costs.sort_by(|a, b| b.total_cmp(a));
            let m = ((alpha * k as f64).ceil() as usize).clamp(1, k);
            costs[..m].iter().sum::<f64>() / m as f64
        }
    }
}

impl RolloutPool {
    /// Starts a pool of `workers` lanes (`workers − 1` threads) for up to
    /// `max_candidates` candidates, on `source`'s model and, with robust sampling, on the
    /// variants it builds for the bank's draws.
    pub fn new(
        source: &impl RolloutModel,
        cfg: &Config,
        workers: usize,
        max_candidates: usize,
        cost: Arc<dyn RolloutCost>,
    ) -> MjResult<RolloutPool> {
        let pc = &cfg.planner;
        let steps = pc.horizon_steps();
        let d0 = Data::new(source.model())?;
        let template = Snapshot {
            qpos: d0.qpos().to_vec(),
            qvel: d0.qvel().to_vec(),
            act: d0.act().to_vec(),
            qacc_warmstart: d0.qacc_warmstart().to_vec(),
            ..Default::default()
        };
        let plan = Plan::constant(
            0.0,
            pc.knot_span_s(),
            pc.knots,
            pc.interpolation,
            &[0.0; KNOT_DIM],
        );
        let robust = pc.robust.clone();
        let bank = variant_bank(&robust, pc.seed);
        let mut models = vec![source.model().clone()];
        for scales in &bank {
            models.push(source.variant(cfg, *scales)?);
        }
        let k = robust.per_candidate();
        let shared = Arc::new(Shared {
            job: RwLock::new(Job {
                slots: (0..k).collect(),
                state: template,
                candidates: vec![plan; max_candidates],
                cost,
                pipeline: None,
                nominal: (0, source.model().clone()),
                stride: 1,
                stepping: models.clone(),
                steps,
                dt: pc.dt_s,
            }),
            next: AtomicUsize::new(0),
            costs: (0..max_candidates * k).map(|_| AtomicU64::new(0)).collect(),
            diverged: AtomicUsize::new(0),
            panics: AtomicUsize::new(0),
            inject_panic: AtomicBool::new(false),
            n: AtomicUsize::new(0),
            busy_ns: AtomicU64::new(0),
        });
        let lane = || -> MjResult<Lane> {
            Ok(Lane {
                data: models.iter().map(Data::new).collect::<MjResult<Vec<_>>>()?,
                pipe: source.pipeline(&cfg.controller, pc.dt_s),
                dt: pc.dt_s,
                nominal: 0,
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
                    crate::os::set_thread_nice(nice);
                    while let Ok(true) = go_rx.recv() {
                        l.serve(&sh);
                        let _ = done.send(());
                    }
                })
                .map_err(|e| MjError::Runtime(format!("spawn rollout worker: {e}")))?;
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
            horizon_s: pc.horizon_s,
            bank_models: models[1..].to_vec(),
            base: models,
            coarse: Vec::new(),
            stride: 1,
            robust,
            bank,
            set_variants: false,
            seed: pc.seed,
            item_costs: Vec::with_capacity(k),
        })
    }

    /// Robust sampling: the variants iteration `iteration` scores every candidate on (the
    /// nominal, then `variants − 1` of the bank chosen with the iteration's seed); returns
    /// their (mass, friction, size) scales. Empty when off.
    pub fn choose_variants(&mut self, iteration: u64) -> Vec<[f64; 3]> {
        let k = self.robust.per_candidate();
        if k <= 1 || self.bank.is_empty() {
            return Vec::new();
        }
        if self.set_variants {
            // The set variants' slots, 0..k, stand ([`RolloutPool::set_variant_models`]).
            return Vec::new();
        }
        // A seeded partial Fisher–Yates shuffle of the bank.
        let mut idx: Vec<usize> = (0..self.bank.len()).collect();
        let mut rng = crate::rng::Rng::new(self.seed ^ 0x7661_7269_616e_7473, iteration);
        for j in 0..(k - 1).min(idx.len()) {
            let r = j + ((rng.uniform() * (idx.len() - j) as f64) as usize).min(idx.len() - j - 1);
            idx.swap(j, r);
        }
        let mut slots = vec![0];
        slots.extend(idx[..k - 1].iter().map(|i| i + 1));
        let scales = std::iter::once([1.0; 3])
            .chain(idx[..k - 1].iter().map(|i| self.bank[*i]))
            .collect();
        self.shared
            .job
            .write()
            .unwrap_or_else(|e| e.into_inner())
            .slots = slots;
        scales
    }

    /// Rolls out on `model` from the next batch on instead of the nominal it was built with
    /// (the same scene with other parameters: `[adapt]`'s estimated box). Each lane remakes
    /// its `mjData` for it once, before its next rollout.
    pub fn set_nominal_model(&mut self, model: Arc<Model>) {
        self.base[0] = model.clone();
        let stepping = self.restage();
        self.time_job(stepping, Some(model));
    }

    /// The lane models at the current stride after `base` changed: its copies at that
    /// stride made anew, or, when a copy fails, `base` itself at stride 1.
    fn restage(&mut self) -> Vec<Arc<Model>> {
        self.coarse.clear();
        let stepping = self.stepping_at(self.stride);
        if stepping.len() == self.base.len() {
            return stepping;
        }
        // No copy at the coarser step: back to the configured one.
        self.stride = 1;
        self.base.clone()
    }

    /// Rolls every candidate out on `models` as its robust variants from the next batch on
    /// (the same scene with other parameters at `planner.dt_s`: `[adapt]`'s posterior
    /// variants; at most `variants − 1` are taken), in that order every iteration, in place
    /// of the bank's choice per iteration. `None`: the bank's variants again. Nothing
    /// changes with robust sampling off.
    pub fn set_variant_models(&mut self, models: Option<Vec<Arc<Model>>>) {
        let k = self.robust.per_candidate();
        if k <= 1 || self.bank_models.is_empty() {
            return;
        }
        self.base.truncate(1);
        self.base.extend(self.bank_models.iter().cloned());
        self.set_variants = models.is_some();
        if let Some(models) = models {
            for (slot, m) in self.base[1..k].iter_mut().zip(models) {
                *slot = m;
            }
            // Every iteration on these, in order ([`RolloutPool::choose_variants`] leaves it).
            self.shared
                .job
                .write()
                .unwrap_or_else(|e| e.into_inner())
                .slots = (0..k).collect();
        }
        let stepping = self.restage();
        self.time_job(stepping, None);
    }

    /// The variant bank's (mass, friction, size) scales, as drawn from the ranges.
    pub fn bank(&self) -> &[[f64; 3]] {
        &self.bank
    }

    /// The model robust variant `j` (1-based; 0 is the nominal) rolls out on at
    /// `planner.dt_s` (`None` beyond the bank).
    pub fn variant_model(&self, j: usize) -> Option<Arc<Model>> {
        self.base.get(j).cloned()
    }

    /// Rolls out with the step `dt_s` × `stride` from the next batch on, over the same
    /// horizon in fewer steps (rate holding's coarser step; 1: `planner.dt_s`). A stride
    /// whose models cannot be copied stays at the current one (a warning).
    pub fn set_stride(&mut self, stride: usize) {
        let stride = stride.max(1);
        if stride == self.stride {
            return;
        }
        let stepping = self.stepping_at(stride);
        if stepping.len() != self.base.len() {
            return;
        }
        self.stride = stride;
        self.time_job(stepping, None);
    }

    /// Rolls out over `horizon_s` at the step `dt_s` from the next batch on (`planner.
    /// horizon_s` and `planner.dt_s` set live): the models are copied at the new step, and
    /// the stride starts over at 1. Nothing changes when both are as they are; a step whose
    /// models cannot be copied is refused (a warning) and the horizon alone is taken.
    pub fn set_timing(&mut self, horizon_s: f64, dt_s: f64) {
        if horizon_s == self.horizon_s && dt_s == self.dt_s {
            return;
        }
        if dt_s != self.dt_s {
            match retimed(&self.base, dt_s)
                .and_then(|b| retimed(&self.bank_models, dt_s).map(|bank| (b, bank)))
            {
                Ok((models, bank)) => {
                    self.base = models;
                    self.bank_models = bank;
                    self.dt_s = dt_s;
                    self.coarse.clear();
                }
                Err(e) => tracing::warn!("rollouts keep their step: no model at {dt_s} s: {e}"),
            }
        }
        self.horizon_s = horizon_s;
        self.stride = 1;
        self.time_job(self.base.clone(), None);
    }

    /// Sets `horizon_steps` for the pool's horizon, step and stride, and hands them to the
    /// lanes with `stepping`, the lane models at that stride (and a new nominal model).
    fn time_job(&mut self, stepping: Vec<Arc<Model>>, nominal: Option<Arc<Model>>) {
        self.horizon_steps = horizon_steps_over(self.horizon_s, self.dt_s, self.stride);
        let mut job = self.shared.job.write().unwrap_or_else(|e| e.into_inner());
        if let Some(model) = nominal {
            job.nominal = (job.nominal.0 + 1, model);
        }
        job.stride = self.stride;
        job.steps = self.horizon_steps;
        job.stepping = stepping;
        job.dt = self.dt_s;
    }

    /// The current stride ([`RolloutPool::set_stride`]).
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// The lane models at `stride`: the base models at 1, their cached (or new) copies at
    /// the coarser timestep otherwise; empty when a copy fails.
    fn stepping_at(&mut self, stride: usize) -> Vec<Arc<Model>> {
        if stride == 1 {
            return self.base.clone();
        }
        if let Some((_, m)) = self.coarse.iter().find(|(s, _)| *s == stride) {
            return m.clone();
        }
        let dt = self.dt_s * stride as f64;
        match retimed(&self.base, dt) {
            Ok(models) => {
                self.coarse.push((stride, models.clone()));
                models
            }
            Err(e) => {
                tracing::warn!("rollouts stay at their step: no model at {dt} s: {e}");
                Vec::new()
            }
        }
    }

    /// The nominal model at `planner.dt_s` (`[adapt]`'s box once set): what the lanes'
    /// first mjData is made for. At a stride above 1 the next batch steps its copy at the
    /// coarser step ([`RolloutPool::set_stride`]).
    pub fn nominal_model(&self) -> Arc<Model> {
        let job = self.shared.job.read().unwrap_or_else(|e| e.into_inner());
        job.nominal.1.clone()
    }

    /// Model variants each candidate is rolled out on (1 when robust sampling is off).
    pub fn variants(&self) -> usize {
        self.robust.per_candidate()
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
        self.shared.costs.len() / self.robust.per_candidate()
    }

    /// Rolls out `n` candidates prepared by `fill` from `state`; costs into `costs`.
    /// The calling thread rolls out its share. Returns the number of diverged rollouts.
    pub fn evaluate(
        &mut self,
        state: &Snapshot,
        n: usize,
        fill: impl FnOnce(&mut [Plan]),
        cost: Option<Arc<dyn RolloutCost>>,
        controller: Option<&ControllerConfig>,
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
        let k = self.robust.per_candidate();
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
        let item = |j: usize| f64::from_bits(self.shared.costs[j].load(Ordering::Acquire));
        for (i, c) in costs.iter_mut().enumerate().take(n) {
            if k == 1 {
                *c = item(i);
            } else {
                self.item_costs.clear();
                self.item_costs.extend((0..k).map(|v| item(i * k + v)));
                *c = aggregate(self.robust.risk, self.robust.alpha, &mut self.item_costs);
            }
        }
        self.shared.diverged.load(Ordering::Acquire)
    }

    /// Reads the first `n` candidates of the last batch at once.
    pub fn with_candidates<R>(&self, n: usize, f: impl FnOnce(&[Plan]) -> R) -> R {
        let job = self.shared.job.read().unwrap_or_else(|e| e.into_inner());
        f(&job.candidates[..n])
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

/// Copies of `models` stepping every `dt_s`.
fn retimed(models: &[Arc<Model>], dt_s: f64) -> MjResult<Vec<Arc<Model>>> {
    models.iter().map(|m| m.with_timestep(dt_s)).collect()
}

/// One rollout: set the state, play `plan` through the controller pipeline for `steps`
/// steps, accumulate the cost (the state's and the tracking errors'). `None` if the
/// simulation diverged.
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
        let err = pipe.step(data, plan).ok()?;
        let c = cost.eval(data) + cost.tracking(&err);
        total += if k + 1 == steps {
            c * cost.terminal_scale()
        } else {
            c
        };
    }
    Some(total)
}
