//! Closed loop in `modeled` timing: real progress on the task, and bit-reproducibility.

use singulate::cell;
use singulate::config::{Config, TimingMode};
use singulate::eval::lockstep::Agent;

fn short(duration_s: f64) -> Config {
    Config::load(
        None,
        &[
            format!("episode.duration_s={duration_s}"),
            "planner.workers=2".into(),
        ],
    )
    .unwrap()
}

#[test]
fn closed_loop_drags_and_lifts_the_focus_box_without_knocking_anything_over() {
    // Scenario 2, seed 2001 (the bench's first episode of scenario 2), 14 s of 30.
    let cfg = short(14.0);
    let scenario = 2;
    let mut agent = Agent::new(&cfg, scenario).unwrap();
    agent.reset(scenario, 2001).unwrap();
    let start = agent
        .cost()
        .expect("the singulation task")
        .terms(&agent.core.data);
    let b0 = cell::box_pos(&agent.core.data, &agent.core.scene.index, scenario);
    let r = agent.run_episode(TimingMode::Modeled, |_, _| {});
    let end = agent
        .cost()
        .expect("the singulation task")
        .terms(&agent.core.data);
    let b1 = cell::box_pos(&agent.core.data, &agent.core.scene.index, scenario);
    use singulate::cell::referee::Outcome;
    assert!(
        r.outcome != Outcome::OtherFell && r.outcome != Outcome::FocusFell,
        "{r:?}"
    );
    assert!(r.replans > 50, "replanned {} times", r.replans);
    // Both pads reach the focus box (from 12 / 18 cm to within 5 cm).
    assert!(
        start.get("reach_left") > 0.1 && start.get("reach_right") > 0.15,
        "start distances {:.3} / {:.3} m",
        start.get("reach_left"),
        start.get("reach_right")
    );
    assert!(
        end.get("reach_left") < 0.05,
        "left pad {:.3} m from the box",
        end.get("reach_left")
    );
    assert!(
        end.get("reach_right") < 0.05,
        "right pad {:.3} m from the box",
        end.get("reach_right")
    );
    // The box is dragged outward over the pallet edge and lifted.
    let out = (b1.y - b0.y) * agent.cost().expect("the singulation task").out_sign;
    assert!(out > 0.03, "dragged {out:.3} m outward");
    // Singulated: lifted more than its own height (14 cm), its bottom clear of the layer top.
    assert!(r.max_lift_m > 0.14, "lifted {:.3} m", r.max_lift_m);
    // The obstacles stay put.
    for k in [0, 1, 3] {
        let d = (cell::box_pos(&agent.core.data, &agent.core.scene.index, k)
            - nalgebra::Vector3::from(singulate::cell::scene::box_rest_pos(&cfg.scene, k)))
        .norm();
        assert!(d < 0.02, "obstacle box {k} moved {d:.3} m");
    }
}

#[test]
fn modeled_episodes_are_bit_reproducible_for_a_seed() {
    let cfg = short(1.5);
    let run = |seed: u64| {
        let mut a = Agent::new(&cfg, 0).unwrap();
        a.reset(0, seed).unwrap();
        let r = a.run_episode(TimingMode::Modeled, |_, _| {});
        (
            a.core.data.qpos().to_vec(),
            a.active.values.clone(),
            r.replans,
        )
    };
    let (q1, p1, n1) = run(5);
    let (q2, p2, n2) = run(5);
    assert_eq!(n1, n2);
    assert_eq!(q1, q2, "same seed → same final state, bit for bit");
    assert_eq!(p1, p2, "same seed → same plan");
    let (q3, _, _) = run(6);
    assert_ne!(q1, q3, "another seed explores differently");
}

#[test]
fn episode_runs_through_the_cli_and_prints_json() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_singulate"))
        .args([
            "episode",
            "--scenario",
            "1",
            "--set",
            "episode.duration_s=0.5",
            "-q",
        ])
        .output()
        .unwrap();
    assert_ok(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["scenario"], 1);
    assert_eq!(v["outcome"], "timeout");
    assert!(v["replans"].as_u64().unwrap() >= 3);
    // Bad input: exit code 2 with the key named.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_singulate"))
        .args(["episode", "--set", "planner.rollouts=0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("planner.rollouts"));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_singulate"))
        .args(["episode", "--scenario", "9"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn bench_cli_writes_episodes_and_summary_and_no_partial_file_is_left() {
    let dir = std::env::temp_dir().join(format!("singulate-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out_path = dir.join("b.jsonl");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_singulate"))
        .args([
            "bench",
            "--scenarios",
            "0,2",
            "--episodes",
            "1",
            "--jobs",
            "2",
        ])
        .args(["--set", "episode.duration_s=0.3", "--out"])
        .arg(&out_path)
        .output()
        .unwrap();
    assert_ok(&out);
    let text = std::fs::read_to_string(&out_path).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3, "two episodes and one summary: {text}");
    assert_eq!(lines[2]["summary"], true);
    assert_eq!(lines[2]["episodes"], 2);
    assert!(
        !dir.join("b.jsonl.partial").exists(),
        "the partial file is removed once the results are written"
    );
    // An unwritable --out fails before any episode runs, naming the path.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_singulate"))
        .args([
            "bench",
            "--scenarios",
            "0",
            "--out",
            "/nonexistent-dir/b.jsonl",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent-dir/b.jsonl"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The command exited 0; its stderr otherwise.
fn assert_ok(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
