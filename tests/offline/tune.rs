//! `singulate tune`: CMA-ES finds a known optimum, an interrupted run resumes to the same
//! log, shards (waiting on a shared directory, or merged afterwards) equal one run, and a
//! log of another run is refused. The synthetic objective reads the tuned values back from
//! the config, so the whole path (space → config → objective → log) is the real one.

use singulate::config::Config;
use singulate::eval::tune::{self, Finish, Param, Score, TuneSpec};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

const OPT: [f64; 3] = [0.7, 0.25, 0.4];

fn space(base: &Config) -> Vec<Param> {
    [
        "cost.weights.bring=0.5:50:log",
        "planner.sigma1=0.01:0.05",
        "planner.p_explore=0.05:0.5",
    ]
    .iter()
    .map(|s| Param::parse(s, base).unwrap())
    .collect()
}

/// Squared distance of the config's tuned values from OPT, in the unit box.
fn sphere(space: &[Param], c: &Config) -> Score {
    let vals = [c.cost.weights.bring, c.planner.sigma1, c.planner.p_explore];
    let d: f64 = space
        .iter()
        .zip(vals)
        .zip(OPT)
        .map(|((p, v), o)| (p.unit(v) - o).powi(2))
        .sum();
    Score {
        objective: d,
        episodes: 1,
        ..Score::default()
    }
}

fn spec(dir: &Path, generations: u64, shard: (usize, usize), base: &Config) -> TuneSpec {
    TuneSpec {
        header: tune::header(space(base), 7, 8, 0.3, base, "sphere".into()),
        generations,
        shard,
        dir: dir.to_path_buf(),
        wait: true,
        // A shard that never comes fails the test as incomplete instead of hanging it.
        wait_limit: Some(std::time::Duration::from_secs(300)),
        max_new: None,
    }
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("singulate-tune-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The log without what differs between equal runs (wall time, which shard).
fn log_of(dir: &Path, s: &TuneSpec) -> BTreeMap<(u64, usize), (Vec<f64>, f64)> {
    tune::read_trials(dir, &s.header)
        .unwrap()
        .into_iter()
        .map(|(k, t)| (k, (t.x, t.score.objective)))
        .collect()
}

fn done(f: Finish) -> tune::Trial {
    match f {
        Finish::Done(t) => t,
        other => panic!("expected a finished run, got {other:?}"),
    }
}

#[test]
fn cmaes_finds_the_optimum_of_a_synthetic_objective() {
    let base = Config::default();
    let dir = tmp("opt");
    let s = spec(&dir, 30, (0, 1), &base);
    let start = sphere(&s.header.space, &base).objective;
    let best = done(tune::run(&s, &base, |c| Ok(sphere(&s.header.space, c)), |_, _| {}).unwrap());
    assert!(
        best.score.objective < 1e-3,
        "best {} (start {start})",
        best.score.objective
    );
    for (x, o) in best.x.iter().zip(OPT) {
        assert!(
            (x - o).abs() < 0.04,
            "best x {:?} vs optimum {OPT:?}",
            best.x
        );
    }
    // The best config, written and read back, carries the tuned values.
    let path = dir.join("best.toml");
    tune::write_best(&path, &base, &s.header.space, &best).unwrap();
    let back = Config::load(Some(&path), &[]).unwrap();
    assert_eq!(
        back,
        tune::config_at(&base, &s.header.space, &best.x).unwrap()
    );
    assert!((s.header.space[0].unit(back.cost.weights.bring) - OPT[0]).abs() < 0.04);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_interrupted_run_resumes_to_the_same_log() {
    let base = Config::default();
    let (whole, cut) = (tmp("whole"), tmp("cut"));
    let s = spec(&whole, 4, (0, 1), &base);
    let f = |c: &Config| Ok(sphere(&s.header.space, c));
    let best = done(tune::run(&s, &base, f, |_, _| {}).unwrap());
    // Stop after 11 evaluations (inside generation 1), then run the same command again.
    let mut c = spec(&cut, 4, (0, 1), &base);
    c.max_new = Some(11);
    match tune::run(&c, &base, f, |_, _| {}).unwrap() {
        Finish::Incomplete {
            generation,
            missing,
        } => {
            assert_eq!(generation, 1);
            assert_eq!(missing, (3..8).collect::<Vec<_>>());
        }
        other => panic!("expected an interruption, got {other:?}"),
    }
    // A trial line cut short by the interruption is dropped and evaluated again.
    let file = tune::trial_file(&cut, (0, 1));
    let mut text = std::fs::read_to_string(&file).unwrap();
    text.push_str("{\"generation\":1,\"index\":3,\"sha");
    std::fs::write(&file, text).unwrap();
    c.max_new = None;
    let count = AtomicUsize::new(0);
    let resumed = done(
        tune::run(
            &c,
            &base,
            |cfg| {
                count.fetch_add(1, Ordering::SeqCst);
                f(cfg)
            },
            |_, _| {},
        )
        .unwrap(),
    );
    assert_eq!(
        count.load(Ordering::SeqCst),
        32 - 11,
        "only the missing trials ran again"
    );
    assert_eq!(log_of(&whole, &s), log_of(&cut, &c));
    assert_eq!(
        (resumed.generation, resumed.index, resumed.x),
        (best.generation, best.index, best.x)
    );
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&cut);
}

#[test]
fn a_shard_waiting_on_one_that_never_comes_gives_up_at_its_limit() {
    let base = Config::default();
    let dir = tmp("alone");
    let mut s = spec(&dir, 3, (0, 2), &base);
    s.wait_limit = Some(std::time::Duration::from_millis(500));
    // On its own thread, so that a shard which never gives up fails the test (30 s) instead
    // of hanging the suite.
    let (tx, rx) = std::sync::mpsc::channel();
    let b = base.clone();
    std::thread::spawn(move || {
        let f = |c: &Config| Ok(sphere(&s.header.space, c));
        let _ = tx.send(tune::run(&s, &b, f, |_, _| {}).map_err(|e| format!("{e:#}")));
    });
    let finish = rx
        .recv_timeout(std::time::Duration::from_secs(30))
        .expect("the lone shard did not give up within 30 s")
        .unwrap_or_else(|e| panic!("tune::run failed: {e}"));
    match finish {
        Finish::Incomplete {
            generation,
            missing,
        } => {
            assert_eq!(generation, 0);
            assert!(!missing.is_empty() && missing.iter().all(|i| i % 2 == 1));
        }
        other => panic!("expected to give up, got {other:?}"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn shards_on_a_shared_directory_and_merged_shards_equal_one_run() {
    let base = Config::default();
    let (one, shared) = (tmp("one"), tmp("shared"));
    let s = spec(&one, 3, (0, 1), &base);
    let f = |c: &Config| Ok(sphere(&s.header.space, c));
    let best = done(tune::run(&s, &base, f, |_, _| {}).unwrap());
    // Two shards at once on one directory: each evaluates its half and waits for the other.
    let bests: Vec<tune::Trial> = std::thread::scope(|sc| {
        let hs: Vec<_> = (0..2)
            .map(|i| {
                let sp = spec(&shared, 3, (i, 2), &base);
                let f = &f;
                let base = &base;
                sc.spawn(move || done(tune::run(&sp, base, f, |_, _| {}).unwrap()))
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for b in &bests {
        assert_eq!(
            (b.generation, b.index, &b.x),
            (best.generation, best.index, &best.x)
        );
    }
    assert_eq!(log_of(&one, &s), log_of(&shared, &s));
    let on_shard = tune::read_trials(&shared, &s.header).unwrap();
    assert!(
        on_shard.values().all(|t| t.shard == t.index % 2),
        "trial i belongs to shard i mod 2"
    );

    // Without a shared directory: each shard stops after its share of generation 0; merged,
    // the trials continue as one run.
    let (a, b, merged) = (tmp("a"), tmp("b"), tmp("merged"));
    for (i, d) in [(0, &a), (1, &b)] {
        let mut sp = spec(d, 3, (i, 2), &base);
        sp.wait = false;
        let fin = tune::run(&sp, &base, f, |_, _| {}).unwrap();
        assert!(
            matches!(fin, Finish::Incomplete { generation: 0, .. }),
            "{fin:?}"
        );
    }
    let files = [tune::trial_file(&a, (0, 2)), tune::trial_file(&b, (1, 2))];
    assert_eq!(tune::merge(&files, &merged).unwrap(), 8);
    let m = spec(&merged, 3, (0, 1), &base);
    let got = done(tune::run(&m, &base, f, |_, _| {}).unwrap());
    assert_eq!(
        (got.generation, got.index, got.x),
        (best.generation, best.index, best.x)
    );
    assert_eq!(log_of(&one, &s), log_of(&merged, &m));
    for d in [one, shared, a, b, merged] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_log_of_another_run_is_refused() {
    let base = Config::default();
    let dir = tmp("other");
    let s = spec(&dir, 1, (0, 1), &base);
    done(tune::run(&s, &base, |c| Ok(sphere(&s.header.space, c)), |_, _| {}).unwrap());
    let mut other = spec(&dir, 1, (0, 1), &base);
    other.header.seed = 8;
    let e = tune::run(&other, &base, |c| Ok(sphere(&s.header.space, c)), |_, _| {}).unwrap_err();
    assert!(e.to_string().contains("another tuning run"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_tune_parameters_are_named() {
    let base = Config::default();
    let err = |s: &str| format!("{:#}", Param::parse(s, &base).unwrap_err());
    assert!(err("planner.sigma9=0:1").contains("no such config key"));
    assert!(err("planner.sigma1=0.05:0.01").contains("must be below"));
    assert!(err("planner.sigma1=0:0.1:log").contains("LO > 0"));
    assert!(err("planner.kind=0:1").contains("not a number"));
    assert!(err("planner.sigma1=0.01").contains("LO:HI"));
    assert!(err("planner.sigma1=a:1").contains("not a finite number"));
    // A bound the config refuses is named with the config's own message.
    let e = err("planner.p_explore=0.1:3");
    assert!(
        e.contains("planner.p_explore") && e.contains("bound 3"),
        "{e}"
    );
    // Integer keys are rounded.
    let k = Param::parse("planner.knots=2:6", &base).unwrap();
    assert!(k.integer);
    assert_eq!(k.value(0.6), 4.0);
}

#[test]
fn every_success_scores_below_every_failure_and_faster_is_better() {
    use singulate::sim::episode::{EpisodeResult, Outcome};
    let slow = success_at(29.0);
    let mut fast = slow.clone();
    fast.reached_at_s = Some(4.0);
    let mut near = slow.clone();
    (near.success, near.outcome, near.reached_at_s) = (false, Outcome::Timeout, None);
    near.min_goal_dist_m = 0.051;
    let mut far = near.clone();
    far.min_goal_dist_m = 0.2;
    let mut fell = near.clone();
    fell.outcome = Outcome::FocusFell;
    let s = |e: &EpisodeResult| tune::episode_score(e, 30.0);
    assert!(s(&fast) < s(&slow) && s(&slow) < s(&near) && s(&near) < s(&far) && s(&far) < s(&fell));
    let sc = tune::score(&[fast.clone(), near.clone()], 30.0);
    assert_eq!((sc.s, sc.ar, sc.episodes), (50.0, Some(4.0), 2));
}

#[test]
fn the_cli_tunes_on_real_episodes_and_writes_a_loadable_best() {
    let dir = tmp("cli");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "tune",
            "--param",
            "planner.sigma1=0.02:0.04",
            "--param",
            "cost.weights.bring=1:10:log",
            "--trials",
            "4",
            "--popsize",
            "2",
            "--episodes",
            "1",
            "--scenarios",
            "0",
            "--jobs",
            "2",
            "--set",
            "episode.duration_s=0.4",
            "-q",
            "--out",
        ];
        args.push(dir.to_str().unwrap());
        args.extend_from_slice(extra);
        std::process::Command::new(env!("CARGO_BIN_EXE_singulate"))
            .args(&args)
            .output()
            .unwrap()
    };
    let out = run(&[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let best: tune::Trial = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(best.score.episodes, 1);
    let text = std::fs::read_to_string(dir.join("trials.jsonl")).unwrap();
    assert_eq!(
        text.lines().count(),
        1 + 4,
        "a header and four trials:\n{text}"
    );
    let cfg = Config::load(Some(&dir.join("best.toml")), &[]).unwrap();
    assert_eq!(cfg.planner.sigma1, best.params["planner.sigma1"]);
    assert_eq!(
        cfg.episode.duration_s, 0.4,
        "the base config's --set is kept"
    );
    // Run again: nothing left to evaluate, the same best.
    let again = run(&[]);
    assert!(again.status.success());
    assert_eq!(again.stdout, out.stdout);
    // The same directory with another space is refused, naming why (exit 1).
    let mut other = std::process::Command::new(env!("CARGO_BIN_EXE_singulate"));
    other
        .args([
            "tune",
            "--param",
            "planner.sigma1=0.02:0.05",
            "--trials",
            "2",
            "--out",
        ])
        .arg(&dir);
    let o = other.output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("another tuning run"));
    // A bad parameter is a usage error (exit 2) naming the key.
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_singulate"))
        .args(["tune", "--param", "planner.nope=0:1", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("planner.nope"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn more_successes_always_rank_first() {
    use singulate::cell::referee::Outcome;
    let fast = success_at(1.0);
    let mut slow = fast.clone();
    slow.reached_at_s = Some(29.0);
    let mut fail = fast.clone();
    (fail.success, fail.outcome, fail.reached_at_s) = (false, Outcome::FocusFell, None);
    fail.min_goal_dist_m = 0.25;
    let three_fast = tune::score(&[fast.clone(), fast.clone(), fast.clone(), fail], 30.0);
    let four_slow = tune::score(&[slow.clone(), slow.clone(), slow.clone(), slow], 30.0);
    assert!(
        four_slow.objective < three_fast.objective,
        "{four_slow:?} vs {three_fast:?}"
    );
}

#[test]
fn a_point_the_config_refuses_is_scored_infeasible_and_the_run_goes_on() {
    let base = Config::default();
    let dir = tmp("infeasible");
    let space: Vec<Param> = ["planner.sigma1=0.01:0.08", "planner.sigma2=0.05:0.2"]
        .iter()
        .map(|s| Param::parse(s, &base).unwrap())
        .collect();
    let s = TuneSpec {
        header: tune::header(
            space,
            3,
            8,
            0.5,
            &base,
            "sigma gap (optimum on the feasible edge)".into(),
        ),
        generations: 10,
        shard: (0, 1),
        dir: dir.clone(),
        wait: true,
        // A shard that never comes fails the test as incomplete instead of hanging it.
        wait_limit: Some(std::time::Duration::from_secs(300)),
        max_new: None,
    };
    let gap = |c: &Config| {
        Ok(Score {
            objective: c.planner.sigma2 - c.planner.sigma1,
            episodes: 1,
            ..Score::default()
        })
    };
    let best = done(tune::run(&s, &base, gap, |_, _| {}).unwrap());
    let log = tune::read_trials(&dir, &s.header).unwrap();
    let refused: Vec<_> = log.values().filter(|t| t.score.error.is_some()).collect();
    assert!(!refused.is_empty(), "some draws have sigma2 < sigma1");
    for t in &refused {
        assert_eq!(t.score.objective, tune::INFEASIBLE);
        assert!(
            t.score.error.as_ref().unwrap().contains("planner.sigma2"),
            "{:?}",
            t.score.error
        );
        assert!(t.params["planner.sigma2"] < t.params["planner.sigma1"]);
    }
    assert!(
        best.score.error.is_none() && best.score.objective < 0.01,
        "{best:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A successful episode's row that reached the goal at `reached_s` (from 0.25 m away).
fn success_at(reached_s: f64) -> singulate::sim::episode::EpisodeResult {
    let line = r#"{"scenario":0,"seed":1,"success":true,"outcome":"success","reached_at_s":1.0,
        "held_s":1.0,"duration_s":30.0,"replans":1,"replan_hz":1.0,"max_lift_m":0.2,
        "planner":"mppi","rollouts":39,"eta":[5,10],"elite_frac":0.1,"timing":"modeled",
        "min_goal_dist_m":0.01,"start_goal_dist_m":0.25,"config_hash":"x","wall_s":1.0}"#;
    let mut e: singulate::sim::episode::EpisodeResult = serde_json::from_str(line).unwrap();
    e.reached_at_s = Some(reached_s);
    e
}
