//! The driver watchdog: a pure state machine over "time since the driver's
//! last input" and "time since the driver disconnected". It owns the
//! thresholds and the transitions; it does not read a clock, touch the
//! session or the network — the caller passes the time (any monotonic
//! `Duration` since an origin of its choice) and acts on the returned
//! [`Trip`]s (the server's live loop: guidance `stale()`, pause and brake,
//! resume, abort).

use std::time::Duration;

use serde::{Deserialize, Serialize};

/// Input older than this counts as stale: guidance ramps out, the car coasts.
/// 100 ms is three control ticks — longer than network jitter on a LAN,
/// far shorter than a human notices a wheel going limp.
pub const INPUT_STALE_AFTER: Duration = Duration::from_millis(100);

/// Input older than this pauses the session and brakes the car to a stop:
/// half a second without a driver at 60 km/h is already 8 m driven blind.
pub const INPUT_PAUSE_AFTER: Duration = Duration::from_millis(500);

/// A disconnected driver may reconnect and resume within this time; after
/// it the session is aborted (its recording finished).
pub const RECONNECT_GRACE: Duration = Duration::from_secs(30);

/// The watchdog's thresholds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WatchdogConfig {
    /// See [`INPUT_STALE_AFTER`], ms.
    pub stale_ms: u64,
    /// See [`INPUT_PAUSE_AFTER`], ms.
    pub pause_ms: u64,
    /// See [`RECONNECT_GRACE`], s.
    pub grace_s: u64,
}

impl Default for WatchdogConfig {
    fn default() -> Self {
        Self {
            stale_ms: INPUT_STALE_AFTER.as_millis() as u64,
            pause_ms: INPUT_PAUSE_AFTER.as_millis() as u64,
            grace_s: RECONNECT_GRACE.as_secs(),
        }
    }
}

/// Why a watchdog configuration is refused.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error(
    "watchdog: need 0 < stale_ms ({stale_ms}) < pause_ms ({pause_ms}) and grace_s ≥ 1 ({grace_s})"
)]
pub struct WatchdogConfigError {
    stale_ms: u64,
    pause_ms: u64,
    grace_s: u64,
}

impl WatchdogConfig {
    /// Check the thresholds are ordered.
    pub fn validate(&self) -> Result<(), WatchdogConfigError> {
        if self.stale_ms > 0 && self.stale_ms < self.pause_ms && self.grace_s >= 1 {
            Ok(())
        } else {
            Err(WatchdogConfigError {
                stale_ms: self.stale_ms,
                pause_ms: self.pause_ms,
                grace_s: self.grace_s,
            })
        }
    }

    fn stale(&self) -> Duration {
        Duration::from_millis(self.stale_ms)
    }

    fn pause(&self) -> Duration {
        Duration::from_millis(self.pause_ms)
    }

    fn grace(&self) -> Duration {
        Duration::from_secs(self.grace_s)
    }
}

/// A change of the watchdog's state; each is recorded as an
/// `Event::Watchdog { state: trip.name() }`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Trip {
    /// No input for `stale_ms`: ramp guidance out, coast.
    Stale,
    /// No input for `pause_ms`: pause, brake to a stop.
    Paused,
    /// The driver's connection dropped: pause, brake to a stop.
    Disconnected,
    /// Input (or the driver) is back: resume.
    Resumed,
    /// The driver stayed away longer than the grace period: abort.
    GraceExpired,
}

impl Trip {
    /// The name written into the recording and sent to clients.
    pub fn name(self) -> &'static str {
        match self {
            Trip::Stale => "stale",
            Trip::Paused => "paused",
            Trip::Disconnected => "disconnected",
            Trip::Resumed => "resumed",
            Trip::GraceExpired => "grace_expired",
        }
    }
}

/// How fresh the driver is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Input is arriving.
    Fresh,
    /// Input stopped a little while ago.
    Stale,
    /// Input stopped long ago, or the driver is gone.
    Paused,
}

/// The watchdog of one session.
#[derive(Debug, Clone)]
pub struct Watchdog {
    config: WatchdogConfig,
    level: Level,
    last_input: Duration,
    /// When the driver left; `None` while connected (or before the first
    /// connection, which is timed from `new`).
    away_since: Option<Duration>,
    expired: bool,
}

impl Watchdog {
    /// A watchdog at time `now`, waiting for a driver to connect (a session
    /// nobody connects to expires after the grace period like one whose
    /// driver left).
    pub fn new(config: WatchdogConfig, now: Duration) -> Self {
        Self {
            config,
            level: Level::Fresh,
            last_input: now,
            away_since: Some(now),
            expired: false,
        }
    }

    /// Current level.
    pub fn level(&self) -> Level {
        self.level
    }

    /// Whether a driver is connected.
    pub fn connected(&self) -> bool {
        self.away_since.is_none()
    }

    fn resume(&mut self) -> Option<Trip> {
        let was = self.level;
        self.level = Level::Fresh;
        (was != Level::Fresh).then_some(Trip::Resumed)
    }

    /// Driver input arrived.
    pub fn on_input(&mut self, now: Duration) -> Option<Trip> {
        self.last_input = now;
        if self.connected() {
            self.resume()
        } else {
            None
        }
    }

    /// The driver connected (first time or again within the grace period).
    pub fn on_connect(&mut self, now: Duration) -> Option<Trip> {
        if self.expired {
            return None;
        }
        self.away_since = None;
        self.last_input = now;
        self.resume()
    }

    /// The driver's connection closed.
    pub fn on_disconnect(&mut self, now: Duration) -> Option<Trip> {
        if !self.connected() {
            return None;
        }
        self.away_since = Some(now);
        self.level = Level::Paused;
        Some(Trip::Disconnected)
    }

    /// Check the clocks. `expect_input`: the session is running with a
    /// person at the wheel (autopilot and paused sessions expect none).
    pub fn poll(&mut self, now: Duration, expect_input: bool) -> Option<Trip> {
        if let Some(since) = self.away_since {
            if !self.expired && now.saturating_sub(since) >= self.config.grace() {
                self.expired = true;
                return Some(Trip::GraceExpired);
            }
            return None;
        }
        if !expect_input {
            // Nothing to watch: the staleness clock restarts when input
            // becomes expected again (e.g. after an explicit resume).
            self.last_input = now;
            return None;
        }
        let silent = now.saturating_sub(self.last_input);
        match self.level {
            Level::Fresh | Level::Stale if silent >= self.config.pause() => {
                self.level = Level::Paused;
                Some(Trip::Paused)
            }
            Level::Fresh if silent >= self.config.stale() => {
                self.level = Level::Stale;
                Some(Trip::Stale)
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    fn connected_at_zero() -> Watchdog {
        let mut w = Watchdog::new(WatchdogConfig::default(), ms(0));
        assert_eq!(w.on_connect(ms(0)), None);
        w
    }

    #[test]
    fn silence_goes_stale_at_100_ms_and_pauses_at_500_ms() {
        let mut w = connected_at_zero();
        assert_eq!(w.poll(ms(99), true), None);
        assert_eq!(w.poll(ms(100), true), Some(Trip::Stale));
        assert_eq!(w.poll(ms(300), true), None);
        assert_eq!(w.poll(ms(499), true), None);
        assert_eq!(w.poll(ms(500), true), Some(Trip::Paused));
        assert_eq!(w.poll(ms(5000), true), None, "a trip fires once");
        assert_eq!(w.on_input(ms(5001)), Some(Trip::Resumed));
        assert_eq!(w.level(), Level::Fresh);
    }

    #[test]
    fn steady_input_never_trips() {
        let mut w = connected_at_zero();
        for k in 1..300 {
            let now = ms(k * 33);
            assert_eq!(w.on_input(now), None);
            assert_eq!(w.poll(now + ms(20), true), None);
        }
    }

    #[test]
    fn no_input_expected_means_no_trip() {
        let mut w = connected_at_zero();
        assert_eq!(w.poll(ms(10_000), false), None);
        // Input expected from now on: the clock starts at the last poll.
        assert_eq!(w.poll(ms(10_050), true), None);
        assert_eq!(w.poll(ms(10_100), true), Some(Trip::Stale));
    }

    #[test]
    fn disconnect_pauses_and_reconnect_within_grace_resumes() {
        let mut w = connected_at_zero();
        assert_eq!(w.on_disconnect(ms(1000)), Some(Trip::Disconnected));
        assert_eq!(w.on_disconnect(ms(1001)), None);
        assert_eq!(w.on_input(ms(1100)), None, "input without a driver");
        assert_eq!(w.poll(ms(29_999), true), None);
        assert_eq!(w.on_connect(ms(30_000)), Some(Trip::Resumed));
        assert_eq!(
            w.poll(ms(30_099), true),
            None,
            "fresh clock after reconnect"
        );
    }

    #[test]
    fn grace_expires_once_and_blocks_reconnection() {
        let mut w = connected_at_zero();
        w.on_disconnect(ms(0));
        assert_eq!(w.poll(ms(29_999), true), None);
        assert_eq!(w.poll(ms(30_000), true), Some(Trip::GraceExpired));
        assert_eq!(w.poll(ms(40_000), true), None);
        assert_eq!(w.on_connect(ms(40_000)), None);
    }

    #[test]
    fn a_session_nobody_joins_expires_after_the_grace_period() {
        let mut w = Watchdog::new(WatchdogConfig::default(), ms(0));
        assert_eq!(w.poll(ms(30_000), true), Some(Trip::GraceExpired));
    }

    #[test]
    fn config_must_be_ordered() {
        assert!(WatchdogConfig::default().validate().is_ok());
        let bad = WatchdogConfig {
            stale_ms: 500,
            pause_ms: 100,
            grace_s: 30,
        };
        assert!(bad.validate().is_err());
    }
}
