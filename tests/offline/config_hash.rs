//! The configuration's hash (recorded in every result file as `config_hash`) pinned for the
//! default and the shipped configs: a change to the config types that changes what
//! serializes (a key, a default, the keys' order, a `skip_serializing_if`) shows up here.

use singulate::config::Config;
use std::path::Path;

fn at(p: &str) -> Config {
    Config::load(Some(Path::new(p)), &[]).unwrap_or_else(|e| panic!("{p}: {e}"))
}

/// `Config::default()` and the shipped files hash as pinned; with rate holding off
/// (`planner.keep_reference_rate = false`, N fixed) each hashes to the value the result files
/// run before that default carry (the key is not written when false, and the floor
/// `rollouts_min` is not written at its default).
#[test]
fn the_shipped_configs_hash_as_pinned() {
    let mut stale = Vec::new();
    let default = Config::default().hash_hex();
    if default != "1a0b25e4230c5bc4" {
        stale.push(format!("Config::default(): {default}"));
    }
    let fixed = |p: &str| {
        let mut c = at(p);
        c.planner.keep_reference_rate = false;
        c.hash_hex()
    };
    for (path, hash, fixed_n) in [
        (
            "config/default.toml",
            "1a0b25e4230c5bc4",
            "b43367b4b5a2a577",
        ),
        (
            "config/no_proposals.toml",
            "69230bb6235b6771",
            "3a3b4930f30cac4c",
        ),
        ("config/paper.toml", "202b13f155ac7a2f", "2930e8590b4cf62a"),
        ("config/stiff.toml", "6ef0617487e0eccf", "b4f17b1561403f6c"),
        (
            "config/ladder/rung1_shaping.toml",
            "5e3ab173e5c01e45",
            "29b68a616c13f548",
        ),
        (
            "config/ladder/rung2_phases.toml",
            "11aaa1d0d77b3499",
            "d87e92c015d36e64",
        ),
        (
            "config/ladder/rung3_sampling.toml",
            "e287bf52df16bda5",
            "e9513c938141dee8",
        ),
        (
            "config/ladder/rung4_mppi39.toml",
            "28055b1215702400",
            "8520ba8f6ee9fa1f",
        ),
    ] {
        let got = at(path).hash_hex();
        if got != hash {
            stale.push(format!("{path}: {got} (pinned {hash})"));
        }
        let got = fixed(path);
        if got != fixed_n {
            stale.push(format!("{path} with N fixed: {got} (pinned {fixed_n})"));
        }
    }
    assert!(stale.is_empty(), "hashes changed: {stale:#?}");
}

/// The hash is the FNV-1a of `toml::to_string`, so the serialized text is pinned with it;
/// it also round-trips to the same config.
#[test]
fn the_default_serializes_and_reads_back() {
    let d = Config::default();
    let text = toml::to_string(&d).unwrap();
    let back = Config::from_toml_str(&text).unwrap();
    assert_eq!(back, d);
    assert_eq!(back.hash_hex(), d.hash_hex());
}
