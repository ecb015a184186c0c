//! Per-caller quotas and the disk-space floor, so one caller cannot take
//! the server from the others and a full disk refuses new work up front
//! instead of failing mid-recording.
//!
//! - live sessions per trainee (instructors are bound by the server's
//!   `max_live_sessions` only);
//! - automated runs per caller, queued and running together;
//! - trials per caller over a sliding hour;
//! - free space of the recording store's file system.
//!
//! A used-up quota is `429 quota_exceeded` with `Retry-After`; the floor
//! is `507 store_full`. The counts are this server process's own.

use std::collections::{HashMap, VecDeque};
use std::path::Path;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use serde::Deserialize;

use super::error::ApiError;

/// The window of the trials quota.
pub const TRIAL_WINDOW: Duration = Duration::from_secs(3600);

/// How soon a caller refused for too many runs may retry, seconds (runs
/// take seconds to minutes; the caller cannot know which).
pub const RUN_RETRY_S: u64 = 10;

/// `[quotas]` of the configuration file.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QuotaConfig {
    /// Live sessions one trainee may hold at once (a session nobody
    /// joins holds its place until the watchdog's grace ends).
    pub live_sessions_per_trainee: usize,
    /// Automated runs one caller may have queued or running at once.
    pub runs_per_caller: usize,
    /// Trials one caller may start within any hour.
    pub trials_per_caller_per_hour: usize,
    /// New sessions and runs are refused when the recording store's file
    /// system has less free space than this, MiB.
    pub min_free_disk_mib: u64,
}

impl Default for QuotaConfig {
    fn default() -> Self {
        Self {
            live_sessions_per_trainee: 3,
            runs_per_caller: 4,
            trials_per_caller_per_hour: 5000,
            min_free_disk_mib: 256,
        }
    }
}

impl QuotaConfig {
    /// Every count must allow at least one of its kind.
    pub fn validate(&self) -> Result<(), String> {
        if self.live_sessions_per_trainee == 0
            || self.runs_per_caller == 0
            || self.trials_per_caller_per_hour == 0
        {
            return Err("quotas.live_sessions_per_trainee, runs_per_caller and \
                 trials_per_caller_per_hour must be at least 1"
                .into());
        }
        Ok(())
    }

    /// Refuse when `store` has less free space than the floor.
    pub fn check_disk(&self, store: &Path) -> Result<(), ApiError> {
        if self.min_free_disk_mib == 0 {
            return Ok(());
        }
        let free = free_bytes(store).map_err(ApiError::internal)?;
        let free_mib = free / (1024 * 1024);
        if free_mib < self.min_free_disk_mib {
            return Err(ApiError::StoreFull {
                free_mib,
                floor_mib: self.min_free_disk_mib,
            });
        }
        Ok(())
    }
}

/// Bytes an unprivileged process may still write on `path`'s file system.
pub fn free_bytes(path: &Path) -> std::io::Result<u64> {
    let s = rustix::fs::statvfs(path)?;
    Ok(s.f_bavail.saturating_mul(s.f_frsize))
}

/// The trials each caller started within the last hour.
#[derive(Debug, Default)]
pub struct TrialLedger {
    started: Mutex<HashMap<String, VecDeque<(Instant, usize)>>>,
}

impl TrialLedger {
    /// Book `trials` for `caller` at `now` if the last hour's total stays
    /// within `limit`; else the error says when enough will have expired.
    pub fn book(
        &self,
        caller: &str,
        trials: usize,
        limit: usize,
        now: Instant,
    ) -> Result<(), ApiError> {
        let mut all = self.started.lock().unwrap_or_else(|p| p.into_inner());
        let mine = all.entry(caller.to_owned()).or_default();
        while mine
            .front()
            .is_some_and(|(t, _)| now.duration_since(*t) >= TRIAL_WINDOW)
        {
            mine.pop_front();
        }
        let used: usize = mine.iter().map(|(_, n)| n).sum();
        if used + trials <= limit {
            mine.push_back((now, trials));
            return Ok(());
        }
        // The oldest bookings expire first: find the one after which it fits.
        let mut freed = 0;
        let mut retry = TRIAL_WINDOW;
        for (t, n) in mine.iter() {
            freed += n;
            if used - freed + trials <= limit {
                retry = TRIAL_WINDOW.saturating_sub(now.duration_since(*t));
                break;
            }
        }
        if mine.is_empty() {
            all.remove(caller);
        }
        Err(ApiError::QuotaExceeded {
            message: format!(
                "{caller} started {used} trials in the last hour; {trials} more would pass \
                 the quota of {limit} per hour"
            ),
            retry_after_s: retry.as_secs().max(1),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_trial_window_slides_and_names_when_to_retry() {
        let ledger = TrialLedger::default();
        let t0 = Instant::now();
        assert!(ledger.book("tom", 150, 300, t0).is_ok());
        assert!(
            ledger
                .book("tom", 100, 300, t0 + Duration::from_secs(600))
                .is_ok()
        );
        // 250 used; 100 more is over 300 until the first 150 expire at t0+1h.
        match ledger.book("tom", 100, 300, t0 + Duration::from_secs(1200)) {
            Err(ApiError::QuotaExceeded { retry_after_s, .. }) => {
                assert_eq!(retry_after_s, 3600 - 1200)
            }
            other => panic!("expected a quota error, got {other:?}"),
        }
        // Another caller has their own hour.
        assert!(ledger.book("ann", 300, 300, t0).is_ok());
        // After the first booking's hour, it fits.
        assert!(ledger.book("tom", 100, 300, t0 + TRIAL_WINDOW).is_ok());
    }

    #[test]
    fn the_disk_floor_refuses_when_free_space_is_below_it() {
        let dir = std::env::temp_dir();
        let free = free_bytes(&dir).unwrap_or(0);
        assert!(free > 0);
        let high = QuotaConfig {
            min_free_disk_mib: free / (1024 * 1024) + 1024 * 1024,
            ..QuotaConfig::default()
        };
        assert!(matches!(
            high.check_disk(&dir),
            Err(ApiError::StoreFull { .. })
        ));
        let off = QuotaConfig {
            min_free_disk_mib: 0,
            ..QuotaConfig::default()
        };
        assert!(off.check_disk(&dir).is_ok());
    }
}
