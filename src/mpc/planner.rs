//! The sampling planner: Predictive Sampling (the best candidate), MPPI (softmax weights at
//! a fixed temperature or with the evolutionary temperature rule) and CEM (elites with a
//! diagonal refit). They share the warm start, the noise mixture ([`super::noise`]) and the
//! rollout pool ([`super::pool`]); only the update rule differs. Nothing here knows the
//! task: the cost, the sampling shape and the proposals come from outside.

use super::noise::coord_sigma;
use super::pool::{RolloutPool, DIVERGED_COST};
use crate::config::{ControllerConfig, MarginFrom, PlannerConfig, PlannerKind};
use crate::plan::{Plan, KNOT_DIM, POSE_DIM};
use crate::sim::snapshot::Snapshot;
use crate::task::{RolloutCost, SamplingShape};
use std::sync::Arc;

/// Most proposals per iteration.
pub const MAX_PROPOSALS: usize = 4;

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
    /// Robust spread of the candidates' costs: 1.4826 × their median absolute deviation
    /// (diverged rollouts left out; 0 with fewer than 2 others).
    pub spread: f64,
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
    /// CEM: current narrow std per knot coordinate, shape `[knots * KNOT_DIM]`: the std of
    /// the independent draw before the task's scale and coupling (while carrying with
    /// coupled pads, the left pad's coupled entries are the common move's std and the
    /// right pad's the differential's).
    sigma1: Vec<f64>,
    /// MPPI temperature λ.
    pub lambda: f64,
    iteration: u64,
    proposals: Vec<[f64; KNOT_DIM]>,
    /// Candidates 1..=this were sampled around the proposals (0: none, or injected).
    proposal_samples: usize,
    log_ratio: Vec<f64>,
    /// Scratch: one candidate's deviation from a centre, shape `[knots * KNOT_DIM]`.
    delta: Vec<f64>,
    /// Scratch for CEM's refit: the elites' summed squared draws per knot coordinate.
    refit_var: Vec<f64>,
    /// Scratch for the costs' spread.
    sorted: Vec<f64>,
    shape: SamplingShape,
    /// The pads' measured positions for the warm-start anchor (`planner.anchor_m`).
    anchor: Option<[[f64; 3]; 2]>,
    cost: Option<Arc<dyn RolloutCost>>,
    controller: Option<ControllerConfig>,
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
            proposal_samples: 0,
            log_ratio: vec![0.0; n],
            delta: vec![0.0; dim],
            refit_var: vec![0.0; dim],
            sorted: Vec::with_capacity(n),
            shape: SamplingShape::default(),
            anchor: None,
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
        self.log_ratio.resize(n, 0.0);
        self.order = (0..n).collect();
        let kind_changed = cfg.kind != self.cfg.kind;
        self.cfg = cfg.clone();
        self.lambda = self.lambda.clamp(cfg.lambda_min, cfg.lambda_max);
        if kind_changed {
            self.reset_sigma();
            self.lambda = cfg.lambda_init;
        }
    }

    /// Proposals for the next iteration: candidates 1..=k become plans that go from the
    /// nominal's first knot straight to each proposal (no noise). They are scored like
    /// every other candidate; at most [`MAX_PROPOSALS`] and never more than N − 2.
    pub fn set_proposals(&mut self, proposals: &[[f64; KNOT_DIM]]) {
        self.proposals.clear();
        let k = proposals
            .len()
            .min(MAX_PROPOSALS)
            .min(self.costs.len().saturating_sub(2));
        self.proposals.extend_from_slice(&proposals[..k]);
    }

    /// How the next iteration's noise is shaped (the task's wish; default: as configured).
    pub fn set_sampling(&mut self, shape: SamplingShape) {
        self.shape = shape;
    }

    /// Where the pads are now (plan position coordinates), for `planner.anchor_m`; `None`
    /// leaves the warm start as shifted.
    pub fn set_anchor(&mut self, pads: Option<[[f64; 3]; 2]>) {
        self.anchor = pads;
    }

    /// Uses `cost` for the following rollouts (a new goal, stage or weights).
    pub fn set_cost(&mut self, cost: Arc<dyn RolloutCost>) {
        self.cost = Some(cost);
    }

    /// Uses new controller gains in the rollouts.
    pub fn set_controller(&mut self, c: &ControllerConfig) {
        self.controller = Some(c.clone());
    }

    /// The `k` lowest-cost candidates of the last iteration, best first.
    pub fn best_candidates(&self, k: usize) -> Vec<Plan> {
        let mut idx: Vec<usize> = (0..self.costs.len()).collect();
        idx.sort_by(|&a, &b| self.costs[a].total_cmp(&self.costs[b]));
        idx.into_iter()
            .take(k)
            .map(|i| self.pool.with_candidate(i, |c| c.clone()))
            .collect()
    }

    /// The iteration counter: the noise stream the next iteration draws from.
    pub fn iteration(&self) -> u64 {
        self.iteration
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

    /// Biased-MPPI's log importance ratios of the last iteration (0 without sampled
    /// proposals), and how many candidates were drawn around proposals.
    pub fn log_ratios(&self) -> (&[f64], usize) {
        (&self.log_ratio, self.proposal_samples)
    }

    /// Which candidates of the last iteration used the wide Gaussian.
    pub fn wide_mask(&self) -> &[bool] {
        &self.wide
    }

    /// Predictive Sampling's margin for this iteration, as a share of the nominal's cost:
    /// from the stage `planner.ps_margin_from` on (as the task's sampling shape reports
    /// it), `planner.ps_margin`, or with `planner.ps_margin_spread` > 0 that many of the
    /// costs' robust spreads (`spread`) over |nominal cost|; 0 before the stage and while
    /// the task reports a stall (`planner.stall_s`).
    pub fn margin(&self, spread: f64) -> f64 {
        let s = self.shape;
        let on = stage_reached(self.cfg.ps_margin_from, s);
        let nominal = self.costs.first().copied().unwrap_or(0.0).abs();
        if !on || s.stalled {
            0.0
        } else if self.cfg.ps_margin_spread > 0.0 {
            // A diverged nominal never stays.
            if nominal > 0.0 && nominal < DIVERGED_COST {
                self.cfg.ps_margin_spread * spread / nominal
            } else {
                0.0
            }
        } else {
            self.cfg.ps_margin
        }
    }

    /// How many candidates are sampled around the proposals (`planner.proposal_share` of
    /// the noisy ones; 0 when proposals are injected noise-free or there are none).
    fn proposal_sample_count(&self) -> usize {
        let n = self.costs.len();
        if self.cfg.proposal_share <= 0.0 || self.proposals.is_empty() {
            return 0;
        }
        let m = (self.cfg.proposal_share * (n - 1) as f64).round() as usize;
        m.min(n - 1)
    }

    /// Rolls out the nominal, the proposals and the noisy candidates from the state.
    /// Injected proposals (share 0) are noise-free candidates 1..=k; sampled ones are
    /// centres that candidates 1..=m add their noise to, in turn.
    fn evaluate_candidates(&mut self) -> usize {
        let n = self.costs.len();
        let knots = self.nominal.knots();
        let dim = knots * KNOT_DIM;
        self.proposal_samples = self.proposal_sample_count();
        let m = self.proposal_samples;
        self.pool.choose_variants(self.iteration);
        let (noise, bounds, base, props) =
            (&self.noise, self.bounds, &self.shifted, &self.proposals);
        self.pool.evaluate(
            &self.state,
            n,
            |cands| {
                for (i, c) in cands.iter_mut().enumerate() {
                    c.assign(base);
                    if m > 0 && i >= 1 && i <= m {
                        for k in 1..knots {
                            c.knot_mut(k).copy_from_slice(&props[(i - 1) % props.len()]);
                        }
                    } else if m == 0 && i >= 1 && i <= props.len() {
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
        )
    }

    /// Sets the candidates' weights by the update rule; MPPI reports η and adapts λ.
    fn weigh(&mut self, best: usize, report: &mut IterationReport) {
        let n = self.costs.len();
        self.weights.fill(0.0);
        match self.cfg.kind {
            PlannerKind::Ps => {
                self.weights[best] = 1.0;
            }
            PlannerKind::Mppi | PlannerKind::MppiFixed => {
                let eta = if self.proposal_samples > 0 && self.importance_ratios() {
                    biased_mppi_weights(
                        &self.costs,
                        &self.log_ratio,
                        self.lambda,
                        &mut self.weights,
                    )
                } else {
                    mppi_weights(&self.costs, self.lambda, &mut self.weights)
                };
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
    }

    /// Biased-MPPI's correction: log p(uᵢ) − log q(uᵢ) of every candidate, p the noise
    /// around the nominal and q the sampler's mixture, (1 − s) p + s/k Σⱼ pⱼ around the
    /// nominal and the k proposals (s = m/(N − 1)). False if a density is undefined.
    fn importance_ratios(&mut self) -> bool {
        let (n, m, k) = (
            self.costs.len(),
            self.proposal_samples,
            self.proposals.len(),
        );
        let s = m as f64 / (n - 1) as f64;
        let dim = self.shifted.knots() * KNOT_DIM;
        // Coordinate `at` of the centre that candidates of proposal `p` (None: the nominal)
        // are drawn around; knot 0 is the nominal's for every centre.
        let (base, props) = (&self.shifted.values, &self.proposals);
        let centre = |p: Option<usize>, at: usize| match p {
            Some(p) if at >= KNOT_DIM => props[p][at % KNOT_DIM],
            _ => base[at],
        };
        self.log_ratio[0] = 0.0; // the nominal itself, drawn with certainty
        for i in 1..n {
            let own = (i <= m).then(|| (i - 1) % k);
            let mut logs = [0.0; MAX_PROPOSALS + 1];
            for (c, slot) in logs.iter_mut().enumerate().take(k + 1) {
                // Candidate i's draw relative to centre c (0: the nominal, j + 1: proposal j).
                let other = c.checked_sub(1);
                for at in 0..dim {
                    let u = centre(own, at) + self.noise[i * dim + at];
                    self.delta[at] = u - centre(other, at);
                }
                match super::noise::log_density(&self.cfg, &self.sigma1, self.shape, &self.delta) {
                    Some(l) => *slot = l,
                    None => return false,
                }
            }
            let log_p = logs[0];
            let mix = std::iter::once((1.0 - s).ln() + log_p)
                .chain((1..=k).map(|c| (s / k as f64).ln() + logs[c]));
            let log_q = super::noise::log_sum_exp(mix.filter(|x| !x.is_nan()));
            self.log_ratio[i] = log_p - log_q;
        }
        true
    }

    /// New nominal = Σ wᵢ Uᵢ over the candidates (base + noise, clamped).
    fn average_into_nominal(&mut self) {
        let w = &self.weights;
        let out = &mut self.nominal;
        out.assign(&self.shifted);
        out.values.fill(0.0);
        for i in 0..w.len() {
            if w[i] == 0.0 {
                continue;
            }
            self.pool.with_candidate(i, |c| {
                for (o, v) in out.values.iter_mut().zip(&c.values) {
                    *o += w[i] * v;
                }
            });
        }
    }

    /// CEM: diagonal refit of Σ1 on the elites around the new mean, blended with the previous
    /// Σ1 by `planner.cem_smoothing` (on the variance) and floored at sigma_min.
    /// Σ1 is the std of the independent draw that `noise::sample` scales and couples, so the
    /// refit undoes both before it measures the spread:
    /// - the task's scale (`noise::shape_scale`: the hold, stall mode, the carry's
    ///   rotations and x), which the next draw applies again: divided out, so a scale < 1 narrows
    ///   each draw once instead of shrinking Σ1 by that factor at every iteration it lasts;
    /// - the carry's coupling (`SamplingShape::coupled_pads`): on the coupled coordinates
    ///   the left pad's Σ1 is refit on the elites' common move (l + r)/2 and the right pad's
    ///   on their differential (l − r)/(2k) (`noise::independent_coord`), not on l and r.
    fn refit_sigma(&mut self) {
        let Self {
            weights,
            pool,
            nominal,
            delta,
            refit_var,
            sigma1,
            cfg,
            shape,
            ..
        } = self;
        refit_var.fill(0.0);
        let mut ne = 0.0;
        for (i, _) in weights.iter().enumerate().filter(|(_, w)| **w > 0.0) {
            ne += 1.0;
            pool.with_candidate(i, |p| {
                for ((d, v), m) in delta.iter_mut().zip(&p.values).zip(&nominal.values) {
                    *d = v - m;
                }
            });
            for (kn, d) in delta.chunks_exact(KNOT_DIM).enumerate() {
                for j in 0..KNOT_DIM {
                    let z = super::noise::independent_coord(cfg, *shape, d, j);
                    refit_var[kn * KNOT_DIM + j] += z * z;
                }
            }
        }
        let keep = cfg.cem_smoothing;
        for (c, s) in sigma1.iter_mut().enumerate() {
            let scale = super::noise::shape_scale(cfg, *shape, c % KNOT_DIM);
            let fit = (refit_var[c] / ne).sqrt() / scale;
            let fit = if keep > 0.0 {
                (keep * *s * *s + (1.0 - keep) * fit * fit).sqrt()
            } else {
                fit
            };
            *s = fit.max(cfg.sigma_min);
        }
    }
}

/// Whether the task, as its sampling shape reports it, has reached the stage `from`
/// (`planner.ps_margin_from`, `planner.anchor_from`).
pub fn stage_reached(from: MarginFrom, s: SamplingShape) -> bool {
    match from {
        MarginFrom::Start => true,
        MarginFrom::Carry => s.carrying || s.holding,
        MarginFrom::Hold => s.holding,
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

/// Biased-MPPI weights `wᵢ ∝ exp(−(Sᵢ − S_min)/λ + log rᵢ)` with the importance ratios
/// `rᵢ = p(uᵢ)/q(uᵢ)` of samples drawn from a mixture q instead of the nominal's p;
/// normalized. Returns η of the cost terms alone (the temperature rule's measure).
pub fn biased_mppi_weights(
    costs: &[f64],
    log_ratio: &[f64],
    lambda: f64,
    weights: &mut [f64],
) -> f64 {
    let smin = costs.iter().cloned().fold(f64::INFINITY, f64::min);
    let mut eta = 0.0;
    let top = costs
        .iter()
        .zip(log_ratio)
        .map(|(c, r)| -(c - smin) / lambda + r)
        .fold(f64::NEG_INFINITY, f64::max);
    let mut sum = 0.0;
    for ((w, c), r) in weights.iter_mut().zip(costs).zip(log_ratio) {
        eta += (-(c - smin) / lambda).exp();
        *w = (-(c - smin) / lambda + r - top).exp();
        sum += *w;
    }
    for w in weights.iter_mut() {
        *w /= sum;
    }
    eta
}

/// The warm-start anchor: for each pad `a` whose first knot lies farther than `radius`
/// from `pads[a]`, translates all of that pad's knot positions by the excess, so that the
/// first knot lies at `radius` from it, towards the plan; the plan's shape and its
/// rotations stay. Returns how many pads moved.
pub fn anchor_plan(plan: &mut Plan, pads: &[[f64; 3]; 2], radius: f64) -> usize {
    let mut moved = 0;
    for (a, pad) in pads.iter().enumerate() {
        let o = a * POSE_DIM;
        let first = plan.knot(0);
        let d: [f64; 3] = std::array::from_fn(|j| first[o + j] - pad[j]);
        let dist = d.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !dist.is_finite() || dist <= radius {
            continue;
        }
        let scale = 1.0 - radius / dist;
        for k in 0..plan.knots() {
            let v = plan.knot_mut(k);
            for j in 0..3 {
                v[o + j] -= d[j] * scale;
            }
        }
        moved += 1;
    }
    moved
}

/// Robust spread of `costs`: 1.4826 × the median absolute deviation from their median,
/// over the finite ones below [`DIVERGED_COST`] (0 with fewer than two); `scratch` is
/// reused.
pub fn cost_spread(costs: &[f64], scratch: &mut Vec<f64>) -> f64 {
    fn median(v: &mut [f64]) -> f64 {
        v.sort_unstable_by(f64::total_cmp);
        let m = v.len() / 2;
        if v.len() % 2 == 1 {
            v[m]
        } else {
            0.5 * (v[m - 1] + v[m])
        }
    }
    scratch.clear();
    scratch.extend(
        costs
            .iter()
            .copied()
            .filter(|c| c.is_finite() && *c < DIVERGED_COST),
    );
    if scratch.len() < 2 {
        return 0.0;
    }
    let med = median(scratch);
    for c in scratch.iter_mut() {
        *c = (*c - med).abs();
    }
    1.4826 * median(scratch)
}

/// Predictive Sampling's pick: `best` (the lowest cost) unless it improves on the nominal
/// (candidate 0) by less than `margin` × |nominal cost|; then the nominal stays. A
/// non-finite nominal cost never stays.
pub fn ps_choice(costs: &[f64], best: usize, margin: f64) -> usize {
    let nominal = costs[0];
    if margin > 0.0 && nominal.is_finite() && costs[best] > nominal - margin * nominal.abs() {
        0
    } else {
        best
    }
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
        // Warm start: the previous plan shifted to the current time.
        self.nominal
            .shifted_into(self.state.time_s, &mut self.shifted);
        let radius = if self.shape.stalled && self.cfg.stall_anchor_m > 0.0 {
            self.cfg.stall_anchor_m
        } else if stage_reached(self.cfg.anchor_from, self.shape) {
            self.cfg.anchor_m
        } else {
            0.0
        };
        if let (Some(pads), true) = (self.anchor, radius > 0.0) {
            anchor_plan(&mut self.shifted, &pads, radius);
        }
        let (iteration, shape) = (self.iteration, self.shape);
        super::noise::sample(
            &self.cfg,
            iteration,
            &self.sigma1,
            shape,
            &mut self.noise,
            &mut self.wide,
        );
        let diverged = self.evaluate_candidates();
        let best = (0..n)
            .min_by(|&a, &b| self.costs[a].total_cmp(&self.costs[b]))
            .unwrap_or(0);
        let mut report = IterationReport {
            nominal_cost: self.costs[0],
            best_cost: self.costs[best],
            eta: 0.0,
            lambda: self.lambda,
            diverged,
            steps: (n * self.pool.variants() * self.pool.horizon_steps) as u64,
            spread: cost_spread(&self.costs, &mut self.sorted),
        };
        self.log_ratio.fill(0.0);
        // Only PS picks one candidate; the other rules weigh them all.
        let pick = match self.cfg.kind {
            PlannerKind::Ps => ps_choice(&self.costs, best, self.margin(report.spread)),
            _ => best,
        };
        self.weigh(pick, &mut report);
        if self.cfg.kind == PlannerKind::Ps {
            // The pick is the plan: one copy, no weighted average of one weight.
            let out = &mut self.nominal;
            self.pool.with_candidate(pick, |c| out.assign(c));
        } else {
            self.average_into_nominal();
            if self.cfg.kind == PlannerKind::Cem {
                self.refit_sigma();
            }
        }
        let out = &mut self.nominal;
        if !out.is_valid() {
            self.pool.with_candidate(0, |c| out.assign(c));
        }
        self.iteration += 1;
        self.proposals.clear();
        report
    }

    fn plan(&self) -> &Plan {
        &self.nominal
    }
}
