//! `drivecoach course`: print the course JSON Schema, or load and validate a
//! course file. Wiring only: the model, validation and schema live in
//! `sim::course`.
//!
//! Exit status comes from the caller: `check` on an invalid file returns the
//! error (every problem listed, with line/column or field path).

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;

use crate::sim::course::generate::{CourseKind, generated};
use crate::sim::course::{Course, course_schema};

/// Subcommands of `drivecoach course`.
#[derive(Debug, clap::Subcommand)]
pub enum CourseCmd {
    /// Print the JSON Schema of course files (pretty JSON) to stdout.
    Schema,
    /// Load and validate a course file; prints "ok: <name>, N cone sets, M cones".
    Check {
        /// The course file (JSON).
        file: PathBuf,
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
        CourseCmd::Check { file } => {
            let course = Course::load(&file)?;
            writeln!(
                out,
                "ok: {}, {} cone sets, {} cones",
                course.name,
                course.cone_sets.len(),
                course.cone_count()
            )
            .context("writing the check result")?;
        }
    }
    Ok(())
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
        let text = output(CourseCmd::Check { file }).unwrap();
        assert_eq!(text, "ok: slalom, 3 cone sets, 60 cones\n");
    }

    #[test]
    fn check_returns_the_validation_error() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("bad.json");
        let json = crate::sim::course::SLALOM_JSON.replacen("280.0", "10.0", 1);
        std::fs::write(&file, json).unwrap();
        let e = output(CourseCmd::Check { file }).unwrap_err();
        let text = format!("{e:#}");
        assert!(text.contains("bad.json: invalid course"), "{text}");
        assert!(text.contains("finish_x_m"), "{text}");
    }
}
