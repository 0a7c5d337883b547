//! The report of `singulate perf`: every round's figures, the ratios made of them, and their
//! medians over the rounds.

use super::{median, StepBreakdown, StepLoad};
use crate::config::Config;
use serde::Serialize;

/// The contract's perf object.
#[derive(Debug, Clone, Serialize)]
pub struct PerfReport {
    /// Plain `mj_step` on the planning model (planner.dt_s), one thread, fixed controls.
    pub bare_steps_per_s: f64,
    /// Plain `mj_step` on the plant model (2 ms), one thread.
    pub bare_steps_per_s_plant_dt: f64,
    /// Rollout steps/s of a one-thread pool (controller + cost included).
    pub rollout_steps_per_s_per_worker: f64,
    /// Rollout steps/s of the full pool.
    pub rollout_steps_per_s_pool: f64,
    /// Pool rollout throughput / (bare × workers).
    pub pool_efficiency: f64,
    /// Plain `mj_step` on the planning model in `workers` threads at once, total steps/s:
    /// what the machine's cores give together (shared caches, clocks, the hypervisor).
    pub bare_steps_per_s_parallel: f64,
    /// bare_steps_per_s_parallel / (bare × workers): the machine's own scaling.
    pub machine_scaling: f64,
    /// Pool rollout throughput / bare_steps_per_s_parallel: the pool's overhead alone.
    pub pool_vs_parallel_bare: f64,
    /// Where one rollout step's time goes (µs), one thread, the hold plan from the start.
    pub step_breakdown_us: StepBreakdown,
    /// Plain `mj_step` replaying the planner's own candidates (their recorded controls, from
    /// the same start state), 1 thread: bare physics on exactly the states rollouts visit.
    pub bare_steps_per_s_same_states: f64,
    /// Rollouts of the same candidates (controller + cost), 1 thread.
    pub rollout_steps_per_s_same_states: f64,
    /// rollout_steps_per_s_same_states / bare_steps_per_s_same_states: our overhead alone.
    pub rollout_vs_bare_same_states: f64,
    /// The same-states replay in `workers` threads at once, total steps/s.
    pub bare_steps_per_s_same_states_parallel: f64,
    /// bare_steps_per_s_same_states_parallel / (bare_steps_per_s_same_states × workers):
    /// the machine's scaling on contact-rich states.
    pub machine_scaling_same_states: f64,
    /// The full pool evaluating the same candidates as one fixed batch, over and over.
    pub pool_steps_per_s_same_states: f64,
    /// pool_steps_per_s_same_states / bare_steps_per_s_same_states_parallel: the pool
    /// against the same physics in as many threads.
    pub pool_vs_parallel_bare_same_states: f64,
    /// pool_steps_per_s_same_states / (bare_steps_per_s_same_states × workers): the
    /// issue's ratio, with the baseline and the pool on the same states.
    pub pool_efficiency_fixed_batch: f64,
    /// Share of the fixed-batch wall time × lanes spent inside rollouts (the rest is
    /// waiting: the batch's tail, wake-ups, the serial part).
    pub pool_busy_fixed_batch: f64,
    /// Plain `mj_step` replaying exactly the work the full pool did while planning in the
    /// same round (every candidate of every iteration, from their recorded controls),
    /// 1 thread: the baseline on the states planning visits (contacts with the boxes
    /// included), which the still arms of `bare_steps_per_s` do not.
    pub bare_steps_per_s_planning_states: f64,
    /// The same replay in `workers` threads at once, total steps/s.
    pub bare_steps_per_s_planning_states_parallel: f64,
    /// bare_steps_per_s_planning_states_parallel / (bare_steps_per_s_planning_states ×
    /// workers): the machine's scaling on that work.
    pub machine_scaling_planning_states: f64,
    /// rollout_steps_per_s_pool / (bare_steps_per_s_planning_states × workers): the issue's
    /// ratio with the pool and its baseline on the same work.
    pub pool_efficiency_planning_states: f64,
    /// rollout_steps_per_s_pool / bare_steps_per_s_planning_states_parallel.
    pub pool_vs_parallel_bare_planning_states: f64,
    /// MuJoCo's work per step on the still arms of `bare_steps_per_s`.
    pub step_load_still_arms: StepLoad,
    /// MuJoCo's work per step on the planning work of the last round.
    pub step_load_planning_states: StepLoad,
    /// Worker threads of the pool.
    pub workers: usize,
    /// Rollouts per iteration.
    pub rollouts: usize,
    /// Steps per rollout.
    pub horizon_steps: usize,
    /// Planner iterations per second at the configured N and horizon.
    pub replans_per_s: f64,
    /// `timing.steps_per_s` that models this host: the pool's planning steps/s per worker
    /// (`--set timing.steps_per_s=… --set timing.modeled_workers=…` to model it on purpose).
    pub calibrated_steps_per_s: f64,
    /// `timing.modeled_workers` that models this host (its rollout lanes).
    pub calibrated_modeled_workers: usize,
    /// Cores of this host.
    pub host_cores: usize,
}

/// The report's figures: each column's median over the rounds (a ratio is the median of the
/// rounds' ratios, not the ratio of the medians).
pub(super) fn report(
    cols: Columns,
    br: StepBreakdown,
    [still_load, planning_load]: [StepLoad; 2],
    cfg: &Config,
    workers: usize,
) -> PerfReport {
    let [b, bp, par, w1, wa, it, eff, scal, vs_par] = cols.general.map(|mut c| median(&mut c));
    let [same_bare, same_roll, same_par, same_ratio, same_scal, same_pool, same_pool_par, same_pool_eff, busy] =
        cols.same.map(|mut c| median(&mut c));
    let [plan_bare, plan_par, plan_eff, plan_vs_par, plan_scal] =
        cols.planning.map(|mut c| median(&mut c));
    PerfReport {
        bare_steps_per_s: b,
        bare_steps_per_s_plant_dt: bp,
        rollout_steps_per_s_per_worker: w1,
        rollout_steps_per_s_pool: wa,
        pool_efficiency: eff,
        bare_steps_per_s_parallel: par,
        machine_scaling: scal,
        pool_vs_parallel_bare: vs_par,
        step_breakdown_us: br,
        bare_steps_per_s_same_states: same_bare,
        rollout_steps_per_s_same_states: same_roll,
        rollout_vs_bare_same_states: same_ratio,
        bare_steps_per_s_same_states_parallel: same_par,
        machine_scaling_same_states: same_scal,
        pool_steps_per_s_same_states: same_pool,
        pool_vs_parallel_bare_same_states: same_pool_par,
        pool_efficiency_fixed_batch: same_pool_eff,
        pool_busy_fixed_batch: busy,
        bare_steps_per_s_planning_states: plan_bare,
        bare_steps_per_s_planning_states_parallel: plan_par,
        machine_scaling_planning_states: plan_scal,
        pool_efficiency_planning_states: plan_eff,
        pool_vs_parallel_bare_planning_states: plan_vs_par,
        step_load_still_arms: still_load,
        step_load_planning_states: planning_load,
        workers,
        rollouts: cfg.planner.rollouts,
        horizon_steps: cfg.planner.horizon_steps(),
        replans_per_s: it,
        calibrated_steps_per_s: wa / workers as f64,
        calibrated_modeled_workers: workers,
        host_cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
    }
}

/// What one round measured, each in steps (or replans) per second of wall time; `same_busy`
/// is the fixed batch's busy fraction.
pub(super) struct Round {
    pub(super) bare: f64,
    pub(super) bare_plant_dt: f64,
    pub(super) bare_parallel: f64,
    pub(super) pool_one: f64,
    pub(super) pool: f64,
    pub(super) replans_per_s: f64,
    pub(super) same_bare: f64,
    pub(super) same_rollouts: f64,
    pub(super) same_parallel: f64,
    pub(super) same_pool: f64,
    pub(super) same_busy: f64,
    pub(super) planning_bare: f64,
    pub(super) planning_parallel: f64,
}

/// Every round's figures, for medians over the rounds.
#[derive(Default)]
pub(super) struct Columns {
    general: [Vec<f64>; 9],
    same: [Vec<f64>; 9],
    planning: [Vec<f64>; 5],
}

impl Columns {
    /// One round's figures and the ratios made of them, with `w` workers.
    pub(super) fn push(&mut self, r: &Round, w: f64) {
        let general = [
            r.bare,
            r.bare_plant_dt,
            r.bare_parallel,
            r.pool_one,
            r.pool,
            r.replans_per_s,
            r.pool / (r.bare * w),
            r.bare_parallel / (r.bare * w),
            r.pool / r.bare_parallel,
        ];
        let same = [
            r.same_bare,
            r.same_rollouts,
            r.same_parallel,
            r.same_rollouts / r.same_bare,
            r.same_parallel / (r.same_bare * w),
            r.same_pool,
            r.same_pool / r.same_parallel,
            r.same_pool / (r.same_bare * w),
            r.same_busy,
        ];
        let (pb, pp) = (r.planning_bare, r.planning_parallel);
        let planning = [pb, pp, r.pool / (pb * w), r.pool / pp, pp / (pb * w)];
        for (c, v) in self.general.iter_mut().zip(general) {
            c.push(v);
        }
        for (c, v) in self.same.iter_mut().zip(same) {
            c.push(v);
        }
        for (c, v) in self.planning.iter_mut().zip(planning) {
            c.push(v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round(bare: f64, pool: f64) -> Round {
        Round {
            bare,
            bare_plant_dt: 5000.0,
            bare_parallel: 17000.0,
            pool_one: 7000.0,
            pool,
            replans_per_s: 20.0,
            same_bare: 9000.0,
            same_rollouts: 8100.0,
            same_parallel: 14400.0,
            same_pool: 12600.0,
            same_busy: 0.6,
            planning_bare: 12000.0,
            planning_parallel: 22800.0,
        }
    }

    /// The ratios on hand-picked figures, worked out by hand, with two workers.
    #[test]
    fn the_ratios_are_the_documented_ones_on_known_figures() {
        let mut cols = Columns::default();
        cols.push(&round(10000.0, 15000.0), 2.0);
        let r = report(
            cols,
            StepBreakdown::default(),
            Default::default(),
            &Config::default(),
            2,
        );
        for (got, want, what) in [
            (r.bare_steps_per_s, 10000.0, "bare"),
            (
                r.bare_steps_per_s_plant_dt,
                5000.0,
                "bare at the plant's dt",
            ),
            (r.rollout_steps_per_s_per_worker, 7000.0, "one worker"),
            (r.rollout_steps_per_s_pool, 15000.0, "pool"),
            (r.replans_per_s, 20.0, "replans"),
            (r.bare_steps_per_s_parallel, 17000.0, "bare, parallel"),
            (r.bare_steps_per_s_same_states, 9000.0, "bare, same states"),
            (
                r.rollout_steps_per_s_same_states,
                8100.0,
                "rollouts, same states",
            ),
            (
                r.bare_steps_per_s_same_states_parallel,
                14400.0,
                "bare, same states, parallel",
            ),
            (r.pool_steps_per_s_same_states, 12600.0, "pool, same states"),
            (
                r.bare_steps_per_s_planning_states,
                12000.0,
                "bare, planning states",
            ),
            (
                r.bare_steps_per_s_planning_states_parallel,
                22800.0,
                "parallel, planning states",
            ),
            (r.pool_efficiency, 0.75, "15000 / (10000 × 2)"),
            (r.machine_scaling, 0.85, "17000 / (10000 × 2)"),
            (r.pool_vs_parallel_bare, 15.0 / 17.0, "15000 / 17000"),
            (r.rollout_vs_bare_same_states, 0.9, "8100 / 9000"),
            (r.machine_scaling_same_states, 0.8, "14400 / (9000 × 2)"),
            (r.pool_vs_parallel_bare_same_states, 0.875, "12600 / 14400"),
            (r.pool_efficiency_fixed_batch, 0.7, "12600 / (9000 × 2)"),
            (r.pool_busy_fixed_batch, 0.6, "busy"),
            (
                r.pool_efficiency_planning_states,
                0.625,
                "15000 / (12000 × 2)",
            ),
            (
                r.machine_scaling_planning_states,
                0.95,
                "22800 / (12000 × 2)",
            ),
            (
                r.pool_vs_parallel_bare_planning_states,
                15.0 / 22.8,
                "15000 / 22800",
            ),
            (r.calibrated_steps_per_s, 7500.0, "15000 / 2 workers"),
        ] {
            assert!((got - want).abs() < 1e-12, "{what}: {got} ≠ {want}");
        }
    }

    /// Over rounds, a ratio is the median of the rounds' ratios: efficiencies 0.75, 0.4
    /// and 0.9 give 0.75, where the medians' ratio would be 14400 / (10000 × 2) = 0.72.
    #[test]
    fn a_ratio_over_rounds_is_the_median_of_the_rounds_ratios() {
        let mut cols = Columns::default();
        for (bare, pool) in [(10000.0, 15000.0), (12000.0, 9600.0), (8000.0, 14400.0)] {
            cols.push(&round(bare, pool), 2.0);
        }
        let r = report(
            cols,
            StepBreakdown::default(),
            Default::default(),
            &Config::default(),
            2,
        );
        assert!(
            (r.pool_efficiency - 0.75).abs() < 1e-12,
            "{}",
            r.pool_efficiency
        );
        assert!((r.rollout_steps_per_s_pool - 14400.0).abs() < 1e-9);
        assert!((r.bare_steps_per_s - 10000.0).abs() < 1e-9);
    }
}
