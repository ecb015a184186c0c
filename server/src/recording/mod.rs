//! Recordings: the MCAP recorder (one file per session, JSON messages with
//! JSON Schema), the reader, the repair of files a crash left unfinished,
//! the writer thread of a live session, the store of recordings on disk,
//! and the Foxglove messages every recording also carries.
//!
//! Depends on `session` (the messages it records) and below; knows nothing
//! of HTTP.

pub mod foxglove;
pub mod reader;
pub mod recorder;
pub mod repair;
pub mod store;
pub mod writer;

/// The wall clock now, ns since the Unix epoch: the start of a recording's
/// log times (`MetaRecord::wall_clock_start_ns`), read by whoever starts a
/// run — the recorder itself never reads a clock.
pub fn wall_clock_ns() -> u64 {
    u64::try_from(time::OffsetDateTime::now_utc().unix_timestamp_nanos()).unwrap_or(0)
}

/// A start time given on a command line: RFC 3339
/// (`2026-01-01T09:00:00Z`) or seconds since the Unix epoch, as ns.
pub fn parse_wall_clock(text: &str) -> Result<u64, String> {
    let ns = if let Ok(seconds) = text.parse::<f64>() {
        if !(seconds.is_finite() && seconds >= 0.0) {
            return Err(format!(
                "{text}: seconds since 1970 must be a finite number ≥ 0"
            ));
        }
        (seconds * 1e9).round() as i128
    } else {
        time::OffsetDateTime::parse(text, &time::format_description::well_known::Rfc3339)
            .map_err(|e| format!("{text}: not RFC 3339 or seconds since 1970 ({e})"))?
            .unix_timestamp_nanos()
    };
    u64::try_from(ns).map_err(|_| format!("{text}: before 1970 or after 2554"))
}

#[cfg(test)]
mod tests {
    #[test]
    fn start_times_parse() {
        assert_eq!(
            super::parse_wall_clock("2026-01-01T00:00:00Z"),
            Ok(1_767_225_600_000_000_000)
        );
        assert_eq!(
            super::parse_wall_clock("1767225600.5"),
            Ok(1_767_225_600_500_000_000)
        );
        assert!(super::parse_wall_clock("yesterday").is_err());
        assert!(super::parse_wall_clock("-5").is_err());
        assert!(super::wall_clock_ns() > 1_577_836_800_000_000_000);
    }
}
