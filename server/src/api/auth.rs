//! Who is calling: the bearer token (header, or `?token=` on WebSocket
//! URLs, which browsers cannot give headers) looked up in constant time
//! against every configured token, or the single local instructor when the
//! server runs unauthenticated on one machine. Also the access rules that
//! follow from a caller's role. Tokens are never logged.

use aide::OperationInput;
use axum::extract::FromRequestParts;
use axum::http::request::Parts;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use subtle::{ConditionallySelectable, ConstantTimeEq};

use super::AppState;
use super::config::{AuthConfig, AuthMode, Role, TokenEntry};
use super::error::ApiError;

/// The name every caller has in local mode.
pub const LOCAL_NAME: &str = "local";

/// An authenticated caller.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, JsonSchema)]
pub struct Caller {
    /// Name (owner of the sessions it creates).
    pub name: String,
    /// Role.
    pub role: Role,
}

impl Caller {
    /// Instructors see everything.
    pub fn is_instructor(&self) -> bool {
        self.role == Role::Instructor
    }

    /// May see (watch, download) something owned by `owner`.
    pub fn may_see(&self, owner: &str) -> bool {
        self.is_instructor() || self.name == owner
    }
}

/// The authenticator.
#[derive(Debug, Clone)]
pub struct Auth {
    mode: AuthMode,
    tokens: Vec<TokenEntry>,
}

impl Auth {
    /// From the `[auth]` config.
    pub fn new(config: &AuthConfig) -> Self {
        Self {
            mode: config.mode.clone(),
            tokens: config.tokens.clone(),
        }
    }

    /// Look a presented token up. Every configured token is compared (in
    /// constant time for equal lengths), so the time taken does not tell
    /// which entry, or how much of one, matched.
    pub fn identify(&self, presented: Option<&str>) -> Result<Caller, ApiError> {
        if self.mode == AuthMode::Local {
            return Ok(Caller {
                name: LOCAL_NAME.to_owned(),
                role: Role::Instructor,
            });
        }
        let presented = presented.ok_or(ApiError::Unauthorized)?.as_bytes();
        let mut found = subtle::Choice::from(0);
        let mut index = 0u64;
        for (i, entry) in self.tokens.iter().enumerate() {
            let hit = entry.token.as_bytes().ct_eq(presented);
            index = u64::conditional_select(&index, &(i as u64), hit);
            found |= hit;
        }
        if bool::from(found) {
            let entry = self
                .tokens
                .get(index as usize)
                .ok_or(ApiError::Unauthorized)?;
            Ok(Caller {
                name: entry.name.clone(),
                role: entry.role,
            })
        } else {
            Err(ApiError::Unauthorized)
        }
    }
}

#[derive(Deserialize)]
struct TokenQuery {
    token: Option<String>,
}

/// The token of a request: `Authorization: Bearer …`, else `?token=…`.
pub fn presented_token(parts: &Parts) -> Option<String> {
    if let Some(v) = parts.headers.get(axum::http::header::AUTHORIZATION) {
        return v
            .to_str()
            .ok()
            .and_then(|s| s.strip_prefix("Bearer "))
            .map(|s| s.trim().to_owned());
    }
    axum::extract::Query::<TokenQuery>::try_from_uri(&parts.uri)
        .ok()
        .and_then(|q| q.0.token)
}

impl FromRequestParts<AppState> for Caller {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        state.auth.identify(presented_token(parts).as_deref())
    }
}

impl OperationInput for Caller {}

#[cfg(test)]
mod tests {
    use super::*;

    fn auth() -> Auth {
        Auth::new(&AuthConfig {
            mode: AuthMode::Tokens,
            tokens: vec![
                TokenEntry {
                    token: "instructor-token-0001".into(),
                    role: Role::Instructor,
                    name: "ines".into(),
                },
                TokenEntry {
                    token: "trainee-token-00001".into(),
                    role: Role::Trainee,
                    name: "tom".into(),
                },
            ],
        })
    }

    #[test]
    fn tokens_identify_their_holder_and_nothing_else() {
        let a = auth();
        let ines = a.identify(Some("instructor-token-0001")).ok();
        assert_eq!(
            ines.map(|c| (c.name, c.role)),
            Some(("ines".into(), Role::Instructor))
        );
        let tom = a.identify(Some("trainee-token-00001")).ok();
        assert_eq!(
            tom.map(|c| (c.name, c.role)),
            Some(("tom".into(), Role::Trainee))
        );
        for bad in [
            None,
            Some(""),
            Some("trainee-token-0000"),
            Some("trainee-token-000012"),
        ] {
            assert!(
                matches!(a.identify(bad), Err(ApiError::Unauthorized)),
                "{bad:?}"
            );
        }
    }

    #[test]
    fn local_mode_makes_everyone_the_local_instructor() {
        let a = Auth::new(&AuthConfig::default());
        let c = a.identify(None).ok();
        assert_eq!(
            c.map(|c| (c.name, c.role)),
            Some((LOCAL_NAME.into(), Role::Instructor))
        );
    }
}
