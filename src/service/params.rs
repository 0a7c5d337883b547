//! The `params` queryable: get the whole configuration or one key, or set keys live. A
//! set is validated as a whole against the configuration in force (all or nothing); the
//! accepted configuration goes to the planner thread, new gains and one-shot faults to the
//! plant.

use super::codec;
use super::commands::CommandQueue;
use super::planner::POOL_CAPACITY;
use super::proto::{ParamsReply, ParamsRequest};
use crate::config::{parse_value, Config};
use crate::sim::Command;
use crossbeam_channel::Sender;

/// Most assignments in one request.
pub const MAX_ASSIGNMENTS: usize = 256;

/// The live configuration and where accepted changes go.
pub struct Params {
    /// The configuration in force.
    pub live: Config,
    to_planner: Sender<Config>,
}

fn refuse(reason: String) -> ParamsReply {
    ParamsReply {
        ok: false,
        reason,
        values_toml: String::new(),
    }
}

fn accept(values_toml: String) -> ParamsReply {
    ParamsReply {
        ok: true,
        reason: String::new(),
        values_toml,
    }
}

impl Params {
    /// Params over `live`, sending accepted configurations to `to_planner`.
    pub fn new(live: Config, to_planner: Sender<Config>) -> Params {
        Params { live, to_planner }
    }

    /// Answers one request (decoded, or the decode error).
    pub fn answer(
        &mut self,
        req: Result<ParamsRequest, String>,
        plant: &CommandQueue,
    ) -> ParamsReply {
        match req {
            Err(e) => refuse(e),
            Ok(req) if !req.key.is_empty() && !req.set.is_empty() => refuse(format!(
                "a params request gets `key` or assigns `set`, not both (key `{}`, {} \
                 assignments)",
                req.key,
                req.set.len()
            )),
            Ok(req) if req.set.is_empty() => self.get(&req.key),
            Ok(req) => match self.validate(&req.set) {
                Err(e) => refuse(e),
                Ok(next) => {
                    self.commit(next, plant);
                    tracing::info!("params set: {:?}", req.set);
                    accept(req.set.join("\n"))
                }
            },
        }
    }

    fn get(&self, key: &str) -> ParamsReply {
        match self.live.get(key) {
            Some(_) if key.is_empty() => accept(toml::to_string(&self.live).unwrap_or_default()),
            Some(v) => accept(format!("{key} = {v}")),
            None => refuse(format!("unknown key `{key}`")),
        }
    }

    /// The configuration with every assignment applied, or why not.
    fn validate(&self, set: &[String]) -> Result<Config, String> {
        if set.len() > MAX_ASSIGNMENTS {
            return Err(format!(
                "{} assignments: at most {MAX_ASSIGNMENTS} per request",
                set.len()
            ));
        }
        let mut next = self.live.clone();
        for a in set {
            let Some((k, v)) = a.split_once('=') else {
                return Err(format!("`{a}`: expected KEY=VALUE"));
            };
            let k = k.trim();
            if self.live.get(k).is_none() {
                return Err(format!(
                    "unknown key `{k}`: no such configuration key (config/default.toml lists them)"
                ));
            }
            codec::live_settable(k)?;
            next = next.with(k, parse_value(v)).map_err(|e| e.to_string())?;
        }
        if next.planner.rollouts > POOL_CAPACITY {
            return Err(format!(
                "planner.rollouts above the pool capacity ({POOL_CAPACITY}) needs a restart"
            ));
        }
        Ok(next)
    }

    /// Puts `next` in force: gains and one-shot faults to the plant, the rest to the
    /// planner.
    fn commit(&mut self, mut next: Config, plant: &CommandQueue) {
        if next.controller != self.live.controller {
            plant.internal(Command::Controller(next.controller.clone()));
        }
        if next.fault.diverge {
            // One-shot: the plant corrupts its state before its next step.
            next.fault.diverge = false;
            plant.internal(Command::InjectDivergence);
        }
        self.live = next.clone();
        // panic_worker is one-shot too: the planner thread clears its copy.
        self.live.fault.panic_worker = false;
        let _ = self.to_planner.send(next);
    }

    /// A new planner seed (a reset with a seed).
    pub fn reseed(&mut self, seed: u64) {
        self.live.planner.seed = seed;
        let _ = self.to_planner.send(self.live.clone());
    }
}
