//! The whole-arm catch script (`examples/python/catch.py`) against a real daemon: one short
//! release. It checks that the box is put above the arms, held, released, and judged.

use crate::common::Daemon;

#[test]
fn one_short_catch_runs_against_the_daemon() {
    // The plain daemon (protobuf, its default): the script decodes it with singulate_client.
    let d = Daemon::start(17496, &["--set", "episode.duration_s=12"]);
    let mut cmd = std::process::Command::new("python3");
    cmd.args([
        "examples/python/catch.py",
        "--connect",
        &d.endpoint,
        "--prefix",
        &d.prefix,
    ])
    .args([
        "--releases",
        "1",
        "--hold-s",
        "1.5",
        "--window",
        "3",
        "--timeout",
        "30",
    ])
    .args(["--allow-arm-contact", "true"]);
    let out = crate::common::output_within(&mut cmd, crate::common::SCRIPT_DEADLINE);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "catch.py failed:\n{stdout}\n{stderr}");
    assert!(
        stderr.contains("\"ok\": true"),
        "the live parameter was accepted: {stderr}"
    );
    let lines: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}")))
        .collect();
    assert_eq!(lines.len(), 2, "one release and the summary:\n{stdout}");
    let (r, sum) = (&lines[0], &lines[1]);
    assert_eq!(sum["releases"], 1);
    // Measured, not commanded: the box stood above the arms when it was let go...
    let held_z = r["held_z"].as_f64().unwrap();
    assert!(held_z > 0.95, "released above the arms: {r}");
    // ... and came down after it (onto the arms, or further): the release happened. The
    // script releases at least 0.12 m above the goal, and a released box came down 0.20 m and
    // more in the runs measured; one held by a pose reset every state dips about 0.01 m
    // between resets, so half the lowest release height tells the two apart. A run whose
    // episode ended before the script saw a state after the release says so.
    match r["lowest_z"].as_f64() {
        Some(lowest_z) => assert!(lowest_z < held_z - 0.06, "came down: {r}"),
        None => assert_eq!(r["episode_ended"], true, "no state after the release: {r}"),
    }
    // A fall is the daemon's own verdict (its episode message).
    if r["fell"] == true {
        assert!(
            matches!(
                r["daemon_outcome"].as_str(),
                Some("focus_fell" | "other_fell")
            ),
            "{r}"
        );
    } else {
        assert!(r["watched_s"].as_f64().unwrap() > 0.5, "{r}");
    }
}
