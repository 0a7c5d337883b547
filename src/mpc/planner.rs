//! The sampling planner: the shared sampling core ([`super::sampling`]) and the update rules
//! side by side, as MuJoCo MPC's agent holds its planners — Predictive Sampling
//! ([`super::ps`]), MPPI with a fixed or an adapted temperature ([`super::mppi`]) and CEM
//! ([`super::cem`]); `planner.kind` selects the rule that turns each iteration's costs
//! into the next plan. Nothing here knows the task: the cost, the sampling shape and the
//! proposals come from outside.

use super::cem::Cem;
use super::mppi::Mppi;
use super::pool::RolloutPool;
use super::ps::Ps;
use super::sampling::{Sampler, MAX_PROPOSALS};
use crate::config::{ControllerConfig, PlannerConfig, PlannerKind};
use crate::plan::{Plan, KNOT_DIM};
use crate::sim::snapshot::Snapshot;
use crate::task::{Bounds, RolloutCost, SamplingShape};
use std::sync::Arc;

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

/// One iteration's candidates and costs, as an update rule sees them.
pub struct Batch<'a> {
    /// The planner settings.
    pub cfg: &'a PlannerConfig,
    /// How the task asked for the candidates to be drawn.
    pub shape: SamplingShape,
    /// The candidates as rolled out (candidate 0: the warm start itself).
    pub candidates: &'a [Plan],
    /// Their costs.
    pub costs: &'a [f64],
    /// The lowest-cost candidate.
    pub best: usize,
    /// The costs' robust spread ([`super::cost_spread`]).
    pub spread: f64,
    /// Biased-MPPI's log importance ratios, when the rule wants them and candidates were
    /// drawn around proposals (`None` otherwise, or when a density was undefined).
    pub log_ratio: Option<&'a [f64]>,
    /// The warm start the candidates were drawn around (its times and knots).
    pub base: &'a Plan,
}

/// What an update rule writes.
pub struct Next<'a> {
    /// The next nominal plan.
    pub nominal: &'a mut Plan,
    /// The narrow noise std per knot coordinate the next draw uses.
    pub sigma1: &'a mut [f64],
    /// The iteration's report (η and λ are the rule's to fill).
    pub report: &'a mut IterationReport,
}

/// An update rule: how one iteration's candidates and costs become the next nominal plan
/// (and noise).
pub trait UpdateRule {
    /// Whether the rule weighs by Biased-MPPI's importance ratios (the core computes them
    /// only then).
    fn wants_log_ratios(&self) -> bool {
        false
    }
    /// Writes the next nominal (and whatever else of [`Next`] the rule updates).
    fn update(&mut self, batch: &Batch<'_>, next: &mut Next<'_>);
}

/// The update rules' states, side by side; `planner.kind` selects the one that updates.
struct Rules {
    ps: Ps,
    mppi: Mppi,
    cem: Cem,
}

impl Rules {
    /// The rule `kind` selects.
    fn get(&mut self, kind: PlannerKind) -> &mut dyn UpdateRule {
        match kind {
            PlannerKind::Ps => &mut self.ps,
            PlannerKind::Mppi | PlannerKind::MppiFixed => &mut self.mppi,
            PlannerKind::Cem => &mut self.cem,
        }
    }
}

/// The shared sampling planner; [`PlannerKind`] selects the update rule.
pub struct SamplingPlanner {
    core: Sampler,
    rules: Rules,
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
        SamplingPlanner {
            core: Sampler::new(cfg, pool, bounds, start),
            rules: Rules {
                ps: Ps,
                mppi: Mppi::new(cfg, n),
                cem: Cem::new(n, start.knots() * KNOT_DIM),
            },
        }
    }

    /// Replaces the planner settings (live tuning); sizes beyond the pool are clamped.
    pub fn set_config(&mut self, cfg: &PlannerConfig) {
        let n = cfg.rollouts.min(self.core.pool.capacity());
        self.resize(n);
        self.core.pool.set_timing(cfg.horizon_s, cfg.dt_s);
        let c = &mut self.core;
        let kind_changed = cfg.kind != c.cfg.kind;
        c.cfg = cfg.clone();
        self.rules.mppi.lambda = self.rules.mppi.lambda.clamp(cfg.lambda_min, cfg.lambda_max);
        if kind_changed {
            c.reset_sigma();
            self.rules.mppi.lambda = cfg.lambda_init;
        }
    }

    /// Plans the next iterations with `n` candidates (rate holding), within `[2, pool
    /// capacity]`; the rules' state (λ, Σ1, the plan) is kept.
    pub fn set_rollouts(&mut self, n: usize) {
        let n = n.clamp(2, self.core.pool.capacity());
        if n != self.core.costs.len() {
            self.resize(n);
        }
    }

    /// Sizes the core's and the rules' per-candidate buffers for `n` candidates (CEM's
    /// order starts over).
    fn resize(&mut self, n: usize) {
        self.core.resize(n);
        self.rules.mppi.resize(n);
        self.rules.cem.resize(n);
    }

    /// Proposals for the next iteration: candidates 1..=k become plans that go from the
    /// nominal's first knot straight to each proposal (no noise). They are scored like
    /// every other candidate; at most [`MAX_PROPOSALS`] and never more than N − 2.
    pub fn set_proposals(&mut self, proposals: &[[f64; KNOT_DIM]]) {
        let c = &mut self.core;
        c.proposals.clear();
        let k = proposals
            .len()
            .min(MAX_PROPOSALS)
            .min(c.costs.len().saturating_sub(2));
        c.proposals.extend_from_slice(&proposals[..k]);
    }

    /// How the next iteration's noise is shaped (the task's wish; default: as configured).
    pub fn set_sampling(&mut self, shape: SamplingShape) {
        self.core.shape = shape;
    }

    /// Where the plan's two effectors are now (plan position coordinates), for the
    /// warm-start anchor; `None` leaves the warm start as shifted.
    pub fn set_anchor(&mut self, points: Option<[[f64; 3]; 2]>) {
        self.core.anchor = points;
    }

    /// Uses `cost` for the following rollouts (a new goal, stage or weights).
    pub fn set_cost(&mut self, cost: Arc<dyn RolloutCost>) {
        self.core.cost = Some(cost);
    }

    /// Uses new controller gains in the rollouts.
    pub fn set_controller(&mut self, c: &ControllerConfig) {
        self.core.controller = Some(c.clone());
    }

    /// The `k` lowest-cost candidates of the last iteration, best first.
    pub fn best_candidates(&self, k: usize) -> Vec<Plan> {
        let c = &self.core;
        let mut idx: Vec<usize> = (0..c.costs.len()).collect();
        idx.sort_by(|&a, &b| c.costs[a].total_cmp(&c.costs[b]));
        idx.into_iter()
            .take(k)
            .map(|i| c.pool.with_candidate(i, |p| p.clone()))
            .collect()
    }

    /// The iteration counter: the noise stream the next iteration draws from.
    pub fn iteration(&self) -> u64 {
        self.core.iteration
    }

    /// Number of rollouts per iteration.
    pub fn rollouts(&self) -> usize {
        self.core.costs.len()
    }

    /// The rollouts' nominal model from the next iteration on (see
    /// [`RolloutPool::set_nominal_model`]).
    pub fn set_rollout_model(&mut self, model: std::sync::Arc<crate::mujoco::Model>) {
        self.core.pool.set_nominal_model(model);
    }

    /// The rollout pool.
    pub fn pool(&self) -> &RolloutPool {
        &self.core.pool
    }

    /// The rollout pool, mutable (benchmarks evaluate fixed batches on it).
    pub fn pool_mut(&mut self) -> &mut RolloutPool {
        &mut self.core.pool
    }

    /// The narrow-noise std per knot coordinate (CEM refits it; the other rules keep the
    /// configured one).
    pub fn sigma1(&self) -> &[f64] {
        &self.core.sigma1
    }

    /// MPPI's temperature λ (kept, unused, under the other rules).
    pub fn lambda(&self) -> f64 {
        self.rules.mppi.lambda
    }

    /// Biased-MPPI's log importance ratios of the last iteration (0 without sampled
    /// proposals), and how many candidates were drawn around proposals.
    pub fn log_ratios(&self) -> (&[f64], usize) {
        (&self.core.log_ratio, self.core.proposal_samples)
    }

    /// Which candidates of the last iteration used the wide Gaussian.
    pub fn wide_mask(&self) -> &[bool] {
        &self.core.wide
    }

    /// Predictive Sampling's margin for this iteration, as a share of the nominal's cost
    /// ([`super::ps::margin`] with the last costs and the task's sampling shape).
    pub fn margin(&self, spread: f64) -> f64 {
        let c = &self.core;
        super::ps::margin(&c.cfg, c.shape, &c.costs, spread)
    }
}

impl Planner for SamplingPlanner {
    fn reset(&mut self, plan: &Plan) {
        let c = &mut self.core;
        c.nominal.assign(plan);
        c.shifted.assign(plan);
        self.rules.mppi.lambda = c.cfg.lambda_init;
        c.reset_sigma();
    }

    fn set_state(&mut self, state: &Snapshot) {
        self.core.state.assign(state);
    }

    fn optimize(&mut self) -> IterationReport {
        let passes = self.core.cfg.anneal_passes.max(1);
        let report = match passes {
            1 => self.pass(0, 1),
            _ => self.annealed(passes),
        };
        let c = &mut self.core;
        c.iteration += 1;
        c.proposals.clear();
        report
    }

    fn plan(&self) -> &Plan {
        &self.core.nominal
    }
}

impl SamplingPlanner {
    /// One sampling pass: warm start (pass 0) or the previous pass's plan (later passes),
    /// draw, roll out, update. A single-pass replan is pass 0 of 1.
    fn pass(&mut self, pass: usize, passes: usize) -> IterationReport {
        let lambda = self.rules.mppi.lambda;
        let c = &mut self.core;
        let n = c.costs.len();
        if pass == 0 {
            c.warm_start();
        } else {
            c.shifted.assign(&c.nominal);
            c.proposals.clear();
        }
        c.draw(super::anneal::stream(c.iteration, pass));
        if passes > 1 {
            let knots = c.shifted.knots();
            super::anneal::shape_noise(&c.cfg, pass, knots, &mut c.noise);
        }
        let diverged = c.evaluate_candidates();
        let best = c.best();
        let mut report = IterationReport {
            nominal_cost: c.costs[0],
            best_cost: c.costs[best],
            eta: 0.0,
            lambda,
            diverged,
            steps: (n * c.pool.variants() * c.pool.horizon_steps) as u64,
            spread: c.spread(),
        };
        c.log_ratio.fill(0.0);
        // Annealed passes shape the noise after the draw: the mixture's density no longer
        // describes it, so Biased-MPPI's ratios are left out there.
        let wants = self.rules.get(c.cfg.kind).wants_log_ratios() && passes == 1;
        let ratios = wants && c.proposal_samples > 0 && c.importance_ratios();
        self.update(best, ratios, &mut report);
        let c = &mut self.core;
        let out = &mut c.nominal;
        if !out.is_valid() {
            c.pool.with_candidate(0, |p| out.assign(p));
        }
        report
    }

    /// `passes` passes of N / passes candidates each ([`super::anneal`]); the report is the
    /// first pass's nominal cost, the last pass's best cost, η and λ, and the sums of the
    /// steps and diverged rollouts.
    fn annealed(&mut self, passes: usize) -> IterationReport {
        let n = self.core.costs.len();
        self.set_rollouts(super::anneal::per_pass(n, passes));
        let keep = self.core.costs.len().saturating_sub(2);
        self.core.proposals.truncate(keep);
        let mut total = self.pass(0, passes);
        for p in 1..passes {
            let r = self.pass(p, passes);
            total = IterationReport {
                nominal_cost: total.nominal_cost,
                steps: total.steps + r.steps,
                diverged: total.diverged + r.diverged,
                ..r
            };
        }
        let np = self.core.costs.len();
        self.set_rollouts(n);
        // The costs beyond the last pass's candidates are not this replan's.
        self.core.costs[np..].fill(f64::INFINITY);
        total
    }

    /// Hands the evaluated batch to the selected rule.
    fn update(&mut self, best: usize, ratios: bool, report: &mut IterationReport) {
        let rule = self.rules.get(self.core.cfg.kind);
        let c = &mut self.core;
        let n = c.costs.len();
        c.pool.with_candidates(n, |candidates| {
            let batch = Batch {
                cfg: &c.cfg,
                shape: c.shape,
                candidates,
                costs: &c.costs,
                best,
                spread: report.spread,
                log_ratio: ratios.then_some(&c.log_ratio[..]),
                base: &c.shifted,
            };
            let mut next = Next {
                nominal: &mut c.nominal,
                sigma1: &mut c.sigma1,
                report,
            };
            rule.update(&batch, &mut next);
        });
    }
}
