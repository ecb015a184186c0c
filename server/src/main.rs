//! The `drivecoach` binary: parses arguments and hands over to `cli`.
//!
//! Exit codes: 0 success, 1 runtime failure (the error is printed), 2 bad
//! command line (clap's own).

/// The allocator of the binary: mimalloc gives memory freed after a load
/// back to the system. glibc's allocator kept it in its per-thread arenas
/// (after a 150 s API fuzz load the server held 112 MB with nothing live;
/// trimming the arenas by hand brought it to 38 MB).
#[global_allocator]
static ALLOCATOR: tikv_jemallocator::Jemalloc = tikv_jemallocator::Jemalloc;

fn main() -> std::process::ExitCode {
    drivecoach::cli::main()
}
