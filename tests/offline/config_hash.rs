//! The configuration's hash (recorded in every result file as `config_hash`) pinned for the
//! default and the shipped configs: a change to the config types that changes what
//! serializes (a key, a default, the keys' order, a `skip_serializing_if`) shows up here.

use singulate::config::Config;
use std::path::Path;

fn at(p: &str) -> Config {
    Config::load(Some(Path::new(p)), &[]).unwrap_or_else(|e| panic!("{p}: {e}"))
}

/// `Config::default()` and the shipped files hash to the values their result files carry.
#[test]
fn the_shipped_configs_hash_as_pinned() {
    assert_eq!(Config::default().hash_hex(), "8c48214e1ab915ca", "default");
    for (path, hash) in [
        ("config/default.toml", "8c48214e1ab915ca"),
        ("config/no_proposals.toml", "37e7f99da1a4565e"),
        ("config/paper.toml", "fe2c680b33dba3fd"),
        ("config/stiff.toml", "b4f17b1561403f6c"),
        ("config/ladder/rung1_shaping.toml", "1e09bae3fc281327"),
        ("config/ladder/rung2_phases.toml", "d87e92c015d36e64"),
        ("config/ladder/rung3_sampling.toml", "e9513c938141dee8"),
        ("config/ladder/rung4_mppi39.toml", "8520ba8f6ee9fa1f"),
    ] {
        assert_eq!(at(path).hash_hex(), hash, "{path}");
    }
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
