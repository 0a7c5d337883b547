//! `singulate client ...`: a Zenoh peer that talks to the daemon (connects to
//! `tcp/127.0.0.1:7447` unless `--connect` says otherwise).

use super::{codec, Keys};
use crate::config::Config;
use crate::service::proto;
use anyhow::{anyhow, bail};
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;

/// Connection settings of a client.
pub struct Conn {
    keys: Keys,
    connect: Vec<String>,
    listen: Vec<String>,
    /// `zenoh.client_config`: a Zenoh config file to start from ("" = a loopback peer).
    file: String,
    /// The plant's tick period (`plant.rate_hz`), for `latency`'s send phases.
    tick: Duration,
}

impl Conn {
    /// From the config prefix and endpoints (default: connect to the loopback daemon).
    pub fn new(cfg: &Config, listen: &[String], connect: &[String]) -> Conn {
        let file = cfg.zenoh.client_config.clone();
        Conn {
            keys: Keys::new(&cfg.zenoh.prefix),
            connect: if connect.is_empty() && file.is_empty() {
                vec!["tcp/127.0.0.1:7447".into()]
            } else {
                connect.to_vec()
            },
            listen: listen.to_vec(),
            file,
            tick: Duration::from_secs_f64(1.0 / cfg.plant.rate_hz),
        }
    }

    /// Runs `f`; a failure names the endpoint it tried, on one line.
    fn block<T>(
        &self,
        f: impl std::future::Future<Output = anyhow::Result<T>>,
    ) -> anyhow::Result<T> {
        tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()?
            .block_on(f)
            .map_err(|e| anyhow!("{e} (endpoint {})", self.endpoints()))
    }

    /// The endpoints tried, for messages.
    fn endpoints(&self) -> String {
        if self.connect.is_empty() {
            format!("from {}", self.file)
        } else {
            self.connect.join(", ")
        }
    }

    async fn open(&self) -> anyhow::Result<zenoh::Session> {
        let e = |e: zenoh::Error| anyhow!("zenoh config: {e}");
        let mut z = if self.file.is_empty() {
            let mut z = zenoh::Config::default();
            z.insert_json5("mode", "\"peer\"").map_err(e)?;
            z.insert_json5("scouting/multicast/enabled", "false")
                .map_err(e)?;
            z.insert_json5("listen/endpoints", &serde_json::to_string(&self.listen)?)
                .map_err(e)?;
            z
        } else {
            zenoh::Config::from_file(&self.file)
                .map_err(|e| anyhow!("zenoh.client_config {}: {e}", self.file))?
        };
        if !self.connect.is_empty() {
            z.insert_json5("connect/endpoints", &serde_json::to_string(&self.connect)?)
                .map_err(e)?;
        }
        let s = zenoh::open(z)
            .await
            .map_err(|e| anyhow!("cannot open a Zenoh session: {e}"))?;
        Ok(s)
    }
}

fn hdr() -> Option<proto::Header> {
    Some(proto::Header {
        schema_version: proto::SCHEMA_VERSION,
        seq: 0,
        stamp_unix_ns: crate::sim::unix_ns(),
        sim_time_s: 0.0,
    })
}

async fn put(s: &zenoh::Session, key: &str, bytes: Vec<u8>) -> anyhow::Result<()> {
    s.put(key, bytes)
        .encoding(Encoding::APPLICATION_PROTOBUF)
        .await
        .map_err(|e| anyhow!("put {key}: {e}"))
}

/// Waits until the daemon's liveliness token is visible (or fails after `timeout`).
async fn wait_alive(s: &zenoh::Session, keys: &Keys, timeout: Duration) -> anyhow::Result<()> {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        let r = s
            .liveliness()
            .get(&keys.alive)
            .timeout(Duration::from_millis(500))
            .await
            .map_err(|e| anyhow!("{e}"))?;
        if r.recv_async().await.is_ok() {
            return Ok(());
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    bail!(
        "no singulate daemon is alive on {} (is `singulate run` up?)",
        keys.alive
    )
}

/// Sends a goal, to apply at once or when the episode reaches `at_episode_s`.
pub fn goal(c: &Conn, g: [f64; 3], at_episode_s: Option<f64>) -> anyhow::Result<()> {
    c.block(async {
        let s = c.open().await?;
        wait_alive(&s, &c.keys, Duration::from_secs(5)).await?;
        let m = proto::Goal {
            header: hdr(),
            id: crate::sim::unix_ns(),
            pos: g.to_vec(),
            at_episode_s,
        };
        put(&s, &c.keys.goal, codec::encode(&m, false)).await?;
        println!("{{\"sent\":\"goal\",\"id\":{},\"pos\":{:?}}}", m.id, g);
        s.close().await.map_err(|e| anyhow!("{e}"))
    })
}

/// Sends a perturbation.
#[allow(clippy::too_many_arguments)]
pub fn perturb(
    c: &Conn,
    body: &str,
    force: Option<Vec<f64>>,
    torque: Option<Vec<f64>>,
    duration_s: f64,
    pos: Option<Vec<f64>>,
    quat: Option<Vec<f64>>,
    linvel: Option<Vec<f64>>,
) -> anyhow::Result<()> {
    if force.is_none() && torque.is_none() && pos.is_none() {
        bail!("perturb: give --force/--torque (a wrench) or --pos (a pose reset)");
    }
    c.block(async {
        let s = c.open().await?;
        wait_alive(&s, &c.keys, Duration::from_secs(5)).await?;
        let m = proto::Perturb {
            header: hdr(),
            id: crate::sim::unix_ns(),
            body: body.into(),
            force: force.unwrap_or_default(),
            torque: torque.unwrap_or_default(),
            duration_s,
            pos: pos.unwrap_or_default(),
            quat: quat.unwrap_or_default(),
            linvel: linvel.unwrap_or_default(),
            angvel: vec![],
        };
        put(&s, &c.keys.perturb, codec::encode(&m, false)).await?;
        println!("{{\"sent\":\"perturb\",\"id\":{}}}", m.id);
        s.close().await.map_err(|e| anyhow!("{e}"))
    })
}

/// Sends a reset.
pub fn reset(c: &Conn, scenario: Option<u32>) -> anyhow::Result<()> {
    c.block(async {
        let s = c.open().await?;
        wait_alive(&s, &c.keys, Duration::from_secs(5)).await?;
        let m = proto::Reset {
            header: hdr(),
            id: crate::sim::unix_ns(),
            scenario,
            seed: None,
        };
        put(&s, &c.keys.reset, codec::encode(&m, false)).await?;
        println!("{{\"sent\":\"reset\",\"id\":{}}}", m.id);
        s.close().await.map_err(|e| anyhow!("{e}"))
    })
}

async fn query<T: prost::Message + Default + serde::de::DeserializeOwned + proto::Fields>(
    s: &zenoh::Session,
    key: &str,
    payload: Option<Vec<u8>>,
) -> anyhow::Result<T> {
    let mut g = s.get(key).timeout(Duration::from_secs(5));
    if let Some(p) = payload {
        g = g.payload(p).encoding(Encoding::APPLICATION_PROTOBUF);
    }
    let r = g.await.map_err(|e| anyhow!("query {key}: {e}"))?;
    let reply = r
        .recv_async()
        .await
        .map_err(|_| anyhow!("no reply on {key} (is the daemon up?)"))?;
    match reply.result() {
        Ok(sample) => {
            let json = *sample.encoding() == Encoding::APPLICATION_JSON;
            codec::decode(&sample.payload().to_bytes(), json)
                .map_err(|e| anyhow!("reply on {key}: {e}"))
        }
        Err(e) => bail!(
            "error reply on {key}: {}",
            String::from_utf8_lossy(&e.payload().to_bytes())
        ),
    }
}

/// Gets (`pairs` empty) or sets parameters; prints the reply as JSON. Fails if refused.
pub fn params(c: &Conn, key: &str, pairs: &[String]) -> anyhow::Result<()> {
    c.block(async {
        let s = c.open().await?;
        wait_alive(&s, &c.keys, Duration::from_secs(5)).await?;
        let req = proto::ParamsRequest {
            key: key.into(),
            set: pairs.to_vec(),
        };
        let rep: proto::ParamsReply =
            query(&s, &c.keys.params, Some(codec::encode(&req, false))).await?;
        println!("{}", serde_json::to_string(&rep)?);
        s.close().await.map_err(|e| anyhow!("{e}"))?;
        if rep.ok {
            Ok(())
        } else {
            bail!("refused: {}", rep.reason)
        }
    })
}

/// Prints the daemon status as JSON.
pub fn status(c: &Conn) -> anyhow::Result<()> {
    c.block(async {
        let s = c.open().await?;
        wait_alive(&s, &c.keys, Duration::from_secs(5)).await?;
        let st: proto::Status = query(&s, &c.keys.status, None).await?;
        println!("{}", serde_json::to_string(&st)?);
        s.close().await.map_err(|e| anyhow!("{e}"))
    })
}

fn pct(v: &mut [f64]) -> serde_json::Value {
    if v.is_empty() {
        return serde_json::json!(null);
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() as f64 * p).ceil() as usize).clamp(1, v.len()) - 1];
    serde_json::json!({"p50": q(0.5), "p99": q(0.99), "max": v[v.len() - 1], "n": v.len()})
}

/// Measures command → applied latency (from the state's echo), plan age at use, replan
/// rate and tick lateness; prints one JSON object.
pub fn latency(c: &Conn, count: usize) -> anyhow::Result<()> {
    c.block(async {
        let s = c.open().await?;
        wait_alive(&s, &c.keys, Duration::from_secs(10)).await?;
        let states = s
            .declare_subscriber(&c.keys.state)
            .await
            .map_err(|e| anyhow!("{e}"))?;
        let metrics = s
            .declare_subscriber(&c.keys.metrics)
            .await
            .map_err(|e| anyhow!("{e}"))?;
        let decode_state = |smp: &zenoh::sample::Sample| -> anyhow::Result<proto::State> {
            let json = *smp.encoding() == Encoding::APPLICATION_JSON;
            codec::decode(&smp.payload().to_bytes(), json).map_err(|e| anyhow!("state: {e}"))
        };
        let first = tokio::time::timeout(Duration::from_secs(5), states.recv_async())
            .await
            .map_err(|_| anyhow!("no state received in 5 s"))?
            .map_err(|e| anyhow!("{e}"))?;
        let goal = decode_state(&first)?.goal;
        let (mut applied, mut echo, mut ages) = (Vec::new(), Vec::new(), Vec::new());
        // The two parts of command → applied: to the daemon's handler (transport and the
        // daemon's receive path), then to the plant (queue and the wait for the next tick).
        let (mut to_daemon, mut to_plant) = (Vec::new(), Vec::new());
        let mut lost = 0usize;
        let base = crate::sim::unix_ns();
        // Each command waits a random part of a plant tick before it leaves: sent right
        // after a state arrives, commands would all meet the plant at the same phase of its
        // tick, and the wait for the tick would be one value rather than its distribution.
        let mut phase = crate::rng::Rng::new(0x1a7e, 0);
        for i in 0..count {
            tokio::time::sleep(c.tick.mul_f64(phase.uniform())).await;
            let id = base + i as u64 + 1;
            let sent = crate::sim::unix_ns();
            let t0 = Instant::now();
            let m = proto::Goal {
                header: hdr(),
                id,
                pos: goal.clone(),
                at_episode_s: None,
            };
            put(&s, &c.keys.goal, codec::encode(&m, false)).await?;
            let deadline = t0 + Duration::from_secs(2);
            loop {
                let left = deadline.saturating_duration_since(Instant::now());
                match tokio::time::timeout(left, states.recv_async()).await {
                    Ok(Ok(smp)) => {
                        let st = decode_state(&smp)?;
                        ages.push(st.plan_age_s);
                        if st.last_cmd_id >= id {
                            let (rx, done) =
                                (st.last_cmd_received_unix_ns, st.last_cmd_applied_unix_ns);
                            applied.push(done.saturating_sub(sent) as f64 * 1e-9);
                            to_daemon.push(rx.saturating_sub(sent) as f64 * 1e-9);
                            to_plant.push(done.saturating_sub(rx) as f64 * 1e-9);
                            echo.push(t0.elapsed().as_secs_f64());
                            break;
                        }
                    }
                    _ => {
                        lost += 1;
                        break;
                    }
                }
            }
        }
        let mut last_metrics = None;
        if let Ok(Ok(m)) =
            tokio::time::timeout(Duration::from_millis(1500), metrics.recv_async()).await
        {
            let json = *m.encoding() == Encoding::APPLICATION_JSON;
            last_metrics = codec::decode::<proto::Metrics>(&m.payload().to_bytes(), json).ok();
        }
        let out = serde_json::json!({
            "count": count,
            "lost": lost,
            "command_to_applied_s": pct(&mut applied),
            "command_to_daemon_s": pct(&mut to_daemon),
            "daemon_to_applied_s": pct(&mut to_plant),
            "command_to_state_echo_s": pct(&mut echo),
            "plan_age_at_use_s": pct(&mut ages),
            "metrics": last_metrics,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        s.close().await.map_err(|e| anyhow!("{e}"))
    })
}
