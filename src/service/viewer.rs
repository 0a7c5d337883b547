//! The live view (`singulate run --viewer [ADDR]`): a Foxglove WebSocket server (the Foxglove
//! SDK) that Foxglove and Lichtblick connect to. It shows
//! - `/scene` (foxglove.SceneUpdate, ≥ 30 Hz): every visible geom of the model (pallet, boxes,
//!   pads, arm links) as primitives, the goal, the current plan's pad trajectories and the
//!   best few candidates of the last iteration;
//! - `/plots/planner` (JSON, per iteration): every cost term at the planner's state, η, λ,
//!   best cost, compute time, stage, `[adapt]`'s mass estimate; `/plots/plant` (JSON): replan rate, plan age, tick
//!   lateness; `/events` (JSON): episode results and errors;
//! - the live-settable parameters in the Parameters panel: a set goes through the same
//!   validation as the Zenoh `params` queryable; a refused one is shown with its reason.
//!
//! The same scene and plots are recorded when `--record` is on (channels of the same names).

use super::fanout::Message;
use super::planner::PlanInfo;
use crate::mujoco::{Data, Model};
use crate::plan::{Plan, KNOT_DIM};
use foxglove::messages::{
    scene_entity_deletion, Color, CubePrimitive, CylinderPrimitive, LinePrimitive, Point3, Pose,
    Quaternion, SceneEntity, SceneEntityDeletion, SceneUpdate, SpherePrimitive, Vector3,
};
use foxglove::remote_common::{
    AnyClient, GetParametersResponder, Parameter, ParameterHandler, ParameterValue,
    SetParametersResponder,
};
use foxglove::websocket::Capability;
use foxglove::{Context, RawChannel, WebSocketServer, WebSocketServerHandle};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Scene updates at most this often: every third state at the default 100 Hz (33 Hz).
pub const SCENE_PERIOD: Duration = Duration::from_millis(25);
/// Every this many scenes goes into a recording too (~11 Hz: the states are there at 500 Hz).
pub const RECORD_EVERY: u64 = 3;
/// Candidates drawn besides the plan.
pub const CANDIDATES: usize = 3;

/// One visible geom: its index, shape and colour.
struct Shape {
    geom: usize,
    kind: i32,
    size: [f64; 3],
    rgba: [f32; 4],
}

/// Builds `foxglove.SceneUpdate`s of the cell from a state with kinematics.
pub struct SceneBuilder {
    shapes: Vec<Shape>,
}

fn v3(p: &[f64]) -> Vector3 {
    Vector3 {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

fn pose(pos: &[f64], xmat: &[f64]) -> Pose {
    let m = Matrix3::from_row_slice(&xmat[..9]);
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
    Pose {
        position: Some(v3(pos)),
        orientation: Some(Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }),
    }
}

fn color(c: [f32; 4]) -> Color {
    Color {
        r: c[0] as f64,
        g: c[1] as f64,
        b: c[2] as f64,
        a: c[3] as f64,
    }
}

fn entity(id: &str) -> SceneEntity {
    SceneEntity {
        frame_id: "world".into(),
        id: id.into(),
        ..Default::default()
    }
}

/// The pad positions along `plan` (left, right), sampled at `n` times over its knots.
fn pad_paths(plan: &Plan, n: usize) -> [Vec<Point3>; 2] {
    let (t0, t1) = (plan.times[0], plan.times[plan.times.len() - 1]);
    let mut out = [Vec::with_capacity(n), Vec::with_capacity(n)];
    let mut k = [0.0; KNOT_DIM];
    for i in 0..n {
        plan.eval(t0 + (t1 - t0) * i as f64 / (n - 1).max(1) as f64, &mut k);
        for (a, path) in out.iter_mut().enumerate() {
            let p = &k[6 * a..6 * a + 3];
            path.push(Point3 {
                x: p[0],
                y: p[1],
                z: p[2],
            });
        }
    }
    out
}

fn strip(points: Vec<Point3>, rgba: [f32; 4], thickness: f64) -> LinePrimitive {
    LinePrimitive {
        r#type: 0, // line strip
        thickness,
        scale_invariant: true,
        points,
        color: Some(color(rgba)),
        ..Default::default()
    }
}

impl SceneBuilder {
    /// The visible geoms of `model` (groups 0–2: the detector spheres, group 3, are left
    /// out; so is the floor plane).
    pub fn new(model: &Model) -> SceneBuilder {
        let shapes = (0..model.ngeom())
            .filter(|&g| model.geom_group(g) < 3 && model.geom_type(g) != 0)
            .map(|g| Shape {
                geom: g,
                kind: model.geom_type(g),
                size: model.geom_size(g),
                rgba: model.geom_rgba(g),
            })
            .collect();
        SceneBuilder { shapes }
    }

    /// The scene at `data` (kinematics done): the cell, the goal, the plan and candidates.
    pub fn update(
        &self,
        data: &Data,
        goal: [f64; 3],
        plan: Option<&Plan>,
        candidates: &[Plan],
    ) -> SceneUpdate {
        let (xpos, xmat) = (data.geom_xpos(), data.geom_xmat());
        let mut cell = entity("cell");
        for s in &self.shapes {
            let at = pose(
                &xpos[3 * s.geom..3 * s.geom + 3],
                &xmat[9 * s.geom..9 * s.geom + 9],
            );
            let [a, b, c] = s.size;
            match s.kind {
                2 => cell.spheres.push(SpherePrimitive {
                    pose: Some(at),
                    size: Some(v3(&[2.0 * a, 2.0 * a, 2.0 * a])),
                    color: Some(color(s.rgba)),
                }),
                // A capsule as its cylinder; the rounded ends are left out.
                3 | 5 => cell.cylinders.push(CylinderPrimitive {
                    pose: Some(at),
                    size: Some(v3(&[2.0 * a, 2.0 * a, 2.0 * b])),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: Some(color(s.rgba)),
                }),
                4 => cell.spheres.push(SpherePrimitive {
                    pose: Some(at),
                    size: Some(v3(&[2.0 * a, 2.0 * b, 2.0 * c])),
                    color: Some(color(s.rgba)),
                }),
                _ => cell.cubes.push(CubePrimitive {
                    pose: Some(at),
                    size: Some(v3(&[2.0 * a, 2.0 * b, 2.0 * c])),
                    color: Some(color(s.rgba)),
                }),
            }
        }
        let mut g = entity("goal");
        g.spheres.push(SpherePrimitive {
            pose: Some(pose(&goal, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])),
            size: Some(v3(&[0.03, 0.03, 0.03])),
            color: Some(color([0.1, 0.9, 0.2, 0.8])),
        });
        let mut p = entity("plan");
        if let Some(plan) = plan {
            let [l, r] = pad_paths(plan, 30);
            p.lines.push(strip(l, [0.2, 0.4, 1.0, 1.0], 3.0));
            p.lines.push(strip(r, [1.0, 0.3, 0.2, 1.0], 3.0));
        }
        for c in candidates {
            let [l, r] = pad_paths(c, 20);
            p.lines.push(strip(l, [0.5, 0.6, 1.0, 0.4], 1.5));
            p.lines.push(strip(r, [1.0, 0.6, 0.5, 0.4], 1.5));
        }
        SceneUpdate {
            deletions: vec![SceneEntityDeletion {
                r#type: scene_entity_deletion::Type::All as i32,
                ..Default::default()
            }],
            entities: vec![cell, g, p],
        }
    }
}

/// A parameter request from the Foxglove client, for the daemon loop (which owns the live
/// configuration and its validation).
pub enum ParamOp {
    /// Get these (empty: all live-settable ones).
    Get(Vec<String>, GetParametersResponder),
    /// Set these.
    Set(Vec<Parameter>, AnyClient, SetParametersResponder),
}

struct Handler {
    tx: tokio::sync::mpsc::Sender<ParamOp>,
}

impl ParameterHandler for Handler {
    fn get(
        &self,
        _client: AnyClient,
        names: Vec<String>,
        _id: Option<String>,
        r: GetParametersResponder,
    ) {
        // A full queue drops the responder, which answers the client with an error.
        let _ = self.tx.try_send(ParamOp::Get(names, r));
    }

    fn set(
        &self,
        client: AnyClient,
        params: Vec<Parameter>,
        _id: Option<String>,
        r: SetParametersResponder,
    ) {
        let _ = self.tx.try_send(ParamOp::Set(params, client, r));
    }
}

/// The running live view.
pub struct Viewer {
    /// The SDK context the channels and the server live in (they close when it drops).
    _ctx: Arc<Context>,
    server: WebSocketServerHandle,
    scene: Arc<foxglove::Channel<SceneUpdate>>,
    planner: Arc<RawChannel>,
    plant: Arc<RawChannel>,
    events: Arc<RawChannel>,
}

/// Host and port of `viewer.addr` / `--viewer` (`HOST:PORT`, or a bare port).
pub fn parse_addr(addr: &str) -> anyhow::Result<(String, u16)> {
    let (host, port) = match addr.rsplit_once(':') {
        Some((h, p)) => (h.to_string(), p),
        None => ("127.0.0.1".to_string(), addr),
    };
    let port = port
        .parse::<u16>()
        .map_err(|_| anyhow::anyhow!("viewer address `{addr}`: expected HOST:PORT or PORT"))?;
    Ok((host, port))
}

impl Viewer {
    /// Starts the server on `addr` (`HOST:PORT`); the parameter requests arrive on the
    /// returned receiver.
    pub async fn start(
        addr: &str,
    ) -> anyhow::Result<(Viewer, tokio::sync::mpsc::Receiver<ParamOp>)> {
        let (host, port) = parse_addr(addr)?;
        let ctx = Context::new();
        let (tx, rx) = tokio::sync::mpsc::channel(64);
        let server = WebSocketServer::new()
            .name("singulate")
            .context(&ctx)
            .bind(host.clone(), port)
            .capabilities([Capability::Parameters])
            .parameter_handler(Arc::new(Handler { tx }))
            .start()
            .await
            .map_err(|e| anyhow::anyhow!("viewer: cannot serve on {host}:{port}: {e}"))?;
        let json = |topic: &str| {
            foxglove::ChannelBuilder::new(topic)
                .context(&ctx)
                .message_encoding("json")
                .build_raw()
                .map_err(|e| anyhow::anyhow!("viewer channel {topic}: {e}"))
        };
        let viewer = Viewer {
            scene: Arc::new(
                foxglove::ChannelBuilder::new("/scene")
                    .context(&ctx)
                    .build(),
            ),
            planner: json("/plots/planner")?,
            plant: json("/plots/plant")?,
            events: json("/events")?,
            server,
            _ctx: ctx.clone(),
        };
        tracing::info!("viewer on ws://{host}:{} (Foxglove or Lichtblick: open a Foxglove WebSocket connection)", viewer.port());
        Ok((viewer, rx))
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.server.port()
    }

    /// Tells every client the current values of `params`.
    pub fn publish_parameters(&self, params: Vec<Parameter>) {
        self.server.publish_parameter_values(params);
    }

    /// Its channels, as a sink of the daemon's fan-out.
    pub fn sink(&self) -> super::fanout::ViewSink {
        super::fanout::ViewSink {
            scene: self.scene.clone(),
            planner: self.planner.clone(),
            plant: self.plant.clone(),
            events: self.events.clone(),
        }
    }

    /// Stops the server.
    pub fn stop(self) {
        let _ = self.server.stop();
    }
}

/// The plot values of a planner iteration (JSON).
pub fn plot_of(p: &PlanInfo) -> serde_json::Value {
    let terms: serde_json::Map<String, serde_json::Value> = p
        .terms
        .iter()
        .map(|(k, v)| (k.to_string(), serde_json::json!(v)))
        .collect();
    serde_json::json!({
        "seq": p.seq,
        "sim_time_s": p.start_s,
        "best_cost": p.best_cost,
        "compute_s": p.compute_s,
        "eta": p.eta,
        "lambda": p.lambda,
        "stage": p.stage,
        "rollouts": p.rollouts,
        "rollout_stride": p.stride,
        "terms": terms,
        "mass_estimate_kg": p.mass.map(|m| m.mean_kg),
        "mass_sigma_kg": p.mass.map(|m| m.sigma_kg),
        "mass_model_kg": p.mass.map(|m| m.model_kg),
    })
}

/// The live-settable parameters of `cfg` with their values, as Foxglove parameters
/// (`names` empty: all of them).
pub fn parameters(cfg: &crate::config::Config, names: &[String]) -> Vec<Parameter> {
    let mut out = super::codec::live_values(cfg);
    if !names.is_empty() {
        out.retain(|(k, _)| names.iter().any(|n| n == k));
    }
    out.into_iter()
        .filter_map(|(k, v)| parameter(&k, &v))
        .collect()
}

fn parameter(name: &str, v: &toml::Value) -> Option<Parameter> {
    Some(match v {
        toml::Value::Float(f) => Parameter::float64(name, *f),
        toml::Value::Integer(i) => Parameter::integer(name, *i),
        toml::Value::Boolean(b) => Parameter::bool(name, *b),
        toml::Value::String(s) => Parameter::string(name, s.clone()),
        toml::Value::Array(a) => {
            let f: Option<Vec<f64>> = a
                .iter()
                .map(|x| x.as_float().or(x.as_integer().map(|i| i as f64)))
                .collect();
            Parameter::float64_array(name, f?)
        }
        _ => return None,
    })
}

/// A Foxglove parameter as a `key=value` assignment for [`super::params`] (TOML value).
pub fn assignment(p: &Parameter) -> Result<String, String> {
    fn lit(v: &ParameterValue) -> Result<String, String> {
        Ok(match v {
            ParameterValue::Integer(i) => i.to_string(),
            ParameterValue::Float64(f) => {
                let s = format!("{f:?}");
                if f.is_finite() {
                    s
                } else {
                    return Err(format!("{f} is not a finite number"));
                }
            }
            ParameterValue::Bool(b) => b.to_string(),
            ParameterValue::String(s) => toml::Value::String(s.clone()).to_string(),
            ParameterValue::Array(a) => {
                let items: Result<Vec<String>, String> = a.iter().map(lit).collect();
                format!("[{}]", items?.join(", "))
            }
            _ => return Err("a map is not a value of this configuration".into()),
        })
    }
    match &p.value {
        None => Err(format!("`{}`: a parameter cannot be unset", p.name)),
        Some(v) => Ok(format!(
            "{}={}",
            p.name,
            lit(v).map_err(|e| format!("`{}`: {e}", p.name))?
        )),
    }
}

/// The daemon's side of watching: the live view if it is on, and the scenes it and the
/// recording are sent (through the fan-out), drawn with the newest plan.
pub struct Watch {
    /// The live view.
    pub viewer: Option<Viewer>,
    params: Option<tokio::sync::mpsc::Receiver<ParamOp>>,
    builder: SceneBuilder,
    plan: Option<(Plan, Vec<Plan>)>,
    /// A recording is on.
    recording: bool,
    last_scene: Instant,
    scenes: u64,
}

impl Watch {
    /// Starts the live view on `addr` if given. A server that cannot start (a port in use)
    /// is an error the daemon reports and runs on without (the returned message).
    pub async fn start(
        model: &Model,
        addr: Option<&str>,
        recording: bool,
    ) -> (Watch, Option<String>) {
        let (mut viewer, mut params, mut err) = (None, None, None);
        if let Some(a) = addr {
            match Viewer::start(a).await {
                Ok((v, rx)) => {
                    viewer = Some(v);
                    params = Some(rx);
                }
                Err(e) => {
                    tracing::error!("{e:#}; running without the live view");
                    err = Some(format!("{e:#}; running without the live view"));
                }
            }
        }
        let w = Watch {
            viewer,
            params,
            builder: SceneBuilder::new(model),
            plan: None,
            recording,
            last_scene: Instant::now() - SCENE_PERIOD,
            scenes: 0,
        };
        (w, err)
    }

    /// Whether anything watches (the live view or a recording).
    pub fn active(&self) -> bool {
        self.viewer.is_some() || self.recording
    }

    /// A published state, `data` holding its kinematics: a scene when one is due.
    pub fn scene(&mut self, data: &Data, goal: [f64; 3]) -> Option<Message<'static>> {
        let due = self.last_scene.elapsed() >= SCENE_PERIOD;
        if !self.active() || !due {
            return None;
        }
        self.last_scene = Instant::now();
        let (plan, cands) = match &self.plan {
            Some((p, c)) => (Some(p), c.as_slice()),
            None => (None, &[][..]),
        };
        let update = self.builder.update(data, goal, plan, cands);
        self.scenes += 1;
        let record = self.scenes % RECORD_EVERY == 1;
        Some(Message::Scene { update, record })
    }

    /// A planner iteration: its plan and candidates for the next scene.
    pub fn plan(&mut self, p: &PlanInfo) {
        if self.active() {
            self.plan = Some((p.plan.clone(), p.candidates.clone()));
        }
    }

    /// The next parameter request of a Foxglove client (never, without a live view).
    pub async fn param_op(&mut self) -> Option<ParamOp> {
        let op = match &mut self.params {
            Some(rx) => rx.recv().await,
            None => std::future::pending().await,
        };
        if op.is_none() {
            // The server let go of its handler: never again (no spinning on a closed queue).
            self.params = None;
        }
        op
    }

    /// Stops the live view.
    pub fn stop(&mut self) {
        self.params = None;
        self.recording = false;
        if let Some(v) = self.viewer.take() {
            v.stop();
        }
    }
}
