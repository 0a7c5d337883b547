//! CMA-ES (Hansen's (μ/μ_w, λ) evolution strategy with cumulative step-size adaptation and
//! rank-one plus rank-μ covariance updates), on the unit box `[0, 1]^n`: candidates are
//! clamped to the box before they are scored and told. Deterministic: generation `g`
//! draws from `Rng::new(seed, g)`, so a run is a pure function of its seed and its scores,
//! which is what lets the tuner resume from and merge its trial log.
//!
//! The parameter choices are those of Hansen, "The CMA Evolution Strategy: A Tutorial"
//! (arXiv:1604.00772), table 1, with positive recombination weights only (no active
//! update); σ is capped at 1 (the whole box).

use crate::rng::Rng;
use nalgebra::{DMatrix, DVector};

/// The strategy's state between generations.
#[derive(Debug, Clone)]
pub struct Cmaes {
    n: usize,
    lambda: usize,
    weights: Vec<f64>,
    mueff: f64,
    cc: f64,
    cs: f64,
    c1: f64,
    cmu: f64,
    damps: f64,
    chi_n: f64,
    seed: u64,
    /// Generations told so far.
    pub generation: u64,
    /// Mean of the search distribution.
    pub mean: DVector<f64>,
    /// Global step size.
    pub sigma: f64,
    cov: DMatrix<f64>,
    b: DMatrix<f64>,
    d: DVector<f64>,
    pc: DVector<f64>,
    ps: DVector<f64>,
}

/// The default population size for `n` parameters: 4 + ⌊3 ln n⌋.
pub fn default_popsize(n: usize) -> usize {
    4 + (3.0 * (n.max(1) as f64).ln()).floor() as usize
}

impl Cmaes {
    /// A strategy in `n = x0.len()` dimensions around `x0` with step `sigma0` and
    /// population `lambda` (≥ 2).
    pub fn new(x0: &[f64], sigma0: f64, lambda: usize, seed: u64) -> Cmaes {
        let n = x0.len();
        let nf = n as f64;
        let lambda = lambda.max(2);
        let mu = lambda / 2;
        let raw: Vec<f64> = (0..mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - ((i + 1) as f64).ln())
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mueff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let cc = (4.0 + mueff / nf) / (nf + 4.0 + 2.0 * mueff / nf);
        let cs = (mueff + 2.0) / (nf + mueff + 5.0);
        let c1 = 2.0 / ((nf + 1.3).powi(2) + mueff);
        let cmu = (1.0 - c1).min(2.0 * (mueff - 2.0 + 1.0 / mueff) / ((nf + 2.0).powi(2) + mueff));
        let damps = 1.0 + 2.0 * (((mueff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + cs;
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        Cmaes {
            n,
            lambda,
            weights,
            mueff,
            cc,
            cs,
            c1,
            cmu,
            damps,
            chi_n,
            seed,
            generation: 0,
            mean: DVector::from_column_slice(x0),
            sigma: sigma0,
            cov: DMatrix::identity(n, n),
            b: DMatrix::identity(n, n),
            d: DVector::from_element(n, 1.0),
            pc: DVector::zeros(n),
            ps: DVector::zeros(n),
        }
    }

    /// Population size λ.
    pub fn popsize(&self) -> usize {
        self.lambda
    }

    /// This generation's λ draws from N(m, σ²C), before clamping.
    pub fn ask_raw(&self) -> Vec<Vec<f64>> {
        let mut rng = Rng::new(self.seed, self.generation);
        (0..self.lambda)
            .map(|_| {
                let z = DVector::from_fn(self.n, |_, _| rng.normal());
                let y = &self.b * z.component_mul(&self.d);
                (&self.mean + self.sigma * y).iter().copied().collect()
            })
            .collect()
    }

    /// This generation's λ candidates, clamped to `[0, 1]^n` (what is scored).
    pub fn ask(&self) -> Vec<Vec<f64>> {
        self.ask_raw()
            .into_iter()
            .map(|x| x.iter().map(|v| v.clamp(0.0, 1.0)).collect())
            .collect()
    }

    /// Updates the distribution from the scores of this generation's candidates (as
    /// [`Cmaes::ask`] gave them; lower is better, ties go to the earlier candidate). The
    /// update uses the unclamped draws, so that clamping does not shrink the spread at a
    /// bound; a draw outside the box is ranked with a penalty of its squared distance from
    /// the box, which keeps the mean inside.
    pub fn tell(&mut self, scores: &[f64]) {
        let xs = self.ask_raw();
        let penalized: Vec<f64> = xs
            .iter()
            .zip(scores)
            .map(|(x, s)| {
                s + x
                    .iter()
                    .map(|v| (v - v.clamp(0.0, 1.0)).powi(2))
                    .sum::<f64>()
            })
            .collect();
        let scores = &penalized;
        let mut order: Vec<usize> = (0..xs.len()).collect();
        order.sort_by(|&a, &b| scores[a].total_cmp(&scores[b]).then(a.cmp(&b)));
        let old = self.mean.clone();
        let sel: Vec<DVector<f64>> = order[..self.weights.len()]
            .iter()
            .map(|&i| DVector::from_column_slice(&xs[i]))
            .collect();
        self.mean = sel
            .iter()
            .zip(&self.weights)
            .fold(DVector::zeros(self.n), |m, (x, w)| m + *w * x);
        let step = (&self.mean - &old) / self.sigma;
        // C^{-1/2} step = B D^{-1} Bᵀ step
        let inv_sqrt =
            &self.b * DMatrix::from_diagonal(&self.d.map(|v| 1.0 / v)) * self.b.transpose();
        self.ps = (1.0 - self.cs) * &self.ps
            + (self.cs * (2.0 - self.cs) * self.mueff).sqrt() * (&inv_sqrt * &step);
        let gen = (self.generation + 1) as f64;
        let ps_norm = self.ps.norm();
        let hsig = ps_norm / (1.0 - (1.0 - self.cs).powf(2.0 * gen)).sqrt() / self.chi_n
            < 1.4 + 2.0 / (self.n as f64 + 1.0);
        let h = if hsig { 1.0 } else { 0.0 };
        self.pc = (1.0 - self.cc) * &self.pc
            + h * (self.cc * (2.0 - self.cc) * self.mueff).sqrt() * &step;
        let mut rank_mu = DMatrix::zeros(self.n, self.n);
        for (x, w) in sel.iter().zip(&self.weights) {
            let y = (x - &old) / self.sigma;
            rank_mu += *w * &y * y.transpose();
        }
        let delta_h = (1.0 - h) * self.cc * (2.0 - self.cc);
        self.cov = (1.0 - self.c1 - self.cmu) * &self.cov
            + self.c1 * (&self.pc * self.pc.transpose() + delta_h * &self.cov)
            + self.cmu * rank_mu;
        self.sigma *= ((self.cs / self.damps) * (ps_norm / self.chi_n - 1.0)).exp();
        self.sigma = self.sigma.min(1.0);
        self.decompose();
        self.generation += 1;
    }

    fn decompose(&mut self) {
        let sym = (&self.cov + self.cov.transpose()) * 0.5;
        let eig = nalgebra::SymmetricEigen::new(sym);
        self.b = eig.eigenvectors;
        self.d = eig.eigenvalues.map(|v| v.max(1e-20).sqrt());
        self.cov = &self.b * DMatrix::from_diagonal(&self.d.map(|v| v * v)) * self.b.transpose();
    }
}
