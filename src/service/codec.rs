//! Decoding and validating command payloads: protobuf, or JSON when the sample's encoding
//! is `application/json`. Every failure names what was wrong.

use super::proto;
use crate::cell::scene::SceneIndex;
use crate::mujoco::{Model, ObjKind};
use crate::sim::Command;

/// Largest accepted command payload (bytes).
pub const MAX_PAYLOAD: usize = 64 * 1024;
/// Largest accepted force (N) and torque (N m) of a wrench perturbation.
pub const MAX_FORCE_N: f64 = 500.0;
/// Largest accepted torque (N m).
pub const MAX_TORQUE_NM: f64 = 100.0;
/// Longest wrench (s).
pub const MAX_WRENCH_S: f64 = 10.0;

/// Decodes `bytes` as `T`, as JSON if `json`, else protobuf. Strict both ways: a field the
/// message does not have is refused, naming it and the fields the message has.
pub fn decode<T>(bytes: &[u8], json: bool) -> Result<T, String>
where
    T: prost::Message + Default + serde::de::DeserializeOwned + proto::Fields,
{
    if bytes.len() > MAX_PAYLOAD {
        return Err(format!(
            "payload of {} bytes exceeds the {MAX_PAYLOAD}-byte limit",
            bytes.len()
        ));
    }
    if json {
        // serde names the unknown field and lists the expected ones.
        serde_json::from_slice(bytes).map_err(|e| format!("invalid JSON: {e}"))
    } else {
        let m = T::decode(bytes).map_err(|e| format!("invalid protobuf: {e}"))?;
        match unknown_tags(bytes, T::FIELDS) {
            Some(tag) => Err(format!(
                "invalid protobuf: unknown field number {tag}; the message has {}",
                field_list(T::FIELDS)
            )),
            None => Ok(m),
        }
    }
}

fn field_list(fields: &[(u32, &str)]) -> String {
    let v: Vec<String> = fields.iter().map(|(t, n)| format!("{n} = {t}")).collect();
    v.join(", ")
}

/// The first top-level field number in the protobuf `bytes` that is not in `fields`
/// (the payload already decoded, so its framing is valid).
fn unknown_tags(bytes: &[u8], fields: &[(u32, &str)]) -> Option<u64> {
    fn varint(b: &[u8], at: &mut usize) -> Option<u64> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let byte = *b.get(*at)?;
            *at += 1;
            v |= ((byte & 0x7f) as u64) << shift;
            if byte & 0x80 == 0 {
                return Some(v);
            }
        }
        None
    }
    let mut at = 0;
    while at < bytes.len() {
        let key = varint(bytes, &mut at)?;
        let tag = key >> 3;
        if !fields.iter().any(|(t, _)| *t as u64 == tag) {
            return Some(tag);
        }
        match key & 7 {
            0 => {
                varint(bytes, &mut at)?;
            }
            1 => at += 8,
            2 => at += varint(bytes, &mut at)? as usize,
            5 => at += 4,
            _ => return Some(tag),
        }
    }
    None
}

/// Encodes `m` as JSON or protobuf.
pub fn encode<T: prost::Message + serde::Serialize>(m: &T, json: bool) -> Vec<u8> {
    if json {
        serde_json::to_vec(m).unwrap_or_default()
    } else {
        m.encode_to_vec()
    }
}

fn vec3(v: &[f64], what: &str, max_abs: f64) -> Result<[f64; 3], String> {
    if v.len() != 3 {
        return Err(format!("{what}: expected 3 numbers, got {}", v.len()));
    }
    if let Some(x) = v.iter().find(|x| !x.is_finite() || x.abs() > max_abs) {
        return Err(format!(
            "{what}: {x} is not a finite number with |x| <= {max_abs}"
        ));
    }
    Ok([v[0], v[1], v[2]])
}

/// Validates a goal.
pub fn goal(m: &proto::Goal) -> Result<Command, String> {
    Ok(Command::Goal(vec3(&m.pos, "goal.pos", 5.0)?))
}

/// Validates a command's schedule: an episode time in [0, 86400] s, or none (at once).
pub fn at_episode_s(at: Option<f64>) -> Result<Option<f64>, String> {
    match at {
        Some(t) if !(t.is_finite() && (0.0..=86_400.0).contains(&t)) => Err(format!(
            "goal.at_episode_s = {t}: must be an episode time in [0, 86400] s"
        )),
        at => Ok(at),
    }
}

/// Validates a reset against the layer size.
pub fn reset(m: &proto::Reset, nbox: usize, current: usize) -> Result<Command, String> {
    let s = m.scenario.map(|s| s as usize).unwrap_or(current);
    if s >= nbox {
        return Err(format!(
            "reset.scenario {s} out of range: the layer has {nbox} boxes (0..{})",
            nbox - 1
        ));
    }
    Ok(Command::Reset { scenario: s })
}

/// Validates a perturbation: a wrench when `force`/`torque` are given, else a pose reset
/// of a free body (a box or the pallet).
pub fn perturb(m: &proto::Perturb, model: &Model, idx: &SceneIndex) -> Result<Command, String> {
    let body = model
        .id(ObjKind::Body, &m.body)
        .map_err(|_| format!("perturb.body `{}`: no such body", m.body))?;
    if body == 0 {
        return Err("perturb.body: the world cannot be perturbed".into());
    }
    if !m.force.is_empty() || !m.torque.is_empty() {
        let f = if m.force.is_empty() {
            [0.0; 3]
        } else {
            vec3(&m.force, "perturb.force", MAX_FORCE_N)?
        };
        let t = if m.torque.is_empty() {
            [0.0; 3]
        } else {
            vec3(&m.torque, "perturb.torque", MAX_TORQUE_NM)?
        };
        if !(m.duration_s.is_finite() && m.duration_s > 0.0 && m.duration_s <= MAX_WRENCH_S) {
            return Err(format!(
                "perturb.duration_s {} must be in (0, {MAX_WRENCH_S}]",
                m.duration_s
            ));
        }
        return Ok(Command::Wrench {
            body,
            wrench: [f[0], f[1], f[2], t[0], t[1], t[2]],
            duration_s: m.duration_s,
        });
    }
    if m.pos.is_empty() {
        return Err("perturb: give force/torque (a wrench) or pos (a pose reset)".into());
    }
    let (qpos_adr, dof_adr) = if body == idx.pallet_body {
        (idx.pallet_qpos, idx.pallet_dof)
    } else if let Some(k) = idx.box_body.iter().position(|b| *b == body) {
        (idx.box_qpos[k], idx.box_dof[k])
    } else {
        return Err(format!(
            "perturb.body `{}`: pose resets apply to free bodies (boxes, pallet)",
            m.body
        ));
    };
    let pos = vec3(&m.pos, "perturb.pos", 5.0)?;
    let quat = if m.quat.is_empty() {
        [1.0, 0.0, 0.0, 0.0]
    } else {
        if m.quat.len() != 4 || m.quat.iter().any(|x| !x.is_finite()) {
            return Err("perturb.quat: expected 4 finite numbers (w, x, y, z)".into());
        }
        let n = m.quat.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n < 1e-6 {
            return Err("perturb.quat: zero quaternion".into());
        }
        [m.quat[0], m.quat[1], m.quat[2], m.quat[3]]
    };
    let linvel = if m.linvel.is_empty() {
        [0.0; 3]
    } else {
        vec3(&m.linvel, "perturb.linvel", 20.0)?
    };
    let angvel = if m.angvel.is_empty() {
        [0.0; 3]
    } else {
        vec3(&m.angvel, "perturb.angvel", 50.0)?
    };
    Ok(Command::BodyState {
        qpos_adr,
        dof_adr,
        pos,
        quat,
        linvel,
        angvel,
    })
}

/// Keys that may be changed while the daemon runs.
pub fn live_settable(key: &str) -> Result<(), String> {
    let ok = key.starts_with("cost.")
        || key.starts_with("controller.")
        || key.starts_with("fault.")
        || key.starts_with("adapt.")
        || (key.starts_with("planner.")
            && key != "planner.workers"
            && key != "planner.nice"
            && !key.starts_with("planner.robust"));
    if ok {
        Ok(())
    } else {
        Err(format!("`{key}` cannot be changed live (only cost.*, planner.* except planner.workers, planner.nice and planner.robust.*, controller.*, fault.*, adapt.*); restart with --set"))
    }
}

/// Every live-settable key of `cfg` (dotted) with its value, in the configuration's order.
pub fn live_values(cfg: &crate::config::Config) -> Vec<(String, toml::Value)> {
    let mut out = Vec::new();
    flatten("", &cfg.to_value(), &mut out);
    out.retain(|(k, _)| live_settable(k).is_ok());
    out
}

fn flatten(prefix: &str, v: &toml::Value, out: &mut Vec<(String, toml::Value)>) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, v, out);
            }
        }
        other => out.push((prefix.to_string(), other.clone())),
    }
}
