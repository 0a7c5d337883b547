//! Annealed sampling, after DIAL-MPC (arXiv 2409.15610): one replan refines the plan in
//! `planner.anneal_passes` passes instead of one. Pass 0 samples around the warm start as a
//! single-pass replan does; each later pass samples around the previous pass's result,
//! with the noise shrunk by `planner.anneal_decay` per pass, and within a pass the far
//! knots noisier than the near ones (`planner.anneal_horizon`). The replan's rollout
//! budget N is split evenly over the passes, so a replan costs what it did. Any update rule
//! (PS, MPPI, CEM) does each pass's update; with one pass nothing here runs.

use crate::config::PlannerConfig;
use crate::plan::KNOT_DIM;

/// The noise scale of pass `pass` on knot `knot` of a plan of `knots`:
/// `decay^pass × ((1 − horizon) + horizon × knot / (knots − 1))` — shrinking over the
/// passes and growing along the plan (knot 0 at 1 − horizon, the last knot at 1).
pub fn scale(cfg: &PlannerConfig, pass: usize, knot: usize, knots: usize) -> f64 {
    let along = if knots > 1 {
        knot as f64 / (knots - 1) as f64
    } else {
        1.0
    };
    let h = cfg.anneal_horizon;
    cfg.anneal_decay.powi(pass as i32) * ((1.0 - h) + h * along)
}

/// Candidates per pass when a replan of `n` rollouts makes `passes` passes: `n / passes`
/// (at least 2: the nominal and one sample), never more than `n`.
pub fn per_pass(n: usize, passes: usize) -> usize {
    (n / passes.max(1)).max(2).min(n)
}

/// The noise stream of `pass` of planner iteration `iteration`: pass 0 draws the
/// iteration's own stream (what a single-pass replan draws), later passes streams of
/// their own.
pub fn stream(iteration: u64, pass: usize) -> u64 {
    match pass {
        0 => iteration,
        p => iteration ^ ((p as u64) << 56),
    }
}

/// Scales drawn noise (`[candidates][knots × KNOT_DIM]`) in place by [`scale`] for `pass`.
pub fn shape_noise(cfg: &PlannerConfig, pass: usize, knots: usize, noise: &mut [f64]) {
    let dim = knots * KNOT_DIM;
    for cand in noise.chunks_mut(dim) {
        for (k, knot) in cand.chunks_mut(KNOT_DIM).enumerate() {
            let s = scale(cfg, pass, k, knots);
            for v in knot {
                *v *= s;
            }
        }
    }
}
