//! MPPI's update rule: softmax weights of the candidates' costs at the temperature λ (with
//! Biased-MPPI's importance ratios when candidates were drawn around proposals), the next
//! nominal their weighted mean; `mppi` adapts λ by the evolutionary temperature rule on η,
//! `mppi-fixed` keeps it.

use super::planner::{Batch, Next, UpdateRule};
use super::sampling::weighted_mean;
use crate::config::{PlannerConfig, PlannerKind};

/// MPPI's state: the temperature and the last weights.
#[derive(Debug, Clone)]
pub struct Mppi {
    /// The temperature λ.
    pub lambda: f64,
    weights: Vec<f64>,
}

impl Mppi {
    /// At `planner.lambda_init`, for `n` candidates.
    pub fn new(cfg: &PlannerConfig, n: usize) -> Self {
        Mppi {
            lambda: cfg.lambda_init,
            weights: vec![0.0; n],
        }
    }

    /// For `n` candidates.
    pub fn resize(&mut self, n: usize) {
        self.weights.resize(n, 0.0);
    }

    /// The last weights.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Weighs `costs` at λ (times the importance ratios `log_ratio` when given); with
    /// `adapt`, then moves λ by [`adapt_temperature`]. Returns η.
    pub fn weigh(
        &mut self,
        cfg: &PlannerConfig,
        adapt: bool,
        costs: &[f64],
        log_ratio: Option<&[f64]>,
    ) -> f64 {
        self.weights.fill(0.0);
        let eta = match log_ratio {
            Some(r) => biased_mppi_weights(costs, r, self.lambda, &mut self.weights),
            None => mppi_weights(costs, self.lambda, &mut self.weights),
        };
        if adapt {
            self.lambda = adapt_temperature(cfg, self.lambda, eta);
        }
        eta
    }
}

impl UpdateRule for Mppi {
    fn wants_log_ratios(&self) -> bool {
        true
    }

    fn update(&mut self, b: &Batch<'_>, next: &mut Next<'_>) {
        let adapt = b.cfg.kind == PlannerKind::Mppi;
        next.report.eta = self.weigh(b.cfg, adapt, b.costs, b.log_ratio);
        next.report.lambda = self.lambda;
        weighted_mean(&self.weights, b.candidates, b.base, next.nominal);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_peaked_softmax_cools_and_a_flat_one_warms() {
        let mut cfg = crate::config::Config::default().planner;
        (cfg.eta_min, cfg.eta_max) = (1.5, 3.0);
        (cfg.lambda_min, cfg.lambda_max) = (1e-6, 1e6);
        let mut m = Mppi::new(&cfg, 4);
        m.lambda = 1.0;
        // All equal: η = 4 above the band, λ falls; the weights are uniform.
        let eta = m.weigh(&cfg, true, &[2.0; 4], None);
        assert_eq!(eta, 4.0);
        assert_eq!(m.lambda, cfg.lambda_decrease);
        assert!(m.weights().iter().all(|w| (w - 0.25).abs() < 1e-15));
        // One far below the rest: η ≈ 1 under the band, λ rises; fixed keeps it.
        let before = m.lambda;
        m.weigh(&cfg, true, &[0.0, 50.0, 50.0, 50.0], None);
        assert_eq!(m.lambda, before * cfg.lambda_increase);
        let kept = m.lambda;
        m.weigh(&cfg, false, &[0.0, 50.0, 50.0, 50.0], None);
        assert_eq!(m.lambda, kept);
    }
}
