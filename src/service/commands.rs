//! Commands from Zenoh (`cmd/goal`, `cmd/perturb`, `cmd/reset`): decoded and validated by
//! [`super::codec`], given an id if they carry none, and queued to the plant thread, which
//! applies them between physics steps.

use super::codec;
use super::proto;
use crate::mujoco::Model;
use crate::sim::scene::SceneIndex;
use crate::sim::{Command, Stamped};
use crossbeam_channel::Sender;
use std::sync::Arc;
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

    /// Queues `cmd` with `id` (0: a generated id). Err names why it was dropped.
    pub fn enqueue(&mut self, id: u64, cmd: Command) -> Result<(), (String, u64)> {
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
        });
    }
}

/// Whether a sample says it is JSON.
pub fn is_json(s: &Sample) -> bool {
    *s.encoding() == Encoding::APPLICATION_JSON
}

/// A command sample as recorded on receipt: its id (0 if it names none or cannot be read)
/// and the message as JSON (a JSON payload as it came; a protobuf one decoded by its key).
pub fn as_received(s: &Sample, keys: &super::Keys) -> (u64, String) {
    let bytes = s.payload().to_bytes();
    let key = s.key_expr().as_str();
    let json = is_json(s);
    fn read<
        T: prost::Message + Default + serde::Serialize + serde::de::DeserializeOwned + proto::Fields,
    >(
        b: &[u8],
        json: bool,
        id: fn(&T) -> u64,
    ) -> (u64, String) {
        match codec::decode::<T>(b, json) {
            Ok(m) => (id(&m), serde_json::to_string(&m).unwrap_or_default()),
            Err(e) => (0, serde_json::json!({ "undecodable": e }).to_string()),
        }
    }
    if key == keys.goal {
        read::<proto::Goal>(&bytes, json, |m| m.id)
    } else if key == keys.perturb {
        read::<proto::Perturb>(&bytes, json, |m| m.id)
    } else if key == keys.reset {
        read::<proto::Reset>(&bytes, json, |m| m.id)
    } else {
        (0, serde_json::json!({ "unknown_key": key }).to_string())
    }
}

/// A `cmd/goal` sample as (id, command).
pub fn goal(s: &Sample) -> Result<(u64, Command), String> {
    let m: proto::Goal = codec::decode(&s.payload().to_bytes(), is_json(s))?;
    Ok((m.id, codec::goal(&m)?))
}

/// A `cmd/perturb` sample as (id, command), checked against the model.
pub fn perturb(s: &Sample, model: &Arc<Model>, idx: &SceneIndex) -> Result<(u64, Command), String> {
    let m: proto::Perturb = codec::decode(&s.payload().to_bytes(), is_json(s))?;
    Ok((m.id, codec::perturb(&m, model, idx)?))
}

/// A `cmd/reset` sample as (id, new planner seed if any, command).
pub fn reset(
    s: &Sample,
    nbox: usize,
    current: usize,
) -> Result<(u64, Option<u64>, Command), String> {
    let m: proto::Reset = codec::decode(&s.payload().to_bytes(), is_json(s))?;
    Ok((m.id, m.seed, codec::reset(&m, nbox, current)?))
}
