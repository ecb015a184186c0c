//! The drivability check of inline courses (`session::drivable`), memoised
//! by course content: a course the synthetic experts cannot drive cleanly
//! is refused with `422 course_not_drivable` and the check's words, and a
//! course seen before is not driven again.
//!
//! Adapter only: the check is the session layer's; this owns the memo and
//! keeps the CPU-bound check off the async workers where it can.

use std::collections::HashMap;
use std::hash::{DefaultHasher, Hash, Hasher};
use std::sync::{LazyLock, Mutex};

use super::error::ApiError;
use crate::session::drivable::{CheckSpeeds, check};
use crate::sim::course::Course;
use crate::sim::plant::PlantParams;

/// Most verdicts remembered: a few hundred distinct inline courses is far
/// beyond what a training centre uploads; past it the memo starts afresh
/// (memory stays bounded whatever clients send).
const MAX_REMEMBERED: usize = 512;

/// Course content hash → `None` (drivable) or the refusal's message.
static VERDICTS: LazyLock<Mutex<HashMap<u64, Option<String>>>> =
    LazyLock::new(|| Mutex::new(HashMap::new()));

/// A hash of the course's content (its canonical JSON).
fn content_hash(course: &Course) -> u64 {
    let mut h = DefaultHasher::new();
    serde_json::to_string(course)
        .unwrap_or_default()
        .hash(&mut h);
    h.finish()
}

/// The check's verdict on `course` in words: `None` if the experts drive
/// it cleanly at the default speeds.
fn verdict(course: &Course) -> Option<String> {
    let v = check(course, &PlantParams::default(), &CheckSpeeds::default());
    if v.is_drivable() {
        return None;
    }
    let lines = v.describe(course);
    let shown: Vec<&str> = lines.iter().take(4).map(String::as_str).collect();
    let more = lines.len().saturating_sub(shown.len());
    let tail = if more > 0 {
        format!("; and {more} more")
    } else {
        String::new()
    };
    Some(format!(
        "course `{}` is not drivable by the synthetic experts at 15-60 km/h: {}{tail}",
        course.name,
        shown.join("; ")
    ))
}

/// `Ok` if the synthetic experts drive `course` cleanly, else
/// [`ApiError::NotDrivable`]; remembered per course content.
pub fn ensure_drivable(course: &Course) -> Result<(), ApiError> {
    let key = content_hash(course);
    let known = VERDICTS.lock().ok().and_then(|m| m.get(&key).cloned());
    let answer = match known {
        Some(a) => a,
        None => {
            let multi = tokio::runtime::Handle::try_current()
                .is_ok_and(|h| h.runtime_flavor() == tokio::runtime::RuntimeFlavor::MultiThread);
            let a = if multi {
                tokio::task::block_in_place(|| verdict(course))
            } else {
                verdict(course)
            };
            if let Ok(mut m) = VERDICTS.lock() {
                if m.len() >= MAX_REMEMBERED {
                    m.clear();
                }
                m.insert(key, a.clone());
            }
            a
        }
    };
    match answer {
        None => Ok(()),
        Some(message) => Err(ApiError::NotDrivable(message)),
    }
}
