//! Training programs and enrolments in the index. A program's document is
//! stored whole (`body`), validated before it is put; an enrolment ties a
//! trainee to a program. A program's runs are the sessions whose
//! `program_id` names it.

use serde::{Deserialize, Serialize};

use super::db::Row;
use super::documents::Documents;
use super::{Index, IndexError, bad_id};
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

const PROGRAM_COLUMNS: &str = "id, owner, created_at_ms, body";

fn program_row(r: &Row) -> Result<ProgramRow, IndexError> {
    Ok(ProgramRow {
        id: SessionId::parse(&r.text(0, "programs.id")?).map_err(bad_id("programs.id"))?,
        owner: r.text(1, "programs.owner")?,
        created_at_ms: r.int(2, "programs.created_at_ms")?,
        program: Documents::Programs.body(r, 3)?,
    })
}

impl Index {
    /// Add (or replace) a program.
    pub fn put_program(&self, row: &ProgramRow) -> Result<(), IndexError> {
        self.put_document(
            Documents::Programs,
            row.id,
            &row.owner,
            row.created_at_ms,
            &row.program,
        )
    }

    /// One program.
    pub fn get_program(&self, id: SessionId) -> Result<Option<ProgramRow>, IndexError> {
        let sql = format!("SELECT {PROGRAM_COLUMNS} FROM programs WHERE id = $1");
        self.db
            .run(|c| c.query_opt(&sql, &[id.to_string().into()]))?
            .as_ref()
            .map(program_row)
            .transpose()
    }

    /// Programs, newest first; with `trainee`, only those it is enrolled in.
    pub fn list_programs(&self, trainee: Option<&str>) -> Result<Vec<ProgramRow>, IndexError> {
        let sql = format!(
            "SELECT {PROGRAM_COLUMNS} FROM programs
             WHERE CAST($1 AS TEXT) IS NULL OR id IN (SELECT program_id FROM enrolments WHERE trainee = $1)
             ORDER BY created_at_ms DESC, id"
        );
        let rows = self.db.run(|c| c.query(&sql, &[trainee.into()]))?;
        rows.iter().map(program_row).collect()
    }

    /// Remove a program and its enrolments (its sessions stay, naming it).
    pub fn delete_program(&self, id: SessionId) -> Result<bool, IndexError> {
        let id = [id.to_string().into()];
        self.db.transaction(None, |c| {
            c.execute("DELETE FROM enrolments WHERE program_id = $1", &id)?;
            Ok(c.execute("DELETE FROM programs WHERE id = $1", &id)? > 0)
        })
    }

    /// Enrol a trainee (again: keeps the first enrolment). True if new.
    pub fn enrol(&self, e: &Enrolment) -> Result<bool, IndexError> {
        let params = [
            e.program_id.to_string().into(),
            e.trainee.as_str().into(),
            e.enrolled_at_ms.into(),
        ];
        let n = self.db.run(|c| {
            c.execute(
                "INSERT INTO enrolments (program_id, trainee, enrolled_at_ms) VALUES ($1, $2, $3)
                 ON CONFLICT (program_id, trainee) DO NOTHING",
                &params,
            )
        })?;
        Ok(n > 0)
    }

    /// Remove an enrolment. True if there was one.
    pub fn unenrol(&self, program_id: SessionId, trainee: &str) -> Result<bool, IndexError> {
        let n = self.db.run(|c| {
            c.execute(
                "DELETE FROM enrolments WHERE program_id = $1 AND trainee = $2",
                &[program_id.to_string().into(), trainee.into()],
            )
        })?;
        Ok(n > 0)
    }

    /// A program's enrolments, in enrolment order.
    pub fn enrolments(&self, program_id: SessionId) -> Result<Vec<Enrolment>, IndexError> {
        let rows = self.db.run(|c| {
            c.query(
                "SELECT trainee, enrolled_at_ms FROM enrolments WHERE program_id = $1
                 ORDER BY enrolled_at_ms, trainee",
                &[program_id.to_string().into()],
            )
        })?;
        rows.iter()
            .map(|r| {
                Ok(Enrolment {
                    program_id,
                    trainee: r.text(0, "enrolments.trainee")?,
                    enrolled_at_ms: r.int(1, "enrolments.enrolled_at_ms")?,
                })
            })
            .collect()
    }
}
