//! Command-line interface: one clap definition, one module per subcommand.
//! Only wiring lives here; the work is done by the library layers.
//!
//! Subcommands print with [`outln!`]/[`out!`], which return a write error
//! instead of panicking: `drivecoach run … | head` stops quietly when the
//! reader goes away.

/// `println!` to stdout that propagates the write error with `?`.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout(), $($t)*)?
    }};
}

/// `print!` to stdout that propagates the write error with `?`.
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout(), $($t)*)?
    }};
}

mod course;
mod dagger;
mod dataset;
mod eval_model;
mod openapi;
mod program;
mod report;
mod run;
mod serve;
mod study;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// drivecoach — a haptic driving trainer: simulated car and force-feedback
/// wheel, a CNN expert and adaptive PD guidance.
#[derive(Debug, Parser)]
#[command(name = "drivecoach", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Course files: print the JSON Schema, check a file.
    #[command(subcommand)]
    Course(course::CourseCmd),
    /// Generate the synthetic expert dataset (recordings + manifest).
    Dataset(dataset::DatasetArgs),
    /// Add DAgger rollouts (the CNN drives, an expert labels) to a dataset.
    Dagger(dagger::DaggerArgs),
    /// MSE and R² of an ONNX expert on a dataset's train and test splits (through tract).
    EvalModel(eval_model::EvalArgs),
    /// Print the server's OpenAPI document (JSON) to stdout.
    Openapi,
    /// Training programs: print the JSON Schema, check a file.
    #[command(subcommand)]
    Program(program::ProgramCmd),
    /// Automated trials faster than real time (autopilot, simulated trainee, demo).
    Run(run::RunArgs),
    /// The evaluation report: the paper's trials and figures, many trials, smoothness vs the experts, the simulated novice.
    Report(report::ReportArgs),
    /// Run the server: live sessions over WebSocket, REST API, recordings.
    Serve(serve::ServeArgs),
    /// Simulated learners through a training program in groups (no guidance, fixed, fading): tests with 95 % intervals.
    Study(study::StudyArgs),
}

/// Parse the command line and run; errors are printed with their causes.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Course(cmd) => course::run(cmd),
        Command::Dataset(args) => dataset::run(args),
        Command::Dagger(args) => dagger::run(args),
        Command::EvalModel(args) => eval_model::run(args),
        Command::Openapi => openapi::run(),
        Command::Program(cmd) => program::run(cmd),
        Command::Run(args) => run::run(args),
        Command::Report(args) => report::run(args),
        Command::Serve(args) => serve::run(args),
        Command::Study(args) => study::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // The reader of stdout went away (`| head`): nothing left to tell.
        Err(e) if closed_stdout(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

/// Whether `e` is a write to a closed pipe.
fn closed_stdout(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
