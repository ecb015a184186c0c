//! The session index, one suite run on both engines: SQLite files (the
//! default) and PostgreSQL (`postgres` below: a database of its own per
//! test, on the server that libpq's environment names — `scripts/test.sh`
//! starts a throwaway cluster with Debian's `pg_virtualenv` and runs these
//! with `--ignored`). Migrations applied once and kept across reopening,
//! from an older version, by two openers at once; listing filters;
//! unfinished sessions; programs; replicas (heartbeats, the sweep of a
//! silent one, shared tickets) and the trial queue under two claimers.

use drivecoach::api::index::{Filter, Index, IndexError, MIGRATIONS, SessionRow};
use drivecoach::api::settings::SessionSettings;
use drivecoach::recording::store::SessionId;
use drivecoach::session::machine::SessionState;
use drivecoach::session::spec::{GuidanceChoice, Mode, SpeedSpec};

/// Where one test's index lives; it can be opened several times.
trait Place: Sync {
    /// Open (migrate to `version`) the index here.
    fn open_at(&self, version: usize) -> Result<Index, IndexError>;
    /// Open (migrate fully) the index here.
    fn open(&self) -> Result<Index, IndexError> {
        self.open_at(MIGRATIONS.len())
    }
}

fn row(owner: &str, mode: Mode, at: i64) -> SessionRow {
    SessionRow {
        id: SessionId::new(),
        owner: owner.into(),
        trainee: owner.into(),
        mode,
        course: "slalom".into(),
        created_at_ms: at,
        state: SessionState::Running,
        settings: SessionSettings {
            mode,
            course: "slalom".into(),
            expert: None,
            driver: None,
            guidance: Default::default(),
            speed: SpeedSpec::default(),
            seed: 3,
            trial: None,
            wheel: Default::default(),
        },
        summary: None,
        run_id: None,
        recording_bytes: None,
        program: None,
    }
}

mod cases {
    use super::*;

    pub fn migrations_reach_the_latest_version_once(at: &dyn Place) -> Result<(), IndexError> {
        let ix = at.open()?;
        assert_eq!(ix.version()?, MIGRATIONS.len() as i64);
        let r = row("ana", Mode::Trainee, 5);
        ix.put(&r)?;
        drop(ix);
        // Reopening applies nothing twice and keeps the data.
        let ix = at.open()?;
        assert_eq!(ix.version()?, MIGRATIONS.len() as i64);
        assert_eq!(ix.get(r.id)?, Some(r));
        Ok(())
    }

    pub fn filters_select_by_owner_mode_and_time(at: &dyn Place) -> Result<(), IndexError> {
        let ix = at.open()?;
        let a = row("ana", Mode::Trainee, 1000);
        let b = row("bob", Mode::Autopilot, 2000);
        let c = row("ana", Mode::Autopilot, 3000);
        for r in [&a, &b, &c] {
            ix.put(r)?;
        }
        let ids = |f: Filter| -> Result<Vec<SessionId>, IndexError> {
            Ok(ix
                .list(&Filter { limit: 100, ..f })?
                .into_iter()
                .map(|r| r.id)
                .collect())
        };
        assert_eq!(ids(Filter::default())?, vec![c.id, b.id, a.id]);
        assert_eq!(
            ids(Filter {
                owner: Some("ana".into()),
                ..Filter::default()
            })?,
            vec![c.id, a.id]
        );
        assert_eq!(
            ids(Filter {
                mode: Some(Mode::Autopilot),
                ..Filter::default()
            })?,
            vec![c.id, b.id]
        );
        assert_eq!(
            ids(Filter {
                since_ms: Some(1500),
                until_ms: Some(3000),
                ..Filter::default()
            })?,
            vec![b.id]
        );
        assert_eq!(ix.unfinished()?.len(), 3);
        ix.set_state(a.id, SessionState::Aborted)?;
        assert_eq!(ix.unfinished()?.len(), 2);
        assert!(ix.delete(a.id)?);
        assert!(!ix.delete(a.id)?);
        Ok(())
    }

    /// A row written before settings were typed (an automated trial stored its
    /// guidance as a name) still lists, its settings read field by field.
    pub fn rows_with_untyped_settings_still_list(at: &dyn Place) -> Result<(), IndexError> {
        let ix = at.open()?;
        let r = row("ana", Mode::Autopilot, 5);
        ix.put(&r)?;
        ix.execute_raw(
        "UPDATE sessions SET settings = $1",
        &[r#"{"mode":"autopilot","trial":4,"seed":9,"speed":{"kind":"random"},"guidance":"fixed"}"#.into()],
    )?;
        drop(ix);
        let ix = at.open()?;
        let got = ix.get(r.id)?.ok_or(IndexError::Poisoned)?;
        assert_eq!(got.settings.trial, Some(4));
        assert_eq!(got.settings.seed, 9);
        assert_eq!(got.settings.guidance, Default::default());
        Ok(())
    }

    /// An index at schema version 2 (before verdicts and programs), with rows
    /// as that version wrote them, is upgraded in place: the rows still load,
    /// the guidance column is back-filled from the settings, and rows without
    /// a verdict match neither `passed` filter.
    pub fn version_2_is_upgraded_with_its_rows(at: &dyn Place) -> Result<(), IndexError> {
        let old = at.open_at(2)?;
        assert_eq!(old.version()?, 2);
        let fading = r#"{"mode":"trainee","course":"slalom","expert":"d1","driver":null,"guidance":{"mode":{"kind":"fading"}},"speed":{"kind":"pedals"},"seed":1}"#;
        let named =
            r#"{"mode":"autopilot","trial":4,"seed":9,"speed":{"kind":"random"},"guidance":"off"}"#;
        // A summary as version 2 wrote it: no verdict, assistance or score.
        let old_summary = r#"{"completed":true,"ticks":900,"duration_s":30.0,"cones_hit":2,"sets_entered":0,"off_road_ticks":0,"speed_min_mps":4.0,"speed_max_mps":11.0,"peak_wheel_angle_rad":0.5,"peak_lateral_accel_mps2":3.0,"metrics":{"rms_error_vs_expert_deg":4.5}}"#;
        let (a, b) = (SessionId::new(), SessionId::new());
        for (id, mode, settings) in [(a, "trainee", fading), (b, "autopilot", named)] {
            old.execute_raw(
            "INSERT INTO sessions (id, owner, trainee, mode, course, created_at_ms, state, settings, summary, run_id, recording_bytes)
             VALUES ($1, 'ana', 'ana', $2, 'slalom', 7, 'finished', $3, $4, NULL, 1234)",
            &[id.to_string().into(), mode.into(), settings.into(), old_summary.into()],
        )?;
        }
        drop(old);
        let ix = at.open()?;
        assert_eq!(ix.version()?, MIGRATIONS.len() as i64);
        let got = ix.get(a)?.ok_or(IndexError::Poisoned)?;
        let summary = got.summary.ok_or(IndexError::Poisoned)?;
        assert_eq!(
            (summary.cones_hit, summary.verdict, summary.score),
            (2, None, None)
        );
        assert_eq!(got.program, None);
        let ids = |f: Filter| -> Result<Vec<SessionId>, IndexError> {
            Ok(ix
                .list(&Filter { limit: 10, ..f })?
                .into_iter()
                .map(|r| r.id)
                .collect())
        };
        let by = |g| Filter {
            guidance: Some(g),
            ..Filter::default()
        };
        assert_eq!(ids(by(GuidanceChoice::Fading))?, vec![a]);
        // The old row stored the guidance as a name.
        assert_eq!(ids(by(GuidanceChoice::Off))?, vec![b]);
        assert_eq!(ids(by(GuidanceChoice::Fixed))?, Vec::<SessionId>::new());
        for passed in [true, false] {
            let f = Filter {
                passed: Some(passed),
                ..Filter::default()
            };
            assert!(ids(f)?.is_empty());
        }
        Ok(())
    }

    pub fn programs_and_enrolments_round_trip(at: &dyn Place) -> Result<(), IndexError> {
        use drivecoach::api::index::{Enrolment, ProgramRow};
        use drivecoach::training::program::Program;
        let ix = at.open()?;
        let p = ProgramRow {
            id: SessionId::new(),
            owner: "ines".into(),
            created_at_ms: 10,
            program: Program::default_program(),
        };
        ix.put_program(&p)?;
        assert_eq!(ix.get_program(p.id)?, Some(p.clone()));
        let e = |t: &str, at| Enrolment {
            program_id: p.id,
            trainee: t.into(),
            enrolled_at_ms: at,
        };
        assert!(ix.enrol(&e("tom", 20))?);
        assert!(
            !ix.enrol(&e("tom", 30))?,
            "a second enrolment keeps the first"
        );
        assert!(ix.enrol(&e("ann", 25))?);
        assert_eq!(ix.enrolments(p.id)?, vec![e("tom", 20), e("ann", 25)]);
        assert_eq!(ix.list_programs(Some("ann"))?.len(), 1);
        assert!(ix.list_programs(Some("bob"))?.is_empty());
        assert!(ix.unenrol(p.id, "ann")?);
        assert!(ix.list_programs(Some("ann"))?.is_empty());
        assert!(ix.delete_program(p.id)?);
        assert_eq!(ix.get_program(p.id)?, None);
        assert!(ix.enrolments(p.id)?.is_empty());
        Ok(())
    }

    /// Two openers of one fresh index at once (replicas starting
    /// together): both succeed, each migration is applied once.
    pub fn two_openers_migrate_once(at: &dyn Place) -> Result<(), IndexError> {
        let (a, b) = std::thread::scope(|s| {
            let a = s.spawn(|| at.open());
            let b = s.spawn(|| at.open());
            (a.join(), b.join())
        });
        let (a, b) = (
            a.map_err(|_| IndexError::Poisoned)??,
            b.map_err(|_| IndexError::Poisoned)??,
        );
        assert_eq!(a.version()?, MIGRATIONS.len() as i64);
        let r = row("ana", Mode::Trainee, 1);
        a.put(&r)?;
        assert_eq!(b.get(r.id)?, Some(r));
        Ok(())
    }

    /// Unfinished sessions, state changes, finish and delete.
    pub fn lifecycle_of_a_row(at: &dyn Place) -> Result<(), IndexError> {
        let ix = at.open()?;
        let (a, b) = (row("ana", Mode::Trainee, 1), row("bob", Mode::Trainee, 2));
        ix.put(&a)?;
        ix.put(&b)?;
        ix.set_state(b.id, SessionState::Paused)?;
        let mut ids = ix.unfinished()?;
        ids.sort();
        let mut want = vec![a.id, b.id];
        want.sort();
        assert_eq!(ids, want);
        let summary: drivecoach::session::messages::SummaryRecord = serde_json::from_str(
            r#"{"completed":true,"ticks":900,"duration_s":30.0,"cones_hit":0,"sets_entered":0,"off_road_ticks":0,"speed_min_mps":4.0,"speed_max_mps":11.0,"peak_wheel_angle_rad":0.5,"peak_lateral_accel_mps2":3.0,"metrics":{}}"#,
        )
        .map_err(|source| IndexError::Json { column: "test", source })?;
        ix.finish(a.id, SessionState::Finished, &summary, Some(4096))?;
        assert_eq!(ix.unfinished()?, vec![b.id]);
        let got = ix.get(a.id)?.ok_or(IndexError::Poisoned)?;
        assert_eq!(
            (got.state, got.recording_bytes, got.summary.map(|s| s.ticks)),
            (SessionState::Finished, Some(4096), Some(900))
        );
        assert!(ix.delete(a.id)?);
        assert!(!ix.delete(a.id)?, "a second delete finds nothing");
        assert_eq!(ix.get(a.id)?, None);
        Ok(())
    }

    /// A version-3 index (before replicas): its unfinished rows belong to
    /// no replica, so the first replica to start closes them.
    pub fn version_3_is_upgraded_for_replicas(at: &dyn Place) -> Result<(), IndexError> {
        let old = at.open_at(3)?;
        let r = row("ana", Mode::Trainee, 5);
        old.execute_raw(
            "INSERT INTO sessions (id, owner, trainee, mode, course, created_at_ms, state, settings)
             VALUES ($1, 'ana', 'ana', 'trainee', 'slalom', 5, 'running', $2)",
            &[
                r.id.to_string().into(),
                serde_json::to_string(&r.settings)
                    .map_err(|source| IndexError::Json {
                        column: "settings",
                        source,
                    })?
                    .into(),
            ],
        )?;
        drop(old);
        let ix = at.open()?.for_replica("a");
        assert_eq!(ix.version()?, MIGRATIONS.len() as i64);
        assert_eq!(ix.unfinished()?, vec![r.id]);
        assert_eq!(ix.session_replica(r.id)?, None);
        // A row written now names its replica; another replica's rows are
        // not this one's to close.
        let mine = row("ana", Mode::Trainee, 6);
        ix.put(&mine)?;
        assert_eq!(ix.session_replica(mine.id)?.as_deref(), Some("a"));
        let b = at.open()?.for_replica("b");
        assert_eq!(b.unfinished()?, vec![r.id]);
        Ok(())
    }

    /// Heartbeats, the sweep of a silent replica, tickets used once.
    pub fn a_silent_replica_is_swept_by_another(at: &dyn Place) -> Result<(), IndexError> {
        let a = at.open()?.for_replica("a");
        let b = at.open()?.for_replica("b");
        a.heartbeat("http://a:1", 1_000)?;
        b.heartbeat("http://b:1", 1_000)?;
        let live = row("ana", Mode::Trainee, 5);
        a.put(&live)?;
        let run = SessionId::new();
        a.queue_run(run, "ana", 1_000, &serde_json::json!({"n": 1}), 3)?;
        assert_eq!(a.claim_trials(1_000, 2)?.len(), 2);
        assert_eq!(b.reap(500)?, Default::default(), "nobody is stale yet");
        let owner = b.live_owner(live.id)?.map(|r| r.name);
        assert_eq!(owner.as_deref(), Some("a"));
        assert_eq!(a.live_owner(live.id)?, None, "not elsewhere for its owner");
        b.heartbeat("http://b:1", 20_000)?;
        let swept = b.reap(10_000)?;
        assert_eq!((swept.sessions_aborted, swept.trials_requeued), (1, 2));
        assert_eq!(
            b.get(live.id)?.map(|r| r.state),
            Some(SessionState::Aborted)
        );
        let row_a = b.replica_row("a")?.ok_or(IndexError::Poisoned)?;
        assert_eq!(
            (row_a.url.as_str(), row_a.heartbeat_ms),
            ("http://a:1", 1_000)
        );
        // A ticket issued through A is redeemed once, through B.
        a.put_ticket("t1", live.id, "{}", 50_000)?;
        let got = b.take_ticket("t1")?.ok_or(IndexError::Poisoned)?;
        assert_eq!((got.session, got.expires_ms), (live.id, 50_000));
        assert_eq!(a.take_ticket("t1")?, None);
        a.put_ticket("t2", live.id, "{}", 10)?;
        assert_eq!(a.purge_tickets(20)?, 0);
        Ok(())
    }

    /// Two replicas draining one queue at once take every trial once.
    pub fn two_claimers_take_each_trial_once(at: &dyn Place) -> Result<(), IndexError> {
        let run = SessionId::new();
        at.open()?
            .queue_run(run, "ana", 1, &serde_json::json!({}), 60)?;
        let claim = |name: &'static str| -> Result<Vec<usize>, IndexError> {
            let ix = at.open()?.for_replica(name);
            let mut mine = Vec::new();
            loop {
                let got = ix.claim_trials(2, 3)?;
                if got.is_empty() {
                    return Ok(mine);
                }
                for c in got {
                    assert!(ix.settle_trial(&c, Ok("{}"))?);
                    mine.push(c.trial);
                }
            }
        };
        let (a, b) = std::thread::scope(|s| {
            let a = s.spawn(|| claim("a"));
            let b = s.spawn(|| claim("b"));
            (a.join(), b.join())
        });
        let (a, b) = (
            a.map_err(|_| IndexError::Poisoned)??,
            b.map_err(|_| IndexError::Poisoned)??,
        );
        let mut all: Vec<usize> = a.iter().chain(&b).copied().collect();
        all.sort_unstable();
        assert_eq!(all, (0..60).collect::<Vec<_>>());
        let n = at.open()?.queue_counts(run)?;
        assert_eq!((n.done, n.queued, n.running), (60, 0, 0));
        Ok(())
    }

    /// Runs: stored whole, replaced, listed newest first per owner.
    pub fn runs_round_trip(at: &dyn Place) -> Result<(), IndexError> {
        let ix = at.open()?;
        let (r1, r2) = (SessionId::new(), SessionId::new());
        ix.put_run(r1, "ana", 10, &serde_json::json!({"n": 1}))?;
        ix.put_run(r2, "bob", 20, &serde_json::json!({"n": 2}))?;
        ix.put_run(r1, "ana", 10, &serde_json::json!({"n": 3}))?;
        let got: Option<(String, serde_json::Value)> = ix.get_run(r1)?;
        assert_eq!(got, Some(("ana".into(), serde_json::json!({"n": 3}))));
        let all: Vec<serde_json::Value> = ix.list_runs(None, 10)?;
        assert_eq!(
            all,
            vec![serde_json::json!({"n": 2}), serde_json::json!({"n": 3})]
        );
        let ana: Vec<serde_json::Value> = ix.list_runs(Some("ana"), 10)?;
        assert_eq!(ana.len(), 1);
        assert_eq!(ix.get_run::<serde_json::Value>(SessionId::new())?, None);
        Ok(())
    }
}

/// The suite's cases, handed to `$m` after its own arguments.
macro_rules! with_cases {
    ($m:ident ! ($($args:tt)*)) => {
        $m!($($args)*;
            migrations_reach_the_latest_version_once,
            filters_select_by_owner_mode_and_time,
            rows_with_untyped_settings_still_list,
            version_2_is_upgraded_with_its_rows,
            programs_and_enrolments_round_trip,
            two_openers_migrate_once,
            lifecycle_of_a_row,
            runs_round_trip,
            version_3_is_upgraded_for_replicas,
            a_silent_replica_is_swept_by_another,
            two_claimers_take_each_trial_once);
    };
}

/// One test per case, on the index `$place` makes.
macro_rules! suite {
    ($place:expr; $($case:ident),*) => {
        $(
            #[test]
            fn $case() -> Result<(), IndexError> {
                super::cases::$case(&$place)
            }
        )*
    };
    ($place:expr, ignore = $why:literal; $($case:ident),*) => {
        $(
            #[test]
            #[ignore = $why]
            fn $case() -> Result<(), IndexError> {
                super::cases::$case(&$place)
            }
        )*
    };
}

/// SQLite: a file in a temporary dir.
mod sqlite {
    use super::*;

    pub struct File(tempfile::TempDir);

    impl File {
        pub fn new() -> Self {
            Self(tempfile::tempdir().unwrap_or_else(|e| panic!("temp dir: {e}")))
        }
    }

    impl Place for File {
        fn open_at(&self, version: usize) -> Result<Index, IndexError> {
            Index::sqlite_at(
                &self.0.path().join(drivecoach::recording::store::INDEX_FILE),
                version,
            )
        }
    }

    with_cases!(suite!(File::new()));
}

/// PostgreSQL: a database of its own per test, on the server libpq's
/// environment (`PGHOST`, `PGPORT`, `PGUSER`, `PGPASSWORD`) names.
mod postgres {
    use super::*;
    use std::sync::OnceLock;

    /// The runtime that drives the driver (the tests' threads block on it).
    fn runtime() -> &'static tokio::runtime::Runtime {
        static RT: OnceLock<tokio::runtime::Runtime> = OnceLock::new();
        RT.get_or_init(|| {
            tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()
                .unwrap_or_else(|e| panic!("runtime: {e}"))
        })
    }

    fn url(db: &str) -> String {
        let env = |k: &str, or: &str| std::env::var(k).unwrap_or_else(|_| or.to_owned());
        let Ok(host) = std::env::var("PGHOST") else {
            panic!(
                "PGHOST is not set: run these under a PostgreSQL server, e.g. `pg_virtualenv cargo test --test index -- --ignored` (scripts/test.sh does)"
            );
        };
        format!(
            "postgres://{}:{}@{}:{}/{db}",
            env("PGUSER", "postgres"),
            env("PGPASSWORD", ""),
            host,
            env("PGPORT", "5432")
        )
    }

    pub struct Database(String);

    impl Database {
        /// A new, empty database.
        pub fn new() -> Self {
            let name = format!(
                "drivecoach_test_{}",
                SessionId::new().to_string().replace('-', "")
            );
            let admin = url(&std::env::var("PGDATABASE").unwrap_or_else(|_| "postgres".into()));
            runtime().block_on(async {
                let (client, conn) = tokio_postgres::connect(&admin, tokio_postgres::NoTls)
                    .await
                    .unwrap_or_else(|e| panic!("connecting to {admin}: {e}"));
                let conn = tokio::spawn(conn);
                client
                    .batch_execute(&format!("CREATE DATABASE {name}"))
                    .await
                    .unwrap_or_else(|e| panic!("CREATE DATABASE {name}: {e}"));
                drop(client);
                let _ = conn.await;
            });
            Self(url(&name))
        }
    }

    impl Place for Database {
        fn open_at(&self, version: usize) -> Result<Index, IndexError> {
            Index::postgres_at(&self.0, runtime().handle().clone(), version)
        }
    }

    with_cases!(suite!(
        Database::new(),
        ignore = "needs PostgreSQL: scripts/test.sh runs these under pg_virtualenv"
    ));

    /// A wrong address is refused at open, naming where (not the password).
    #[test]
    fn an_unreachable_server_is_named() {
        let err = Index::postgres(
            "postgres://nobody:secret@127.0.0.1:1/none",
            runtime().handle().clone(),
        )
        .map(drop)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
        assert!(err.contains("127.0.0.1:1/none"), "{err}");
        assert!(!err.contains("secret"), "{err}");
    }
}
