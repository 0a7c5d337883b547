//! Property-based fuzzing of every command/query decoder and validator: arbitrary bytes and
//! arbitrary (often absurd) field values never panic, and anything accepted is finite and in
//! range. CI runs the default 256 cases per property.

use proptest::prelude::*;
use singulate::cell::scene::Scene;
use singulate::config::Config;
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

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(-f64::INFINITY),
        Just(0.0),
        -1e12..1e12f64,
        -2.0..2.0f64
    ]
}

proptest! {
    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512), json in any::<bool>()) {
        let s = scene();
        if let Ok(m) = codec::decode::<proto::Goal>(&bytes, json) { if let Ok(c) = codec::goal(&m) { prop_assert!(finite(&c)); } }
        if let Ok(m) = codec::decode::<proto::Perturb>(&bytes, json) { if let Ok(c) = codec::perturb(&m, &s.model, &s.index) { prop_assert!(finite(&c)); } }
        if let Ok(m) = codec::decode::<proto::Reset>(&bytes, json) { if let Ok(c) = codec::reset(&m, 4, 0) { prop_assert!(finite(&c)); } }
        let _ = codec::decode::<proto::ParamsRequest>(&bytes, json);
    }

    #[test]
    fn absurd_goals_are_rejected_or_finite(pos in proptest::collection::vec(any_f64(), 0..6)) {
        let m = proto::Goal { header: None, id: 1, pos };
        match codec::goal(&m) {
            Ok(c) => prop_assert!(finite(&c)),
            Err(e) => prop_assert!(e.contains("goal.pos")),
        }
    }

    #[test]
    fn absurd_perturbations_are_rejected_or_finite(
        body in prop_oneof![Just("box0".to_string()), Just("pallet".to_string()), Just("left_link3".to_string()), "[a-z0-9_]{0,12}"],
        force in proptest::collection::vec(any_f64(), 0..5),
        pos in proptest::collection::vec(any_f64(), 0..5),
        quat in proptest::collection::vec(any_f64(), 0..6),
        duration_s in any_f64(),
    ) {
        let s = scene();
        let m = proto::Perturb { id: 1, body, force, pos, quat, duration_s, ..Default::default() };
        if let Ok(c) = codec::perturb(&m, &s.model, &s.index) {
            prop_assert!(finite(&c));
            if let Command::Wrench { wrench, duration_s, .. } = c {
                prop_assert!(wrench[..3].iter().all(|f| f.abs() <= codec::MAX_FORCE_N));
                prop_assert!(duration_s <= codec::MAX_WRENCH_S);
            }
        }
    }

    #[test]
    fn live_param_assignments_never_panic_and_what_is_accepted_validates(
        k in 0..live_keys().len(),
        value in prop_oneof![
            "[ -~]{0,20}",
            any_f64().prop_map(|v| format!("{v:?}")),
            (-1000i64..1000).prop_map(|v| v.to_string()),
            Just("true".to_string()),
            Just("false".to_string()),
        ],
    ) {
        let key = &live_keys()[k];
        prop_assert!(codec::live_settable(key).is_ok());
        if let Ok(n) = Config::default().with(key, singulate::config::parse_value(&value)) {
            prop_assert!(n.validate().is_ok(), "{key} = {value} accepted but invalid");
        }
    }
}
