//! `drivecoach program`: print the training-program JSON Schema, or load
//! and check a program file. Wiring only: the document, its rules and its
//! schema live in `training::program`.

use std::path::PathBuf;

use anyhow::Context;

use crate::training::program::{Program, program_schema};

/// Subcommands of `drivecoach program`.
#[derive(Debug, clap::Subcommand)]
pub enum ProgramCmd {
    /// Print the JSON Schema of program documents (pretty JSON) to stdout.
    Schema,
    /// Load and check a program file; prints "ok: <name>, N steps, M runs".
    Check {
        /// The program file (JSON).
        file: PathBuf,
    },
}

/// Run a `program` subcommand.
pub fn run(cmd: ProgramCmd) -> anyhow::Result<()> {
    match cmd {
        ProgramCmd::Schema => {
            outln!("{}", serde_json::to_string_pretty(&program_schema())?);
        }
        ProgramCmd::Check { file } => {
            let text = std::fs::read_to_string(&file)
                .with_context(|| format!("{}: reading the file", file.display()))?;
            let p = Program::from_json_str(&text).with_context(|| file.display().to_string())?;
            outln!(
                "ok: {}, {} steps, {} runs",
                p.name,
                p.steps.len(),
                p.run_count()
            );
        }
    }
    Ok(())
}
