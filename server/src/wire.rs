//! How request values are read where serde's defaults are looser or
//! stricter than the JSON Schema the OpenAPI publishes:
//!
//! - a `kind` tag must be a string (serde's internally tagged enums also
//!   take a variant's index, so `{"kind": 0}` would pass as the first
//!   variant);
//! - a whole number may be written `5.0` (JSON Schema's `integer` is any
//!   number without a fractional part), below 2^64 (every such `f64` above
//!   2^53 is a whole number; it is taken as written).
//!
//! Use with `#[serde(deserialize_with = "…")]` on the fields that hold
//! such values.

use serde::de::{DeserializeOwned, Error};
use serde::{Deserialize, Deserializer};
use serde_json::Value;

/// 2^64: the first whole number a `u64` cannot hold.
const TWO_TO_64: f64 = 18_446_744_073_709_551_616.0;

fn tagged<T: DeserializeOwned, E: Error>(v: Value) -> Result<T, E> {
    if let Some(tag) = v.get("kind")
        && !tag.is_string()
    {
        return Err(E::custom(format!("`kind` must be a string, not `{tag}`")));
    }
    serde_json::from_value(v).map_err(E::custom)
}

/// A `kind`-tagged value.
pub fn kind_tagged<'de, D: Deserializer<'de>, T: DeserializeOwned>(d: D) -> Result<T, D::Error> {
    tagged(Value::deserialize(d)?)
}

/// An optional `kind`-tagged value (`null` is none).
pub fn kind_tagged_opt<'de, D: Deserializer<'de>, T: DeserializeOwned>(
    d: D,
) -> Result<Option<T>, D::Error> {
    match Option::<Value>::deserialize(d)? {
        None | Some(Value::Null) => Ok(None),
        Some(v) => tagged(v).map(Some),
    }
}

fn whole<E: Error>(v: &Value) -> Result<u64, E> {
    if let Some(n) = v.as_u64() {
        return Ok(n);
    }
    match v.as_f64() {
        Some(f) if f.fract() == 0.0 && (0.0..TWO_TO_64).contains(&f) => Ok(f as u64),
        _ => Err(E::custom(format!("expected a whole number ≥ 0, got `{v}`"))),
    }
}

/// A whole number (`5` or `5.0`) that fits a `u32`.
pub fn whole_u32<'de, D: Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    let n = whole::<D::Error>(&Value::deserialize(d)?)?;
    u32::try_from(n).map_err(D::Error::custom)
}

/// A whole number (`5` or `5.0`).
pub fn whole_usize<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    let n = whole::<D::Error>(&Value::deserialize(d)?)?;
    usize::try_from(n).map_err(D::Error::custom)
}

/// An optional whole number (`null` is none).
pub fn whole_u64_opt<'de, D: Deserializer<'de>>(d: D) -> Result<Option<u64>, D::Error> {
    match Option::<Value>::deserialize(d)? {
        None | Some(Value::Null) => Ok(None),
        Some(v) => whole(&v).map(Some),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, Deserialize)]
    #[serde(tag = "kind", rename_all = "snake_case")]
    enum Speed {
        Constant {
            kmh: f64,
        },
        Profile {
            #[serde(deserialize_with = "kind_tagged")]
            profile: Profile,
        },
    }

    #[derive(Debug, PartialEq, Deserialize)]
    #[serde(tag = "kind", rename_all = "snake_case")]
    enum Profile {
        Constant { speed_mps: f64 },
    }

    #[derive(Debug, Deserialize)]
    struct Probe {
        #[serde(default, deserialize_with = "kind_tagged_opt")]
        speed: Option<Speed>,
        #[serde(default, deserialize_with = "whole_u64_opt")]
        seed: Option<u64>,
    }

    fn probe(json: &str) -> Result<Probe, String> {
        serde_json::from_str(json).map_err(|e| e.to_string())
    }

    #[test]
    fn tags_must_be_strings() {
        let ok = probe(r#"{"speed": {"kind": "constant", "kmh": 40}}"#);
        assert_eq!(ok.map(|p| p.speed), Ok(Some(Speed::Constant { kmh: 40.0 })));
        let bad = probe(r#"{"speed": {"kind": 1, "kmh": 40}}"#);
        assert!(bad.is_err_and(|e| e.contains("`kind` must be a string")));
        // Nested: a profile's own tag.
        let nested =
            probe(r#"{"speed": {"kind": "profile", "profile": {"kind": 0, "speed_mps": 5}}}"#);
        assert!(nested.is_err_and(|e| e.contains("`kind` must be a string")));
        assert!(probe(r#"{"speed": null}"#).is_ok_and(|p| p.speed.is_none()));
        let fine = probe(
            r#"{"speed": {"kind": "profile", "profile": {"kind": "constant", "speed_mps": 5}}}"#,
        );
        assert_eq!(
            fine.map(|p| p.speed),
            Ok(Some(Speed::Profile {
                profile: Profile::Constant { speed_mps: 5.0 }
            }))
        );
    }

    #[test]
    fn whole_numbers_may_carry_a_zero_fraction() {
        let seed = |s: &str| probe(&format!(r#"{{"seed": {s}}}"#)).map(|p| p.seed);
        assert_eq!(seed("18548"), Ok(Some(18548)));
        assert_eq!(seed("18548.0"), Ok(Some(18548)));
        assert_eq!(seed("9007199254740992.0"), Ok(Some(1 << 53)));
        assert_eq!(seed("1.2e19"), Ok(Some(12_000_000_000_000_000_000)));
        assert_eq!(seed("null"), Ok(None));
        for bad in [
            "1.5",
            "-1",
            "-1.0",
            "1e300",
            "18446744073709551616.0",
            "\"7\"",
        ] {
            assert!(seed(bad).is_err(), "{bad}");
        }
    }
}
