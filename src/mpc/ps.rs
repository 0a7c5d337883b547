//! Predictive Sampling's update rule: the next nominal is the lowest-cost candidate, unless
//! it improves on the nominal by less than a margin (`planner.ps_margin`, or a number of the
//! costs' robust spreads with `planner.ps_margin_spread`), then the nominal stays. No state.

use super::planner::{Batch, Next, UpdateRule};
use super::pool::DIVERGED_COST;
use crate::config::PlannerConfig;
use crate::task::SamplingShape;

/// Predictive Sampling (stateless).
#[derive(Debug, Clone, Copy, Default)]
pub struct Ps;

impl Ps {
    /// The candidate the next nominal is a copy of: [`ps_choice`] with [`margin`].
    pub fn pick(
        cfg: &PlannerConfig,
        shape: SamplingShape,
        costs: &[f64],
        best: usize,
        spread: f64,
    ) -> usize {
        ps_choice(costs, best, margin(cfg, shape, costs, spread))
    }
}

impl UpdateRule for Ps {
    fn update(&mut self, b: &Batch<'_>, next: &mut Next<'_>) {
        let pick = Ps::pick(b.cfg, b.shape, b.costs, b.best, b.spread);
        // The pick is the plan: one copy, no weighted average of one weight.
        next.nominal.assign(&b.candidates[pick]);
    }
}

/// Predictive Sampling's margin for this iteration, as a share of the nominal's cost
/// (`costs[0]`): where the task's sampling shape lets it apply (`shape.ps_margin`),
/// `planner.ps_margin`, or with `planner.ps_margin_spread` > 0 that many of the costs'
/// robust spreads (`spread`) over |nominal cost|; 0 where the shape does not.
pub fn margin(cfg: &PlannerConfig, shape: SamplingShape, costs: &[f64], spread: f64) -> f64 {
    let nominal = costs.first().copied().unwrap_or(0.0).abs();
    if !shape.ps_margin {
        0.0
    } else if cfg.ps_margin_spread > 0.0 {
        // A diverged nominal never stays.
        if nominal > 0.0 && nominal < DIVERGED_COST {
            cfg.ps_margin_spread * spread / nominal
        } else {
            0.0
        }
    } else {
        cfg.ps_margin
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nominal_stays_within_the_margin() {
        let mut cfg = crate::config::Config::default().planner;
        cfg.ps_margin = 0.1;
        cfg.ps_margin_spread = 0.0;
        let shape = SamplingShape::default();
        // 5 % better than the nominal: kept under a 10 % margin, taken without one.
        assert_eq!(Ps::pick(&cfg, shape, &[1.0, 0.95, 2.0], 1, 0.0), 0);
        assert_eq!(Ps::pick(&cfg, shape, &[1.0, 0.85, 2.0], 1, 0.0), 1);
        cfg.ps_margin = 0.0;
        assert_eq!(Ps::pick(&cfg, shape, &[1.0, 0.95, 2.0], 1, 0.0), 1);
    }
}
