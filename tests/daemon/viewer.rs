//! The live view over the Foxglove WebSocket protocol, with a real WebSocket client
//! (`tests/python/ws_probe.py`): it connects, subscribes, receives scene updates and plot
//! topics, reads the parameters, sets one, and sees an out-of-range one refused with its
//! reason. A viewer port already in use is reported and the daemon runs on without it.

use crate::common;
use crate::common::OutputWithin;

use crate::common::{rt, session, Daemon};

/// The strings of a JSON list (whole names: \"eta\" is not found in \"beta\").
fn names(v: &serde_json::Value) -> Vec<&str> {
    let list = v
        .as_array()
        .unwrap_or_else(|| panic!("a list of names: {v}"));
    list.iter().filter_map(|x| x.as_str()).collect()
}

#[test]
fn a_foxglove_client_sees_the_scene_plots_and_parameters() {
    let port = 17485;
    let addr = format!("127.0.0.1:{}", port + 1);
    let d = Daemon::start(port, &["--viewer", &addr]);
    rt().block_on(async {
        session(&d).await.close().await.unwrap(); // waits until alive
    });
    let v = common::python_json("tests/python/ws_probe.py", &[&format!("ws://{addr}")]);
    assert!(names(&v["capabilities"]).contains(&"parameters"), "{v}");
    let entities = names(&v["scene"]["entities"]);
    for e in ["cell", "goal", "plan"] {
        assert!(entities.contains(&e), "{e}: {v}");
    }
    // The pallet and the four boxes (cubes), the arm links (cylinders).
    assert!(v["scene"]["cubes"].as_u64().unwrap() >= 5, "{v}");
    assert!(v["scene"]["cylinders"].as_u64().unwrap() >= 4, "{v}");
    for k in ["eta", "lambda", "best_cost", "compute_s", "stage", "terms"] {
        assert!(names(&v["plot_keys"]).contains(&k), "{k}: {v}");
    }
    for t in ["reach_left", "bring", "careful", "pallet"] {
        assert!(names(&v["terms"]).contains(&t), "term {t}: {v}");
    }
    for k in ["replan_hz", "plan_age_s", "tick_lateness_p99_s"] {
        assert!(names(&v["plant_keys"]).contains(&k), "{k}: {v}");
    }
    assert!(v["parameters"].as_u64().unwrap() > 20, "{v}");
    assert_eq!(v["set_ok"]["cost.terminal_scale"], 2.5, "{v}");
    let refused = v["refused"]["message"].as_str().unwrap();
    assert!(refused.contains("planner.rollouts"), "{refused}");
    assert_eq!(v["refused"]["level"], 2, "an error status: {v}");
    assert_eq!(
        v["after_refusal"]["planner.rollouts"], v["rollouts_before"],
        "the refused value was not applied: {v}"
    );
}

#[test]
fn a_viewer_port_in_use_is_reported_and_the_daemon_runs_on() {
    let _machine = crate::common::exclusive();
    let taken = std::net::TcpListener::bind("127.0.0.1:17488").unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_singulate"))
        .args(["run", "--duration-s", "3", "--viewer", "127.0.0.1:17488"])
        .args([
            "--listen",
            "tcp/127.0.0.1:17487",
            "--set",
            "zenoh.config=\"/nonexistent\"",
        ])
        .output_within();
    drop(taken);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "the daemon ran on to its deadline: {err}"
    );
    assert!(
        err.contains("127.0.0.1:17488") && err.contains("running without the live view"),
        "{err}"
    );
    assert!(err.contains("--duration-s reached"), "{err}");
}
