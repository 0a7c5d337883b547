//! The bench measures what it is told: without sweep flags it runs the configuration's
//! planner; a sweep flag that contradicts a `--set` is refused (exit 2) naming the key; and
//! a `modeled` bench gives the same rows whatever the rollout thread count.

use singulate::config::{Config, PlannerKind, TimingMode};
use singulate::eval::bench::{self, Sweep, SweepFlags};

fn load(sets: &[&str]) -> (Config, Vec<String>) {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    (Config::load(None, &sets).unwrap(), sets)
}

#[test]
fn without_flags_the_sweep_is_the_configuration() {
    let (cfg, sets) = load(&["planner.kind=ps", "planner.rollouts=13"]);
    let c = SweepFlags::default().configs(&cfg, &sets).unwrap();
    assert_eq!(c.len(), 1);
    assert_eq!((c[0].planner, c[0].rollouts), (PlannerKind::Ps, 13));
    // A flag that agrees with the --set is fine; a flag with no --set sweeps freely.
    let flags = SweepFlags {
        rollouts: Some(vec![13]),
        etas: Some(vec![[5.0, 10.0], [9.0, 20.0]]),
        ..Default::default()
    };
    assert_eq!(
        flags.configs(&cfg, &sets).unwrap().len(),
        1,
        "PS has no η band"
    );
    let (cfg, sets) = load(&[]);
    let c = SweepFlags::default().configs(&cfg, &sets).unwrap();
    assert_eq!(
        (c[0].planner, c[0].rollouts),
        (cfg.planner.kind, cfg.planner.rollouts)
    );
}

#[test]
fn a_flag_that_contradicts_a_set_names_the_key() {
    let (cfg, sets) = load(&["planner.rollouts=26"]);
    let flags = SweepFlags {
        rollouts: Some(vec![39]),
        ..Default::default()
    };
    let e = flags.configs(&cfg, &sets).unwrap_err();
    assert!(
        e.contains("--rollouts") && e.contains("planner.rollouts"),
        "{e}"
    );
    let (cfg, sets) = load(&["planner.kind=cem"]);
    let flags = SweepFlags {
        planners: Some(vec![PlannerKind::Mppi]),
        ..Default::default()
    };
    let e = flags.configs(&cfg, &sets).unwrap_err();
    assert!(e.contains("planner.kind"), "{e}");
}

#[test]
fn the_cli_refuses_a_contradiction_with_exit_2() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_singulate"))
        .args(["bench", "--rollouts", "39", "--set", "planner.rollouts=26"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("planner.rollouts"), "{err}");
}

/// The same modeled episodes with 1, 2 and 4 rollout threads: the same rows.
#[test]
fn a_modeled_bench_gives_the_same_rows_with_any_worker_count() {
    let rows: Vec<Vec<String>> = [1, 2, 4]
        .iter()
        .map(|w| {
            let (cfg, sets) = load(&["episode.duration_s=1.5", &format!("planner.workers={w}")]);
            let sweep = Sweep {
                configs: SweepFlags::default().configs(&cfg, &sets).unwrap(),
                scenarios: vec![1],
                episodes: 1,
                seed: 7,
                timing: TimingMode::Modeled,
            };
            let eps = bench::run_tasks(&cfg, &sweep, &sweep.tasks(), 1, |_| {}).unwrap();
            eps.iter()
                .map(|e| {
                    format!(
                        "{:?} {} {:?} {:x} {:x} {}",
                        e.outcome,
                        e.replans,
                        e.reached_at_s.map(f64::to_bits),
                        e.held_s.to_bits(),
                        e.max_lift_m.to_bits(),
                        e.modeled_workers
                    )
                })
                .collect()
        })
        .collect();
    assert_eq!(rows[0], rows[1]);
    assert_eq!(rows[0], rows[2]);
}

/// The shipped configurations load, and the ladder's rungs switch what they say.
#[test]
fn the_paper_and_ladder_configs_load_and_differ_as_documented() {
    let at = |p: &str| Config::load(Some(std::path::Path::new(p)), &[]).unwrap();
    let paper = at("config/paper.toml");
    assert!(!paper.cost.shaping.enabled && !paper.planner.proposals);
    assert!(!paper.planner.alternate_arms && !paper.planner.task.couple_carry);
    assert_eq!(paper.planner.knot_span_frac, 1.0);
    assert_eq!(paper.planner.task.hold_sigma_scale, 1.0);
    let r1 = at("config/ladder/rung1_shaping.toml");
    assert!(r1.cost.shaping.enabled && !r1.cost.shaping.phase_switch);
    let r2 = at("config/ladder/rung2_phases.toml");
    assert!(r2.cost.shaping.phase_switch && !r2.planner.task.couple_carry);
    let r3 = at("config/ladder/rung3_sampling.toml");
    let default = Config::default();
    assert!(!r3.planner.proposals);
    assert_eq!(
        r3.planner.task.couple_carry,
        default.planner.task.couple_carry
    );
    let mut r4 = r3.clone();
    r4.planner.proposals = true;
    let rung4 = at("config/ladder/rung4_mppi39.toml");
    assert_eq!(r4, rung4, "rung 3 is rung 4 without proposals");
    // Rung 4 is the shipped default with the ladder's planner (MPPI, N = 39), as measured:
    // without the far pad's hold term, which the default took up later.
    let mut d = default.clone();
    d.planner.kind = rung4.planner.kind;
    d.planner.rollouts = rung4.planner.rollouts;
    d.cost.shaping.phase2_over = 0.0;
    assert_eq!(
        d, rung4,
        "rung 4 is the default but for its planner and the hold term"
    );
    assert_eq!(
        (rung4.planner.kind, rung4.planner.rollouts),
        (PlannerKind::Mppi, 39)
    );
    // The stiffer controller of the mismatch rows is the default but for two gains and the
    // hold term (its rows were run before the default took it up).
    let stiff = at("config/stiff.toml");
    let mut d = default.clone();
    d.controller.stiffness_pos = 1600.0;
    d.controller.damping_pos = 85.0;
    d.cost.shaping.phase2_over = 0.0;
    assert_ne!(stiff, default);
    assert_eq!(
        d, stiff,
        "config/stiff.toml is the default but for its two gains (and the hold term, as measured)"
    );
    // The sampler alone: the default without proposals, the clamp written as four terms,
    // planned 1.0 s ahead with N = 8 (the same rollout steps per replan as the default's), in
    // stall mode.
    let alone = at("config/no_proposals.toml");
    let mut d = default.clone();
    d.planner.proposals = false;
    d.planner.horizon_s = 1.0;
    d.planner.rollouts = 8;
    d.planner.task.stall_s = 5.0;
    d.planner.task.stall_sigma_scale = 2.0;
    d.planner.noise_correlation = 0.8;
    assert_eq!(
        alone.planner.rollouts * alone.planner.horizon_steps(),
        800,
        "within 3 % of the default's 13 × 60 steps: the same replan rate"
    );
    d.cost.shaping.over = 10.0;
    d.cost.shaping.press = 5.0;
    d.cost.shaping.phase2_grip = 10.0;
    assert_eq!(
        d, alone,
        "config/no_proposals.toml is the default without proposals, with three more terms on, its horizon, stall mode and correlated noise"
    );
    assert_eq!(default.cost.shaping.over, 0.0, "off in the default");
    assert_eq!(
        (
            default.cost.shaping.phase2_over,
            alone.cost.shaping.phase2_over
        ),
        (10.0, 10.0),
        "the hold term: on in the default (since 2026-12-24) and in no_proposals.toml"
    );
}
