//! Annealed sampling (`planner.anneal_passes`): the schedule's known answers, one pass being
//! the single-pass rule bit for bit, and the pass structure of a replan (the budget split
//! over the passes, each later pass refining the one before), on the real scene.

use crate::planners::{play, setup, small_cfg};
use singulate::config::{Config, PlannerKind};
use singulate::mpc::anneal::{per_pass, scale, stream};
use singulate::mpc::Planner;

fn with(mut c: Config, passes: usize, decay: f64, horizon: f64) -> Config {
    c.planner.anneal_passes = passes;
    c.planner.anneal_decay = decay;
    c.planner.anneal_horizon = horizon;
    c.validate().unwrap();
    c
}

#[test]
fn the_schedule_known_answers() {
    let c = with(small_cfg(PlannerKind::Ps), 3, 0.5, 0.4);
    let p = &c.planner;
    // Knot 0 of 5 at 1 − 0.4, the last at 1; pass 2 at 0.5² of that.
    assert_eq!(scale(p, 0, 0, 5), 0.6);
    assert_eq!(scale(p, 0, 4, 5), 1.0);
    assert!((scale(p, 2, 2, 5) - 0.25 * 0.8).abs() < 1e-15);
    // No horizon slope: every knot of a pass alike.
    let flat = with(small_cfg(PlannerKind::Ps), 3, 0.5, 0.0);
    assert_eq!(scale(&flat.planner, 1, 0, 5), 0.5);
    assert_eq!(scale(&flat.planner, 1, 4, 5), 0.5);
    // The budget split: 16 rollouts over 3 passes are 5 a pass; at least 2.
    assert_eq!(
        (per_pass(16, 3), per_pass(16, 1), per_pass(3, 4)),
        (5, 16, 2)
    );
    // Pass 0 draws the iteration's own stream.
    assert_eq!(stream(7, 0), 7);
    assert_eq!(stream(7, 1), 7 ^ (1 << 56));
    assert_ne!(stream(7, 1), stream(7, 2));
}

#[test]
fn one_pass_is_the_single_pass_rule_bit_for_bit() {
    for kind in [PlannerKind::Ps, PlannerKind::Mppi, PlannerKind::Cem] {
        let base = small_cfg(kind);
        // One pass with a schedule that would change every draw if it were applied.
        let one = with(base.clone(), 1, 0.2, 0.9);
        let (mut a, mut b) = (setup(&base, 2), setup(&one, 2));
        for _ in 0..4 {
            let (ra, rb) = (a.planner.optimize(), b.planner.optimize());
            assert_eq!(ra, rb, "{kind:?}");
            assert_eq!(a.planner.plan().values, b.planner.plan().values, "{kind:?}");
        }
    }
}

#[test]
fn passes_split_the_budget_and_refine_the_plan() {
    let base = small_cfg(PlannerKind::Ps);
    let annealed = with(base.clone(), 4, 0.5, 0.0);
    let (mut one, mut four) = (setup(&base, 2), setup(&annealed, 2));
    let (r1, r4) = (one.planner.optimize(), four.planner.optimize());
    // 16 rollouts as 4 passes of 4: the same rollout steps per replan.
    assert_eq!(r1.steps, r4.steps);
    assert_eq!(
        four.planner.rollouts(),
        16,
        "N is the replan's again after the passes"
    );
    // The report's best cost is the last pass's: a later pass starts from the earlier
    // passes' best plan (PS keeps its nominal, candidate 0, unless a sample beats it), so
    // the best cost never rises from the first pass's nominal.
    assert!(r4.best_cost <= r4.nominal_cost, "{r4:?}");
    // Over a few replans the annealed planner brings the pad towards the point as well.
    for _ in 0..5 {
        one.planner.optimize();
        four.planner.optimize();
    }
    let start = play(&four, &annealed, four.planner.plan(), 0.0);
    let d4 = (play(&four, &annealed, four.planner.plan(), 0.6) - four.target).norm();
    let d0 = (start - four.target).norm();
    assert!(d4 < 0.7 * d0, "annealed: {d4:.3} m from {d0:.3} m");
}
