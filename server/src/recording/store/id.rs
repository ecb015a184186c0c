//! Session (and run) ids: random v4 UUIDs, accepted only in their
//! canonical lowercase form, so a file name or object key built from one
//! can never leave the data dir or the key prefix.

use std::fmt;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A string that is not an id (its first 80 characters).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{0}` is not a valid id")]
pub struct InvalidId(pub String);

/// The id of a session or run: a v4 UUID, canonical lowercase hyphenated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SessionId(uuid::Uuid);

impl SessionId {
    /// A fresh random id.
    pub fn new() -> Self {
        Self(uuid::Uuid::new_v4())
    }

    /// Parse the canonical form only (36 characters, lowercase, hyphens):
    /// anything else — other UUID spellings included — is refused.
    pub fn parse(s: &str) -> Result<Self, InvalidId> {
        match uuid::Uuid::try_parse(s) {
            Ok(u) if s.len() == 36 && u.hyphenated().to_string() == s => Ok(Self(u)),
            _ => Err(InvalidId(s.chars().take(80).collect())),
        }
    }
}

impl Default for SessionId {
    fn default() -> Self {
        Self::new()
    }
}

impl fmt::Display for SessionId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.0.hyphenated(), f)
    }
}

impl Serialize for SessionId {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for SessionId {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        SessionId::parse(&s).map_err(serde::de::Error::custom)
    }
}

impl JsonSchema for SessionId {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Id".into()
    }

    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "type": "string",
            "format": "uuid",
            "pattern": "^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$",
            "description": "A UUID in canonical lowercase form"
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_canonical_ids_parse() {
        let id = SessionId::new();
        let s = id.to_string();
        assert_eq!(SessionId::parse(&s).ok(), Some(id));
        for bad in [
            s.to_uppercase(),
            s.replace('-', ""),
            format!("{{{s}}}"),
            format!("urn:uuid:{s}"),
            "../../etc/passwd".to_owned(),
            format!("{s}/../x"),
            format!("..%2F{s}"),
            String::new(),
        ] {
            assert!(SessionId::parse(&bad).is_err(), "{bad}");
        }
    }
}
