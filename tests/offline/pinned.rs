//! Behaviour pinned across refactors: short `modeled` episodes whose results were recorded
//! on commit d80873f (2026-12-16), before the source tree was reorganised by layer. A change
//! to any of these values means the planner, the task or the plant now behaves differently
//! (the bench in `results/ladder/README.md` would no longer reproduce
//! `results/ladder/rung4_default.jsonl`).

use singulate::config::{Config, TimingMode};
use singulate::eval::lockstep::Agent;

/// FNV-1a over the bits of a float slice: one number for a whole state.
fn fingerprint(v: &[f64]) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for x in v {
        for b in x.to_bits().to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x100000001b3);
        }
    }
    h
}

struct Pinned {
    replans: u64,
    reached_at_s: Option<f64>,
    held_s: f64,
    max_lift_m: f64,
    qpos: u64,
}

fn run(scenario: usize, seed: u64, duration_s: f64) -> Pinned {
    let cfg = Config::load(
        None,
        &[
            format!("episode.duration_s={duration_s}"),
            "planner.workers=2".into(),
            // The planner these were recorded with (the default until 2026-12-17).
            "planner.kind=\"mppi\"".into(),
            "planner.rollouts=39".into(),
            // ... and without the far pad's hold term (the default from 2026-12-24).
            "cost.shaping.phase2_over=0".into(),
        ],
    )
    .unwrap();
    let mut agent = Agent::new(&cfg, scenario).unwrap();
    agent.reset(scenario, seed).unwrap();
    let r = agent.run_episode(TimingMode::Modeled, |_, _| {});
    Pinned {
        replans: r.replans,
        reached_at_s: r.reached_at_s,
        held_s: r.held_s,
        max_lift_m: r.max_lift_m,
        qpos: fingerprint(agent.core.data.qpos()),
    }
}

fn check(p: Pinned, replans: u64, reached: Option<u64>, held: u64, lift: u64, qpos: u64) {
    let got = format!(
        "replans {} reached {:?} held {:#x} lift {:#x} qpos {:#x}",
        p.replans,
        p.reached_at_s.map(f64::to_bits),
        p.held_s.to_bits(),
        p.max_lift_m.to_bits(),
        p.qpos
    );
    assert_eq!(p.replans, replans, "{got}");
    assert_eq!(p.reached_at_s.map(f64::to_bits), reached, "{got}");
    assert_eq!(p.held_s.to_bits(), held, "{got}");
    assert_eq!(p.max_lift_m.to_bits(), lift, "{got}");
    assert_eq!(p.qpos, qpos, "{got}");
}

/// Scenario 3, seed 3008: drags, switches to the carry, reaches the goal at 4.4 s and holds
/// it (phase switch, coupled carry, proposals and the hold hysteresis all take part).
#[test]
fn scenario_3_seed_3008_reaches_and_holds_as_recorded() {
    check(
        run(3, 3008, 6.0),
        46,
        Some(4616603949220476194),
        0x3ffa24dd2f1a9c94,
        0x3fc3945a811a615c,
        0x2ec20090ab675735,
    );
}

/// Scenario 0, seed 1: the first seconds of the approach and the drag.
#[test]
fn scenario_0_seed_1_approach_as_recorded() {
    check(
        run(0, 1, 2.5),
        19,
        None,
        0,
        0x3f6f52678c20f900,
        0xf58e48f3de4ab58f,
    );
}
