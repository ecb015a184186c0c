//! Training programs and enrolments in the index. A program's document is
//! stored whole (`body`), validated before it is put; an enrolment ties a
//! trainee to a program. A program's runs are the sessions whose
//! `program_id` names it.

use rusqlite::{OptionalExtension, params};
use serde::{Deserialize, Serialize};

use super::{Index, IndexError, json_col};
use crate::recording::store::SessionId;
use crate::training::program::Program;

/// A stored program.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProgramRow {
    /// Id.
    pub id: SessionId,
    /// Who defined it.
    pub owner: String,
    /// When, ms since the epoch.
    pub created_at_ms: i64,
    /// The document.
    pub program: Program,
}

/// A trainee enrolled in a program.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Enrolment {
    /// The program.
    pub program_id: SessionId,
    /// The trainee.
    pub trainee: String,
    /// When, ms since the epoch.
    pub enrolled_at_ms: i64,
}

fn bad_id(_: crate::recording::store::InvalidId) -> IndexError {
    IndexError::Sql(rusqlite::Error::InvalidQuery)
}

fn program_row(r: (String, String, i64, String)) -> Result<ProgramRow, IndexError> {
    Ok(ProgramRow {
        id: SessionId::parse(&r.0).map_err(bad_id)?,
        owner: r.1,
        created_at_ms: r.2,
        program: json_col("programs.body", Some(r.3))?
            .ok_or(IndexError::Sql(rusqlite::Error::InvalidQuery))?,
    })
}

impl Index {
    /// Add a program.
    pub fn put_program(&self, row: &ProgramRow) -> Result<(), IndexError> {
        let body = serde_json::to_string(&row.program).map_err(|source| IndexError::Json {
            column: "programs.body",
            source,
        })?;
        self.with(|c| {
            c.execute(
                "INSERT OR REPLACE INTO programs (id, owner, created_at_ms, body) VALUES (?1, ?2, ?3, ?4)",
                params![row.id.to_string(), row.owner, row.created_at_ms, body],
            )?;
            Ok(())
        })
    }

    /// One program.
    pub fn get_program(&self, id: SessionId) -> Result<Option<ProgramRow>, IndexError> {
        let r = self.with(|c| {
            Ok(c.query_row(
                "SELECT id, owner, created_at_ms, body FROM programs WHERE id = ?1",
                [id.to_string()],
                |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)),
            )
            .optional()?)
        })?;
        r.map(program_row).transpose()
    }

    /// Programs, newest first; with `trainee`, only those it is enrolled in.
    pub fn list_programs(&self, trainee: Option<&str>) -> Result<Vec<ProgramRow>, IndexError> {
        let rows: Vec<(String, String, i64, String)> = self.with(|c| {
            let mut stmt = c.prepare_cached(
                "SELECT id, owner, created_at_ms, body FROM programs
                 WHERE ?1 IS NULL OR id IN (SELECT program_id FROM enrolments WHERE trainee = ?1)
                 ORDER BY created_at_ms DESC, id",
            )?;
            let rows = stmt
                .query_map([trainee], |r| {
                    Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?))
                })?
                .collect::<Result<Vec<_>, _>>()?;
            Ok(rows)
        })?;
        rows.into_iter().map(program_row).collect()
    }

    /// Remove a program and its enrolments (its sessions stay, naming it).
    pub fn delete_program(&self, id: SessionId) -> Result<bool, IndexError> {
        self.with(|c| {
            c.execute(
                "DELETE FROM enrolments WHERE program_id = ?1",
                [id.to_string()],
            )?;
            Ok(c.execute("DELETE FROM programs WHERE id = ?1", [id.to_string()])? > 0)
        })
    }

    /// Enrol a trainee (again: keeps the first enrolment). True if new.
    pub fn enrol(&self, e: &Enrolment) -> Result<bool, IndexError> {
        self.with(|c| {
            Ok(c.execute(
                "INSERT OR IGNORE INTO enrolments (program_id, trainee, enrolled_at_ms) VALUES (?1, ?2, ?3)",
                params![e.program_id.to_string(), e.trainee, e.enrolled_at_ms],
            )? > 0)
        })
    }

    /// Remove an enrolment. True if there was one.
    pub fn unenrol(&self, program_id: SessionId, trainee: &str) -> Result<bool, IndexError> {
        self.with(|c| {
            Ok(c.execute(
                "DELETE FROM enrolments WHERE program_id = ?1 AND trainee = ?2",
                params![program_id.to_string(), trainee],
            )? > 0)
        })
    }

    /// A program's enrolments, in enrolment order.
    pub fn enrolments(&self, program_id: SessionId) -> Result<Vec<Enrolment>, IndexError> {
        let rows: Vec<(String, i64)> = self.with(|c| {
            let mut stmt = c.prepare_cached(
                "SELECT trainee, enrolled_at_ms FROM enrolments WHERE program_id = ?1
                 ORDER BY enrolled_at_ms, trainee",
            )?;
            let rows = stmt
                .query_map([program_id.to_string()], |r| Ok((r.get(0)?, r.get(1)?)))?
                .collect::<Result<Vec<_>, _>>()?;
            Ok(rows)
        })?;
        Ok(rows
            .into_iter()
            .map(|(trainee, enrolled_at_ms)| Enrolment {
                program_id,
                trainee,
                enrolled_at_ms,
            })
            .collect())
    }
}
