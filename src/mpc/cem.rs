//! CEM's update rule: the elites (the `planner.elite_frac` lowest-cost candidates, at least
//! two) weigh equally, the next nominal is their mean, and the narrow noise std Σ1 is refit
//! on them (diagonal, optionally smoothed by `planner.cem_smoothing`, floored at
//! `planner.sigma_min`).

use super::planner::{Batch, Next, UpdateRule};
use super::sampling::weighted_mean;
use crate::config::PlannerConfig;
use crate::plan::{Plan, KNOT_DIM};
use crate::task::SamplingShape;

/// CEM's state: the candidates' order by cost (kept between iterations: the sort is stable,
/// so ties keep the last order), the elites' weights and the refit's scratch.
#[derive(Debug, Clone)]
pub struct Cem {
    order: Vec<usize>,
    weights: Vec<f64>,
    /// Scratch: one elite's deviation from the new mean, shape `[knots * KNOT_DIM]`.
    delta: Vec<f64>,
    /// Scratch: the elites' summed squared draws per knot coordinate.
    refit_var: Vec<f64>,
}

impl Cem {
    /// For `n` candidates of `dim` coordinates.
    pub fn new(n: usize, dim: usize) -> Self {
        Cem {
            order: (0..n).collect(),
            weights: vec![0.0; n],
            delta: vec![0.0; dim],
            refit_var: vec![0.0; dim],
        }
    }

    /// For `n` candidates (the order starts over).
    pub fn resize(&mut self, n: usize) {
        self.weights.resize(n, 0.0);
        self.order = (0..n).collect();
    }

    /// The last weights (1/n_e on the elites, 0 elsewhere).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Weighs the elites of `costs` equally.
    pub fn elites(&mut self, cfg: &PlannerConfig, costs: &[f64]) {
        let n = costs.len();
        self.weights.fill(0.0);
        self.order.sort_by(|&a, &b| costs[a].total_cmp(&costs[b]));
        let ne = ((cfg.elite_frac * n as f64).round() as usize).clamp(2, n);
        for &i in &self.order[..ne] {
            self.weights[i] = 1.0 / ne as f64;
        }
    }

    /// Diagonal refit of `sigma1` on the elites of `candidates` around their mean `mean`,
    /// blended with the previous `sigma1` by `planner.cem_smoothing` (on the variance) and
    /// floored at sigma_min. Σ1 is the std of the independent draw that `noise::sample`
    /// scales and couples, so the refit undoes both before it measures the spread:
    /// - the task's scale (`noise::shape_scale`), which the next draw applies again: divided
    ///   out, so a scale < 1 narrows each draw once instead of shrinking Σ1 by that factor
    ///   at every iteration it lasts;
    /// - the task's coupling (`noise::independent_coord`): on the coupled coordinates the
    ///   first effector's Σ1 is refit on the elites' common move (l + r)/2 and the second's
    ///   on their differential (l − r)/(2k), not on l and r.
    pub fn refit(
        &mut self,
        cfg: &PlannerConfig,
        shape: SamplingShape,
        candidates: &[Plan],
        mean: &Plan,
        sigma1: &mut [f64],
    ) {
        let Self {
            weights,
            delta,
            refit_var,
            ..
        } = self;
        refit_var.fill(0.0);
        let mut ne = 0.0;
        for (i, _) in weights.iter().enumerate().filter(|(_, w)| **w > 0.0) {
            ne += 1.0;
            let p = &candidates[i];
            for ((d, v), m) in delta.iter_mut().zip(&p.values).zip(&mean.values) {
                *d = v - m;
            }
            for (kn, d) in delta.chunks_exact(KNOT_DIM).enumerate() {
                for j in 0..KNOT_DIM {
                    let z = super::noise::independent_coord(shape, d, j);
                    refit_var[kn * KNOT_DIM + j] += z * z;
                }
            }
        }
        let keep = cfg.cem_smoothing;
        for (c, s) in sigma1.iter_mut().enumerate() {
            let scale = super::noise::shape_scale(shape, c % KNOT_DIM);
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

impl UpdateRule for Cem {
    fn update(&mut self, b: &Batch<'_>, next: &mut Next<'_>) {
        self.elites(b.cfg, b.costs);
        weighted_mean(&self.weights, b.candidates, b.base, next.nominal);
        self.refit(b.cfg, b.shape, b.candidates, next.nominal, next.sigma1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_elites_set_the_mean_and_the_refit_their_spread() {
        let mut cfg = crate::config::Config::default().planner;
        cfg.elite_frac = 0.5;
        cfg.sigma_min = 1e-9;
        cfg.cem_smoothing = 0.0;
        let plan = |v: f64| Plan::constant(0.0, 0.1, 2, cfg.interpolation, &[v; KNOT_DIM]);
        // The two cheapest sit at ±0.2 around 1: mean 1, std 0.2 on every coordinate.
        let cands = [plan(5.0), plan(0.8), plan(1.2), plan(-3.0)];
        let mut cem = Cem::new(4, 2 * KNOT_DIM);
        cem.elites(&cfg, &[3.0, 1.0, 2.0, 4.0]);
        assert_eq!(cem.weights(), &[0.0, 0.5, 0.5, 0.0]);
        let mut mean = plan(0.0);
        weighted_mean(cem.weights(), &cands, &cands[0], &mut mean);
        assert!(mean.values.iter().all(|v| (v - 1.0).abs() < 1e-12));
        let mut sigma1 = vec![1.0; 2 * KNOT_DIM];
        cem.refit(&cfg, SamplingShape::default(), &cands, &mean, &mut sigma1);
        assert!(sigma1.iter().all(|s| (s - 0.2).abs() < 1e-12), "{sigma1:?}");
    }
}
