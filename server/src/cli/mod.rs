//! Command-line interface: one clap definition, one module per subcommand.
//! Only wiring lives here; the work is done by the library layers.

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
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
