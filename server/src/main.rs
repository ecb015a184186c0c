//! The `drivecoach` binary: parses arguments and hands over to `cli`.
//!
//! Exit codes: 0 success, 1 runtime failure (the error is printed), 2 bad
//! command line (clap's own).

fn main() -> std::process::ExitCode {
    drivecoach::cli::main()
}
