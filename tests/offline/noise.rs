//! The candidates' noise correlated over the knots (`planner.noise_correlation`): known
//! answers for the AR(1) chain's draw and its density.

use singulate::config::Config;
use singulate::mpc::noise::{coord_sigma, log_density, sample};
use singulate::plan::pose::KNOT_DIM;
use singulate::task::SamplingShape;

const KNOTS: usize = 4;

/// The embedded defaults with every candidate perturbing both arms from the narrow Gaussian
/// (so each coordinate's std is its configured σ1) at correlation `rho`.
fn cfg(rho: f64) -> Config {
    let mut c = Config::load(None, &[]).unwrap();
    c.planner.alternate_arms = false;
    c.planner.p_explore = 0.0;
    c.planner.noise_correlation = rho;
    c
}

fn sigma1(c: &Config) -> Vec<f64> {
    (0..KNOTS * KNOT_DIM)
        .map(|j| coord_sigma(&c.planner, j % KNOT_DIM, false))
        .collect()
}

/// Iteration 3's draw for `n` candidates, shape `[n][KNOTS * KNOT_DIM]`.
fn draw(c: &Config, n: usize) -> Vec<f64> {
    let s = sigma1(c);
    let mut noise = vec![0.0; n * s.len()];
    let mut wide = vec![false; n];
    sample(
        &c.planner,
        3,
        &s,
        SamplingShape::default(),
        &mut noise,
        &mut wide,
    );
    noise
}

#[test]
fn correlated_draw_is_the_ar1_chain_over_the_independent_one() {
    let (rho, n) = (0.8, 6);
    let (free, chained) = (draw(&cfg(0.0), n), draw(&cfg(rho), n));
    let s = sigma1(&cfg(rho));
    let dim = KNOTS * KNOT_DIM;
    let k = (1.0 - rho * rho).sqrt();
    for i in 0..n {
        let mut u = [0.0; KNOT_DIM];
        for kn in 0..KNOTS {
            for j in 0..KNOT_DIM {
                let c = i * dim + kn * KNOT_DIM + j;
                let z = free[c] / s[kn * KNOT_DIM + j];
                u[j] = if kn == 0 { z } else { rho * u[j] + k * z };
                let want = u[j] * s[kn * KNOT_DIM + j];
                assert!(
                    (chained[c] - want).abs() < 1e-12,
                    "candidate {i} knot {kn} coord {j}: {} against {want}",
                    chained[c]
                );
            }
        }
    }
    // The nominal stays noise-free.
    assert!(chained[..dim].iter().all(|x| *x == 0.0));
}

#[test]
fn correlated_draw_keeps_each_knots_std_and_correlates_its_neighbours() {
    let (rho, n) = (0.8, 4001);
    let c = cfg(rho);
    let noise = draw(&c, n);
    let s = sigma1(&c);
    let dim = KNOTS * KNOT_DIM;
    // The right pad's z (coordinate 8): standardized draws per knot.
    let j = 8;
    let u = |kn: usize| -> Vec<f64> {
        (1..n)
            .map(|i| noise[i * dim + kn * KNOT_DIM + j] / s[kn * KNOT_DIM + j])
            .collect()
    };
    let corr = |a: &[f64], b: &[f64]| {
        let m = a.len() as f64;
        let (ma, mb) = (a.iter().sum::<f64>() / m, b.iter().sum::<f64>() / m);
        let cov = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - ma) * (y - mb))
            .sum::<f64>()
            / m;
        let va = a.iter().map(|x| (x - ma).powi(2)).sum::<f64>() / m;
        let vb = b.iter().map(|y| (y - mb).powi(2)).sum::<f64>() / m;
        (cov / (va * vb).sqrt(), va.sqrt())
    };
    let knots: Vec<Vec<f64>> = (0..KNOTS).map(u).collect();
    for (kn, k) in knots.iter().enumerate() {
        // 4000 draws: the std's standard error is about 1.1 %; allow 5 %.
        let (_, sd) = corr(k, k);
        assert!(
            (sd - 1.0).abs() < 0.05,
            "knot {kn}: std {sd} of the configured"
        );
    }
    // Correlation rho between neighbours, rho^2 two knots apart (standard error ~0.01-0.015).
    let (c01, _) = corr(&knots[0], &knots[1]);
    let (c02, _) = corr(&knots[0], &knots[2]);
    let (c13, _) = corr(&knots[1], &knots[3]);
    assert!((c01 - rho).abs() < 0.04, "neighbours {c01}");
    assert!((c02 - rho * rho).abs() < 0.05, "two apart {c02}");
    assert!((c13 - rho * rho).abs() < 0.05, "two apart {c13}");
    // Without correlation the knots are independent.
    let free = draw(&cfg(0.0), n);
    let f = |kn: usize| -> Vec<f64> { (1..n).map(|i| free[i * dim + kn * KNOT_DIM + j]).collect() };
    let (c, _) = corr(&f(0), &f(1));
    assert!(c.abs() < 0.05, "independent knots correlate {c}");
}

#[test]
fn correlated_density_is_the_ar1_gaussian() {
    // One coordinate moves (the right pad's z), the others stay 0: the density of that
    // chain is the Gaussian with the AR(1) precision (1/(1 − ρ²)) tridiag(−ρ; 1, 1 + ρ², …, 1)
    // over the standardized draws. Compared as differences between two deltas, so constants
    // cancel.
    let rho = 0.7;
    let c = cfg(rho);
    let s = sigma1(&c);
    let dim = KNOTS * KNOT_DIM;
    let j = 8;
    let exact = |u: &[f64; KNOTS]| {
        let mut q = 0.0;
        for a in 0..KNOTS {
            let diag = if a == 0 || a == KNOTS - 1 {
                1.0
            } else {
                1.0 + rho * rho
            };
            q += diag * u[a] * u[a];
            if a + 1 < KNOTS {
                q -= 2.0 * rho * u[a] * u[a + 1];
            }
        }
        -0.5 * q / (1.0 - rho * rho)
    };
    let delta = |u: &[f64; KNOTS]| {
        let mut d = vec![0.0; dim];
        for kn in 0..KNOTS {
            d[kn * KNOT_DIM + j] = u[kn] * s[kn * KNOT_DIM + j];
        }
        d
    };
    let shape = SamplingShape::default();
    let (a, b) = ([0.3, 0.9, -0.4, 1.2], [-1.0, 0.2, 0.5, 0.1]);
    let la = log_density(&c.planner, &s, shape, &delta(&a)).unwrap();
    let lb = log_density(&c.planner, &s, shape, &delta(&b)).unwrap();
    let want = exact(&a) - exact(&b);
    assert!((la - lb - want).abs() < 1e-9, "{} against {want}", la - lb);
    // A smooth offset (the same on every knot) is likelier than a zig-zag of the same size
    // under correlation, equally likely without it.
    let (flat, zig) = ([1.0; KNOTS], [1.0, -1.0, 1.0, -1.0]);
    let lf = log_density(&c.planner, &s, shape, &delta(&flat)).unwrap();
    let lz = log_density(&c.planner, &s, shape, &delta(&zig)).unwrap();
    assert!(lf > lz + 1.0, "flat {lf}, zig-zag {lz}");
    let c0 = cfg(0.0);
    let lf0 = log_density(&c0.planner, &s, shape, &delta(&flat)).unwrap();
    let lz0 = log_density(&c0.planner, &s, shape, &delta(&zig)).unwrap();
    assert!((lf0 - lz0).abs() < 1e-12);
}

#[test]
fn noise_correlation_out_of_range_is_refused_by_name() {
    for bad in ["1.0", "-0.1", "nan"] {
        let e = Config::load(None, &[format!("planner.noise_correlation={bad}")])
            .err()
            .unwrap_or_else(|| panic!("{bad} accepted"));
        assert!(
            format!("{e:#}").contains("planner.noise_correlation"),
            "{bad}: {e:#}"
        );
    }
}
