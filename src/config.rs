//! Configuration: TOML sections, embedded defaults, dotted `--set` overrides and validation.
//!
//! The defaults in `config/default.toml` are embedded in the binary, so it runs from any
//! directory. A user file is merged over them key by key; `--set a.b=v` overrides are
//! applied last. Unknown keys and out-of-range values are rejected with the key's name.

pub use crate::plan::spline::Interpolation;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The default configuration, embedded at build time.
pub const DEFAULT_TOML: &str = include_str!("../config/default.toml");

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

/// `[scene]`: everything the MJCF generator needs.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct SceneConfig {
    pub box_size_m: f64,
    pub box_mass_kg: f64,
    pub box_friction: f64,
    pub pad_friction: f64,
    pub layer_rows: usize,
    pub layer_cols: usize,
    pub box_gap_m: f64,
    pub pallet_size_m: [f64; 3],
    pub pallet_mass_kg: f64,
    pub pallet_pos_m: [f64; 3],
    pub goal_pos_m: [f64; 3],
    pub goal_mirror_y: bool,
    pub goal_mirror_x: bool,
    pub left_base_pos_m: [f64; 3],
    pub right_base_pos_m: [f64; 3],
    pub home_q_rad: [f64; 7],
    pub home_q_near_rad: [f64; 7],
    pub pad_size_m: [f64; 3],
    pub detector_range_m: f64,
    pub timestep_s: f64,
    pub solver_iterations: u32,
}

/// Which sampling planner.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum PlannerKind {
    /// Predictive Sampling: the best candidate wins.
    Ps,
    /// MPPI with the evolutionary temperature rule.
    Mppi,
    /// MPPI with fixed temperature.
    MppiFixed,
    /// Cross-Entropy Method with diagonal refit.
    Cem,
}

impl PlannerKind {
    /// The CLI/config spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            PlannerKind::Ps => "ps",
            PlannerKind::Mppi => "mppi",
            PlannerKind::MppiFixed => "mppi-fixed",
            PlannerKind::Cem => "cem",
        }
    }
}

impl std::str::FromStr for PlannerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "ps" => Ok(PlannerKind::Ps),
            "mppi" => Ok(PlannerKind::Mppi),
            "mppi-fixed" => Ok(PlannerKind::MppiFixed),
            "cem" => Ok(PlannerKind::Cem),
            _ => Err(format!("unknown planner `{s}` (ps|mppi|mppi-fixed|cem)")),
        }
    }
}

/// From which stage of the task Predictive Sampling's margin (`planner.ps_margin`) applies,
/// and the warm-start anchor (`planner.anchor_from`).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum MarginFrom {
    /// Always.
    #[default]
    Start,
    /// From the carry on (shaping phase 2, and the hold).
    Carry,
    /// Only while the focus box is held at the goal.
    Hold,
}

fn is_start(v: &MarginFrom) -> bool {
    *v == MarginFrom::Start
}

fn is_false(v: &bool) -> bool {
    !*v
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn is_one(v: &f64) -> bool {
    *v == 1.0
}

fn one() -> f64 {
    1.0
}

/// `[planner]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct PlannerConfig {
    pub kind: PlannerKind,
    pub rollouts: usize,
    pub horizon_s: f64,
    pub dt_s: f64,
    pub knots: usize,
    pub knot_span_frac: f64,
    pub interpolation: Interpolation,
    pub sigma1: f64,
    pub sigma1_rot: f64,
    pub sigma2: f64,
    pub sigma2_rot: f64,
    pub p_explore: f64,
    pub sigma_x_scale: f64,
    pub alternate_arms: bool,
    pub couple_carry: bool,
    /// With `couple_carry`, the two pads' rotation noise is coupled the same way as their
    /// positions while carrying (a common turn and a `COUPLED_DIFFERENTIAL` share of a
    /// differential one), so the clamp's pads turn together instead of independently and
    /// stay nearly anti-parallel. false: rotations stay independent (not written at false).
    #[serde(default, skip_serializing_if = "is_false")]
    pub couple_carry_rot: bool,
    pub hold_sigma_scale: f64,
    /// While the task reports carrying (`SamplingShape::carrying`: shaping phase 2, a hold
    /// in it included; not a hold without the phase switch), every rotation noise std is
    /// scaled by this (1: unchanged; not written at 1). The traces of the proposal-free drops show the
    /// clamp turning: each candidate turns both pads independently by σ_rot, the argmax takes
    /// whichever turn the short horizon does not see, and the pinch drifts from the box's top
    /// and bottom to its sides, where the box rolls out.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub carry_rot_scale: f64,
    /// While the task reports carrying, the along-x position noise std of both pads (the
    /// layer's depth, already `sigma_x_scale` of σ) is scaled by this as well (1: unchanged;
    /// not written at 1). The traces of the proposal-free late drops show the clamp 4–9 cm
    /// off the box's centre in x through the carry; x noise at 0.3 σ corrects it slowly.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub carry_x_scale: f64,
    /// Stall mode (s): > 0 scales every noise std by `stall_sigma_scale`, and turns PS's
    /// margin off, while the task reports no progress for this long (the singulation: the
    /// focus box dragged less than 5 mm further outward in phase 1). 0: off (not written).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub stall_s: f64,
    /// Scale on every noise std in stall mode (1: unchanged; not written at 1).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub stall_sigma_scale: f64,
    /// The warm-start anchor's radius in stall mode (m; 0: `anchor_m` as always; not
    /// written at 0).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub stall_anchor_m: f64,
    /// Predictive Sampling keeps the nominal unless a candidate's cost is lower by this
    /// share of the nominal's (0: the plain argmax).
    pub ps_margin: f64,
    /// Predictive Sampling only: the task stage from which `ps_margin` applies (before it,
    /// the plain argmax).
    pub ps_margin_from: MarginFrom,
    /// Predictive Sampling only: > 0 measures the margin against the candidates' spread
    /// instead of the nominal's cost: the nominal stays unless the best candidate is cheaper
    /// by this many robust standard deviations (1.4826 × the median absolute deviation) of
    /// the iteration's costs that did not diverge. 0 (the default): `ps_margin` × |nominal
    /// cost|. `ps_margin_from` decides when either applies. (Not written when 0, so that
    /// the configs' hashes stay those from before the key.)
    #[serde(default, skip_serializing_if = "is_zero")]
    pub ps_margin_spread: f64,
    /// Warm-start anchor (m): > 0 translates each pad's knot positions of the shifted plan
    /// so that its first knot lies at most this far from the pad's measured position (the
    /// plan's anti-windup: a target the arm cannot reach stops drifting away from it). 0:
    /// off (and then not written, as `ps_margin_spread`).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub anchor_m: f64,
    /// The task stage from which `anchor_m` applies (start: always; the stages as for
    /// `ps_margin_from`). `anchor_m` in every phase caps the drag's deep press; the carry's
    /// plans are wound up 10-44 cm past the pads (seed 201's traces), but anchoring them
    /// from the carry on lost the holds (docs/results.md). Not written at start.
    #[serde(default, skip_serializing_if = "is_start")]
    pub anchor_from: MarginFrom,
    pub proposals: bool,
    pub proposal_share: f64,
    pub eta_min: f64,
    pub eta_max: f64,
    pub lambda_init: f64,
    pub lambda_min: f64,
    pub lambda_max: f64,
    pub lambda_decrease: f64,
    pub lambda_increase: f64,
    pub elite_frac: f64,
    pub sigma_min: f64,
    /// CEM: the share of the previous Σ1 kept at each refit, on the variance:
    /// σ1² ← s σ1² + (1 − s) σ1_fit² (0: the paper's plain refit; not written at 0). With
    /// few elites the plain refit narrows Σ1 fast; smoothing slows that, as iCEM and PETS do.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub cem_smoothing: f64,
    pub workers: usize,
    /// Niceness (0–19) of the rollout threads: the 500 Hz plant thread (nice 0) preempts
    /// them when they share a core.
    pub nice: i32,
    pub seed: u64,
    /// `[planner.robust]`: candidates scored over model variants.
    #[serde(default)]
    pub robust: RobustConfig,
}

/// How `[planner.robust]` aggregates a candidate's costs over the model variants.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum Risk {
    /// The mean over the variants.
    #[default]
    Mean,
    /// The worst variant.
    Worst,
    /// CVaR_α: the mean of the worst ⌈α K⌉ variants.
    Cvar,
}

impl Risk {
    /// The config spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Risk::Mean => "mean",
            Risk::Worst => "worst",
            Risk::Cvar => "cvar",
        }
    }
}

/// `[planner.robust]`: each candidate is rolled out on K model variants (the nominal model
/// and K − 1 drawn from the ranges), and its cost is their mean, worst or CVaR_α.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RobustConfig {
    pub variants: usize,
    pub risk: Risk,
    pub alpha: f64,
    pub mass_scale: [f64; 2],
    pub friction_scale: [f64; 2],
    pub size_scale: [f64; 2],
    pub bank: usize,
}

impl Default for RobustConfig {
    fn default() -> Self {
        RobustConfig {
            variants: 0,
            risk: Risk::Mean,
            alpha: 0.5,
            mass_scale: [0.5, 2.0],
            friction_scale: [0.7, 1.3],
            size_scale: [1.0, 1.0],
            bank: 4,
        }
    }
}

impl RobustConfig {
    /// Rollouts per candidate (1 when off).
    pub fn per_candidate(&self) -> usize {
        self.variants.max(1)
    }
}

impl PlannerConfig {
    /// Worker threads actually used (0 → available cores).
    pub fn effective_workers(&self) -> usize {
        if self.workers == 0 {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        } else {
            self.workers
        }
    }
    /// Time spanned by the knots (s): `horizon_s × knot_span_frac`; the rollout then holds
    /// the last knot for the rest of the horizon, so the last knot's effect is scored.
    pub fn knot_span_s(&self) -> f64 {
        self.horizon_s * self.knot_span_frac
    }
    /// Rollout steps per candidate.
    pub fn horizon_steps(&self) -> usize {
        ((self.horizon_s / self.dt_s).round() as usize).max(1)
    }
}

/// `[cost.weights]`: one weight per paper term.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct CostWeights {
    pub reach_left: f64,
    pub reach_right: f64,
    pub bring: f64,
    pub opposite_contact: f64,
    pub surface_alignment: f64,
    pub anti_parallel: f64,
    pub y_difference: f64,
    pub careful: f64,
    pub pallet: f64,
}

/// `[cost.shaping]`: the optional two-phase task shaping (see `config/default.toml`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ShapingConfig {
    pub enabled: bool,
    pub phase_switch: bool,
    pub phase_return: bool,
    pub overhang: f64,
    pub overhang_target_m: f64,
    pub under: f64,
    pub tilt: f64,
    pub phase2_bring: f64,
    pub phase2_tilt: f64,
    pub phase2_under: f64,
    pub switch_travel_m: f64,
    pub ledge_ref_m: f64,
    pub switch_under_m: f64,
    pub under_gap_m: f64,
    pub press_m: f64,
    pub drag_m: f64,
    pub press: f64,
    pub press_force_n: f64,
    pub phase2_grip: f64,
    pub grip_force_n: f64,
    pub phase2_centre: f64,
    pub over: f64,
    pub phase2_over: f64,
    pub phase2_support_centre: bool,
}

/// `[cost]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct CostConfig {
    pub careful_allow_arm_focus_contact: bool,
    pub terminal_scale: f64,
    pub contact_range_m: f64,
    pub pallet_scale_per_m: f64,
    pub obstacle_scale_per_m: f64,
    pub fall_cost: f64,
    pub shaping: ShapingConfig,
    pub weights: CostWeights,
}

/// `[controller]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ControllerConfig {
    pub stiffness_pos: f64,
    pub damping_pos: f64,
    pub stiffness_rot: f64,
    pub damping_rot: f64,
    pub nullspace_stiffness: f64,
    pub nullspace_damping: f64,
    pub torque_limits: [f64; 7],
    pub filter_cutoff_hz: f64,
}

/// `[plant]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct PlantConfig {
    pub rate_hz: f64,
    pub spin_s: f64,
    pub max_plan_age_s: f64,
    /// SCHED_FIFO priority (1–99) of the realtime plant thread; 0 = the normal scheduler.
    pub rt_priority: i32,
    /// The plant's model where it differs from the planner's.
    pub model: PlantModelConfig,
}

/// `[plant.model]`: overrides of the plant's model only (0 = as `[scene]`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct PlantModelConfig {
    pub box_mass_kg: f64,
    pub box_friction: f64,
    pub box_size_m: f64,
    pub pad_friction: f64,
}

/// `[mismatch]`: per-episode scales of the plant's model, `[lo, hi]` each.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct MismatchConfig {
    pub mass_scale: [f64; 2],
    pub friction_scale: [f64; 2],
}

/// `[estimate]`: the planner's view of the plant state.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct EstimateConfig {
    pub pose_noise_m: f64,
    pub pose_noise_rad: f64,
    pub delay_s: f64,
    pub rate_hz: f64,
}

/// Timing modes of the agent.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum TimingMode {
    /// Plant at 500 Hz on the wall clock; planner replans back to back.
    Realtime,
    /// Lockstep: the plant advances by each replan's measured compute time.
    Measured,
    /// Lockstep with a deterministic compute-time model.
    Modeled,
}

impl TimingMode {
    /// The CLI/config spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            TimingMode::Realtime => "realtime",
            TimingMode::Measured => "measured",
            TimingMode::Modeled => "modeled",
        }
    }
}

impl std::str::FromStr for TimingMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "realtime" => Ok(TimingMode::Realtime),
            "measured" => Ok(TimingMode::Measured),
            "modeled" => Ok(TimingMode::Modeled),
            _ => Err(format!(
                "unknown timing mode `{s}` (realtime|measured|modeled)"
            )),
        }
    }
}

/// `[timing]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct TimingConfig {
    pub mode: TimingMode,
    pub steps_per_s: f64,
    pub overhead_s: f64,
    pub modeled_workers: usize,
}

/// `[episode]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct EpisodeConfig {
    pub duration_s: f64,
    pub goal_tolerance_m: f64,
    pub fall_height_m: f64,
    pub auto_reset: bool,
    pub scenario: usize,
}

/// `[viewer]`: the live Foxglove view of `singulate run`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ViewerConfig {
    /// Serve the live view (also `--viewer`).
    pub enabled: bool,
    /// `HOST:PORT` of its WebSocket server.
    pub addr: String,
}

/// `[fault]`: fault injection for tests and drills (all off by default).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct FaultConfig {
    pub stall_s: f64,
    pub diverge: bool,
    pub panic_worker: bool,
}

/// `[zenoh]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ZenohConfig {
    pub config: String,
    pub client_config: String,
    pub prefix: String,
    pub encoding: String,
    pub state_rate_hz: f64,
    /// SCHED_FIFO priority (1–98, below plant.rt_priority) of the threads on the command
    /// path: the daemon's Zenoh I/O and command loop, and `singulate client`'s; 0 = the
    /// normal scheduler.
    pub rt_priority: i32,
}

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

    /// Checks every value's range; the error names the key.
    pub fn validate(&self) -> ConfigResult<()> {
        validate_scene(&self.scene)?;
        validate_planner(&self.planner)?;
        validate_cost(&self.cost)?;
        validate_controller(&self.controller)?;
        validate_runtime(self)
    }
}

fn bad(key: &str, value: impl std::fmt::Display, reason: &str) -> ConfigError {
    ConfigError::Invalid {
        key: key.into(),
        value: value.to_string(),
        reason: reason.into(),
    }
}
fn range(key: &str, v: f64, lo: f64, hi: f64) -> ConfigResult<()> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(bad(
            key,
            v,
            &format!("must be a finite number in [{lo}, {hi}]"),
        ))
    }
}
fn finite3(key: &str, v: &[f64]) -> ConfigResult<()> {
    if v.iter().all(|x| x.is_finite() && x.abs() < 100.0) {
        Ok(())
    } else {
        Err(bad(
            key,
            format!("{v:?}"),
            "every component must be finite, |x| < 100",
        ))
    }
}
/// `[scene]`.
fn validate_scene(s: &SceneConfig) -> ConfigResult<()> {
    range("scene.box_size_m", s.box_size_m, 0.02, 0.5)?;
    range("scene.box_mass_kg", s.box_mass_kg, 0.01, 20.0)?;
    range("scene.box_friction", s.box_friction, 0.01, 3.0)?;
    range("scene.pad_friction", s.pad_friction, 0.01, 3.0)?;
    range("scene.layer_rows", s.layer_rows as f64, 1.0, 6.0)?;
    range("scene.layer_cols", s.layer_cols as f64, 1.0, 6.0)?;
    range("scene.box_gap_m", s.box_gap_m, 0.0, 0.05)?;
    for (i, v) in s.pallet_size_m.iter().enumerate() {
        range(&format!("scene.pallet_size_m[{i}]"), *v, 0.02, 3.0)?;
    }
    range("scene.pallet_mass_kg", s.pallet_mass_kg, 0.1, 100.0)?;
    finite3("scene.pallet_pos_m", &s.pallet_pos_m)?;
    finite3("scene.goal_pos_m", &s.goal_pos_m)?;
    finite3("scene.left_base_pos_m", &s.left_base_pos_m)?;
    finite3("scene.right_base_pos_m", &s.right_base_pos_m)?;
    for (i, v) in s.home_q_rad.iter().enumerate() {
        range(&format!("scene.home_q_rad[{i}]"), *v, -3.8, 3.8)?;
    }
    for (i, v) in s.home_q_near_rad.iter().enumerate() {
        range(&format!("scene.home_q_near_rad[{i}]"), *v, -3.8, 3.8)?;
    }
    for (i, v) in s.pad_size_m.iter().enumerate() {
        range(&format!("scene.pad_size_m[{i}]"), *v, 0.002, 0.5)?;
    }
    range("scene.detector_range_m", s.detector_range_m, 0.001, 0.5)?;
    range("scene.timestep_s", s.timestep_s, 1e-4, 0.02)?;
    range(
        "scene.solver_iterations",
        s.solver_iterations as f64,
        1.0,
        200.0,
    )?;
    Ok(())
}

/// `[planner]`.
fn validate_planner(p: &PlannerConfig) -> ConfigResult<()> {
    range("planner.rollouts", p.rollouts as f64, 2.0, 4096.0)?;
    range("planner.horizon_s", p.horizon_s, 0.01, 10.0)?;
    range("planner.dt_s", p.dt_s, 1e-4, 0.05)?;
    if p.dt_s > p.horizon_s {
        return Err(bad(
            "planner.dt_s",
            p.dt_s,
            "must not exceed planner.horizon_s",
        ));
    }
    range("planner.knots", p.knots as f64, 2.0, 64.0)?;
    range("planner.knot_span_frac", p.knot_span_frac, 0.1, 1.0)?;
    range("planner.sigma1", p.sigma1, 0.0, 1.0)?;
    range("planner.sigma1_rot", p.sigma1_rot, 0.0, 3.2)?;
    range("planner.sigma2", p.sigma2, 0.0, 2.0)?;
    range("planner.sigma2_rot", p.sigma2_rot, 0.0, 6.3)?;
    if p.sigma2 < p.sigma1 {
        return Err(bad("planner.sigma2", p.sigma2, "must be >= planner.sigma1"));
    }
    if p.sigma2_rot < p.sigma1_rot {
        return Err(bad(
            "planner.sigma2_rot",
            p.sigma2_rot,
            "must be >= planner.sigma1_rot",
        ));
    }
    range("planner.p_explore", p.p_explore, 0.0, 1.0)?;
    range("planner.sigma_x_scale", p.sigma_x_scale, 0.0, 10.0)?;
    range("planner.eta_min", p.eta_min, 1.0, 1e6)?;
    range("planner.eta_max", p.eta_max, 1.0, 1e6)?;
    if p.eta_max < p.eta_min {
        return Err(bad(
            "planner.eta_max",
            p.eta_max,
            "must be >= planner.eta_min",
        ));
    }
    range("planner.lambda_min", p.lambda_min, 1e-12, 1e12)?;
    range("planner.lambda_max", p.lambda_max, 1e-12, 1e12)?;
    if p.lambda_max < p.lambda_min {
        return Err(bad(
            "planner.lambda_max",
            p.lambda_max,
            "must be >= planner.lambda_min",
        ));
    }
    range(
        "planner.lambda_init",
        p.lambda_init,
        p.lambda_min,
        p.lambda_max,
    )?;
    range("planner.lambda_decrease", p.lambda_decrease, 0.01, 0.999)?;
    range("planner.lambda_increase", p.lambda_increase, 1.001, 100.0)?;
    range("planner.elite_frac", p.elite_frac, 0.0, 1.0)?;
    range("planner.sigma_min", p.sigma_min, 0.0, 1.0)?;
    range("planner.cem_smoothing", p.cem_smoothing, 0.0, 0.99)?;
    range("planner.hold_sigma_scale", p.hold_sigma_scale, 0.01, 1.0)?;
    range("planner.stall_s", p.stall_s, 0.0, 600.0)?;
    range("planner.stall_sigma_scale", p.stall_sigma_scale, 0.1, 10.0)?;
    range("planner.carry_rot_scale", p.carry_rot_scale, 0.01, 1.0)?;
    range("planner.carry_x_scale", p.carry_x_scale, 0.1, 10.0)?;
    range("planner.stall_anchor_m", p.stall_anchor_m, 0.0, 1.0)?;
    range("planner.ps_margin", p.ps_margin, 0.0, 0.5)?;
    range("planner.ps_margin_spread", p.ps_margin_spread, 0.0, 10.0)?;
    range("planner.anchor_m", p.anchor_m, 0.0, 1.0)?;
    range("planner.proposal_share", p.proposal_share, 0.0, 1.0)?;
    if p.proposal_share > 0.0 && p.alternate_arms {
        return Err(bad(
            "planner.proposal_share",
            p.proposal_share,
            "needs planner.alternate_arms = false (the importance weights need a \
             full-support sampling density)",
        ));
    }
    range("planner.workers", p.workers as f64, 0.0, 256.0)?;
    range("planner.nice", p.nice as f64, 0.0, 19.0)?;
    validate_robust(&p.robust)
}

/// `[planner.robust]`.
fn validate_robust(r: &RobustConfig) -> ConfigResult<()> {
    range("planner.robust.variants", r.variants as f64, 0.0, 16.0)?;
    range("planner.robust.bank", r.bank as f64, 1.0, 16.0)?;
    if !(r.alpha > 0.0 && r.alpha <= 1.0) {
        return Err(bad("planner.robust.alpha", r.alpha, "must be in (0, 1]"));
    }
    for (key, [lo, hi], (min, max)) in [
        ("planner.robust.mass_scale", r.mass_scale, (0.05, 20.0)),
        (
            "planner.robust.friction_scale",
            r.friction_scale,
            (0.05, 5.0),
        ),
        ("planner.robust.size_scale", r.size_scale, (0.5, 1.0)),
    ] {
        range(&format!("{key}[0]"), lo, min, max)?;
        range(&format!("{key}[1]"), hi, min, max)?;
        if hi < lo {
            return Err(bad(&format!("{key}[1]"), hi, "must be >= the lower bound"));
        }
    }
    Ok(())
}

/// `[cost]`, its shaping and its weights.
fn validate_cost(c: &CostConfig) -> ConfigResult<()> {
    range("cost.terminal_scale", c.terminal_scale, 0.0, 1e4)?;
    range("cost.contact_range_m", c.contact_range_m, 0.0, 0.5)?;
    range("cost.pallet_scale_per_m", c.pallet_scale_per_m, 0.0, 1e6)?;
    range(
        "cost.obstacle_scale_per_m",
        c.obstacle_scale_per_m,
        0.0,
        1e6,
    )?;
    range("cost.fall_cost", c.fall_cost, 0.0, 1e6)?;
    let sh = &c.shaping;
    for (k, v, hi) in [
        ("overhang", sh.overhang, 1e4),
        ("overhang_target_m", sh.overhang_target_m, 0.5),
        ("under", sh.under, 1e4),
        ("tilt", sh.tilt, 1e4),
        ("phase2_bring", sh.phase2_bring, 1e4),
        ("phase2_tilt", sh.phase2_tilt, 1e4),
        ("phase2_under", sh.phase2_under, 1e4),
        ("switch_travel_m", sh.switch_travel_m, 0.5),
        ("switch_under_m", sh.switch_under_m, 0.5),
        ("under_gap_m", sh.under_gap_m, 0.2),
        ("press_m", sh.press_m, 0.1),
        ("drag_m", sh.drag_m, 0.2),
        ("press", sh.press, 1e4),
        ("phase2_grip", sh.phase2_grip, 1e4),
        ("phase2_centre", sh.phase2_centre, 1e4),
        ("over", sh.over, 1e4),
        ("phase2_over", sh.phase2_over, 1e4),
    ] {
        range(&format!("cost.shaping.{k}"), v, 0.0, hi)?;
    }
    range("cost.shaping.ledge_ref_m", sh.ledge_ref_m, -0.5, 0.5)?;
    range("cost.shaping.press_force_n", sh.press_force_n, 0.1, 1e3)?;
    range("cost.shaping.grip_force_n", sh.grip_force_n, 0.1, 1e3)?;
    let w = &c.weights;
    for (k, v) in [
        ("reach_left", w.reach_left),
        ("reach_right", w.reach_right),
        ("bring", w.bring),
        ("opposite_contact", w.opposite_contact),
        ("surface_alignment", w.surface_alignment),
        ("anti_parallel", w.anti_parallel),
        ("y_difference", w.y_difference),
        ("careful", w.careful),
        ("pallet", w.pallet),
    ] {
        range(&format!("cost.weights.{k}"), v, 0.0, 1e4)?;
    }
    Ok(())
}

/// `[controller]`.
fn validate_controller(k: &ControllerConfig) -> ConfigResult<()> {
    range("controller.stiffness_pos", k.stiffness_pos, 0.0, 1e5)?;
    range("controller.damping_pos", k.damping_pos, 0.0, 1e4)?;
    range("controller.stiffness_rot", k.stiffness_rot, 0.0, 1e4)?;
    range("controller.damping_rot", k.damping_rot, 0.0, 1e3)?;
    range(
        "controller.nullspace_stiffness",
        k.nullspace_stiffness,
        0.0,
        1e3,
    )?;
    range(
        "controller.nullspace_damping",
        k.nullspace_damping,
        0.0,
        1e3,
    )?;
    for (i, v) in k.torque_limits.iter().enumerate() {
        range(&format!("controller.torque_limits[{i}]"), *v, 0.0, 1000.0)?;
    }
    range(
        "controller.filter_cutoff_hz",
        k.filter_cutoff_hz,
        0.01,
        1000.0,
    )?;
    Ok(())
}

/// `[plant.model]`, `[mismatch]` and `[estimate]`.
fn validate_plant_model(c: &Config) -> ConfigResult<()> {
    let m = &c.plant.model;
    for (k, v, lo, hi) in [
        ("box_mass_kg", m.box_mass_kg, 0.01, 20.0),
        ("box_friction", m.box_friction, 0.01, 3.0),
        ("box_size_m", m.box_size_m, 0.02, 0.5),
        ("pad_friction", m.pad_friction, 0.01, 3.0),
    ] {
        if v != 0.0 {
            let key = format!("plant.model.{k}");
            range(&key, v, lo, hi).map_err(|_| {
                bad(
                    &key,
                    v,
                    &format!("must be 0 (as [scene]) or in [{lo}, {hi}]"),
                )
            })?;
        }
    }
    for (k, [lo, hi]) in [
        ("mass_scale", c.mismatch.mass_scale),
        ("friction_scale", c.mismatch.friction_scale),
    ] {
        let key = format!("mismatch.{k}");
        range(&key, lo, 0.1, 10.0)?;
        range(&key, hi, lo, 10.0)?;
    }
    let e = &c.estimate;
    range("estimate.pose_noise_m", e.pose_noise_m, 0.0, 0.1)?;
    range("estimate.pose_noise_rad", e.pose_noise_rad, 0.0, 1.0)?;
    range("estimate.delay_s", e.delay_s, 0.0, 1.0)?;
    range("estimate.rate_hz", e.rate_hz, 0.0, 1000.0)
}

/// `[plant]`, `[timing]`, `[episode]`, `[zenoh]` and `[fault]`.
fn validate_runtime(c: &Config) -> ConfigResult<()> {
    range("plant.rate_hz", c.plant.rate_hz, 1.0, 5000.0)?;
    range("plant.spin_s", c.plant.spin_s, 0.0, 0.01)?;
    range("plant.rt_priority", c.plant.rt_priority as f64, 0.0, 99.0)?;
    range("plant.max_plan_age_s", c.plant.max_plan_age_s, 0.001, 1e6)?;
    validate_plant_model(c)?;
    range("timing.steps_per_s", c.timing.steps_per_s, 1.0, 1e9)?;
    range("timing.overhead_s", c.timing.overhead_s, 0.0, 10.0)?;
    range(
        "timing.modeled_workers",
        c.timing.modeled_workers as f64,
        1.0,
        1024.0,
    )?;

    let e = &c.episode;
    range("episode.duration_s", e.duration_s, 0.01, 86400.0)?;
    range("episode.goal_tolerance_m", e.goal_tolerance_m, 0.001, 1.0)?;
    range("episode.fall_height_m", e.fall_height_m, -10.0, 10.0)?;
    let nbox = c.scene.layer_rows * c.scene.layer_cols;
    if e.scenario >= nbox {
        return Err(bad(
            "episode.scenario",
            e.scenario,
            &format!("must be < {nbox} (boxes in the layer)"),
        ));
    }
    let z = &c.zenoh;
    if z.prefix.is_empty() || z.prefix.contains(['*', '$', '#', '?']) || z.prefix.ends_with('/') {
        return Err(bad(
            "zenoh.prefix",
            &z.prefix,
            "must be a non-empty key expression without wildcards or a trailing /",
        ));
    }
    if z.encoding != "protobuf" && z.encoding != "json" {
        return Err(bad(
            "zenoh.encoding",
            &z.encoding,
            "must be protobuf or json",
        ));
    }
    range("zenoh.state_rate_hz", z.state_rate_hz, 0.1, 1000.0)?;
    range("zenoh.rt_priority", z.rt_priority as f64, 0.0, 98.0)?;
    if z.rt_priority > 0 && z.rt_priority >= c.plant.rt_priority {
        return Err(bad(
            "zenoh.rt_priority",
            z.rt_priority.to_string(),
            &format!(
                "must be below plant.rt_priority ({}): the plant's ticks come before the \
                 command path (set both, or zenoh.rt_priority = 0)",
                c.plant.rt_priority
            ),
        ));
    }
    range("fault.stall_s", c.fault.stall_s, 0.0, 60.0)?;
    let a = &c.viewer.addr;
    let port_ok = a
        .rsplit_once(':')
        .map_or(a.as_str(), |(_, p)| p)
        .parse::<u16>()
        .is_ok();
    if !port_ok {
        return Err(bad(
            "viewer.addr",
            a,
            "must be HOST:PORT or PORT, e.g. 127.0.0.1:8765",
        ));
    }
    Ok(())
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
            "planner.stall_sigma_scale",
            "planner.anchor_m",
            "planner.anchor_from",
            "planner.stall_anchor_m",
            "planner.ps_margin_spread",
        ] {
            let v = c.get(key).unwrap_or_else(|| panic!("{key} unknown"));
            let back = c.with(key, v).unwrap();
            assert_eq!(back.hash_hex(), c.hash_hex(), "{key} at its off value");
        }
        let set = c
            .with("planner.carry_rot_scale", toml::Value::Float(0.3))
            .unwrap();
        assert_eq!(set.planner.carry_rot_scale, 0.3);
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
        let e = Config::load(None, &["planner.nice=-5".into()]).unwrap_err();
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
