//! Sharded and unsharded runs of the same sweep give the same table (modeled timing).

use singulate::config::{Config, PlannerKind, TimingMode};
use singulate::eval::bench::{self, Sweep, SweepConfig};

#[test]
fn shards_merge_into_the_unsharded_table() {
    let base = Config::load(
        None,
        &["episode.duration_s=0.3".into(), "planner.workers=2".into()],
    )
    .unwrap();
    let mk = |p, n| SweepConfig {
        planner: p,
        rollouts: n,
        eta: [5.0, 10.0],
        elite_frac: 0.1,
    };
    let sweep = Sweep {
        configs: vec![mk(PlannerKind::Mppi, 8), mk(PlannerKind::Cem, 8)],
        scenarios: vec![0, 3],
        episodes: 2,
        seed: 11,
        timing: TimingMode::Modeled,
    };
    let all = bench::run_tasks(&base, &sweep, &sweep.tasks(), 2, |_| {}).unwrap();
    assert_eq!(all.len(), 8);
    let dir = std::env::temp_dir().join(format!("singulate-shard-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut files = Vec::new();
    for i in 0..3 {
        let part = bench::run_tasks(&base, &sweep, &sweep.shard(i, 3), 1, |_| {}).unwrap();
        let f = dir.join(format!("part{i}.jsonl"));
        bench::write_jsonl(&f, &part, &bench::summarize_all(&part)).unwrap();
        files.push(f);
    }
    let merged = bench::read_jsonl(&files).unwrap();
    assert_eq!(merged.len(), all.len(), "every task in exactly one shard");
    let strip = |mut v: Vec<singulate::sim::episode::EpisodeResult>| {
        v.iter_mut().for_each(|e| e.wall_s = 0.0);
        v.sort_by(|a, b| {
            (a.planner.as_str(), a.scenario, a.seed).cmp(&(b.planner.as_str(), b.scenario, b.seed))
        });
        v
    };
    let (a, m) = (strip(all), strip(merged));
    assert_eq!(a, m, "identical episodes");
    assert_eq!(
        bench::markdown(&bench::summarize_all(&a)),
        bench::markdown(&bench::summarize_all(&m)),
        "identical table"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn summary_percentages_add_up() {
    use singulate::sim::episode::{EpisodeResult, Outcome};
    let e = |o: Outcome, reached: Option<f64>, held: f64| EpisodeResult {
        scenario: 0,
        seed: 0,
        success: o == Outcome::Success,
        outcome: o,
        reached_at_s: reached,
        held_s: held,
        duration_s: 30.0,
        replans: 100,
        replan_hz: 3.3,
        max_lift_m: 0.0,
        longest_hold_s: held,
        at_goal_end: o == Outcome::Success,
        min_goal_dist_m: 0.0,
        start_goal_dist_m: 0.0,
        robust_variants: 0,
        robust_risk: String::new(),
        planner: "mppi".into(),
        rollouts: 39,
        eta: [5.0, 10.0],
        elite_frac: 0.1,
        timing: "modeled".into(),
        steps_per_s: 9000.0,
        modeled_workers: 2,
        host_cores: 2,
        mismatch: [1.0, 1.0],
        plant_model: [0.0; 4],
        estimate: [0.0; 3],
        estimate_rate_hz: 0.0,
        target_hz: 0.0,
        rate: None,
        realtime: None,
        adapt: None,
        config_hash: String::new(),
        wall_s: 0.0,
    };
    let s = bench::summarize(&[
        e(Outcome::Success, Some(4.0), 20.0),
        e(Outcome::Success, Some(6.0), 10.0),
        e(Outcome::FocusFell, None, 0.0),
        e(Outcome::Timeout, None, 0.0),
    ]);
    assert_eq!(s.s + s.f1 + s.f2 + s.t + s.fault, 100.0);
    assert_eq!(
        (s.s, s.ah, s.ar, s.f1, s.t),
        (50.0, 15.0, Some(5.0), 25.0, 25.0)
    );
    let none = bench::summarize(&[e(Outcome::Timeout, None, 0.0)]);
    assert_eq!(
        (none.ah, none.ar),
        (0.0, None),
        "AH 0 and AR inf (null) without successes"
    );
}
