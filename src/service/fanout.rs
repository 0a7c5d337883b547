//! One call per outgoing message: [`Sinks::log`] hands a [`Message`] to every sink that takes
//! it — its Zenoh topic, the live view's channel, the recording — as the Foxglove SDK's
//! `log` fans a channel out to its sinks. Each sink says here, in one place, what it makes
//! of each message; the daemon never writes to a sink by hand.

use super::codec;
use super::planner::PlanInfo;
use super::proto;
use super::record::{Record, RecordTx};
use foxglove::messages::SceneUpdate;
use foxglove::RawChannel;
use std::sync::Arc;
use zenoh::pubsub::Publisher;

/// Something the daemon tells the world.
pub enum Message<'a> {
    /// A plant snapshot (`<prefix>/state`).
    State(proto::State),
    /// A planner iteration (`<prefix>/plan`; the view's and the recording's
    /// `/plots/planner`).
    Plan(&'a PlanInfo),
    /// The metrics of a window (`<prefix>/metrics`; the view's `/plots/plant`, with the plan
    /// age the plant saw).
    Metrics {
        /// The message.
        metrics: proto::Metrics,
        /// Age of the plan the plant used last (s).
        plan_age_s: f64,
    },
    /// An episode's result (`<prefix>/episode`; the view's `/events`).
    Episode(proto::Episode),
    /// A refused command or a fault (`<prefix>/errors`; the view's `/events`).
    Error(proto::Error),
    /// A scene of the cell (the view's `/scene`; the recording's too when `record`).
    Scene {
        /// The scene.
        update: SceneUpdate,
        /// Whether the recording keeps this one (it keeps every few).
        record: bool,
    },
    /// A `params` set, accepted or refused (the recording only).
    Param(proto::ParamChange),
    /// A command as received (the recording only).
    Received {
        /// Zenoh key.
        key: String,
        /// Command id (0: the daemon gives one).
        id: u64,
        /// The decoded message as JSON.
        json: String,
        /// When the daemon took it (wall clock, Unix ns).
        unix_ns: u64,
    },
}

/// The daemon's five Zenoh publishers, in the daemon's `zenoh.encoding`.
pub struct Topics {
    /// `<prefix>/state`.
    pub state: Publisher<'static>,
    /// `<prefix>/plan`.
    pub plan: Publisher<'static>,
    /// `<prefix>/metrics`.
    pub metrics: Publisher<'static>,
    /// `<prefix>/episode`.
    pub episode: Publisher<'static>,
    /// `<prefix>/errors`.
    pub errors: Publisher<'static>,
    /// JSON instead of protobuf.
    pub json: bool,
}

impl Topics {
    /// Puts the message on its topic, if it has one.
    async fn put(&self, m: &Message<'_>) {
        let j = self.json;
        let (publisher, bytes) = match m {
            Message::State(s) => (&self.state, codec::encode(s, j)),
            Message::Plan(p) => (&self.plan, codec::encode(&plan_message(p), j)),
            Message::Metrics { metrics, .. } => (&self.metrics, codec::encode(metrics, j)),
            Message::Episode(e) => (&self.episode, codec::encode(e, j)),
            Message::Error(e) => (&self.errors, codec::encode(e, j)),
            Message::Scene { .. } | Message::Param(_) | Message::Received { .. } => return,
        };
        let _ = publisher.put(bytes).await;
    }
}

/// The `plan` message of an iteration.
pub fn plan_message(p: &PlanInfo) -> proto::Plan {
    let m = p.mass.unwrap_or_default();
    proto::Plan {
        best_cost: p.best_cost,
        compute_s: p.compute_s,
        rollouts: p.rollouts as u32,
        rollout_stride: p.stride as u32,
        mass_estimate_kg: m.mean_kg,
        mass_sigma_kg: m.sigma_kg,
        mass_model_kg: m.model_kg,
        ..super::record::plan_message(p.seq, p.start_s, &p.plan)
    }
}

/// The live view's channels (see `crate::service::viewer`).
pub struct ViewSink {
    /// `/scene`.
    pub scene: Arc<foxglove::Channel<SceneUpdate>>,
    /// `/plots/planner`.
    pub planner: Arc<RawChannel>,
    /// `/plots/plant`.
    pub plant: Arc<RawChannel>,
    /// `/events`.
    pub events: Arc<RawChannel>,
}

impl ViewSink {
    fn log(&self, m: &Message<'_>, plot: Option<&[u8]>) {
        let event = |kind: &str, key: &str, text: &str| {
            let v = match kind {
                "error" => serde_json::json!({"kind": kind, "key": key, "text": text}),
                _ => serde_json::json!({"kind": kind, "outcome": key, "text": text}),
            };
            v.to_string().into_bytes()
        };
        match m {
            Message::Plan(_) => {
                if let Some(plot) = plot {
                    self.planner.log(plot);
                }
            }
            Message::Metrics {
                metrics,
                plan_age_s,
            } => {
                let mut v = serde_json::to_value(metrics).unwrap_or_default();
                v["plan_age_s"] = serde_json::json!(plan_age_s);
                self.plant.log(v.to_string().as_bytes());
            }
            Message::Episode(e) => self.events.log(&event("episode", &e.outcome, &e.json)),
            Message::Error(e) => self.events.log(&event("error", &e.key, &e.reason)),
            Message::Scene { update, .. } => self.scene.log(update),
            Message::State(_) | Message::Param(_) | Message::Received { .. } => {}
        }
    }
}

/// Every sink of the daemon's messages.
pub struct Sinks {
    /// The Zenoh topics (always there).
    pub zenoh: Topics,
    /// The live view, when it is on.
    pub view: Option<ViewSink>,
    /// The recording, when it is on.
    pub record: Option<RecordTx>,
}

impl Sinks {
    /// Whether anything but Zenoh takes messages (the live view or a recording).
    pub fn watched(&self) -> bool {
        self.view.is_some() || self.record.is_some()
    }

    /// Hands `m` to every sink that takes it.
    pub async fn log(&self, m: Message<'_>) {
        self.zenoh.put(&m).await;
        self.log_local(m);
    }

    /// Hands `m` to the sinks in this process (the live view, the recording): for a message
    /// no topic carries, from code that cannot wait on Zenoh.
    pub fn log_local(&self, m: Message<'_>) {
        let plot = match (&m, self.watched()) {
            (Message::Plan(p), true) => Some(super::viewer::plot_of(p).to_string().into_bytes()),
            _ => None,
        };
        if let Some(v) = &self.view {
            v.log(&m, plot.as_deref());
        }
        if let Some(r) = &self.record {
            if let Some(rec) = record_of(m, plot) {
                r.send(rec);
            }
        }
    }
}

/// What the recording keeps of `m` (`plot`: the plan's plot values, encoded).
fn record_of(m: Message<'_>, plot: Option<Vec<u8>>) -> Option<Record> {
    Some(match m {
        Message::Plan(_) => Record::Foxglove {
            topic: "/plots/planner",
            bytes: plot?,
        },
        Message::Metrics { metrics, .. } => Record::Metrics(metrics),
        Message::Episode(e) => Record::Episode(e),
        Message::Error(e) => Record::Error(e),
        Message::Scene {
            update,
            record: true,
        } => Record::Foxglove {
            topic: "/scene",
            bytes: prost::Message::encode_to_vec(&update),
        },
        Message::Param(p) => Record::Param(p),
        Message::Received {
            key,
            id,
            json,
            unix_ns,
        } => Record::Received {
            key,
            id,
            json,
            unix_ns,
        },
        Message::State(_) | Message::Scene { .. } => return None,
    })
}
