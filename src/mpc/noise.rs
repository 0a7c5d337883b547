//! The noise of the candidates: a mixture of two Gaussians (narrow σ1 and, with
//! probability `p_explore`, wide σ2) per knot coordinate, shaped by what the task asks for
//! (a scale per coordinate, and optionally the two effectors' first pose coordinates drawn
//! as a common and a differential move), and optionally correlated from knot to knot
//! (`planner.noise_correlation`, an AR(1) chain).

use crate::config::PlannerConfig;
use crate::plan::{KNOT_DIM, POSE_DIM};
use crate::rng::Rng;
use crate::task::SamplingShape;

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

/// The task's scale on knot coordinate `j`'s std (0..12): `shape.sigma_scale[j]`.
pub fn shape_scale(shape: SamplingShape, j: usize) -> f64 {
    shape.sigma_scale[j % KNOT_DIM]
}

/// Draws iteration `iteration`'s noise for `wide.len()` candidates of `dim` coordinates into
/// `noise` (shape `[candidates][dim]`) and marks in `wide` which used the wide Gaussian.
/// Candidate 0 (the nominal) gets none. The draw depends only on `cfg.seed`, `iteration`,
/// `sigma1` and `shape`.
pub fn sample(
    cfg: &PlannerConfig,
    iteration: u64,
    sigma1: &[f64],
    shape: SamplingShape,
    noise: &mut [f64],
    wide: &mut [bool],
) {
    let dim = sigma1.len();
    let mut rng = Rng::new(cfg.seed, iteration);
    for i in 0..wide.len() {
        let w = i > 0 && rng.uniform() < cfg.p_explore;
        wide[i] = w;
        // With `alternate_arms`, candidate i perturbs only arm i % 2, so each sample's cost
        // difference is credited to one arm (better credit assignment).
        let arm_only = (cfg.alternate_arms && shape.coupling.is_none()).then_some(i % 2);
        // Each coordinate's standardized draw on the knot before (the AR(1) chain).
        let mut prev = [0.0; KNOT_DIM];
        for c in 0..dim {
            let z = chain(cfg.noise_correlation, rng.normal(), c, &mut prev);
            let s = if w {
                coord_sigma(cfg, c % KNOT_DIM, true)
            } else {
                sigma1[c]
            };
            let arm = (c % KNOT_DIM) / POSE_DIM;
            let on = i != 0 && arm_only.is_none_or(|a| a == arm);
            let scale = shape_scale(shape, c % KNOT_DIM);
            noise[i * dim + c] = if on { z * s * scale } else { 0.0 };
        }
        if let Some(c) = shape.coupling {
            couple(&mut noise[i * dim..(i + 1) * dim], c.k, c.coords);
        }
    }
}

/// Knot coordinate `c`'s standardized draw from the fresh normal `z`: with a correlation
/// `rho` above 0 the AR(1) chain over the knots, `rho u + sqrt(1 − rho²) z` with `u` the
/// coordinate's draw on the knot before (kept in `prev`), so every knot's draw has unit
/// variance and neighbouring knots correlation `rho`; the first knot, and every knot at
/// `rho` = 0, is `z`.
fn chain(rho: f64, z: f64, c: usize, prev: &mut [f64; KNOT_DIM]) -> f64 {
    if rho == 0.0 {
        return z;
    }
    let j = c % KNOT_DIM;
    let u = if c < KNOT_DIM {
        z
    } else {
        rho * prev[j] + (1.0 - rho * rho).sqrt() * z
    };
    prev[j] = u;
    u
}

/// Turns one candidate's noise on an effector's first `n` pose coordinates into a common
/// move and a differential: the first effector's draw becomes the common move c and the
/// second's the differential d; first = c + k d, second = c − k d (the coordinates past `n`
/// stay independent).
fn couple(noise: &mut [f64], k: f64, n: usize) {
    for knot in noise.chunks_exact_mut(KNOT_DIM) {
        for j in 0..n {
            let (c, d) = (knot[j], knot[POSE_DIM + j]);
            knot[j] = c + k * d;
            knot[POSE_DIM + j] = c - k * d;
        }
    }
}

/// Coordinate `j` (0..12) of the independent draw behind one knot's noise `d` (shape
/// `[KNOT_DIM]`), the inverse of [`couple`]: on the coupled coordinates the first
/// effector's is the common move c = (l + r)/2 and the second's the differential
/// d = (l − r)/(2k); every other coordinate is its own draw.
pub fn independent_coord(shape: SamplingShape, d: &[f64], j: usize) -> f64 {
    let coords = shape.coupling.map_or(0, |c| c.coords);
    match (shape.coupling, j % POSE_DIM < coords, j / POSE_DIM) {
        (Some(_), true, 0) => 0.5 * (d[j] + d[j + POSE_DIM]),
        (Some(c), true, _) => 0.5 * (d[j - POSE_DIM] - d[j]) / c.k,
        _ => d[j],
    }
}

/// Log-density (up to a constant shared by every candidate) of the noise that turns a
/// centre into `u`, with `delta = u − centre` of shape `[knots * KNOT_DIM]`: the two-Gaussian
/// mixture (narrow σ1 with probability 1 − p_explore, wide σ2) over the AR(1) chain of the
/// knots (`planner.noise_correlation`: each knot's standardized noise conditional on the
/// previous knot's), scaled and coupled as `shape` says. `None` when a std is zero (no
/// density). Like the ratios it feeds, it ignores the clamp to the bounds after the draw.
pub fn log_density(
    cfg: &PlannerConfig,
    sigma1: &[f64],
    shape: SamplingShape,
    delta: &[f64],
) -> Option<f64> {
    let mut narrow = 0.0;
    let mut wide = 0.0;
    // The standardized draws on the knot before, per component (the AR(1) chain): a knot's
    // density is the chain's conditional given the knot before, whose constant factor
    // 1/sqrt(1 − rho²) is the same for every candidate and cancels in ratios.
    let rho = cfg.noise_correlation;
    let (mut prev_n, mut prev_w) = ([0.0; KNOT_DIM], [0.0; KNOT_DIM]);
    for (kn, d) in delta.chunks_exact(KNOT_DIM).enumerate() {
        for j in 0..KNOT_DIM {
            // Back to the independent draw: the coupling is linear, so its Jacobian is the
            // same for every centre and cancels in ratios.
            let z = independent_coord(shape, d, j);
            let scale = shape_scale(shape, j);
            let s1 = sigma1[kn * KNOT_DIM + j] * scale;
            let s2 = coord_sigma(cfg, j, true) * scale;
            if s1 <= 0.0 || s2 <= 0.0 {
                return None;
            }
            let (un, uw) = (z / s1, z / s2);
            let (en, ew) = if rho == 0.0 || kn == 0 {
                (un, uw)
            } else {
                let k = (1.0 - rho * rho).sqrt();
                ((un - rho * prev_n[j]) / k, (uw - rho * prev_w[j]) / k)
            };
            (prev_n[j], prev_w[j]) = (un, uw);
            narrow += -0.5 * en * en - s1.ln();
            wide += -0.5 * ew * ew - s2.ln();
        }
    }
    let (pn, pw) = (1.0 - cfg.p_explore, cfg.p_explore);
    let terms = [(pn, narrow), (pw, wide)];
    Some(log_sum_exp(
        terms
            .iter()
            .filter(|(p, _)| *p > 0.0)
            .map(|(p, l)| p.ln() + l),
    ))
}

/// log Σ exp(xᵢ), stable.
pub fn log_sum_exp(xs: impl Iterator<Item = f64> + Clone) -> f64 {
    let m = xs.clone().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    m + xs.map(|x| (x - m).exp()).sum::<f64>().ln()
}
