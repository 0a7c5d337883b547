//! Planners, temperature rule, CEM refit, noise mixture, cost terms and determinism, on the
//! real scene with real MuJoCo rollouts.

use nalgebra::Vector3;
use singulate::cell;
use singulate::cell::scene::Scene;
use singulate::config::{Config, MarginFrom, PlannerKind};
use singulate::mpc::{
    adapt_temperature, cost_spread, mppi_weights, ps_choice, Planner, RolloutPool, SamplingPlanner,
    DIVERGED_COST,
};
use singulate::mujoco::Data;
use singulate::plan::pose::{PadTarget, KNOT_DIM, POSE_DIM};
use singulate::plan::spline::Plan;
use singulate::sim::controller::{current_targets, Pipeline};
use singulate::sim::{PlantCore, Snapshot};
use singulate::task::singulation::{workspace_bounds, SamplingState, SingulationTask};
use singulate::task::singulation::{Cost, Terms, TERM_NAMES};
use singulate::task::{RolloutCost, SamplingShape, Task};
use std::sync::Arc;

/// Known-optimum problem: the right pad to a point 5 cm below and 3 cm in from its start.
struct PadToPoint {
    index: Arc<singulate::cell::scene::SceneIndex>,
    target: Vector3<f64>,
}

impl RolloutCost for PadToPoint {
    fn eval(&self, d: &Data) -> f64 {
        (cell::pad_pos(d, &self.index, 1) - self.target).norm()
    }
    fn terminal_scale(&self) -> f64 {
        5.0
    }
}

pub(crate) fn small_cfg(kind: PlannerKind) -> Config {
    Config::load(
        None,
        &[
            format!("planner.kind=\"{}\"", kind.as_str()),
            "planner.rollouts=16".into(),
            "planner.horizon_s=0.4".into(),
            "planner.proposals=false".into(),
            "planner.seed=7".into(),
        ],
    )
    .unwrap()
}

/// The configured narrow std of every coordinate of `knots` knots (`noise::coord_sigma`).
fn configured_sigma1(cfg: &Config, knots: usize) -> Vec<f64> {
    (0..knots * KNOT_DIM)
        .map(|j| singulate::mpc::noise::coord_sigma(&cfg.planner, j % KNOT_DIM, false))
        .collect()
}

/// `noise::sample`'s draw for `candidates` candidates of iteration `iteration`, shape
/// `[candidates][sigma1.len()]`.
fn draw_noise(
    cfg: &Config,
    iteration: u64,
    sigma1: &[f64],
    shape: SamplingState,
    candidates: usize,
) -> Vec<f64> {
    let mut noise = vec![0.0; candidates * sigma1.len()];
    let mut wide = vec![false; candidates];
    singulate::mpc::noise::sample(
        &cfg.planner,
        iteration,
        sigma1,
        shape.shape(&cfg.planner),
        &mut noise,
        &mut wide,
    );
    noise
}

pub(crate) struct Setup {
    pub(crate) planner: SamplingPlanner,
    pub(crate) state: Snapshot,
    pub(crate) target: Vector3<f64>,
    pub(crate) scene: Scene,
}

pub(crate) fn setup(cfg: &Config, threads: usize) -> Setup {
    // Scenario 0: the right arm is the far arm and starts at the common home posture.
    let core = PlantCore::new(cfg, 0).unwrap();
    let scene = Scene::build(&cfg.scene, cfg.planner.dt_s).unwrap();
    let mut state = Snapshot::default();
    state.fill(&core, 0);
    let target = cell::pad_pos(&core.data, &core.scene.index, 1) + Vector3::new(0.0, -0.03, -0.05);
    let cost = Arc::new(PadToPoint {
        index: scene.index.clone(),
        target,
    });
    let pool = RolloutPool::new(&scene, cfg, threads, cfg.planner.rollouts, cost).unwrap();
    let hold = singulate::eval::lockstep::hold_current_plan(cfg, &core);
    let mut planner = SamplingPlanner::new(&cfg.planner, pool, workspace_bounds(&cfg.scene), &hold);
    planner.set_state(&state);
    Setup {
        planner,
        state,
        target,
        scene,
    }
}

/// Final pad position when the plant-equivalent pipeline plays `plan` from `state`.
pub(crate) fn play(s: &Setup, cfg: &Config, plan: &Plan, seconds: f64) -> Vector3<f64> {
    let mut d = Data::new(&s.scene.model).unwrap();
    s.state.write_to(&mut d);
    let mut p = Pipeline::new(
        &cfg.controller,
        s.scene.index.clone(),
        s.scene.model.nv(),
        cfg.planner.dt_s,
    );
    p.sync_filter_state(&s.state.filter);
    for _ in 0..(seconds / cfg.planner.dt_s) as usize {
        p.step(&mut d, plan).unwrap();
    }
    cell::pad_pos(&d, &s.scene.index, 1)
}

#[test]
fn every_planner_lowers_the_cost_and_reaches_the_point() {
    for kind in [
        PlannerKind::Ps,
        PlannerKind::Mppi,
        PlannerKind::MppiFixed,
        PlannerKind::Cem,
    ] {
        let mut cfg = small_cfg(kind);
        cfg.planner.horizon_s = 0.6;
        let mut s = setup(&cfg, 2);
        let first = s.planner.optimize();
        let mut last = first;
        for _ in 0..50 {
            let prev = last;
            last = s.planner.optimize();
            if kind == PlannerKind::Ps {
                // From a fixed state, PS's nominal is the last winner: it never gets worse.
                assert!(
                    last.nominal_cost <= prev.nominal_cost + 1e-12,
                    "PS: nominal {} after {}",
                    last.nominal_cost,
                    prev.nominal_cost
                );
            }
        }
        assert!(
            last.nominal_cost < 0.5 * first.nominal_cost,
            "{kind:?}: cost {} -> {}",
            first.nominal_cost,
            last.nominal_cost
        );
        let end = play(&s, &cfg, s.planner.plan(), cfg.planner.horizon_s);
        let err = (end - s.target).norm();
        eprintln!(
            "{kind:?}: cost {:.3} -> {:.3}, final error {err:.4} m",
            first.nominal_cost, last.nominal_cost
        );
        // The start is 5.8 cm away; 16 samples in a 48-D plan space get within 3 cm in 50 iterations.
        assert!(
            err < 0.03,
            "{kind:?}: pad ends {err:.3} m from the optimum at the horizon"
        );
    }
}

#[test]
fn ps_never_returns_a_plan_worse_than_the_nominal() {
    // Plain PS (no margin): the next nominal is always the last iteration's best.
    let mut cfg = small_cfg(PlannerKind::Ps);
    cfg.planner.ps_margin = 0.0;
    let mut s = setup(&cfg, 2);
    // From a fixed state and time, the next nominal is exactly the last winner.
    let mut prev = s.planner.optimize().best_cost;
    for _ in 0..15 {
        let r = s.planner.optimize();
        // The same rollout from the same state: the very cost, bit for bit.
        assert_eq!(
            r.nominal_cost.to_bits(),
            prev.to_bits(),
            "nominal {} vs previous best {prev}",
            r.nominal_cost
        );
        prev = r.best_cost;
    }
}

#[test]
fn ps_margin_keeps_the_nominal_unless_a_candidate_is_clearly_better() {
    // Nominal 100: with a 2 % margin a candidate must cost below 98 to replace it.
    let costs = [100.0, 99.0, 101.0, 98.5];
    assert_eq!(ps_choice(&costs, 1, 0.0), 1, "no margin: the plain argmax");
    assert_eq!(ps_choice(&costs, 1, 0.02), 0, "1 % better is not enough");
    let costs = [100.0, 97.0, 101.0];
    assert_eq!(ps_choice(&costs, 1, 0.02), 1, "3 % better wins");
    // Negative costs: the margin is a share of |nominal|.
    let costs = [-50.0, -50.5, -52.0];
    assert_eq!(ps_choice(&costs, 2, 0.02), 2);
    assert_eq!(ps_choice(&[-50.0, -50.5], 1, 0.02), 0);
    // A diverged nominal never stays.
    assert_eq!(ps_choice(&[f64::INFINITY, 3.0], 1, 0.5), 1);
}

#[test]
fn cost_spread_is_the_scaled_median_absolute_deviation_of_the_finite_costs() {
    let mut scratch = Vec::new();
    // Median 3, absolute deviations [2, 1, 0, 1, 97]: their median is 1. The outlier does
    // not move it, and diverged rollouts (the pool's DIVERGED_COST) are left out.
    let d = singulate::mpc::DIVERGED_COST;
    let costs = [
        1.0,
        2.0,
        3.0,
        4.0,
        100.0,
        d,
        d,
        d,
        d,
        d,
        f64::INFINITY,
        f64::NAN,
    ];
    assert!((cost_spread(&costs, &mut scratch) - 1.4826).abs() < 1e-12);
    // An even count takes the mean of the middle two: median 3, deviations [2, 1, 1, 7],
    // their median 1.5 (the upper or lower middle would give 3 or 1).
    let even = cost_spread(&[1.0, 2.0, 4.0, 10.0], &mut scratch);
    assert!((even - 1.4826 * 1.5).abs() < 1e-12, "{even}");
    assert_eq!(cost_spread(&[5.0, d], &mut scratch), 0.0);
    assert_eq!(cost_spread(&[], &mut scratch), 0.0);
}

#[test]
fn ps_margin_spread_ignores_a_constant_added_to_every_cost() {
    // The share-of-nominal margin (0.5 %) lets a 1-unit step win at cost 100, and hides it
    // once a constant 1000 is added to every candidate (as the saturated drag terms do).
    // Measured in spreads, the pick is the same with and without the constant.
    let base = [100.0, 99.0, 99.8, 100.3, 100.1, 99.9, 100.2];
    let lifted: Vec<f64> = base.iter().map(|c| c + 1000.0).collect();
    assert_eq!(ps_choice(&base, 1, 0.005), 1);
    assert_eq!(
        ps_choice(&lifted, 1, 0.005),
        0,
        "the constant hides the step"
    );
    let mut scratch = Vec::new();
    let by_spread = |costs: &[f64], k: f64, scratch: &mut Vec<f64>| {
        let margin = k * cost_spread(costs, scratch) / costs[0].abs();
        ps_choice(costs, 1, margin)
    };
    // Spread 1.4826 × 0.2: one unit is ~3.4 spreads.
    for k in [1.0, 3.0] {
        assert_eq!(by_spread(&base, k, &mut scratch), 1, "k {k}");
        assert_eq!(by_spread(&lifted, k, &mut scratch), 1, "k {k}");
    }
    for k in [4.0, 8.0] {
        assert_eq!(by_spread(&base, k, &mut scratch), 0, "k {k}");
        assert_eq!(by_spread(&lifted, k, &mut scratch), 0, "k {k}");
    }

    // The rule on known figures: k spreads over |nominal cost|, 2 × 0.5 / 4 = 0.25 (the sign
    // of the nominal aside); 0 for a diverged nominal or a shape without the margin;
    // `ps_margin` itself when k = 0.
    let mut pc = Config::default().planner;
    pc.ps_margin = 0.3;
    pc.ps_margin_spread = 2.0;
    let on = SamplingShape::default();
    let off = SamplingShape {
        ps_margin: false,
        ..on
    };
    assert!((singulate::mpc::ps::margin(&pc, on, &[4.0, 3.0], 0.5) - 0.25).abs() < 1e-15);
    assert!((singulate::mpc::ps::margin(&pc, on, &[-4.0, 3.0], 0.5) - 0.25).abs() < 1e-15);
    assert_eq!(
        singulate::mpc::ps::margin(&pc, on, &[DIVERGED_COST, 3.0], 0.5),
        0.0
    );
    assert_eq!(singulate::mpc::ps::margin(&pc, off, &[4.0, 3.0], 0.5), 0.0);
    pc.ps_margin_spread = 0.0;
    assert_eq!(singulate::mpc::ps::margin(&pc, on, &[4.0, 3.0], 0.5), 0.3);

    // The planner applies it with its own costs (wiring, not the rule: the rule's answers are
    // the known ones above): with ps_margin_spread k its margin is k × spread / |nominal|
    // and ps_margin is unused; the report carries the spread it used.
    let mut cfg = small_cfg(PlannerKind::Ps);
    cfg.planner.ps_margin = 0.3;
    cfg.planner.ps_margin_spread = 2.0;
    let mut s = setup(&cfg, 2);
    let r = s.planner.optimize();
    assert!(
        r.spread > 0.0 && r.spread.is_finite(),
        "spread {}",
        r.spread
    );
    let want = 2.0 * r.spread / r.nominal_cost.abs();
    assert!((s.planner.margin(r.spread) - want).abs() < 1e-12 * want.max(1.0));
    cfg.planner.ps_margin_spread = 0.0;
    let s = setup(&cfg, 2);
    assert_eq!(s.planner.margin(r.spread), 0.3);

    // And `optimize` picks with it: with ps_margin 0 (the plain argmax) a margin of 10
    // spreads keeps the nominal over cheaper candidates; 0 spreads never does.
    let kept = |k: f64| {
        let mut cfg = small_cfg(PlannerKind::Ps);
        cfg.planner.ps_margin = 0.0;
        cfg.planner.ps_margin_spread = k;
        nominal_kept(&cfg, SamplingState::default()).1
    };
    assert!(kept(10.0) > 0, "10 spreads never kept the nominal");
    assert_eq!(kept(0.0), 0, "0 spreads: the plain argmax");
}

/// From the fixed start state, 16 PS iterations with the task's sampling `shape`: the
/// planner's margin before the first, and how many of the last 15 kept the nominal over the
/// previous iteration's cheaper best (under the plain argmax the next nominal is always the
/// last best, bit for bit).
fn nominal_kept(cfg: &Config, shape: SamplingState) -> (f64, usize) {
    let mut s = setup(cfg, 2);
    s.planner.set_sampling(shape.shape(&cfg.planner));
    let margin = s.planner.margin(0.0);
    let mut prev = s.planner.optimize().best_cost;
    let mut kept = 0;
    for _ in 0..15 {
        let r = s.planner.optimize();
        if r.nominal_cost.to_bits() != prev.to_bits() {
            kept += 1;
        }
        prev = r.best_cost;
    }
    (margin, kept)
}

#[test]
fn ps_margin_from_takes_the_argmax_before_its_stage() {
    // `planner.ps_margin_from`: before its stage PS takes the plain argmax (the next nominal
    // is always the last best, bit for bit); from it on, the 5 % margin keeps the nominal
    // over a cheaper candidate at least once.
    let mut cfg = small_cfg(PlannerKind::Ps);
    cfg.planner.ps_margin = 0.05;
    let kept_with = |cfg: &Config, carrying: bool, holding: bool, stalled: bool| {
        let shape = SamplingState {
            carrying,
            holding,
            stalled,
            ..SamplingState::default()
        };
        nominal_kept(cfg, shape)
    };
    let kept =
        |cfg: &Config, carrying: bool, holding: bool| kept_with(cfg, carrying, holding, false);
    // (from, carrying, holding) -> whether the margin applies.
    let cases = [
        (MarginFrom::Start, false, false, true),
        (MarginFrom::Carry, false, false, false),
        (MarginFrom::Carry, true, false, true),
        (MarginFrom::Carry, false, true, true),
        (MarginFrom::Hold, true, false, false),
        (MarginFrom::Hold, true, true, true),
    ];
    for (from, carrying, holding, on) in cases {
        cfg.planner.ps_margin_from = from;
        let (margin, k) = kept(&cfg, carrying, holding);
        let case = format!("{from:?}, carrying {carrying}, holding {holding}");
        assert_eq!(margin, if on { 0.05 } else { 0.0 }, "{case}");
        if on {
            assert!(k > 0, "{case}: the margin never kept the nominal");
        } else {
            assert_eq!(k, 0, "{case}: PS did not take the plain argmax");
        }
    }
    // A stall the task reports (`planner.stall_s`) turns the margin off at any stage.
    cfg.planner.ps_margin_from = MarginFrom::Start;
    let (margin, k) = kept_with(&cfg, true, true, true);
    assert_eq!((margin, k), (0.0, 0), "stalled: the plain argmax");
}

#[test]
fn ps_with_a_margin_moves_only_on_clear_improvements() {
    // From a fixed state, PS's next nominal cost is the cost of what it picked. With a 5 %
    // margin every change must improve the nominal by at least 5 %, and the plan then stops
    // moving near the optimum, where plain PS keeps taking tiny improvements.
    let run = |margin: f64| {
        let mut cfg = small_cfg(PlannerKind::Ps);
        cfg.planner.ps_margin = margin;
        let mut s = setup(&cfg, 2);
        let mut prev = s.planner.optimize().nominal_cost;
        let mut changes = 0;
        let mut smallest_gain = f64::INFINITY;
        for _ in 0..30 {
            let now = s.planner.optimize().nominal_cost;
            if now.to_bits() != prev.to_bits() {
                changes += 1;
                smallest_gain = smallest_gain.min((prev - now) / prev);
            }
            prev = now;
        }
        (changes, smallest_gain, prev)
    };
    let (plain, plain_gain, plain_cost) = run(0.0);
    let (kept, kept_gain, kept_cost) = run(0.05);
    assert!(kept_gain >= 0.05, "a change improved by only {kept_gain}");
    assert!(
        plain_gain < 0.05,
        "plain PS took no small step ({plain_gain})"
    );
    assert!(kept < plain, "margin: {kept} changes, plain: {plain}");
    assert!(
        kept_cost < 2.0 * plain_cost,
        "margin {kept_cost} vs plain {plain_cost}"
    );
}

#[test]
fn mppi_weights_sum_to_one_and_favour_low_cost() {
    let costs = [3.0, 1.0, 2.0, 10.0, 1.5];
    let mut w = [0.0; 5];
    for lambda in [0.01, 0.5, 1.0, 100.0] {
        let eta = mppi_weights(&costs, lambda, &mut w);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // Known answer: η = Σ exp(−(Sᵢ − S_min)/λ) and wᵢ = exp(−(Sᵢ − S_min)/λ) / η.
        let terms: Vec<f64> = costs.iter().map(|c| (-(c - 1.0) / lambda).exp()).collect();
        let expected: f64 = terms.iter().sum();
        assert!(
            (eta - expected).abs() < 1e-12,
            "λ {lambda}: η {eta} vs {expected}"
        );
        for (wi, ti) in w.iter().zip(&terms) {
            assert!((wi - ti / expected).abs() < 1e-12);
        }
        assert!(w[1] >= w[4] && w[4] >= w[2] && w[2] >= w[0] && w[0] >= w[3]);
    }
    // By hand at λ = 1: η = e⁻² + 1 + e⁻¹ + e⁻⁹ + e⁻⁰·⁵ = 2.10987 (Python's math.exp).
    let eta = mppi_weights(&costs, 1.0, &mut w);
    assert!((eta - 2.1098687939247753).abs() < 1e-12, "η {eta}");
    let by_hand = [
        0.0641439333,
        0.4739631217,
        0.1743612884,
        0.0000584917,
        0.2874731649,
    ];
    for (wi, hi) in w.iter().zip(by_hand) {
        assert!((wi - hi).abs() < 1e-9, "{w:?}");
    }
}

#[test]
fn temperature_rule_moves_lambda_the_right_way_and_respects_clamps() {
    let mut p = Config::default().planner;
    p.eta_min = 5.0;
    p.eta_max = 10.0;
    p.lambda_min = 0.5;
    p.lambda_max = 2.0;
    assert!(
        (adapt_temperature(&p, 1.0, 20.0) - 0.9).abs() < 1e-12,
        "η above the band → λ·0.9"
    );
    assert_eq!(adapt_temperature(&p, 1.0, 7.0), 1.0, "inside → unchanged");
    assert!(
        (adapt_temperature(&p, 1.0, 2.0) - 1.2).abs() < 1e-12,
        "η below → λ·1.2"
    );
    assert_eq!(adapt_temperature(&p, 0.51, 20.0), 0.5, "clamped at λ_min");
    assert_eq!(adapt_temperature(&p, 1.9, 1.0), 2.0, "clamped at λ_max");
}

#[test]
fn cem_variance_shrinks_and_stays_above_sigma_min() {
    let mut cfg = small_cfg(PlannerKind::Cem);
    cfg.planner.sigma_min = 0.004;
    cfg.planner.elite_frac = 0.25;
    let mut s = setup(&cfg, 2);
    let mean0: f64 = s.planner.sigma1().iter().sum::<f64>() / s.planner.sigma1().len() as f64;
    for _ in 0..25 {
        s.planner.optimize();
        assert!(s
            .planner
            .sigma1()
            .iter()
            .all(|v| *v >= cfg.planner.sigma_min - 1e-15));
    }
    let mean: f64 = s.planner.sigma1().iter().sum::<f64>() / s.planner.sigma1().len() as f64;
    assert!(mean < 0.6 * mean0, "σ1 {mean0} → {mean}");
}

/// The CEM refit divides out the task's scale on the draw (the hold's, stall mode's, the
/// carry's rotations and x): under a scale of 0.3 for four iterations Σ1 stays about where it
/// stays unscaled, instead of shrinking by 0.3 at every iteration (0.3⁴ ≈ 0.008).
#[test]
fn cem_refit_divides_out_the_task_scale() {
    let mut cfg = small_cfg(PlannerKind::Cem);
    cfg.planner.sigma_min = 1e-9;
    cfg.planner.elite_frac = 0.25;
    cfg.planner.p_explore = 0.0;
    let mean_after = |scale: f64| {
        let mut s = setup(&cfg, 2);
        s.planner.set_sampling(
            SamplingState {
                sigma_scale: scale,
                ..SamplingState::default()
            }
            .shape(&cfg.planner),
        );
        for _ in 0..4 {
            s.planner.optimize();
        }
        s.planner.sigma1().iter().sum::<f64>() / s.planner.sigma1().len() as f64
    };
    let (free, scaled) = (mean_after(1.0), mean_after(0.3));
    let ratio = scaled / free;
    assert!(
        (0.5..2.0).contains(&ratio),
        "σ1 {free} unscaled, {scaled} at 0.3: {ratio}"
    );
}

/// `noise::independent_coord` inverts the carry's coupling exactly: a coupled draw gives
/// back, coordinate by coordinate, the draw it was made from (the same stream uncoupled),
/// with Σ1 different on the two pads and every carry scale away from 1.
#[test]
fn independent_coord_gives_back_the_draw_before_coupling() {
    use singulate::mpc::noise::independent_coord;
    for rot in [false, true] {
        let mut cfg = small_cfg(PlannerKind::Cem);
        cfg.planner.alternate_arms = false;
        cfg.planner.task.carry_x_scale = 2.0;
        cfg.planner.task.carry_rot_scale = 0.5;
        cfg.planner.task.couple_carry_rot = rot;
        let sigma1: Vec<f64> = (0..3 * KNOT_DIM)
            .map(|c| 0.01 * (1.0 + (c % KNOT_DIM) as f64))
            .collect();
        let free = SamplingState {
            carrying: true,
            sigma_scale: 0.7,
            ..SamplingState::default()
        };
        let coupled = SamplingState {
            coupled_pads: Some(2.0),
            ..free
        };
        let (raw, mixed) = (
            draw_noise(&cfg, 3, &sigma1, free, 7),
            draw_noise(&cfg, 3, &sigma1, coupled, 7),
        );
        let n = if rot { POSE_DIM } else { 3 };
        for (at, (knot_raw, knot)) in raw
            .chunks_exact(KNOT_DIM)
            .zip(mixed.chunks_exact(KNOT_DIM))
            .enumerate()
        {
            for j in 0..KNOT_DIM {
                let back = independent_coord(coupled.shape(&cfg.planner), knot, j);
                assert!(
                    (back - knot_raw[j]).abs() < 1e-15,
                    "rot {rot}, knot {at}, coordinate {j}: {} -> {back}",
                    knot_raw[j]
                );
                if j % POSE_DIM < n && knot_raw[j] != 0.0 {
                    assert_ne!(knot[j], knot_raw[j], "coordinate {j} is coupled");
                }
            }
        }
    }
}

/// CEM's refit under the carry's coupling: Σ1 is the std of the independent draws (the
/// common move c on the left pad's coupled coordinates, the differential d on the right's),
/// so refitting on every candidate of one draw gives Σ1 back, on each pad and each kind of
/// coordinate, with the carry's scales divided out. Refitting on the pads' own moves
/// l = c + k d and r = c − k d, as the refit did before, widens both by √(1 + k²) at every
/// iteration and never learns the differential; the test measures that spread too. k = 2
/// (the task's is 0.35) makes the two differ by √5; Σ1 is small enough that no draw meets
/// the plan's bounds.
#[test]
fn cem_refit_under_coupled_pads_recovers_the_draws_std() {
    let k = 2.0;
    for rot in [false, true] {
        let mut cfg = small_cfg(PlannerKind::Cem);
        cfg.planner.rollouts = 401;
        cfg.planner.horizon_s = 0.02; // two steps: only the sampler matters here
        cfg.planner.elite_frac = 1.0; // every candidate is an elite: costs play no part
        cfg.planner.p_explore = 0.0;
        cfg.planner.sigma_min = 1e-9;
        cfg.planner.sigma1 = 0.004;
        cfg.planner.sigma1_rot = 0.01;
        cfg.planner.task.carry_x_scale = 2.0;
        cfg.planner.task.carry_rot_scale = 0.5;
        cfg.planner.task.couple_carry_rot = rot;
        let mut s = setup(&cfg, 2);
        let shape = SamplingState {
            carrying: true,
            sigma_scale: 0.7,
            coupled_pads: Some(k),
            ..SamplingState::default()
        }
        .shape(&cfg.planner);
        s.planner.set_sampling(shape);
        let before = s.planner.sigma1().to_vec();
        s.planner.optimize();
        let mean = s.planner.plan().clone();
        let coupled = if rot { POSE_DIM } else { 3 };
        let n = s.planner.rollouts() as f64;
        // [left coupled (c), right coupled (d), independent] × [Σ refit/Σ1, count]
        let mut sums = [[0.0; 2]; 3];
        let (mut naive, mut naive_count) = (0.0, 0.0);
        for (c, (b, a)) in before.iter().zip(s.planner.sigma1()).enumerate() {
            let j = c % KNOT_DIM;
            let bucket = match (j % POSE_DIM < coupled, j / POSE_DIM) {
                (true, 0) => 0,
                (true, _) => 1,
                _ => 2,
            };
            sums[bucket][0] += a / b;
            sums[bucket][1] += 1.0;
            if bucket < 2 {
                // The spread of the pad's own move on this coordinate, around the new mean,
                // without the scale the draw applied.
                let scale = singulate::mpc::noise::shape_scale(shape, j);
                let mut var = 0.0;
                for i in 0..s.planner.rollouts() {
                    let v = s.planner.pool().with_candidate(i, |p| p.values[c]);
                    var += (v - mean.values[c]).powi(2);
                }
                naive += (var / n).sqrt() / scale / b;
                naive_count += 1.0;
            }
        }
        for (name, [sum, count]) in [
            "left pad's common",
            "right pad's differential",
            "independent",
        ]
        .iter()
        .zip(sums)
        {
            if count > 0.0 {
                let ratio = sum / count;
                assert!(
                    (ratio - 1.0).abs() < 0.03,
                    "rot {rot}: {name} coordinates refit to {ratio} of Σ1"
                );
            }
        }
        let naive = naive / naive_count;
        let widened = (1.0 + k * k).sqrt();
        assert!(
            (naive - widened).abs() < 0.1,
            "rot {rot}: the pads' own spread {naive} of Σ1, expected {widened}"
        );
    }
}

/// `planner.cem_smoothing` s: the refit keeps s of the previous variance,
/// σ1² ← s σ1² + (1 − s) σ_fit². Two planners on the same seed draw the same first iteration
/// and pick the same elites, so the smoothed Σ1 must be that blend of the plain refit's.
#[test]
fn cem_smoothing_blends_the_refit_with_the_previous_sigma() {
    let keep = 0.6;
    let run = |smoothing: f64| {
        let mut cfg = small_cfg(PlannerKind::Cem);
        cfg.planner.rollouts = 40;
        cfg.planner.elite_frac = 0.1;
        cfg.planner.sigma_min = 1e-9;
        cfg.planner.cem_smoothing = smoothing;
        let mut s = setup(&cfg, 2);
        let before = s.planner.sigma1().to_vec();
        s.planner.optimize();
        (before, s.planner.sigma1().to_vec())
    };
    let (before, plain) = run(0.0);
    let (before_s, smoothed) = run(keep);
    assert_eq!(before, before_s, "both start from the configured Σ1");
    let mut narrowed = 0;
    for (c, ((b, p), m)) in before.iter().zip(&plain).zip(&smoothed).enumerate() {
        let expected = (keep * b * b + (1.0 - keep) * p * p).sqrt();
        assert!(
            (m - expected).abs() <= 1e-12 * expected.max(1e-9),
            "coordinate {c}: smoothed {m}, expected {expected} (Σ1 {b}, plain refit {p})"
        );
        if p < &(0.9 * b) {
            narrowed += 1;
        }
    }
    // Four elites of 40 narrow most coordinates: the test compares a real change.
    assert!(
        narrowed > plain.len() / 2,
        "the plain refit narrowed only {narrowed} of {} coordinates",
        plain.len()
    );
}

#[test]
fn mixture_uses_the_wide_gaussian_for_about_p_explore_of_the_samples() {
    let mut cfg = small_cfg(PlannerKind::Mppi);
    cfg.planner.rollouts = 40;
    cfg.planner.horizon_s = 0.02; // two steps: only the sampler matters here
    cfg.planner.p_explore = 0.25;
    let mut s = setup(&cfg, 2);
    let (mut wide, mut total) = (0usize, 0usize);
    for _ in 0..50 {
        s.planner.optimize();
        wide += s.planner.wide_mask().iter().skip(1).filter(|w| **w).count();
        total += s.planner.wide_mask().len() - 1;
    }
    let frac = wide as f64 / total as f64;
    // 1950 Bernoulli(0.25) draws: σ ≈ 0.0098; allow 4σ.
    assert!((frac - 0.25).abs() < 0.04, "wide share {frac}");
}

/// Correlation of the left and right pads' position noise (y, z) over the candidates of
/// the last iteration.
fn pad_noise_correlation(s: &Setup, base: &Plan) -> f64 {
    let (mut lr, mut ll, mut rr) = (0.0, 0.0, 0.0);
    for i in 1..s.planner.rollouts() {
        s.planner.pool().with_candidate(i, |c| {
            for k in 0..c.knots() {
                for j in 1..3 {
                    let at = k * KNOT_DIM + j;
                    let l = c.values[at] - base.values[at];
                    let r = c.values[at + POSE_DIM] - base.values[at + POSE_DIM];
                    lr += l * r;
                    ll += l * l;
                    rr += r * r;
                }
            }
        });
    }
    lr / (ll * rr).sqrt().max(1e-300)
}

/// The sampling the singulation task asks for while carrying (phase 2) under `cfg`.
fn carry_shape(cfg: &Config) -> SamplingShape {
    let scene = Scene::build(&cfg.scene, cfg.planner.dt_s).unwrap();
    let mut t = SingulationTask::new(cfg, scene.index.clone(), 3, [0.0, 0.4, 0.9]);
    t.cost.set_phase(2);
    t.sampling()
}

#[test]
fn carry_mode_moves_both_pads_together() {
    let mut cfg = small_cfg(PlannerKind::Mppi);
    cfg.planner.rollouts = 40;
    cfg.planner.horizon_s = 0.02;
    let mut s = setup(&cfg, 1);
    let base = s.planner.plan().clone();
    s.planner.optimize();
    // One arm per candidate: the pads' noise never overlaps.
    assert_eq!(pad_noise_correlation(&s, &base), 0.0);
    let mut s = setup(&cfg, 1);
    s.planner.set_sampling(carry_shape(&cfg));
    s.planner.optimize();
    // Common move c and differential d: corr = (1 − k²)/(1 + k²) ≈ 0.78 for k = 0.35.
    let corr = pad_noise_correlation(&s, &base);
    assert!((0.6..0.92).contains(&corr), "correlation {corr}");
    cfg.planner.task.couple_carry = false;
    cfg.planner.alternate_arms = false;
    let mut s = setup(&cfg, 1);
    s.planner.set_sampling(carry_shape(&cfg));
    s.planner.optimize();
    let corr = pad_noise_correlation(&s, &base);
    assert!(corr.abs() < 0.25, "independent arms: correlation {corr}");
}

#[test]
fn same_seed_gives_the_same_plan_with_one_or_two_workers() {
    let cfg = small_cfg(PlannerKind::Mppi);
    let mut a = setup(&cfg, 1);
    let mut b = setup(&cfg, 2);
    for _ in 0..4 {
        let ra = a.planner.optimize();
        let rb = b.planner.optimize();
        assert_eq!(ra.best_cost.to_bits(), rb.best_cost.to_bits());
    }
    assert_eq!(a.planner.plan(), b.planner.plan(), "bit-identical plans");
}

// ---- cost terms on hand-built states ----

struct World {
    cfg: Config,
    core: PlantCore,
    cost: Cost,
}

fn world() -> World {
    let cfg = Config::default();
    let core = PlantCore::new(&cfg, 3).unwrap();
    let mut cost = Cost::for_scenario(&cfg, core.scene.index.clone(), 3, core.tracker.goal);
    cost.set_rest_from(core.data.qpos());
    World { cfg, core, cost }
}

/// Holds the focus box at `box_pos` (re-set every step) while the pads track `targets`.
fn pose_pads(w: &mut World, box_pos: Vector3<f64>, targets: [PadTarget; 2]) {
    let idx = w.core.scene.index.clone();
    let mut t = current_targets(&w.core.data, &idx);
    targets[0].write(&mut t[..POSE_DIM]);
    targets[1].write(&mut t[POSE_DIM..]);
    let mut p = Pipeline::new(
        &w.cfg.controller,
        idx.clone(),
        w.core.scene.model.nv(),
        0.002,
    );
    p.sync_filter_state(&current_targets(&w.core.data, &idx));
    let a = idx.box_qpos[3];
    let v = idx.box_dof[3];
    for _ in 0..1500 {
        let q = w.core.data.qpos_mut();
        q[a..a + 3].copy_from_slice(box_pos.as_slice());
        q[a + 3..a + 7].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
        w.core.data.qvel_mut()[v..v + 6].fill(0.0);
        p.step_to(&mut w.core.data, &t).unwrap();
    }
}

fn facing(arm: usize, pos: Vector3<f64>, normal: Vector3<f64>) -> PadTarget {
    let n0 = singulate::plan::pose::nominal_rotation(arm) * Vector3::z();
    let r = nalgebra::Rotation3::rotation_between(&n0, &normal).unwrap()
        * singulate::plan::pose::nominal_rotation(arm);
    PadTarget::from_pose(arm, pos, &r)
}

#[test]
fn opposite_contact_is_low_on_opposite_faces_and_high_on_the_same_face() {
    let mut w = world();
    let c = Vector3::new(0.0, 0.0, 1.0);
    let h = 0.07 + 0.01;
    pose_pads(
        &mut w,
        c,
        [
            facing(0, c - Vector3::y() * h, Vector3::y()),
            facing(1, c + Vector3::y() * h, -Vector3::y()),
        ],
    );
    let t = w.cost.terms(&w.core.data);
    assert!(
        t.get("opposite_contact") < 0.1,
        "opposite faces: {}",
        t.get("opposite_contact")
    );
    assert!(
        t.get("surface_alignment") < 0.1,
        "facing the surfaces: {}",
        t.get("surface_alignment")
    );
    assert!(t.get("anti_parallel") < 0.1);

    let mut w = world();
    let top = c + Vector3::z() * h;
    pose_pads(
        &mut w,
        c,
        [
            facing(0, top - Vector3::x() * 0.02, -Vector3::z()),
            facing(1, top + Vector3::x() * 0.02, -Vector3::z()),
        ],
    );
    let t = w.cost.terms(&w.core.data);
    assert!(
        t.get("opposite_contact") > 0.9,
        "same face: {}",
        t.get("opposite_contact")
    );
    assert!(
        t.get("anti_parallel") > 0.9,
        "parallel pads: {}",
        t.get("anti_parallel")
    );
}

#[test]
fn press_is_low_while_the_far_pad_pushes_down_on_the_box_and_one_when_it_hovers() {
    // Scenario 3: the focus box is at +x, +y; the near arm is the right one, the far pad
    // (left) drags the box by pressing on its top.
    let rest = Vector3::from(singulate::cell::scene::box_rest_pos(
        &Config::default().scene,
        3,
    ));
    let top = rest + Vector3::z() * 0.07;
    let near = facing(1, Vector3::new(rest.x, 0.205, 0.615), Vector3::z());
    let press = |depth: f64| {
        let mut w = world();
        assert_eq!(w.cost.near, 1);
        let far = facing(0, top - Vector3::z() * depth, -Vector3::z());
        pose_pads(&mut w, rest, [far, near]);
        w.cost.terms(&w.core.data).get("press")
    };
    // A target 3.5 cm below the top at 800 N/m: the pad sinks ~1 cm into the box (pad and
    // contact softness), the rest pushes ~20 N, the configured target force. The pad, not
    // the wrist link behind it, must make that contact.
    let pressing = press(0.035);
    let hovering = press(-0.03);
    assert!(pressing < 0.3, "pressing: {pressing}");
    assert_eq!(hovering, 1.0, "hovering 3 cm above the top");
}

#[test]
fn grip_is_low_only_while_both_pads_clamp_the_box_and_weighs_only_in_the_carry() {
    // The box held in the air between the pads on opposite faces (y), each pad's target
    // `depth` inside its face: grip needs both normal forces, so one pad off the box is 1.
    let c = Vector3::new(0.0, 0.0, 1.0);
    let grip = |left_depth: f64, right_depth: f64| {
        let mut w = world();
        // A target force above what either clamp reaches, so that neither saturates.
        let mut cost_cfg = w.cfg.cost.clone();
        cost_cfg.shaping.grip_force_n = 200.0;
        w.cost.set_config(&cost_cfg);
        pose_pads(
            &mut w,
            c,
            [
                facing(0, c - Vector3::y() * (0.07 - left_depth), Vector3::y()),
                facing(1, c + Vector3::y() * (0.07 - right_depth), -Vector3::y()),
            ],
        );
        w.cost.terms(&w.core.data).get("grip")
    };
    let both = grip(0.04, 0.04);
    let one = grip(0.04, -0.03);
    let light = grip(0.01, 0.01);
    assert!(both < 0.95, "both pads 4 cm in: {both}");
    assert_eq!(one, 1.0, "the right pad 3 cm off its face");
    assert!(
        light > both,
        "a lighter clamp grips less: {light} vs {both}"
    );

    // Weighted only in phase 2, by cost.shaping.phase2_grip.
    let weights = weight_by_phase("grip", |c| c.cost.shaping.phase2_grip = 7.0);
    assert_eq!(weights, (0.0, 7.0), "(phase 1, phase 2)");
}

#[test]
fn centre_grows_with_the_pads_offset_across_the_arms_plane_and_weighs_only_in_the_carry() {
    // The box held in the air between the pads on opposite faces (y); both pads moved by `dx`
    // along x. Each pad adds min(1, |x_pad - x_box| / 0.07).
    let c = Vector3::new(0.0, 0.0, 1.0);
    let centre = |dx: f64| {
        let mut w = world();
        let off = Vector3::x() * dx;
        pose_pads(
            &mut w,
            c,
            [
                facing(0, c - Vector3::y() * 0.06 + off, Vector3::y()),
                facing(1, c + Vector3::y() * 0.06 + off, -Vector3::y()),
            ],
        );
        w.cost.terms(&w.core.data).get("centre")
    };
    let centred = centre(0.0);
    let half_off = centre(0.035);
    let far_off = centre(0.12);
    assert!(centred < 0.1, "centred pads: {centred}");
    assert!(
        (half_off - 1.0).abs() < 0.2,
        "3.5 cm off, half the half-edge each: {half_off}"
    );
    assert!(far_off > 1.9, "12 cm off caps at 1 per pad: {far_off}");

    let weights = weight_by_phase("centre", |c| c.cost.shaping.phase2_centre = 4.0);
    assert_eq!(weights, (0.0, 4.0), "(phase 1, phase 2)");
}

#[test]
fn over_grows_with_the_far_pads_offset_along_the_top_and_its_tilt_and_weighs_by_phase() {
    // The box held in the air; the far pad 1 cm above its top, moved by `off` along it and
    // facing along `normal`; the near pad 13 cm off the box's side, facing it.
    let c = Vector3::new(0.0, 0.0, 0.92);
    let over = |off: Vector3<f64>, normal: Vector3<f64>| {
        let mut w = world();
        let near = w.cost.near;
        let side = if near == 0 { -1.0 } else { 1.0 };
        let mut t = [
            facing(0, c + Vector3::z() * 0.09 + off, normal),
            facing(1, c + Vector3::z() * 0.09 + off, normal),
        ];
        t[near] = facing(near, c + Vector3::y() * (0.2 * side), -Vector3::y() * side);
        pose_pads(&mut w, c, t);
        w.cost.terms(&w.core.data).get("over")
    };
    let down = -Vector3::z();
    let centred = over(Vector3::zeros(), down);
    let off_x = over(Vector3::x() * 0.1, down);
    let off_y = over(Vector3::y() * -0.05, down);
    let tilted = over(
        Vector3::zeros(),
        Vector3::new(0.0, 60f64.to_radians().sin(), -60f64.to_radians().cos()),
    );
    assert!(centred < 0.05, "centred, facing down: {centred}");
    assert!(
        (off_x - 0.5).abs() < 0.08,
        "10 cm off in x is 0.1 / 0.2: {off_x}"
    );
    assert!(
        (off_y - 0.25).abs() < 0.08,
        "5 cm off in y is 0.05 / 0.2: {off_y}"
    );
    assert!(
        (tilted - 0.25).abs() < 0.08,
        "tilted 60 degrees: (1 - cos 60) / 2: {tilted}"
    );

    let weights = weight_by_phase("over", |c| {
        c.cost.shaping.over = 6.0;
        c.cost.shaping.phase2_over = 0.0;
    });
    assert_eq!(weights, (6.0, 0.0), "(phase 1, phase 2)");
    let weights = weight_by_phase("over", |c| c.cost.shaping.phase2_over = 4.0);
    assert_eq!(weights, (0.0, 4.0), "phase2_over: (phase 1, phase 2)");
}

#[test]
fn phase2_support_centre_puts_the_support_under_the_lifted_box() {
    // Scenario 3 (outward +y, pallet edge at y 0.15): the support point clears the pallet at
    // y 0.205; with `phase2_support_centre`, in phase 2, it moves under the box's centre once
    // the box is lifted 5 cm, and stays by the edge while the box is barely lifted.
    let support = |centre: bool, phase: u8, lift: f64| {
        let mut w = world();
        let mut c = w.cfg.cost.clone();
        c.shaping.phase2_support_centre = centre;
        w.cost.set_config(&c);
        w.cost.set_phase(phase);
        let b = Vector3::new(0.0705, 0.18, w.cost.rest_height() + lift);
        let idx = w.core.scene.index.clone();
        let t = current_targets(&w.core.data, &idx);
        let held = [
            PadTarget::from_slice(&t[..POSE_DIM]),
            PadTarget::from_slice(&t[POSE_DIM..]),
        ];
        pose_pads(&mut w, b, held);
        // Where the box is after the last step (gravity moved it for one step).
        let at = cell::box_pos(&w.core.data, &idx, 3);
        (w.cost.support_point(&w.core.data), at)
    };
    let (off, _) = support(false, 2, 0.10);
    assert!((off.y - 0.205).abs() < 1e-6, "off: by the edge, {}", off.y);
    let (on, b) = support(true, 2, 0.10);
    assert!(
        (on.y - b.y).abs() < 1e-6,
        "lifted 10 cm: under the centre, {}",
        on.y
    );
    assert!(
        (on.z - (b.z - 0.07 - 0.005)).abs() < 1e-6,
        "touching the bottom: {}",
        on.z
    );
    let (low, _) = support(true, 2, 0.01);
    assert!(
        (low.y - 0.205).abs() < 1e-6,
        "lifted 1 cm: by the edge, {}",
        low.y
    );
    let (half, b) = support(true, 2, 0.035);
    let mid = 0.5 * (0.205 + b.y);
    assert!(
        (half.y - mid).abs() < 1e-3,
        "lifted 3.5 cm: halfway, {}",
        half.y
    );
    let (p1, _) = support(true, 1, 0.10);
    assert!((p1.y - 0.205).abs() < 1e-6, "phase 1 unchanged: {}", p1.y);
}

/// The weight of term `name` in phase 1 and in phase 2 under the default config as `set`
/// changes it: the weighted cost of a state whose only nonzero term is `name` at 1.
fn weight_by_phase(name: &str, set: impl FnOnce(&mut Config)) -> (f64, f64) {
    let mut cfg = Config::default();
    set(&mut cfg);
    let core = PlantCore::new(&cfg, 3).unwrap();
    let mut cost = Cost::for_scenario(&cfg, core.scene.index.clone(), 3, core.tracker.goal);
    let mut only = Terms::default();
    let k = TERM_NAMES.iter().position(|n| *n == name).unwrap();
    only.values[k] = 1.0;
    let phase1 = cost.weighted(&only);
    cost.set_phase(2);
    (phase1, cost.weighted(&only))
}

#[test]
fn crossed_arms_raise_y_difference() {
    let mut w = world();
    let t0 = w.cost.terms(&w.core.data);
    assert_eq!(t0.get("y_difference"), 0.0, "home: left at -y, right at +y");
    let c = Vector3::new(0.0, 0.0, 1.1);
    pose_pads(
        &mut w,
        Vector3::new(0.0, 0.0, 1.6),
        [
            facing(0, c + Vector3::y() * 0.06, Vector3::y()),
            facing(1, c - Vector3::y() * 0.06, -Vector3::y()),
        ],
    );
    let t = w.cost.terms(&w.core.data);
    assert!(
        t.get("y_difference") > 0.9,
        "crossed: {}",
        t.get("y_difference")
    );
}

#[test]
fn knocked_obstacle_and_moved_pallet_are_penalized() {
    let w = world();
    let base = w.cost.terms(&w.core.data);
    let idx = w.core.scene.index.clone();
    let mut d = Data::new(&w.core.scene.model).unwrap();
    d.copy_state_from(&w.core.data);
    d.qpos_mut()[idx.box_qpos[0]] += 0.05; // obstacle box 0 knocked 5 cm
    d.forward().unwrap();
    let t = w.cost.terms(&d);
    assert!(
        t.get("careful") > base.get("careful") + 10.0,
        "careful {} → {}",
        base.get("careful"),
        t.get("careful")
    );
    let mut d = Data::new(&w.core.scene.model).unwrap();
    d.copy_state_from(&w.core.data);
    d.qpos_mut()[idx.pallet_qpos + 1] += 0.03; // pallet moved 3 cm
    d.forward().unwrap();
    let t = w.cost.terms(&d);
    assert!(t.get("pallet") > 5.0, "pallet {}", t.get("pallet"));
    assert!(
        base.get("pallet") < 0.01 && base.get("careful") < 0.01,
        "start state is clean: {:?}",
        base.values
    );
}

#[test]
fn diverged_rollouts_score_a_large_finite_cost() {
    // A cost that turns NaN: the pool must report it as diverged, never crash.
    struct Nan;
    impl RolloutCost for Nan {
        fn eval(&self, _: &Data) -> f64 {
            f64::NAN
        }
        fn terminal_scale(&self) -> f64 {
            1.0
        }
    }
    let cfg = small_cfg(PlannerKind::Mppi);
    let core = PlantCore::new(&cfg, 0).unwrap();
    let scene = Scene::build(&cfg.scene, cfg.planner.dt_s).unwrap();
    let mut st = Snapshot::default();
    st.fill(&core, 0);
    let mut pool = RolloutPool::new(&scene, &cfg, 2, 4, Arc::new(Nan)).unwrap();
    let plan = Plan::constant(0.0, 0.2, 3, cfg.planner.interpolation, &[0.5; KNOT_DIM]);
    let mut costs = [0.0; 4];
    let n = pool.evaluate(
        &st,
        4,
        |c| c.iter_mut().for_each(|p| p.assign(&plan)),
        None,
        None,
        &mut costs,
    );
    assert_eq!(n, 4);
    assert!(costs.iter().all(|c| *c == singulate::mpc::DIVERGED_COST));
}

#[test]
fn biased_mppi_weights_multiply_the_softmax_by_the_importance_ratios() {
    use singulate::mpc::biased_mppi_weights;
    let costs = [2.0, 1.0, 3.0];
    let ratios = [1.0f64, 0.5, 2.0];
    let log_r: Vec<f64> = ratios.iter().map(|r| r.ln()).collect();
    let mut w = [0.0; 3];
    let lambda = 0.7;
    let eta = biased_mppi_weights(&costs, &log_r, lambda, &mut w);
    let raw: Vec<f64> = costs.iter().map(|c| (-(c - 1.0) / lambda).exp()).collect();
    let z: f64 = raw.iter().zip(&ratios).map(|(e, r)| e * r).sum();
    for i in 0..3 {
        assert!(
            (w[i] - raw[i] * ratios[i] / z).abs() < 1e-12,
            "w{i} {}",
            w[i]
        );
    }
    // η stays the temperature rule's measure: the cost terms alone.
    assert!((eta - raw.iter().sum::<f64>()).abs() < 1e-12);
    // Equal ratios change nothing.
    let mut plain = [0.0; 3];
    mppi_weights(&costs, lambda, &mut plain);
    biased_mppi_weights(&costs, &[0.3; 3], lambda, &mut w);
    for i in 0..3 {
        assert!((w[i] - plain[i]).abs() < 1e-12);
    }
}

#[test]
fn the_noise_density_is_the_mixture_of_the_narrow_and_wide_gaussians() {
    use singulate::mpc::noise::log_density;
    let mut cfg = small_cfg(PlannerKind::Mppi);
    cfg.planner.p_explore = 0.0;
    cfg.planner.sigma_x_scale = 1.0;
    let s1 = cfg.planner.sigma1;
    let sigma1 = vec![s1; KNOT_DIM];
    let shape = SamplingShape::default();
    let words = SamplingState::default();
    let mut d = vec![0.0; KNOT_DIM];
    let l0 = log_density(&cfg.planner, &sigma1, shape, &d).unwrap();
    d[1] = 2.0 * s1;
    let l1 = log_density(&cfg.planner, &sigma1, shape, &d).unwrap();
    assert!(
        (l1 - l0 + 2.0).abs() < 1e-12,
        "two narrow stds: -½·2² = -2, got {}",
        l1 - l0
    );
    // Halving the scale of every std: the density at 0 rises by ln 2 per coordinate.
    let half = SamplingState {
        sigma_scale: 0.5,
        ..words
    }
    .shape(&cfg.planner);
    d[1] = 0.0;
    let lh = log_density(&cfg.planner, &sigma1, half, &d).unwrap();
    assert!((lh - l0 - KNOT_DIM as f64 * 2f64.ln()).abs() < 1e-9);
    // Coupled pads: a common move of both pads by c costs what a left draw of c costs.
    let k = 0.35;
    let coupled = SamplingState {
        coupled_pads: Some(k),
        ..words
    }
    .shape(&cfg.planner);
    let mut common = vec![0.0; KNOT_DIM];
    common[2] = 0.01;
    common[POSE_DIM + 2] = 0.01;
    let mut left_only = vec![0.0; KNOT_DIM];
    left_only[2] = 0.01;
    let a = log_density(&cfg.planner, &sigma1, coupled, &common).unwrap();
    let b = log_density(&cfg.planner, &sigma1, shape, &left_only).unwrap();
    assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    // With the wide Gaussian in the mixture a far draw is far more likely than narrow alone.
    cfg.planner.p_explore = 0.2;
    d[0] = 10.0 * s1;
    let mixed = log_density(&cfg.planner, &sigma1, shape, &d).unwrap();
    cfg.planner.p_explore = 0.0;
    let narrow = log_density(&cfg.planner, &sigma1, shape, &d).unwrap();
    assert!(mixed > narrow + 10.0);
}

/// `planner.carry_rot_scale`: while carrying, every rotation std is scaled (in the draw and
/// in the density the Biased-MPPI ratios use), positions are not; outside the carry nothing
/// changes.
#[test]
fn carry_rot_scale_narrows_only_the_rotations_of_a_carry() {
    use singulate::mpc::noise::log_density;
    let mut cfg = small_cfg(PlannerKind::Mppi);
    cfg.planner.alternate_arms = false;
    let sigma1 = configured_sigma1(&cfg, 2);
    let carry = SamplingState {
        carrying: true,
        ..SamplingState::default()
    };
    let draw = |cfg: &Config, shape: SamplingState| draw_noise(cfg, 7, &sigma1, shape, 5);
    let full = draw(&cfg, carry);
    let free = draw(&cfg, SamplingState::default());
    cfg.planner.task.carry_rot_scale = 0.25;
    let narrow = draw(&cfg, carry);
    assert_eq!(
        draw(&cfg, SamplingState::default()),
        free,
        "not carrying: unchanged"
    );
    let mut turned = 0;
    for (c, (a, b)) in full.iter().zip(&narrow).enumerate() {
        if c % POSE_DIM >= 3 {
            assert!((b - 0.25 * a).abs() < 1e-15, "rotation {c}: {a} -> {b}");
            turned += (a.abs() > 0.0) as usize;
        } else {
            assert_eq!(a, b, "position {c}");
        }
    }
    assert!(turned > 20, "the candidates drew rotations ({turned})");
    // The density: a rotation delta of one narrow (scaled) std costs ½ below the origin's,
    // and the origin gains ln 4 per rotation coordinate.
    cfg.planner.p_explore = 0.0;
    let mut d = vec![0.0; 2 * KNOT_DIM];
    let at0 = log_density(&cfg.planner, &sigma1, carry.shape(&cfg.planner), &d).unwrap();
    cfg.planner.task.carry_rot_scale = 1.0;
    let at0_full = log_density(&cfg.planner, &sigma1, carry.shape(&cfg.planner), &d).unwrap();
    let rot_coords = (0..d.len()).filter(|c| c % POSE_DIM >= 3).count() as f64;
    assert!((at0 - at0_full - rot_coords * 4f64.ln()).abs() < 1e-9);
    cfg.planner.task.carry_rot_scale = 0.25;
    d[4] = 0.25 * sigma1[4];
    let one_std = log_density(&cfg.planner, &sigma1, carry.shape(&cfg.planner), &d).unwrap();
    assert!((at0 - one_std - 0.5).abs() < 1e-12, "{}", at0 - one_std);
}

/// `planner.carry_x_scale`: while carrying, the pads' x position stds are scaled (in the
/// draw, coupled or not, and in the density); y, z and the rotations are not, and outside
/// the carry nothing changes.
#[test]
fn carry_x_scale_widens_only_x_of_a_carry() {
    use singulate::mpc::noise::log_density;
    let mut cfg = small_cfg(PlannerKind::Mppi);
    cfg.planner.alternate_arms = false;
    let sigma1 = configured_sigma1(&cfg, 2);
    let k = 0.35;
    let carry = SamplingState {
        carrying: true,
        coupled_pads: Some(k),
        ..SamplingState::default()
    };
    let draw = |cfg: &Config, shape: SamplingState| draw_noise(cfg, 7, &sigma1, shape, 5);
    let free = draw(&cfg, SamplingState::default());
    for shape in [
        carry,
        SamplingState {
            coupled_pads: None,
            ..carry
        },
    ] {
        cfg.planner.task.carry_x_scale = 1.0;
        let full = draw(&cfg, shape);
        cfg.planner.task.carry_x_scale = 3.0;
        let wider = draw(&cfg, shape);
        assert_eq!(draw(&cfg, SamplingState::default()), free, "not carrying");
        for (c, (a, b)) in full.iter().zip(&wider).enumerate() {
            if c % POSE_DIM == 0 {
                assert!((b - 3.0 * a).abs() < 1e-15, "{shape:?}: x {c}: {a} -> {b}");
            } else {
                assert_eq!(a, b, "{shape:?}: coordinate {c}");
            }
        }
    }
    // The density: the origin loses ln 3 per x coordinate (a wider Gaussian); a common x
    // move of both pads by one (scaled) narrow std costs ½, and so does an opposite move
    // whose differential (l − r)/(2k) is one such std.
    cfg.planner.p_explore = 0.0;
    let mut d = vec![0.0; 2 * KNOT_DIM];
    let at0 = log_density(&cfg.planner, &sigma1, carry.shape(&cfg.planner), &d).unwrap();
    cfg.planner.task.carry_x_scale = 1.0;
    let at0_full = log_density(&cfg.planner, &sigma1, carry.shape(&cfg.planner), &d).unwrap();
    let x_coords = (0..d.len()).filter(|c| c % POSE_DIM == 0).count() as f64;
    assert!((at0_full - at0 - x_coords * 3f64.ln()).abs() < 1e-9);
    cfg.planner.task.carry_x_scale = 3.0;
    d[0] = 3.0 * sigma1[0];
    d[POSE_DIM] = 3.0 * sigma1[0];
    let one_std = log_density(&cfg.planner, &sigma1, carry.shape(&cfg.planner), &d).unwrap();
    assert!((at0 - one_std - 0.5).abs() < 1e-12, "{}", at0 - one_std);
    d[0] = 3.0 * k * sigma1[POSE_DIM];
    d[POSE_DIM] = -3.0 * k * sigma1[POSE_DIM];
    let one_std = log_density(&cfg.planner, &sigma1, carry.shape(&cfg.planner), &d).unwrap();
    assert!((at0 - one_std - 0.5).abs() < 1e-12, "{}", at0 - one_std);
}

/// `planner.couple_carry_rot`: while carrying with coupled pads, the two pads' rotation
/// draws become a common turn c and a small differential d, like their positions: left −
/// right becomes 2k d, about √2 k ≈ 0.5 of the independent l − r over many candidates, and
/// the density of a coupled draw is the density of the draw it came from.
#[test]
fn couple_carry_rot_turns_the_pads_together() {
    use singulate::mpc::noise::log_density;
    let mut cfg = small_cfg(PlannerKind::Mppi);
    cfg.planner.alternate_arms = false;
    cfg.planner.p_explore = 0.0;
    let sigma1 = configured_sigma1(&cfg, 2);
    let k = 0.35;
    let carry = SamplingState {
        carrying: true,
        coupled_pads: Some(k),
        ..SamplingState::default()
    };
    let draw = |cfg: &Config| draw_noise(cfg, 11, &sigma1, carry, 401);
    let free = draw(&cfg);
    cfg.planner.task.couple_carry_rot = true;
    let coupled = draw(&cfg);
    let mut gap_free = 0.0;
    let mut gap_coupled = 0.0;
    for (c, (a, b)) in free.iter().zip(&coupled).enumerate() {
        let j = c % KNOT_DIM;
        if j % POSE_DIM < 3 {
            assert_eq!(a, b, "position {c}: coupled either way");
        } else if j < POSE_DIM {
            // Left pad's rotation: common + k d, from the same two draws as without it.
            let (l, r) = (free[c], free[c + POSE_DIM]);
            assert!((b - (l + k * r)).abs() < 1e-15, "left rotation {c}");
            assert!((coupled[c + POSE_DIM] - (l - k * r)).abs() < 1e-15);
            gap_free += (l - r).powi(2);
            gap_coupled += (b - coupled[c + POSE_DIM]).powi(2);
        }
    }
    assert!(gap_free > 0.0);
    // Over 400 candidates (2400 rotation pairs) the pads' relative turn is √2 k of the
    // independent one's, to a few per cent.
    let ratio = (gap_coupled / gap_free).sqrt();
    let expect = 2f64.sqrt() * k;
    assert!(
        (ratio - expect).abs() < 0.05,
        "relative turn ratio {ratio}, expected {expect}"
    );
    // The density inverts the coupling: a coupled draw built from (c, d) has the density of
    // the independent draw (c, d).
    let dim = sigma1.len();
    let mut indep = cfg.clone();
    indep.planner.task.couple_carry_rot = false;
    let density = |cfg: &Config, v: &[f64]| {
        log_density(&cfg.planner, &sigma1, carry.shape(&cfg.planner), v).unwrap()
    };
    for i in 1..6 {
        let a = density(&cfg, &coupled[i * dim..(i + 1) * dim]);
        let b = density(&indep, &free[i * dim..(i + 1) * dim]);
        assert!((a - b).abs() < 1e-9, "candidate {i}: {a} vs {b}");
    }
}

/// Sampled proposals: a proposal at the nominal changes nothing (ratio 1); a far one gives
/// its samples ratios below 1 and the nominal's samples 1/(1 − s), s = m/(N − 1).
#[test]
fn sampled_proposals_carry_the_importance_ratio_of_the_mixture() {
    let mut cfg = small_cfg(PlannerKind::Mppi);
    cfg.planner.alternate_arms = false;
    cfg.planner.proposal_share = 0.5;
    let mut s = setup(&cfg, 1);
    let at_nominal: [f64; KNOT_DIM] = s.planner.plan().knot(0).try_into().unwrap();
    s.planner.set_proposals(&[at_nominal]);
    s.planner.optimize();
    let (r, m) = s.planner.log_ratios();
    assert_eq!(
        m,
        ((cfg.planner.rollouts - 1) as f64 * 0.5).round() as usize
    );
    assert!(r.iter().all(|x| x.abs() < 1e-9), "{r:?}");
    let mut far = at_nominal;
    far[POSE_DIM + 2] -= 0.2; // the right pad 20 cm lower: 4σ2 away
    let mut s = setup(&cfg, 1);
    s.planner.set_proposals(&[far]);
    s.planner.optimize();
    let (r, m) = s.planner.log_ratios();
    let share = m as f64 / (cfg.planner.rollouts - 1) as f64;
    for (i, x) in r.iter().enumerate().skip(1) {
        if i <= m {
            assert!(*x < -1.0, "proposal sample {i}: log ratio {x}");
        } else {
            let expect = -(1.0 - share).ln();
            // q ≥ (1 − s) p, so the ratio is at most 1/(1 − s); the far proposal adds
            // almost nothing to q here.
            let ok = *x <= expect + 1e-12 && *x > expect - 0.01;
            assert!(ok, "nominal sample {i}: log ratio {x} vs {expect}");
        }
    }
    // With alternate arms the density is degenerate: refused at load, naming the key.
    let e = Config::load(None, &["planner.proposal_share=0.5".into()]).unwrap_err();
    assert!(e.to_string().contains("planner.proposal_share"), "{e}");
}

#[test]
fn anchor_plan_pulls_a_wound_up_pad_to_the_radius_and_keeps_the_plan_shape() {
    use singulate::mpc::anchor_plan;
    let cfg = small_cfg(PlannerKind::Ps);
    let mut v = [0.0; KNOT_DIM];
    v[3] = 0.4; // a rotation, which must stay
    v[POSE_DIM] = 0.3;
    v[POSE_DIM + 2] = 1.0;
    let mut plan = Plan::constant(0.0, 0.6, 4, cfg.planner.interpolation, &v);
    // The right pad's plan rises 1 cm per knot.
    for k in 0..4 {
        plan.knot_mut(k)[POSE_DIM + 2] += 0.01 * k as f64;
    }
    let before = plan.clone();
    // Left pad on its plan; right pad 12 cm below it and 9 cm to the side (as in the
    // stalled drag of scenario 1, seed 1008): 15 cm from its first knot.
    let pads = [[0.0, 0.0, 0.0], [0.3, -0.09, 0.88]];
    assert_eq!(anchor_plan(&mut plan, &pads, 0.05), 1);
    let first = &plan.knot(0)[POSE_DIM..POSE_DIM + 3];
    let dist =
        ((first[0] - 0.3).powi(2) + (first[1] + 0.09).powi(2) + (first[2] - 0.88).powi(2)).sqrt();
    assert!(
        (dist - 0.05).abs() < 1e-12,
        "first knot {dist} m from the pad"
    );
    for k in 0..4 {
        let (a, b) = (before.knot(k), plan.knot(k));
        // The left pad and every rotation are untouched.
        assert_eq!(&a[..POSE_DIM], &b[..POSE_DIM], "knot {k}: left pad");
        assert_eq!(
            &a[POSE_DIM + 3..],
            &b[POSE_DIM + 3..],
            "knot {k}: right rotation"
        );
        // The right pad moves by one vector: 10 cm of the 15, towards the pad.
        let shift: Vec<f64> = (0..3).map(|j| b[POSE_DIM + j] - a[POSE_DIM + j]).collect();
        let want = [0.0, -0.09 * 2.0 / 3.0, -0.12 * 2.0 / 3.0];
        for j in 0..3 {
            assert!(
                (shift[j] - want[j]).abs() < 1e-12,
                "knot {k} axis {j}: {shift:?}"
            );
        }
    }
    // Within the radius nothing moves.
    let again = plan.clone();
    assert_eq!(anchor_plan(&mut plan, &pads, 0.05 + 1e-9), 0);
    assert_eq!(plan.knot(3), again.knot(3));
}

/// One PS iteration from the start state with the warm start's right pad wound up `lift`
/// above the measured pad, the anchor given the measured pads (or, with `anchor_at_plan`,
/// the plan's own first knot): the new plan's first-knot height over the pad, the nominal
/// cost and the plan.
fn anchored_iteration(
    anchor_m: f64,
    stall_anchor_m: f64,
    stalled: bool,
    lift: f64,
    anchor_at_plan: bool,
) -> (f64, f64, Plan) {
    let shape = SamplingState {
        stalled,
        ..SamplingState::default()
    };
    anchored_iteration_in(
        MarginFrom::Start,
        shape,
        anchor_m,
        stall_anchor_m,
        lift,
        anchor_at_plan,
    )
}

/// [`anchored_iteration`] with `planner.anchor_from` and the task's whole sampling shape.
fn anchored_iteration_in(
    anchor_from: MarginFrom,
    shape: SamplingState,
    anchor_m: f64,
    stall_anchor_m: f64,
    lift: f64,
    anchor_at_plan: bool,
) -> (f64, f64, Plan) {
    let mut cfg = small_cfg(PlannerKind::Ps);
    cfg.planner.anchor_m = anchor_m;
    cfg.planner.anchor_from = anchor_from;
    cfg.planner.task.stall_anchor_m = stall_anchor_m;
    let core = PlantCore::new(&cfg, 0).unwrap();
    let mut s = setup(&cfg, 2);
    let mut start = singulate::eval::lockstep::hold_current_plan(&cfg, &core);
    for k in 0..start.knots() {
        start.knot_mut(k)[POSE_DIM + 2] += lift;
    }
    s.planner.reset(&start);
    s.planner.set_sampling(shape.shape(&cfg.planner));
    let idx = &core.scene.index;
    let (l, r) = (
        cell::pad_pos(&core.data, idx, 0),
        cell::pad_pos(&core.data, idx, 1),
    );
    let mut pads = [[l.x, l.y, l.z], [r.x, r.y, r.z]];
    if anchor_at_plan {
        for (a, p) in pads.iter_mut().enumerate() {
            p.copy_from_slice(&start.knot(0)[a * POSE_DIM..a * POSE_DIM + 3]);
        }
    }
    s.planner.set_anchor(Some(pads));
    let rep = s.planner.optimize();
    let z_gap = s.planner.plan().knot(0)[POSE_DIM + 2] - r.z;
    (z_gap, rep.nominal_cost, s.planner.plan().clone())
}

#[test]
fn the_planner_anchors_its_warm_start_only_when_asked() {
    // The warm start's right pad wound up 70 cm above the measured pad: with the anchor
    // the next plan starts near the pad, without it the plan stays up there; an anchor at
    // the plan's own pads changes nothing, bit for bit.
    let (free, _, _) = anchored_iteration(0.0, 0.0, false, 0.7, false);
    let (anchored, _, _) = anchored_iteration(0.05, 0.0, false, 0.7, false);
    assert!(
        free > 0.4,
        "without the anchor the plan stays wound up ({free} m)"
    );
    assert!(
        anchored < free - 0.4,
        "anchored {anchored} m against {free} m"
    );
    let (_, c_off, p_off) = anchored_iteration(0.0, 0.0, false, 0.0, true);
    let (_, c_on, p_on) = anchored_iteration(0.05, 0.0, false, 0.0, true);
    assert_eq!(c_off.to_bits(), c_on.to_bits());
    assert_eq!(p_off.knot(2), p_on.knot(2));
    // `stall_anchor_m` anchors only while the task reports a stall.
    let (unstalled, _, _) = anchored_iteration(0.0, 0.05, false, 0.7, false);
    let (stalled, _, _) = anchored_iteration(0.0, 0.05, true, 0.7, false);
    assert_eq!(
        unstalled.to_bits(),
        free.to_bits(),
        "not stalled: no anchor"
    );
    assert!(stalled < free - 0.4, "stalled {stalled} m against {free} m");
    // `anchor_from = "carry"`: the anchor only from the carry on (phase 2 or the hold).
    for (carrying, holding) in [(false, false), (true, false), (false, true)] {
        let shape = SamplingState {
            carrying,
            holding,
            ..SamplingState::default()
        };
        let (gap, _, _) = anchored_iteration_in(MarginFrom::Carry, shape, 0.05, 0.0, 0.7, false);
        let (unanchored, _, _) =
            anchored_iteration_in(MarginFrom::Start, shape, 0.0, 0.0, 0.7, false);
        if carrying || holding {
            assert!(
                gap < unanchored - 0.4,
                "carrying {carrying}, holding {holding}: {gap} m"
            );
        } else {
            assert_eq!(
                gap.to_bits(),
                unanchored.to_bits(),
                "before the carry: no anchor"
            );
        }
    }
}
