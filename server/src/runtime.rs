//! Driving async clients from synchronous callers. The session index's
//! PostgreSQL driver and the recording store's S3 client are async; their
//! callers are the recording writer's and run workers' OS threads, the
//! blocking pool and start-up code. They block on the server's runtime
//! through its [`Handle`], which every such client keeps.
//!
//! Owns nothing: no runtime is created here, and nothing is spawned.

use std::future::Future;

use tokio::runtime::Handle;

/// Block on `fut`, driven by `handle`'s runtime: from a plain or blocking
/// thread directly, from a runtime worker by first handing that worker's
/// other tasks to another one (`block_in_place`), so the runtime keeps
/// running while this thread waits. Must not be called on a
/// current-thread runtime (tokio panics there).
pub fn block_on<F: Future>(handle: &Handle, fut: F) -> F::Output {
    tokio::task::block_in_place(|| handle.block_on(fut))
}
