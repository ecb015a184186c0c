//! `drivecoach course`: print the course JSON Schema, load and check a
//! course file, or generate one. Wiring only: the model, validation and
//! schema live in `sim::course`, the drivability check in
//! `session::drivable`.
//!
//! `check` validates the file, then has the synthetic experts d1–d4 drive
//! it at 15, 30, 45 and 60 km/h (`--speeds` to change), two seeds each.
//! Exit status comes from the caller: an invalid file returns the error
//! (every problem listed, with line/column or field path); a course the
//! experts cannot drive cleanly prints each problem (expert, speed, set or
//! row, where) and returns an error, so the exit status is 1.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;

use crate::session::drivable::{CheckSpeeds, DEFAULT_SEEDS, DEFAULT_SPEEDS_KMH, check};
use crate::sim::course::generate::{CourseKind, generated};
use crate::sim::course::{Course, course_schema};
use crate::sim::plant::PlantParams;

/// Subcommands of `drivecoach course`.
#[derive(Debug, clap::Subcommand)]
pub enum CourseCmd {
    /// Print the JSON Schema of course files (pretty JSON) to stdout.
    Schema,
    /// Load and validate a course file ("ok: <name>, N cone sets, M
    /// cones"), then check that experts d1–d4 drive it cleanly at each
    /// speed; exits 1 naming expert, speed and set or row if not.
    Check {
        /// The course file (JSON).
        file: PathBuf,
        /// Constant speeds to drive it at, km/h, comma-separated.
        #[arg(long, value_delimiter = ',', default_values_t = DEFAULT_SPEEDS_KMH)]
        speeds: Vec<f64>,
        /// Only validate the file; do not drive it.
        #[arg(long)]
        no_drive: bool,
    },
    /// Write a course generated from a seed (ranges: `sim::course::generate`).
    Generate {
        /// Seed of the course's dimensions.
        #[arg(long)]
        seed: u64,
        /// What kind of course.
        #[arg(long, value_enum, default_value_t = CourseKind::Mixed)]
        kind: CourseKind,
        /// Write it here (default: stdout).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// Run a `course` subcommand, writing to stdout.
pub fn run(cmd: CourseCmd) -> anyhow::Result<()> {
    let stdout = std::io::stdout();
    run_to(cmd, &mut stdout.lock())
}

/// Run a `course` subcommand, writing its output to `out`.
pub fn run_to(cmd: CourseCmd, out: &mut impl Write) -> anyhow::Result<()> {
    match cmd {
        CourseCmd::Schema => {
            serde_json::to_writer_pretty(&mut *out, &course_schema())
                .context("writing the course schema")?;
            writeln!(out).context("writing the course schema")?;
        }
        CourseCmd::Generate {
            seed,
            kind,
            out: file,
        } => {
            let course = generated(kind, seed);
            course
                .validate()
                .context("the generated course is invalid (a bug: please report the seed)")?;
            let json = serde_json::to_string_pretty(&course).context("writing the course")?;
            match file {
                Some(path) => std::fs::write(&path, json + "\n")
                    .with_context(|| format!("{}: writing the course", path.display()))?,
                None => writeln!(out, "{json}").context("writing the course")?,
            }
        }
        CourseCmd::Check {
            file,
            speeds,
            no_drive,
        } => {
            let course = Course::load(&file)?;
            writeln!(
                out,
                "ok: {}, {} cone sets, {} cones",
                course.name,
                course.cone_sets.len(),
                course.cone_count()
            )
            .context("writing the check result")?;
            if !no_drive {
                drive(&course, speeds, out)?;
            }
        }
    }
    Ok(())
}

/// The drivability half of `check`.
fn drive(course: &Course, speeds_kmh: Vec<f64>, out: &mut impl Write) -> anyhow::Result<()> {
    if let Some(bad) = speeds_kmh.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
        anyhow::bail!("--speeds: {bad} is not a speed in km/h");
    }
    let list = speeds_kmh
        .iter()
        .map(|v| format!("{v}"))
        .collect::<Vec<_>>()
        .join(", ");
    let speeds = CheckSpeeds {
        speeds_kmh,
        seeds: DEFAULT_SEEDS,
    };
    let verdict = check(course, &PlantParams::default(), &speeds);
    if verdict.is_drivable() {
        writeln!(
            out,
            "drivable: experts d1-d4 drive it cleanly at {list} km/h ({} runs)",
            verdict.runs
        )
        .context("writing the check result")?;
        return Ok(());
    }
    for line in verdict.describe(course) {
        writeln!(out, "not drivable: {line}").context("writing the check result")?;
    }
    anyhow::bail!(
        "{}: the synthetic experts cannot drive it cleanly at {list} km/h ({} problems)",
        course.name,
        verdict.problems.len()
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn output(cmd: CourseCmd) -> anyhow::Result<String> {
        let mut out = Vec::new();
        run_to(cmd, &mut out)?;
        Ok(String::from_utf8(out).unwrap())
    }

    #[test]
    fn schema_prints_pretty_json() {
        let text = output(CourseCmd::Schema).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["title"], "drivecoach course");
        assert!(text.contains("\n  \""), "pretty-printed");
    }

    #[test]
    fn check_reports_the_shipped_slalom() {
        let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../courses/slalom.json");
        let text = output(CourseCmd::Check {
            file,
            speeds: DEFAULT_SPEEDS_KMH.to_vec(),
            no_drive: false,
        })
        .unwrap();
        assert_eq!(
            text,
            "ok: slalom, 3 cone sets, 60 cones\n\
             drivable: experts d1-d4 drive it cleanly at 15, 30, 45, 60 km/h (32 runs)\n"
        );
    }

    #[test]
    fn check_returns_the_validation_error() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("bad.json");
        let json = crate::sim::course::SLALOM_JSON.replacen("280.0", "10.0", 1);
        std::fs::write(&file, json).unwrap();
        let e = output(CourseCmd::Check {
            file,
            speeds: DEFAULT_SPEEDS_KMH.to_vec(),
            no_drive: false,
        })
        .unwrap_err();
        let text = format!("{e:#}");
        assert!(text.contains("bad.json: invalid course"), "{text}");
        assert!(text.contains("finish_x_m"), "{text}");
    }
}
