//! Shared helpers of the daemon tests: start `singulate run` on its own port, open a
//! loopback Zenoh session, wait on state conditions with deadlines.
#![allow(dead_code)]

use prost::Message;
use singulate::service::proto;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub type Sub =
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// The daemons need the machine's cores (a 500 Hz plant and a rollout pool each): one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Holds the machine for a test that runs `singulate` itself (a daemon or an episode) without
/// [`Daemon`], so that it does not run beside another daemon test in this binary.
pub fn exclusive() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

pub struct Daemon {
    _serial: std::sync::MutexGuard<'static, ()>,
    pub child: Child,
    pub endpoint: String,
    pub prefix: String,
}

impl Daemon {
    pub fn start(port: u16, extra: &[&str]) -> Daemon {
        Daemon::start_on(port, &format!("tcp/127.0.0.1:{port}"), extra)
    }

    /// A daemon listening on `endpoint` (e.g. `tls/localhost:PORT`), prefix by `port`.
    pub fn start_on(port: u16, endpoint: &str, extra: &[&str]) -> Daemon {
        let serial = exclusive();
        // A stale daemon on this port would answer under the same prefix: refuse to start
        // rather than test it.
        if let Err(e) = std::net::TcpListener::bind(("127.0.0.1", port)) {
            panic!("port {port} is taken ({e}): a daemon left from another run?");
        }
        let endpoint = endpoint.to_string();
        let prefix = format!("singulate/test{port}");
        let mut args = vec![
            "run".to_string(),
            "--listen".into(),
            endpoint.clone(),
            "--set".into(),
            format!("zenoh.prefix=\"{prefix}\""),
            "--set".into(),
            "zenoh.config=\"/nonexistent\"".into(),
            "-q".into(),
        ];
        if !extra.contains(&"--duration-s") {
            args.extend(["--duration-s".into(), "120".into()]);
        }
        args.extend(extra.iter().map(|s| s.to_string()));
        let child = Command::new(env!("CARGO_BIN_EXE_singulate"))
            .args(&args)
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        Daemon {
            _serial: serial,
            child,
            endpoint,
            prefix,
        }
    }
    /// Whether the daemon's process is still running (not exited, not a zombie).
    pub fn running(&self) -> bool {
        let stat = std::fs::read_to_string(format!("/proc/{}/stat", self.child.id()));
        // The state is the field after the parenthesised command name.
        stat.ok()
            .and_then(|s| {
                s.rsplit_once(')')
                    .map(|(_, rest)| rest.trim_start().to_string())
            })
            .is_some_and(|rest| !rest.starts_with('Z') && !rest.starts_with('X'))
    }

    pub fn key(&self, k: &str) -> String {
        format!("{}/{k}", self.prefix)
    }
}

impl Daemon {
    /// Stops the daemon as Ctrl-C does (SIGINT: threads joined, recording closed) and
    /// waits for it; its exit status.
    pub fn interrupt(mut self) -> std::process::ExitStatus {
        let pid = self.child.id().to_string();
        Command::new("kill").args(["-INT", &pid]).status().unwrap();
        let t0 = Instant::now();
        loop {
            if let Some(st) = self.child.try_wait().unwrap() {
                return st;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(20),
                "daemon did not stop on SIGINT"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub async fn session(d: &Daemon) -> zenoh::Session {
    session_as(d, None).await
}

/// A session authenticated with Zenoh's user/password (`Some((user, password))`).
pub async fn session_as(d: &Daemon, user: Option<(&str, &str)>) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    if let Some((u, p)) = user {
        c.insert_json5("transport/auth/usrpwd/user", &format!("\"{u}\""))
            .unwrap();
        c.insert_json5("transport/auth/usrpwd/password", &format!("\"{p}\""))
            .unwrap();
    }
    c.insert_json5("mode", "\"peer\"").unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    c.insert_json5("listen/endpoints", "[]").unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"{}\"]", d.endpoint))
        .unwrap();
    let s = zenoh::open(c).await.unwrap();
    // Wait for the daemon's liveliness token.
    let t0 = Instant::now();
    loop {
        let r = s
            .liveliness()
            .get(d.key("alive"))
            .timeout(Duration::from_millis(300))
            .await
            .unwrap();
        if r.recv_async().await.is_ok() {
            break;
        }
        assert!(d.running(), "the daemon exited before it was alive");
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "daemon not alive within 30 s"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    s
}

pub fn rt() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

pub async fn next_state(
    sub: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    deadline: Instant,
) -> proto::State {
    let left = deadline.saturating_duration_since(Instant::now());
    let s = tokio::time::timeout(left, sub.recv_async())
        .await
        .expect("state before the deadline")
        .unwrap();
    proto::State::decode(&*s.payload().to_bytes()).unwrap()
}

pub async fn wait_state(
    sub: &Sub,
    within: Duration,
    mut pred: impl FnMut(&proto::State) -> bool,
) -> proto::State {
    let deadline = Instant::now() + within;
    loop {
        let st = next_state(sub, deadline).await;
        if pred(&st) {
            return st;
        }
    }
}

/// Queries `key` (optionally with a protobuf payload) and decodes the first reply as `T`.
pub async fn query<T: Message + Default>(
    s: &zenoh::Session,
    key: &str,
    payload: Option<Vec<u8>>,
) -> T {
    let mut g = s.get(key).timeout(Duration::from_secs(5));
    if let Some(p) = payload {
        g = g.payload(p);
    }
    let r = g.await.unwrap();
    let reply = r.recv_async().await.unwrap();
    T::decode(&*reply.result().unwrap().payload().to_bytes()).unwrap()
}

/// `s` puts `payload` on the daemon's `key` and the ACL must drop it. A status query on the
/// same link follows it (once answered, the put has reached the daemon if it got in); over
/// the next 500 plant ticks no state may show it (`shows`, failing with `what`), and the
/// daemon's count of commands received must not move (which involves no timing).
pub async fn assert_put_refused(
    s: &zenoh::Session,
    states: &Sub,
    d: &Daemon,
    (key, payload): (&str, Vec<u8>),
    what: &str,
    shows: impl Fn(&proto::State) -> bool,
) {
    let before: proto::Status = query(s, &d.key("status"), None).await;
    s.put(d.key(key), payload).await.unwrap();
    let _: proto::Status = query(s, &d.key("status"), None).await;
    let first = next_state(states, Instant::now() + Duration::from_secs(10)).await;
    wait_state(states, Duration::from_secs(20), |st| {
        assert!(
            !shows(st),
            "{what}: last_cmd_id {}, goal {:?}",
            st.last_cmd_id,
            st.goal
        );
        st.tick > first.tick + 500
    })
    .await;
    let after: proto::Status = query(s, &d.key("status"), None).await;
    assert_eq!(
        after.commands, before.commands,
        "{what}: the daemon received it"
    );
}

/// The reason of the next error on `errors` that contains `needle`, within `within`; the
/// payload read as JSON or protobuf by its encoding. Panics if none comes.
pub async fn wait_error(errors: &Sub, within: Duration, needle: &str) -> String {
    next_error(errors, within, needle)
        .await
        .unwrap_or_else(|| panic!("no error containing `{needle}`"))
}

/// The first error report containing `needle` within `within`, or `None`.
pub async fn next_error(errors: &Sub, within: Duration, needle: &str) -> Option<String> {
    let deadline = Instant::now() + within;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let e = tokio::time::timeout(left, errors.recv_async())
            .await
            .ok()?
            .unwrap();
        let json = *e.encoding() == zenoh::bytes::Encoding::APPLICATION_JSON;
        let m: proto::Error =
            singulate::service::codec::decode(&e.payload().to_bytes(), json).unwrap();
        eprintln!("errors: {}: {}", m.key, m.reason);
        if m.reason.contains(needle) {
            return Some(m.reason);
        }
    }
}

/// Runs `tests/python/probe.py` with the eclipse-zenoh Python client: its JSON answer, or a
/// panic with its stderr (python3 with eclipse-zenoh is required, as `scripts/setup-debian.sh`
/// installs it).
pub fn python_probe(args: &[&str]) -> serde_json::Value {
    python_json("tests/python/probe.py", args)
}

/// How long a script or a `singulate` command a test runs may take before it is killed and
/// the test fails (its own timeouts are shorter; this bounds a hang).
pub const SCRIPT_DEADLINE: Duration = Duration::from_secs(180);

/// `cmd`'s output, like [`Command::output`], but killed and failed after `within`.
pub fn output_within(cmd: &mut Command, within: Duration) -> std::process::Output {
    use std::io::Read;
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| {
            panic!("{cmd:?}: {e} (scripts/setup-debian.sh installs what it needs)")
        });
    // Each pipe read to its end on its own thread; the result comes over a channel, so that a
    // grandchild still holding a pipe after the kill cannot hold the test past the deadline.
    let drain = |mut r: Box<dyn Read + Send>| {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut v = Vec::new();
            let _ = r.read_to_end(&mut v);
            let _ = tx.send(v);
        });
        move |within: Duration| rx.recv_timeout(within).unwrap_or_default()
    };
    let out = drain(Box::new(child.stdout.take().unwrap()));
    let err = drain(Box::new(child.stderr.take().unwrap()));
    let deadline = Instant::now() + within;
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() >= deadline {
            let _ = child.kill();
            let _ = child.wait();
            let (o, e) = (out(Duration::from_secs(5)), err(Duration::from_secs(5)));
            panic!(
                "{cmd:?} still running after {within:?}: killed\n{}\n{}",
                String::from_utf8_lossy(&o),
                String::from_utf8_lossy(&e)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    std::process::Output {
        status,
        stdout: out(within),
        stderr: err(within),
    }
}

/// [`output_within`] as a method, with [`SCRIPT_DEADLINE`].
pub trait OutputWithin {
    fn output_within(&mut self) -> std::process::Output;
}

impl OutputWithin for Command {
    fn output_within(&mut self) -> std::process::Output {
        output_within(self, SCRIPT_DEADLINE)
    }
}

/// Runs a script of `tests/python/` and parses the one JSON object it prints.
pub fn python_json(script: &str, args: &[&str]) -> serde_json::Value {
    let out = output_within(
        Command::new("python3").arg(script).args(args),
        SCRIPT_DEADLINE,
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{script} {args:?} failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("{script} output {stdout}: {e}"))
}

/// The daemon goes on (after a fault, bad input, ...): its own counters advance over the next 30 states
/// (each one's publication number and plant tick above the last), within a generous
/// deadline. No wall-clock rate: the publisher skips intervals a loaded machine misses.
pub async fn still_publishing(states: &Sub) {
    let deadline = Instant::now() + Duration::from_secs(20);
    let first = next_state(states, deadline).await;
    let (mut seq, mut tick) = (first.header.unwrap_or_default().seq, first.tick);
    for _ in 0..30 {
        let st = next_state(states, deadline).await;
        let s = st.header.unwrap_or_default().seq;
        assert!(
            s > seq && st.tick > tick,
            "seq {seq} → {s}, tick {tick} → {}",
            st.tick
        );
        (seq, tick) = (s, st.tick);
    }
}

/// Over the next `n` states: every publication number above the last, and the median
/// step of the plant's tick between two publications (the publisher's period in plant
/// ticks, on the daemon's own clocks; a late publication shows as one long step).
pub async fn median_tick_step(states: &Sub, n: usize) -> u64 {
    let deadline = Instant::now() + Duration::from_secs(30);
    let first = next_state(states, deadline).await;
    let (mut seq, mut tick) = (first.header.unwrap_or_default().seq, first.tick);
    let mut steps = Vec::with_capacity(n);
    for _ in 0..n {
        let st = next_state(states, deadline).await;
        let s = st.header.unwrap_or_default().seq;
        assert!(s > seq, "publication {seq} then {s}");
        steps.push(st.tick.saturating_sub(tick));
        (seq, tick) = (s, st.tick);
    }
    steps.sort_unstable();
    steps[n / 2]
}
