//! `drivecoach openapi`: print the server's OpenAPI document (generated
//! from the routes, as served at `GET /api/openapi.json`), for the web
//! app's type generation.

use std::io::Write;

/// Print it.
pub fn run() -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "{}", crate::api::openapi::document_json())?;
    Ok(())
}
