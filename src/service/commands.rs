//! Commands from Zenoh (`cmd/goal`, `cmd/perturb`, `cmd/reset`): decoded once by their key
//! ([`Incoming`]), validated by [`super::codec`], given an id if they carry none, and queued
//! to the plant thread, which applies them between physics steps.

use super::codec;
use super::proto;
use crate::sim::{Command, Stamped};
use crossbeam_channel::Sender;
use std::time::Instant;
use zenoh::bytes::Encoding;
use zenoh::sample::Sample;

/// The queue to the plant thread, with the ids and counts it hands out.
pub struct CommandQueue {
    tx: Sender<Stamped>,
    next_id: u64,
    /// Commands received (valid ones).
    pub received: u64,
}

impl CommandQueue {
    /// A queue over `tx`; generated ids start at 2^48 (clients choose smaller ones).
    pub fn new(tx: Sender<Stamped>) -> CommandQueue {
        CommandQueue {
            tx,
            next_id: 1 << 48,
            received: 0,
        }
    }

    /// Queues `cmd` with `id` (0: a generated id), to apply at once or when the episode
    /// reaches `at_episode_s`. Err names why it was dropped.
    pub fn enqueue(
        &mut self,
        id: u64,
        cmd: Command,
        at_episode_s: Option<f64>,
    ) -> Result<(), (String, u64)> {
        self.received += 1;
        let id = if id == 0 {
            self.next_id += 1;
            self.next_id
        } else {
            id
        };
        let stamped = Stamped {
            id,
            cmd,
            received: Instant::now(),
            received_unix_ns: crate::sim::unix_ns(),
            at_episode_s,
        };
        self.tx.try_send(stamped).map_err(|_| {
            let why = "command queue full (the plant is behind): command dropped";
            (why.to_string(), id)
        })
    }

    /// Queues an internal command (controller gains, fault injection) without counting it.
    pub fn internal(&self, cmd: Command) {
        let _ = self.tx.try_send(Stamped {
            id: 0,
            cmd,
            received: Instant::now(),
            received_unix_ns: crate::sim::unix_ns(),
            at_episode_s: None,
        });
    }
}

/// Whether a sample says it is JSON.
pub fn is_json(s: &Sample) -> bool {
    *s.encoding() == Encoding::APPLICATION_JSON
}

/// A command message, decoded once by its key.
#[derive(Debug, Clone)]
pub enum Incoming {
    /// `cmd/goal`.
    Goal(proto::Goal),
    /// `cmd/perturb`.
    Perturb(proto::Perturb),
    /// `cmd/reset`.
    Reset(proto::Reset),
}

impl Incoming {
    /// Decodes a command sample by its key (protobuf, or JSON by its encoding); the error
    /// names what was wrong, or the key if it is no command key.
    pub fn decode(s: &Sample, keys: &super::Keys) -> Result<Incoming, String> {
        let b = s.payload().to_bytes();
        let (key, json) = (s.key_expr().as_str(), is_json(s));
        if key == keys.goal {
            codec::decode(&b, json).map(Incoming::Goal)
        } else if key == keys.perturb {
            codec::decode(&b, json).map(Incoming::Perturb)
        } else if key == keys.reset {
            codec::decode(&b, json).map(Incoming::Reset)
        } else {
            Err(format!(
                "unknown command key `{key}` (commands: {}, {}, {})",
                keys.goal, keys.perturb, keys.reset
            ))
        }
    }

    /// The id the client gave it (0: none).
    pub fn id(&self) -> u64 {
        match self {
            Incoming::Goal(m) => m.id,
            Incoming::Perturb(m) => m.id,
            Incoming::Reset(m) => m.id,
        }
    }

    /// The message as JSON, for the recording.
    pub fn json(&self) -> String {
        match self {
            Incoming::Goal(m) => serde_json::to_string(m),
            Incoming::Perturb(m) => serde_json::to_string(m),
            Incoming::Reset(m) => serde_json::to_string(m),
        }
        .unwrap_or_default()
    }
}

/// A decoded command as recorded on receipt: its id (0 if it names none or could not be
/// read) and its JSON (or what was wrong with it).
pub fn as_received(m: &Result<Incoming, String>) -> (u64, String) {
    match m {
        Ok(m) => (m.id(), m.json()),
        Err(e) => (0, serde_json::json!({ "undecodable": e }).to_string()),
    }
}
