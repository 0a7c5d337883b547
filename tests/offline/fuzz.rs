//! Property-based fuzzing of every command/query decoder and validator: arbitrary bytes and
//! arbitrary (often absurd) field values never panic, and anything accepted is finite and in
//! range. Each property runs [`CASES`] cases drawn from the project's seeded generator, so a
//! failure names its case and reproduces exactly.

use singulate::cell::scene::Scene;
use singulate::config::Config;
use singulate::rng::Rng;
use singulate::service::codec;
use singulate::service::proto;
use singulate::sim::Command;
use std::sync::OnceLock;

fn scene() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| Scene::build(&Config::default().scene, 0.002).unwrap())
}

/// Every dotted key of the default configuration that can be set live (the property draws
/// from these, so that its body runs on every case).
fn live_keys() -> &'static [String] {
    static K: OnceLock<Vec<String>> = OnceLock::new();
    K.get_or_init(|| {
        let all: Vec<String> = codec::live_values(&Config::default())
            .into_iter()
            .map(|(k, _)| k)
            .collect();
        assert!(all.len() > 30, "live-settable keys: {all:?}");
        all
    })
}

fn finite(c: &Command) -> bool {
    match c {
        Command::Goal(g) => g.iter().all(|v| v.is_finite()),
        Command::Wrench {
            wrench, duration_s, ..
        } => wrench.iter().all(|v| v.is_finite()) && duration_s.is_finite() && *duration_s > 0.0,
        Command::BodyState {
            pos,
            quat,
            linvel,
            angvel,
            ..
        } => pos
            .iter()
            .chain(quat)
            .chain(linvel)
            .chain(angvel)
            .all(|v| v.is_finite()),
        Command::Reset { scenario } => *scenario < 4,
        Command::Controller(_) | Command::InjectDivergence => true,
    }
}

/// Cases per property.
const CASES: u64 = 256;

/// Runs `property` on [`CASES`] generators seeded by the property's `name` and the case.
fn cases(name: &str, mut property: impl FnMut(&mut Rng) -> Result<(), String>) {
    let seed = name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    });
    for case in 0..CASES {
        let mut g = Rng::new(seed, case);
        if let Err(e) = property(&mut g) {
            panic!("{name}, case {case} (Rng::new({seed:#x}, {case})): {e}");
        }
    }
}

/// An index in `0..n`.
fn below(g: &mut Rng, n: usize) -> usize {
    (g.next_u64() % n.max(1) as u64) as usize
}

/// A float that is often absurd: NaN, ±inf, 0, huge or small.
fn any_f64(g: &mut Rng) -> f64 {
    match below(g, 6) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3 => 0.0,
        4 => -1e12 + 2e12 * g.uniform(),
        _ => -2.0 + 4.0 * g.uniform(),
    }
}

fn floats(g: &mut Rng, max_len: usize) -> Vec<f64> {
    (0..below(g, max_len)).map(|_| any_f64(g)).collect()
}

/// A string of up to `max_len` characters drawn from `alphabet`.
fn string(g: &mut Rng, alphabet: &[u8], max_len: usize) -> String {
    (0..below(g, max_len + 1))
        .map(|_| alphabet[below(g, alphabet.len())] as char)
        .collect()
}

fn check(ok: bool, what: impl FnOnce() -> String) -> Result<(), String> {
    if ok {
        Ok(())
    } else {
        Err(what())
    }
}

#[test]
fn random_bytes_never_panic() {
    let s = scene();
    cases("random_bytes_never_panic", |g| {
        let bytes: Vec<u8> = (0..below(g, 512)).map(|_| g.next_u64() as u8).collect();
        let json = g.next_u64() & 1 == 1;
        if let Ok(m) = codec::decode::<proto::Goal>(&bytes, json) {
            if let Ok(c) = codec::goal(&m) {
                check(finite(&c), || format!("{c:?}"))?;
            }
        }
        if let Ok(m) = codec::decode::<proto::Perturb>(&bytes, json) {
            if let Ok(c) = codec::perturb(&m, &s.model, &s.index) {
                check(finite(&c), || format!("{c:?}"))?;
            }
        }
        if let Ok(m) = codec::decode::<proto::Reset>(&bytes, json) {
            if let Ok(c) = codec::reset(&m, 4, 0) {
                check(finite(&c), || format!("{c:?}"))?;
            }
        }
        let _ = codec::decode::<proto::ParamsRequest>(&bytes, json);
        Ok(())
    });
}

#[test]
fn absurd_goals_are_rejected_or_finite() {
    cases("absurd_goals_are_rejected_or_finite", |g| {
        let m = proto::Goal {
            header: None,
            id: 1,
            pos: floats(g, 6),
            at_episode_s: None,
        };
        match codec::goal(&m) {
            Ok(c) => check(finite(&c), || format!("{c:?}"))?,
            Err(e) => check(e.contains("goal.pos"), || e)?,
        }
        let at = (g.next_u64() & 1 == 1).then(|| any_f64(g));
        match codec::at_episode_s(at) {
            Ok(Some(t)) => check(t.is_finite() && t >= 0.0, || format!("{t}")),
            Ok(None) => check(at.is_none(), || format!("{at:?} accepted as none")),
            Err(e) => check(e.contains("goal.at_episode_s"), || e),
        }
    });
}

#[test]
fn absurd_perturbations_are_rejected_or_finite() {
    let s = scene();
    cases("absurd_perturbations_are_rejected_or_finite", |g| {
        let body = match below(g, 4) {
            0 => "box0".to_string(),
            1 => "pallet".to_string(),
            2 => "left_link3".to_string(),
            _ => string(g, b"abcdefghijklmnopqrstuvwxyz0123456789_", 12),
        };
        let m = proto::Perturb {
            id: 1,
            body,
            force: floats(g, 5),
            pos: floats(g, 5),
            quat: floats(g, 6),
            duration_s: any_f64(g),
            ..Default::default()
        };
        if let Ok(c) = codec::perturb(&m, &s.model, &s.index) {
            check(finite(&c), || format!("{c:?}"))?;
            if let Command::Wrench {
                wrench, duration_s, ..
            } = c
            {
                check(
                    wrench[..3].iter().all(|f| f.abs() <= codec::MAX_FORCE_N),
                    || format!("{wrench:?}"),
                )?;
                check(duration_s <= codec::MAX_WRENCH_S, || {
                    format!("{duration_s}")
                })?;
            }
        }
        Ok(())
    });
}

#[test]
fn live_param_assignments_never_panic_and_what_is_accepted_validates() {
    let printable: Vec<u8> = (b' '..=b'~').collect();
    cases("live_param_assignments", |g| {
        let key = &live_keys()[below(g, live_keys().len())];
        let value = match below(g, 5) {
            0 => string(g, &printable, 20),
            1 => format!("{:?}", any_f64(g)),
            2 => (below(g, 2000) as i64 - 1000).to_string(),
            3 => "true".to_string(),
            _ => "false".to_string(),
        };
        check(codec::live_settable(key).is_ok(), || key.clone())?;
        if let Ok(n) = Config::default().with(key, singulate::config::parse_value(&value)) {
            check(n.validate().is_ok(), || {
                format!("{key} = {value} accepted but invalid")
            })?;
        }
        Ok(())
    });
}
