//! Configuration: TOML sections, embedded defaults, dotted `--set` overrides and validation.
//!
//! The defaults in `config/default.toml` are embedded in the binary, so it runs from any
//! directory. A user file is merged over them key by key; `--set a.b=v` overrides are
//! applied last. Unknown keys and out-of-range values are rejected with the key's name.
//!
//! Each section is declared by the layer that reads it, in that layer's `config.rs`: its
//! structs, serde defaults and validation (`cell::config` for `[scene]` and `[episode]`,
//! `sim::config` for the plant's, `task::singulation::config` for `[cost]`, `mpc::config` for
//! `[planner]`, `agent::config` for `[timing]`, `service::config` for the daemon's). Those
//! files are leaves: they use nothing above this module (`tests/offline/layout.rs`). Here
//! live the aggregate [`Config`], loading and the dotted merge, the hash and the shared range
//! checks ([`check`]); every section is re-exported, so each type keeps its path
//! `crate::config::X`.

pub mod check;

pub use crate::agent::config::{AdaptConfig, TimingConfig, TimingMode};
pub use crate::cell::config::{EpisodeConfig, SceneConfig};
pub use crate::mpc::config::{PlannerConfig, PlannerKind, Risk, RobustConfig};
pub use crate::plan::spline::Interpolation;
pub use crate::service::config::{FaultConfig, ViewerConfig, ZenohConfig};
pub use crate::sim::config::{
    ControllerConfig, EstimateConfig, MismatchConfig, PlantConfig, PlantModelConfig,
};
pub use crate::task::singulation::config::{CostConfig, CostWeights, MarginFrom, ShapingConfig};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The default configuration, embedded at build time.
pub const DEFAULT_TOML: &str = include_str!("../../config/default.toml");

/// Configuration errors; each names the offending key.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config file {path}: {source}")]
    Io {
        /// Path tried.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// TOML syntax or type error.
    #[error("config: {0}")]
    Parse(String),
    /// A key that does not exist.
    #[error("config: unknown key `{0}`")]
    UnknownKey(String),
    /// A value outside its allowed range.
    #[error("config: `{key}` = {value} is invalid: {reason}")]
    Invalid {
        /// Dotted key.
        key: String,
        /// Value given.
        value: String,
        /// Allowed range or reason.
        reason: String,
    },
}

/// Result alias for configuration.
pub type ConfigResult<T> = Result<T, ConfigError>;

/// The whole configuration.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct Config {
    pub scene: SceneConfig,
    pub planner: PlannerConfig,
    pub cost: CostConfig,
    pub controller: ControllerConfig,
    pub plant: PlantConfig,
    pub timing: TimingConfig,
    pub episode: EpisodeConfig,
    pub zenoh: ZenohConfig,
    pub fault: FaultConfig,
    pub viewer: ViewerConfig,
    pub mismatch: MismatchConfig,
    pub estimate: EstimateConfig,
    /// `[adapt]`, last and left out of the hash at its defaults.
    #[serde(default, skip_serializing_if = "AdaptConfig::is_default")]
    pub adapt: AdaptConfig,
}

impl Default for Config {
    fn default() -> Self {
        Config::from_value(default_value()).expect("embedded default config is valid")
    }
}

fn default_value() -> toml::Value {
    toml::from_str(DEFAULT_TOML).expect("embedded default config parses")
}

/// Merges `over` into `base`, key by key; a key of `over` that `base` lacks is unknown.
fn merge(base: &mut toml::Value, over: toml::Value, path: &str) -> ConfigResult<()> {
    match (base, over) {
        (toml::Value::Table(b), toml::Value::Table(o)) => {
            for (k, v) in o {
                let key = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v, &key)?,
                    None => return Err(ConfigError::UnknownKey(key)),
                }
            }
            Ok(())
        }
        (b, o) => {
            *b = o;
            Ok(())
        }
    }
}

/// Parses the right-hand side of `KEY=VALUE` as a TOML value; bare words become strings.
pub fn parse_value(raw: &str) -> toml::Value {
    let raw = raw.trim();
    match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(raw.into())),
        Err(_) => toml::Value::String(raw.into()),
    }
}

fn lookup<'a>(v: &'a toml::Value, key: &str) -> Option<&'a toml::Value> {
    key.split('.').try_fold(v, |cur, part| cur.get(part))
}

fn set_dotted(root: &mut toml::Value, key: &str, value: toml::Value) -> ConfigResult<()> {
    let mut cur = root;
    let parts: Vec<&str> = key.split('.').collect();
    for (i, part) in parts.iter().enumerate() {
        let table = cur
            .as_table_mut()
            .ok_or_else(|| ConfigError::UnknownKey(key.into()))?;
        let slot = table
            .get_mut(*part)
            .ok_or_else(|| ConfigError::UnknownKey(key.into()))?;
        if i + 1 == parts.len() {
            if slot.is_table() {
                return Err(ConfigError::Invalid {
                    key: key.into(),
                    value: value.to_string(),
                    reason: "is a section, not a value".into(),
                });
            }
            // Allow integers where floats are expected (e.g. `--set cost.weights.bring=5`).
            let value = match (&*slot, value) {
                (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(i as f64),
                (toml::Value::Array(_), toml::Value::Array(a)) => toml::Value::Array(
                    a.into_iter()
                        .map(|x| match x {
                            toml::Value::Integer(i) => toml::Value::Float(i as f64),
                            x => x,
                        })
                        .collect(),
                ),
                (_, v) => v,
            };
            *slot = value;
            return Ok(());
        }
        cur = slot;
    }
    Err(ConfigError::UnknownKey(key.into()))
}

impl Config {
    /// Loads the embedded defaults, merges `path` (if given) and applies `overrides`
    /// (`KEY=VALUE` strings), then validates.
    pub fn load(path: Option<&Path>, overrides: &[String]) -> ConfigResult<Config> {
        let mut v = default_value();
        if let Some(p) = path {
            let text = std::fs::read_to_string(p).map_err(|e| ConfigError::Io {
                path: p.display().to_string(),
                source: e,
            })?;
            let user: toml::Value = toml::from_str(&text)
                .map_err(|e| ConfigError::Parse(format!("{}: {e}", p.display())))?;
            merge(&mut v, user, "")?;
        }
        for o in overrides {
            let (k, val) = o.split_once('=').ok_or_else(|| ConfigError::Invalid {
                key: o.clone(),
                value: String::new(),
                reason: "expected KEY=VALUE".into(),
            })?;
            set_dotted(&mut v, k.trim(), parse_value(val))?;
        }
        Config::from_value(v)
    }

    /// Parses a TOML string as a full or partial config over the defaults.
    pub fn from_toml_str(text: &str) -> ConfigResult<Config> {
        let mut v = default_value();
        let user: toml::Value =
            toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        merge(&mut v, user, "")?;
        Config::from_value(v)
    }

    fn from_value(v: toml::Value) -> ConfigResult<Config> {
        let c: Config = v
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError::Parse(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// This config as a TOML value tree, every key present. The keys that serde leaves out
    /// at their off values (so that the configs' hashes stay those from before the key) come
    /// back from the embedded defaults, which list them at those values; without them `get`,
    /// `with`, the live parameter service and `singulate tune --param` would call such a key
    /// unknown until it is set.
    pub fn to_value(&self) -> toml::Value {
        let own = toml::Value::try_from(self).expect("config serializes");
        let mut v = default_value();
        merge(&mut v, own, "").expect("a config's own keys are all in the defaults");
        v
    }

    /// A value by dotted key (`None` if unknown).
    pub fn get(&self, key: &str) -> Option<toml::Value> {
        if key.is_empty() {
            return Some(self.to_value());
        }
        lookup(&self.to_value(), key).cloned()
    }

    /// Returns a copy with `key` set to `value`, validated; `self` is unchanged on error.
    pub fn with(&self, key: &str, value: toml::Value) -> ConfigResult<Config> {
        let mut v = self.to_value();
        set_dotted(&mut v, key, value)?;
        Config::from_value(v)
    }

    /// A short stable hash of the configuration (FNV-1a over its TOML text).
    pub fn hash_hex(&self) -> String {
        let text = toml::to_string(self).unwrap_or_default();
        let mut h: u64 = 0xcbf29ce484222325;
        for b in text.bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x100000001b3);
        }
        format!("{h:016x}")
    }

    /// Checks every value's range, section by section; the error names the key.
    pub fn validate(&self) -> ConfigResult<()> {
        self.scene.validate()?;
        self.planner.validate()?;
        self.cost.validate()?;
        self.controller.validate()?;
        self.plant.validate()?;
        self.mismatch.validate()?;
        self.estimate.validate()?;
        self.timing.validate()?;
        self.episode
            .validate(self.scene.layer_rows * self.scene.layer_cols)?;
        self.zenoh.validate(self.plant.rt_priority)?;
        self.fault.validate()?;
        self.viewer.validate()?;
        self.adapt.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_load_and_validate() {
        let c = Config::default();
        assert_eq!((c.planner.kind, c.planner.rollouts), (PlannerKind::Ps, 13));
        assert_eq!(c.planner.ps_margin, 0.005);
        assert_eq!(c.scene.layer_rows, 2);
    }

    /// The keys left out of the hash at their off values are still there for `get` and
    /// `with` (the live parameter service, `tune --param`), and setting one to its off value
    /// gives the same hash.
    #[test]
    fn keys_off_at_their_defaults_can_be_read_and_set() {
        let c = Config::default();
        for key in [
            "planner.carry_rot_scale",
            "planner.carry_x_scale",
            "planner.cem_smoothing",
            "planner.couple_carry_rot",
            "planner.stall_s",
            "planner.stall_carry",
            "planner.stall_sigma_scale",
            "planner.anchor_m",
            "planner.anchor_from",
            "planner.stall_anchor_m",
            "planner.ps_margin_spread",
            "planner.noise_correlation",
            "cost.shaping.windup",
            "cost.shaping.phase2_windup",
            "cost.shaping.windup_deadzone_m",
        ] {
            let v = c.get(key).unwrap_or_else(|| panic!("{key} unknown"));
            let back = c.with(key, v).unwrap();
            assert_eq!(back.hash_hex(), c.hash_hex(), "{key} at its off value");
        }
        let set = c
            .with("planner.carry_rot_scale", toml::Value::Float(0.3))
            .unwrap();
        assert_eq!(set.planner.task.carry_rot_scale, 0.3);
        assert_ne!(set.hash_hex(), c.hash_hex());
        assert_eq!(
            set.get("planner.carry_rot_scale"),
            Some(toml::Value::Float(0.3))
        );
    }

    #[test]
    fn overrides_apply_and_unknown_keys_are_named() {
        let c = Config::load(
            None,
            &["planner.rollouts=13".into(), "cost.weights.bring=7".into()],
        )
        .unwrap();
        assert_eq!(c.planner.rollouts, 13);
        assert_eq!(c.cost.weights.bring, 7.0);
        let e = Config::load(None, &["planner.nope=1".into()]).unwrap_err();
        assert!(e.to_string().contains("planner.nope"), "{e}");
        let e = Config::from_toml_str("[scene]\nbox_sise_m = 0.1\n").unwrap_err();
        assert!(e.to_string().contains("scene.box_sise_m"), "{e}");
    }

    #[test]
    fn out_of_range_names_the_key() {
        let e = Config::load(None, &["planner.rollouts=1".into()]).unwrap_err();
        assert!(e.to_string().contains("planner.rollouts"), "{e}");
        let e = Config::load(None, &["scene.box_size_m=nan".into()]).unwrap_err();
        assert!(e.to_string().contains("scene.box_size_m"), "{e}");
        let e = Config::load(None, &["planner.nice=-21".into()]).unwrap_err();
        assert!(e.to_string().contains("planner.nice"), "{e}");
        let e = Config::load(None, &["zenoh.rt_priority=40".into()]).unwrap_err();
        assert!(
            e.to_string().contains("below plant.rt_priority (40)"),
            "{e}"
        );
        let e = Config::load(None, &["plant.rt_priority=100".into()]).unwrap_err();
        assert!(e.to_string().contains("plant.rt_priority"), "{e}");
        let e = Config::load(None, &["planner.kind=\"fast\"".into()]).unwrap_err();
        assert!(
            e.to_string().contains("kind") || e.to_string().contains("fast"),
            "{e}"
        );
    }

    #[test]
    fn with_is_atomic() {
        let c = Config::default();
        assert!(c.with("planner.eta_max", toml::Value::Float(1.0)).is_err());
        let d = c.with("planner.eta_max", toml::Value::Float(20.0)).unwrap();
        assert_eq!(d.planner.eta_max, 20.0);
        assert_eq!(c.planner.eta_max, 10.0);
    }
}
