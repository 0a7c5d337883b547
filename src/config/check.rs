//! The range checks every section's validation shares; each error names the dotted key.

use super::{ConfigError, ConfigResult};

/// An invalid value of `key`, with the reason.
pub fn bad(key: &str, value: impl std::fmt::Display, reason: &str) -> ConfigError {
    ConfigError::Invalid {
        key: key.into(),
        value: value.to_string(),
        reason: reason.into(),
    }
}
/// `v` must be finite and in `[lo, hi]`.
pub fn range(key: &str, v: f64, lo: f64, hi: f64) -> ConfigResult<()> {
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
/// Every component finite and below 100 in magnitude.
pub fn finite3(key: &str, v: &[f64]) -> ConfigResult<()> {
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

/// Serde helpers for keys left out of the hash at their off values.
pub fn is_false(v: &bool) -> bool {
    !*v
}

/// `skip_serializing_if` for a key whose off value is 0.
pub fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// `skip_serializing_if` for a key whose off value is 1.
pub fn is_one(v: &f64) -> bool {
    *v == 1.0
}

/// `default` for a key whose off value is 1.
pub fn one() -> f64 {
    1.0
}
