//! Zenoh's TLS transport with mutual TLS on loopback, certificates made at test time by
//! `scripts/make-test-ca.sh`: a client with a valid certificate works; one without a
//! certificate, or with one from another CA, is refused; the ACL applies per certificate
//! identity (a `viewer` cannot send commands, an `operator` can).

use crate::common;
use crate::common::OutputWithin;

use crate::common::{rt, wait_state, Daemon};
use prost::Message;
use singulate::service::proto;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A fresh CA and certificates in a directory of this process and `test` (the tests of this
/// file run in parallel and each removes its own).
fn certs(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("singulate-tls-{}-{test}", std::process::id()));
    // openssl's key generation beside a daemon test would take its cores: one at a time.
    let _machine = crate::common::exclusive();
    let out = std::process::Command::new("scripts/make-test-ca.sh")
        .arg(&dir)
        .output_within();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    dir
}

/// The daemon's Zenoh config: TLS listener with mTLS, the viewer read-only.
fn daemon_config(dir: &Path, port: u16) -> PathBuf {
    let c = |f: &str| dir.join(f).display().to_string();
    let text = std::fs::read_to_string("config/zenoh-tls.json5")
        .unwrap()
        .replace("certs/", &format!("{}/", dir.display()))
        .replace("tls/localhost:7447", &format!("tls/localhost:{port}"));
    assert!(text.contains(&c("ca.pem")));
    let p = dir.join("daemon.json5");
    std::fs::write(&p, text).unwrap();
    p
}

/// A client-mode session over TLS trusting `ca`, presenting `who` (None: no certificate).
async fn open(dir: &Path, port: u16, ca: &str, who: Option<&str>) -> zenoh::Result<zenoh::Session> {
    let mut c = zenoh::Config::default();
    let q = |p: PathBuf| format!("\"{}\"", p.display());
    c.insert_json5("mode", "\"client\"").unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"tls/localhost:{port}\"]"))
        .unwrap();
    c.insert_json5("transport/link/tls/root_ca_certificate", &q(dir.join(ca)))
        .unwrap();
    if let Some(w) = who {
        let key = q(dir.join(format!("{w}.key")));
        let cert = q(dir.join(format!("{w}.pem")));
        c.insert_json5("transport/link/tls/enable_mtls", "true")
            .unwrap();
        c.insert_json5("transport/link/tls/connect_private_key", &key)
            .unwrap();
        c.insert_json5("transport/link/tls/connect_certificate", &cert)
            .unwrap();
    }
    zenoh::open(c).await
}

/// Whether `s` gets a `status` reply within 3 s.
async fn answered(s: &zenoh::Session, d: &Daemon) -> bool {
    let r = s
        .get(d.key("status"))
        .timeout(Duration::from_secs(3))
        .await
        .unwrap();
    r.recv_async().await.is_ok_and(|r| r.result().is_ok())
}

#[test]
fn mutual_tls_accepts_certified_clients_refuses_others_and_keeps_the_acl() {
    let dir = certs("rust");
    let port = 17491;
    let cfg = daemon_config(&dir, port);
    let endpoint = format!("tls/localhost:{port}");
    let set = format!("zenoh.config=\"{}\"", cfg.display());
    let d = Daemon::start_on(port, &endpoint, &["--set", &set]);
    rt().block_on(async {
        // The operator connects (retrying while the daemon starts) and is answered.
        let t0 = Instant::now();
        let operator = loop {
            if let Ok(s) = open(&dir, port, "ca.pem", Some("operator")).await {
                if answered(&s, &d).await {
                    break s;
                }
            }
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "operator never answered"
            );
            tokio::time::sleep(Duration::from_millis(200)).await;
        };
        // No client certificate, or a certificate from another CA: refused at the link. A
        // missing file fails the same way in zenoh, so the files are checked first; a wrong
        // config key panics in `open`. What differs from the operator's accepted session
        // is the certificate alone.
        for f in ["ca.pem", "rogue-ca.pem", "rogue.pem", "rogue.key"] {
            assert!(dir.join(f).is_file(), "{f} was not made");
        }
        let refused = |r: zenoh::Result<zenoh::Session>, what: &str| match r {
            Ok(_) => panic!("{what} accepted"),
            Err(e) => assert!(e.to_string().contains("Unable to connect"), "{what}: {e}"),
        };
        refused(open(&dir, port, "ca.pem", None).await, "no certificate");
        refused(
            open(&dir, port, "rogue-ca.pem", Some("rogue")).await,
            "a client of another CA",
        );
        // The ACL per identity: the viewer reads but cannot move the goal.
        let viewer = open(&dir, port, "ca.pem", Some("viewer")).await.unwrap();
        let vstates = viewer.declare_subscriber(d.key("state")).await.unwrap();
        wait_state(&vstates, Duration::from_secs(10), |_| true).await;
        let goal = |id, pos: Vec<f64>| {
            proto::Goal {
                header: None,
                id,
                pos,
                at_episode_s: None,
            }
            .encode_to_vec()
        };
        let refused = ("cmd/goal", goal(91, vec![0.0, 0.3, 1.0]));
        common::assert_put_refused(
            &viewer,
            &vstates,
            &d,
            refused,
            "the viewer moved the goal",
            |st| st.last_cmd_id == 91,
        )
        .await;
        let ostates = operator.declare_subscriber(d.key("state")).await.unwrap();
        operator
            .put(d.key("cmd/goal"), goal(92, vec![0.0, 0.25, 0.95]))
            .await
            .unwrap();
        let st = wait_state(&ostates, Duration::from_secs(5), |st| st.last_cmd_id == 92).await;
        assert_eq!(st.goal, vec![0.0, 0.25, 0.95]);
        viewer.close().await.unwrap();
        operator.close().await.unwrap();
    });
    drop(d);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The same with the eclipse-zenoh Python client against a JSON daemon: a certified client
/// is answered and its goal applied; no certificate, or one of another CA, is refused at the
/// handshake; the viewer's certificate reads but its goal is dropped by the ACL.
#[test]
fn the_python_client_over_mutual_tls() {
    let dir = certs("python");
    let port = 17492;
    let cfg = daemon_config(&dir, port);
    let endpoint = format!("tls/localhost:{port}");
    let set = format!("zenoh.config=\"{}\"", cfg.display());
    let d = Daemon::start_on(
        port,
        &endpoint,
        &["--set", &set, "--set", "zenoh.encoding=\"json\""],
    );
    let f = |n: &str| dir.join(n).display().to_string();
    let (ca, rogue_ca) = (f("ca.pem"), f("rogue-ca.pem"));
    let probe = |ca: &str, who: Option<&str>, goal: u64| {
        let mut a = vec![
            "tls".to_string(),
            "--connect".into(),
            endpoint.clone(),
            "--prefix".into(),
            d.prefix.clone(),
            "--ca".into(),
            ca.to_string(),
            "--goal-id".into(),
            goal.to_string(),
        ];
        if let Some(w) = who {
            a.extend(["--cert".into(), f(&format!("{w}.pem"))]);
            a.extend(["--key".into(), f(&format!("{w}.key"))]);
        }
        common::python_probe(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    // The operator, retried while the daemon starts.
    let t0 = Instant::now();
    let op = loop {
        let v = probe(&ca, Some("operator"), 93);
        if v["answered"] == true || t0.elapsed() > Duration::from_secs(30) {
            break v;
        }
        std::thread::sleep(Duration::from_millis(300));
    };
    assert_eq!(op["answered"], true, "{op}");
    assert_eq!(op["goal_applied"], true, "{op}");
    // Refused at the link, and for that reason: the files exist, and the error is zenoh's
    // connect failure (a missing file or a bad config key fails differently).
    for n in ["ca.pem", "rogue-ca.pem", "rogue.pem", "rogue.key"] {
        assert!(dir.join(n).is_file(), "{n} missing");
    }
    let refused_link = |v: &serde_json::Value| {
        v["connected"] == false
            && v["error"]
                .as_str()
                .is_some_and(|e| e.contains("Unable to connect"))
    };
    let none = probe(&ca, None, 0);
    assert!(
        refused_link(&none),
        "no certificate accepted, or refused otherwise: {none}"
    );
    let rogue = probe(&rogue_ca, Some("rogue"), 0);
    assert!(
        refused_link(&rogue),
        "another CA accepted, or refused otherwise: {rogue}"
    );
    let viewer = probe(&ca, Some("viewer"), 94);
    assert_eq!(viewer["answered"], true, "{viewer}");
    assert_eq!(
        viewer["goal_applied"], false,
        "the viewer moved the goal: {viewer}"
    );
    drop(d);
    let _ = std::fs::remove_dir_all(&dir);
}
