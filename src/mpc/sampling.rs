//! The shared sampling core of every update rule: the warm start (the last plan shifted to
//! the state's time, optionally anchored), the noise mixture's draws ([`super::noise`]), the
//! proposals, the candidates' evaluation on the rollout pool ([`super::pool`]) and the
//! importance ratios of candidates drawn around proposals. What the costs then make of the
//! candidates is the update rule's ([`super::ps`], [`super::mppi`], [`super::cem`]).

use super::noise::coord_sigma;
use super::pool::{RolloutPool, DIVERGED_COST};
use crate::config::{ControllerConfig, PlannerConfig};
use crate::plan::{Plan, KNOT_DIM, POSE_DIM};
use crate::sim::snapshot::Snapshot;
use crate::task::{Bounds, RolloutCost, SamplingShape};
use std::sync::Arc;

/// Most proposals per iteration.
pub const MAX_PROPOSALS: usize = 4;

/// The sampling core's state: the plans, the noise, the candidates' costs and what the
/// task asked for this iteration. The update rules read it through [`super::planner::Batch`].
pub struct Sampler {
    pub(super) cfg: PlannerConfig,
    pub(super) pool: RolloutPool,
    bounds: Bounds,
    /// The current plan (the last update's result).
    pub(super) nominal: Plan,
    /// The warm start of this iteration: the nominal shifted to the state's time.
    pub(super) shifted: Plan,
    pub(super) state: Snapshot,
    pub(super) noise: Vec<f64>,
    pub(super) wide: Vec<bool>,
    pub(super) costs: Vec<f64>,
    /// The narrow std per knot coordinate, shape `[knots * KNOT_DIM]`, that the next draw
    /// scales and couples: the configured one, or CEM's refit of it.
    pub(super) sigma1: Vec<f64>,
    pub(super) iteration: u64,
    pub(super) proposals: Vec<[f64; KNOT_DIM]>,
    /// Candidates 1..=this were sampled around the proposals (0: none, or injected).
    pub(super) proposal_samples: usize,
    pub(super) log_ratio: Vec<f64>,
    /// Scratch: one candidate's deviation from a centre, shape `[knots * KNOT_DIM]`.
    delta: Vec<f64>,
    /// Scratch for the costs' spread.
    sorted: Vec<f64>,
    pub(super) shape: SamplingShape,
    /// The effectors' measured positions for the warm-start anchor.
    pub(super) anchor: Option<[[f64; 3]; 2]>,
    pub(super) cost: Option<Arc<dyn RolloutCost>>,
    pub(super) controller: Option<ControllerConfig>,
}

impl Sampler {
    /// The core over `pool` with config `cfg`, starting from `start`.
    pub(super) fn new(
        cfg: &PlannerConfig,
        pool: RolloutPool,
        bounds: Bounds,
        start: &Plan,
    ) -> Self {
        let n = cfg.rollouts.min(pool.capacity());
        let dim = start.knots() * KNOT_DIM;
        let mut s = Sampler {
            cfg: cfg.clone(),
            pool,
            bounds,
            nominal: start.clone(),
            shifted: start.clone(),
            state: Snapshot::default(),
            noise: vec![0.0; n * dim],
            wide: vec![false; n],
            costs: vec![0.0; n],
            sigma1: vec![0.0; dim],
            iteration: 0,
            proposals: Vec::with_capacity(MAX_PROPOSALS),
            proposal_samples: 0,
            log_ratio: vec![0.0; n],
            delta: vec![0.0; dim],
            sorted: Vec::with_capacity(n),
            shape: SamplingShape::default(),
            anchor: None,
            cost: None,
            controller: None,
        };
        s.reset_sigma();
        s
    }

    /// Σ1 back to the configured narrow std.
    pub(super) fn reset_sigma(&mut self) {
        for (i, s) in self.sigma1.iter_mut().enumerate() {
            *s = coord_sigma(&self.cfg, i % KNOT_DIM, false);
        }
    }

    /// Sizes the per-candidate buffers for `n` candidates.
    pub(super) fn resize(&mut self, n: usize) {
        let dim = self.nominal.knots() * KNOT_DIM;
        self.noise.resize(n * dim, 0.0);
        self.wide.resize(n, false);
        self.costs.resize(n, 0.0);
        self.log_ratio.resize(n, 0.0);
    }

    /// The warm start: the previous plan shifted to the state's time, then anchored to the
    /// effectors' measured positions at the radius the task's shape asks for (if any).
    pub(super) fn warm_start(&mut self) {
        self.nominal
            .shifted_into(self.state.time_s, &mut self.shifted);
        let radius = self.shape.anchor_m;
        if let (Some(points), true) = (self.anchor, radius > 0.0) {
            anchor_plan(&mut self.shifted, &points, radius);
        }
    }

    /// Draws the noise of stream `stream` (a single-pass replan: the iteration counter).
    pub(super) fn draw(&mut self, stream: u64) {
        super::noise::sample(
            &self.cfg,
            stream,
            &self.sigma1,
            self.shape,
            &mut self.noise,
            &mut self.wide,
        );
    }

    /// The lowest-cost candidate of the last evaluation.
    pub(super) fn best(&self) -> usize {
        (0..self.costs.len())
            .min_by(|&a, &b| self.costs[a].total_cmp(&self.costs[b]))
            .unwrap_or(0)
    }

    /// The robust spread of the last evaluation's costs ([`cost_spread`]).
    pub(super) fn spread(&mut self) -> f64 {
        cost_spread(&self.costs, &mut self.sorted)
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
    /// centres that candidates 1..=m add their noise to, in turn. Returns the number of
    /// diverged rollouts.
    pub(super) fn evaluate_candidates(&mut self) -> usize {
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

    /// Biased-MPPI's correction: log p(uᵢ) − log q(uᵢ) of every candidate, p the noise
    /// around the nominal and q the sampler's mixture, (1 − s) p + s/k Σⱼ pⱼ around the
    /// nominal and the k proposals (s = m/(N − 1)). False if a density is undefined.
    pub(super) fn importance_ratios(&mut self) -> bool {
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
}

/// `out` = Σ wᵢ Uᵢ over `candidates` (with `base`'s times and knots): the weighted mean the
/// averaging rules make their next nominal of. Candidates of weight 0 are skipped.
pub fn weighted_mean(weights: &[f64], candidates: &[Plan], base: &Plan, out: &mut Plan) {
    out.assign(base);
    out.values.fill(0.0);
    for (w, c) in weights.iter().zip(candidates) {
        if *w == 0.0 {
            continue;
        }
        for (o, v) in out.values.iter_mut().zip(&c.values) {
            *o += w * v;
        }
    }
}

/// The warm-start anchor: for each effector `a` whose first knot lies farther than
/// `radius` from `points[a]`, translates all of that effector's knot positions by the
/// excess, so that the first knot lies at `radius` from it, towards the plan; the plan's
/// shape and its rotations stay. Returns how many effectors moved.
pub fn anchor_plan(plan: &mut Plan, points: &[[f64; 3]; 2], radius: f64) -> usize {
    let mut moved = 0;
    for (a, at) in points.iter().enumerate() {
        let o = a * POSE_DIM;
        let first = plan.knot(0);
        let d: [f64; 3] = std::array::from_fn(|j| first[o + j] - at[j]);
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
