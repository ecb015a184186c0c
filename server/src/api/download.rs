//! `GET /api/sessions/{id}/recording`: the finished MCAP file, streamed
//! from the store — a file of the data dir, or the S3 object read with
//! ranged GETs — with byte ranges (RFC 9110 §14). One range is served as
//! `206 Partial Content` with `Content-Range`; one that starts past the
//! end is `416` with `Content-Range: bytes */<size>`; a malformed or
//! multi-range header, or one under `If-Range` (no validators are sent,
//! so none can match), gets the whole file, `200`, as RFC 9110 allows.
//! The parsing ([`requested`]) is pure; the handler only wires it.

use std::ops::Range;

use axum::body::Body;
use axum::extract::State;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::IntoResponse;

use super::AppState;
use super::auth::Caller;
use super::error::{ApiError, ApiResult};
use super::extract::{ApiPath, McapFile};
use super::sessions::{IdPath, finished_recording};

/// What a request asks for of a representation of `size` bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Requested {
    /// All of it, `200` (no `Range`, or one to ignore).
    Whole,
    /// These bytes, `206`.
    Part(Range<u64>),
    /// Nothing it could have, `416`.
    Unsatisfiable,
}

/// One `first-last`, `first-` or `-suffix` of a `bytes=` range set, or
/// `None` when it is not one (malformed: ignored, the whole is served).
fn one_range(spec: &str, size: u64) -> Option<Requested> {
    let (first, last) = spec.trim().split_once('-')?;
    let number = |s: &str| -> Option<u64> {
        (!s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()))
            .then(|| s.parse().ok())
            .flatten()
    };
    Some(match (first.is_empty(), last.is_empty()) {
        // `-n`: the last n bytes (all of them if n >= size).
        (true, false) => {
            let n = number(last)?;
            if n == 0 || size == 0 {
                Requested::Unsatisfiable
            } else {
                Requested::Part(size.saturating_sub(n)..size)
            }
        }
        // `a-`: from a to the end.
        (false, true) => {
            let a = number(first)?;
            if a >= size {
                Requested::Unsatisfiable
            } else {
                Requested::Part(a..size)
            }
        }
        // `a-b`: a to b inclusive, b clamped to the end.
        (false, false) => {
            let (a, b) = (number(first)?, number(last)?);
            if b < a {
                return None;
            }
            if a >= size {
                Requested::Unsatisfiable
            } else {
                Requested::Part(a..b.saturating_add(1).min(size))
            }
        }
        (true, true) => return None,
    })
}

/// What the `Range` header `range` asks of `size` bytes (`if_range`: the
/// request has an `If-Range`, which never matches here).
pub fn requested(range: Option<&str>, if_range: bool, size: u64) -> Requested {
    let Some(range) = range else {
        return Requested::Whole;
    };
    if if_range {
        return Requested::Whole;
    }
    let Some((unit, set)) = range.trim().split_once('=') else {
        return Requested::Whole;
    };
    // The unit is case-insensitive; several ranges are served whole.
    if !unit.trim().eq_ignore_ascii_case("bytes") || set.contains(',') {
        return Requested::Whole;
    }
    one_range(set, size).unwrap_or(Requested::Whole)
}

fn header_value(s: &str) -> HeaderValue {
    // Only ever built from digits, ids and fixed words.
    HeaderValue::from_str(s).unwrap_or_else(|_| HeaderValue::from_static(""))
}

/// `GET /api/sessions/{id}/recording`: the finished MCAP file, streamed.
pub async fn recording(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(p): ApiPath<IdPath>,
    headers: HeaderMap,
) -> ApiResult<McapFile> {
    let id = p.parse()?;
    finished_recording(&state, &caller, id).await?;
    let not_found = || ApiError::NotFound {
        what: "recording",
        id: id.to_string(),
    };
    let recording = state
        .store
        .open_recording(id)
        .await
        .map_err(ApiError::internal)?
        .ok_or_else(not_found)?;
    let size = recording.size;
    let range = requested(
        headers.get(header::RANGE).and_then(|v| v.to_str().ok()),
        headers.contains_key(header::IF_RANGE),
        size,
    );
    let (status, bytes) = match range {
        Requested::Whole => (StatusCode::OK, 0..size),
        Requested::Part(r) => (StatusCode::PARTIAL_CONTENT, r),
        Requested::Unsatisfiable => return Err(ApiError::RangeNotSatisfiable { size }),
    };
    let body = state
        .store
        .read(&recording, bytes.clone())
        .await
        .map_err(ApiError::internal)?;
    let mut res = (status, Body::from_stream(body)).into_response();
    let h = res.headers_mut();
    h.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/octet-stream"),
    );
    h.insert(
        header::CONTENT_DISPOSITION,
        header_value(&format!("attachment; filename=\"{id}.mcap\"")),
    );
    h.insert(header::ACCEPT_RANGES, HeaderValue::from_static("bytes"));
    h.insert(
        header::CONTENT_LENGTH,
        HeaderValue::from(bytes.end - bytes.start),
    );
    if status == StatusCode::PARTIAL_CONTENT {
        h.insert(
            header::CONTENT_RANGE,
            header_value(&format!("bytes {}-{}/{size}", bytes.start, bytes.end - 1)),
        );
    }
    Ok(McapFile(res))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn of(range: &str, size: u64) -> Requested {
        requested(Some(range), false, size)
    }

    #[test]
    fn one_range_of_each_form() {
        use Requested::{Part, Unsatisfiable, Whole};
        // A 1000-byte file (RFC 9110 §14.1.2's examples, and its edges).
        assert_eq!(of("bytes=0-499", 1000), Part(0..500));
        assert_eq!(of("bytes=500-999", 1000), Part(500..1000));
        assert_eq!(of("bytes=500-", 1000), Part(500..1000));
        assert_eq!(of("bytes=-500", 1000), Part(500..1000));
        assert_eq!(of("bytes=9500-", 1000), Unsatisfiable);
        assert_eq!(of("bytes=0-0", 1000), Part(0..1));
        assert_eq!(of("bytes=-1", 1000), Part(999..1000));
        assert_eq!(of("bytes=999-999", 1000), Part(999..1000));
        // The last byte position past the end is the end.
        assert_eq!(of("bytes=990-5000", 1000), Part(990..1000));
        // A suffix longer than the file is all of it, still as a range.
        assert_eq!(of("bytes=-5000", 1000), Part(0..1000));
        assert_eq!(of("bytes=1000-", 1000), Unsatisfiable);
        assert_eq!(of("bytes=1000-1001", 1000), Unsatisfiable);
        assert_eq!(of("bytes=-0", 1000), Unsatisfiable);
        // Nothing is in an empty file.
        assert_eq!(of("bytes=-5", 0), Unsatisfiable);
        assert_eq!(of("bytes=0-", 0), Unsatisfiable);
        // The unit is case-insensitive, whitespace around the spec allowed.
        assert_eq!(of("Bytes=10-19", 1000), Part(10..20));
        assert_eq!(of("bytes= 10-19 ", 1000), Part(10..20));
        assert_eq!(requested(None, false, 1000), Whole);
    }

    #[test]
    fn malformed_multi_and_conditional_ranges_get_the_whole() {
        for bad in [
            "bytes=",
            "bytes=-",
            "bytes=5-4",
            "bytes=a-b",
            "bytes=+1-2",
            "bytes=1-2-3",
            "bytes=0x10-",
            "bytes=18446744073709551616-",
            "items=0-10",
            "bytes 0-10",
            "0-10",
            "bytes=0-1,5-6",
            "bytes=-1, 0-0",
        ] {
            assert_eq!(of(bad, 1000), Requested::Whole, "{bad}");
        }
        assert_eq!(requested(Some("bytes=0-9"), true, 1000), Requested::Whole);
    }

    #[test]
    fn the_largest_positions_do_not_overflow() {
        let max = u64::MAX;
        assert_eq!(
            of(&format!("bytes=0-{max}"), 1000),
            Requested::Part(0..1000)
        );
        assert_eq!(of(&format!("bytes=-{max}"), 1000), Requested::Part(0..1000));
        assert_eq!(
            of(&format!("bytes={}-", max - 1), max),
            Requested::Part(max - 1..max)
        );
    }
}
