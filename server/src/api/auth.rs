//! Who is calling: the bearer token of the `Authorization` header (the
//! scheme matched case-insensitively, RFC 9110 §11.1) looked up in constant
//! time against every configured token, or the single local instructor
//! when the server runs unauthenticated on one machine. Plain REST routes
//! take the header only; the WebSocket route, which browsers cannot give
//! headers, also takes a short-lived single-use ticket
//! ([`Tickets`], `POST /api/sessions/{id}/ws-ticket`) or `?token=`.
//! Also the access rules that follow from a caller's role. Tokens and
//! tickets are never logged.

use std::time::Duration;

use aide::OperationInput;
use axum::extract::FromRequestParts;
use axum::http::HeaderMap;
use axum::http::request::Parts;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use subtle::{ConditionallySelectable, ConstantTimeEq};

use super::AppState;
use super::config::{AuthConfig, AuthMode, Role, TokenEntry};
use super::error::ApiError;
use super::index::Index;
use super::sessions::now_ms;
use crate::recording::store::SessionId;

/// The name every caller has in local mode.
pub const LOCAL_NAME: &str = "local";

/// An authenticated caller.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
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

/// The bearer token of `Authorization: <scheme> <token>`, the scheme
/// `Bearer` in any case; `None` without the header or with another scheme.
pub fn bearer_token(headers: &HeaderMap) -> Option<&str> {
    let value = headers
        .get(axum::http::header::AUTHORIZATION)?
        .to_str()
        .ok()?;
    let (scheme, token) = value.trim_start().split_once(' ')?;
    scheme
        .eq_ignore_ascii_case("bearer")
        .then(|| token.trim())
        .filter(|t| !t.is_empty())
}

impl FromRequestParts<AppState> for Caller {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        state.auth.identify(bearer_token(&parts.headers))
    }
}

/// How long a WebSocket ticket is valid.
pub const TICKET_TTL: Duration = Duration::from_secs(30);

/// Most unused tickets held at once, over all replicas (each is a row of
/// a few hundred bytes; expired ones are removed by the heartbeat sweep).
pub const MAX_TICKETS: i64 = 4096;

/// Short-lived, single-use WebSocket tickets: a caller authenticated by its
/// header asks for one for a session, then opens the socket with
/// `?ticket=`, so a long-lived token never sits in a URL. They live in the
/// index, so a ticket issued by one replica opens a socket on another
/// (a load balancer need not be sticky); redeeming deletes the row in the
/// same statement that reads it. Blocking: call off the async threads.
#[derive(Debug, Clone)]
pub struct Tickets {
    index: Index,
}

impl Tickets {
    /// Tickets kept in `index`.
    pub fn new(index: Index) -> Self {
        Self { index }
    }

    /// A new ticket for `caller` on `session`, valid for [`TICKET_TTL`].
    pub fn issue(&self, caller: &Caller, session: SessionId) -> Result<String, ApiError> {
        let now = now_ms();
        let held = self.index.purge_tickets(now).map_err(ApiError::internal)?;
        if held >= MAX_TICKETS {
            return Err(ApiError::QuotaExceeded {
                message: format!("{MAX_TICKETS} WebSocket tickets are waiting to be used"),
                retry_after_s: TICKET_TTL.as_secs(),
            });
        }
        // Two v4 UUIDs: 244 random bits from the OS generator.
        let ticket = format!(
            "{}{}",
            uuid::Uuid::new_v4().simple(),
            uuid::Uuid::new_v4().simple()
        );
        let who = serde_json::to_string(caller).map_err(ApiError::internal)?;
        let expires = now + TICKET_TTL.as_millis() as i64;
        self.index
            .put_ticket(&ticket, session, &who, expires)
            .map_err(ApiError::internal)?;
        Ok(ticket)
    }

    /// Use a ticket up: its caller, if it is unexpired and for `session`.
    pub fn redeem(&self, ticket: &str, session: SessionId) -> Result<Caller, ApiError> {
        // Only our own spelling reaches the index.
        if ticket.len() != 64 || !ticket.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(ApiError::Unauthorized);
        }
        let t = self
            .index
            .take_ticket(ticket)
            .map_err(ApiError::internal)?
            .ok_or(ApiError::Unauthorized)?;
        if t.expires_ms <= now_ms() || t.session != session {
            return Err(ApiError::Unauthorized);
        }
        serde_json::from_str(&t.caller).map_err(|_| ApiError::Unauthorized)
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
    fn the_bearer_scheme_is_matched_in_any_case() {
        let with = |v: &str| {
            let mut h = HeaderMap::new();
            h.insert(
                axum::http::header::AUTHORIZATION,
                axum::http::HeaderValue::from_str(v).unwrap_or_else(|_| unreachable!()),
            );
            bearer_token(&h).map(str::to_owned)
        };
        for v in ["Bearer abc", "bearer abc", "BEARER  abc ", "BeArEr abc"] {
            assert_eq!(with(v).as_deref(), Some("abc"), "{v}");
        }
        for v in ["Basic abc", "Bearer", "Bearer ", "Bearerabc", "abc"] {
            assert_eq!(with(v), None, "{v}");
        }
        assert_eq!(bearer_token(&HeaderMap::new()), None);
    }

    #[test]
    fn tickets_are_single_use_and_bound_to_their_session() {
        let tickets = Tickets::new(Index::in_memory().unwrap_or_else(|e| panic!("{e}")));
        let tom = Caller {
            name: "tom".into(),
            role: Role::Trainee,
        };
        let (a, b) = (SessionId::new(), SessionId::new());
        let t = tickets.issue(&tom, a).unwrap_or_default();
        assert_eq!(t.len(), 64);
        assert!(matches!(tickets.redeem(&t, b), Err(ApiError::Unauthorized)));
        // A ticket tried on the wrong session is spent.
        assert!(tickets.redeem(&t, a).is_err());
        let t = tickets.issue(&tom, a).unwrap_or_default();
        assert_eq!(tickets.redeem(&t, a).ok(), Some(tom.clone()));
        assert!(tickets.redeem(&t, a).is_err(), "used twice");
        assert!(tickets.redeem("", a).is_err());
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
