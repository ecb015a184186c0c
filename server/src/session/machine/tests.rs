//! The lifecycle driven by synthetic time: no clock, no threads, no
//! disk. Thresholds are the watchdog's defaults (stale 100 ms, pause
//! 500 ms, grace 30 s); ticks come every 33 ms like the server's.
use super::*;
use crate::session::spec::{ExpertChoice, Mode, SessionSpec, SpeedSpec};
use crate::sim::course::Course;

const TICK: Duration = Duration::from_millis(33);

struct Rig {
    m: LiveMachine,
    now: Duration,
    out: Vec<Output>,
}

fn rig(initial_speed_mps: f64) -> Rig {
    let course = Course::default_slalom().unwrap_or_else(|e| panic!("{e}"));
    let spec = SessionSpec {
        speed: SpeedSpec::Pedals { initial_speed_mps },
        ..SessionSpec::new(Mode::Trainee, course, ExpertChoice::D1, 7)
    };
    let session = spec.build(None).unwrap_or_else(|e| panic!("{e}"));
    Rig {
        m: LiveMachine::new(session, WatchdogConfig::default(), Duration::ZERO),
        now: Duration::ZERO,
        out: Vec::new(),
    }
}

fn input() -> Command {
    Command::Input(DriverInput::new(Some(0.05), 0.3, 0.0).unwrap_or_else(|e| panic!("{e}")))
}

impl Rig {
    fn cmd(&mut self, c: Command) -> Vec<Output> {
        self.m.command(c, self.now, &mut self.out);
        std::mem::take(&mut self.out)
    }

    /// One tick `TICK` after the last.
    fn tick(&mut self) -> Vec<Output> {
        self.now += TICK;
        self.m.tick(self.now, &mut self.out);
        std::mem::take(&mut self.out)
    }

    /// Ticks with input each tick for `d`.
    fn drive(&mut self, d: Duration) -> usize {
        let end = self.now + d;
        let mut stepped = 0;
        while self.now < end {
            self.cmd(input());
            stepped += ticks(&self.tick());
        }
        stepped
    }

    /// Silent ticks until a status comes; (reason, time since `from`).
    fn until_status(&mut self, from: Duration) -> (SessionState, Reason, Duration) {
        for _ in 0..3000 {
            for o in self.tick() {
                match o {
                    Output::Status(s, r)
                    | Output::End {
                        state: s,
                        reason: r,
                        ..
                    } => {
                        return (s, r, self.now - from);
                    }
                    _ => {}
                }
            }
        }
        panic!("no status change");
    }

    fn speed(&self) -> f64 {
        self.m.session().run().state().car.speed_mps
    }
}

fn ticks(out: &[Output]) -> usize {
    out.iter()
        .filter(|o| matches!(o, Output::Tick { .. }))
        .count()
}

fn statuses(out: &[Output]) -> Vec<(SessionState, Reason)> {
    out.iter()
        .filter_map(|o| match o {
            Output::Status(s, r) => Some((*s, *r)),
            _ => None,
        })
        .collect()
}

#[test]
fn created_sessions_wait_for_start_and_record_the_command() {
    let mut r = rig(5.0);
    r.cmd(Command::DriverJoined);
    assert_eq!(ticks(&r.tick()), 0, "nothing moves before start");
    let out = r.cmd(Command::Control(ControlCommand::Start));
    assert!(matches!(&out[0], Output::Event(_, Event::Control { command }) if command == "start"));
    assert_eq!(statuses(&out), [(SessionState::Running, "start")]);
    assert_eq!(r.drive(Duration::from_millis(330)), 10);
    assert_eq!(r.m.state(), SessionState::Running);
}

#[test]
fn silence_goes_stale_then_pauses_brakes_to_a_stop_and_input_resumes() {
    let mut r = rig(8.0);
    r.cmd(Command::DriverJoined);
    r.cmd(Command::Control(ControlCommand::Start));
    r.drive(Duration::from_secs(2));
    // The last input came just before the last tick.
    let silent_from = r.now - TICK;
    let (state, reason, after) = r.until_status(silent_from);
    assert_eq!((state, reason), (SessionState::Running, "stale"));
    assert!(after >= Duration::from_millis(100) && after < Duration::from_millis(133));
    assert_eq!(r.m.session().hold(), crate::session::live::Hold::Coast);
    assert_eq!(
        r.m.session().input().throttle(),
        0.3,
        "the input is kept, not overwritten"
    );
    let (state, reason, after) = r.until_status(silent_from);
    assert_eq!((state, reason), (SessionState::Paused, "watchdog"));
    assert!(after >= Duration::from_millis(500) && after < Duration::from_millis(533));
    // Paused by the watchdog: it brakes to a stop, then stops stepping.
    assert!(r.speed() > 1.0);
    let mut stepped = 0;
    for _ in 0..300 {
        stepped += ticks(&r.tick());
    }
    assert!(
        stepped > 0 && stepped < 300,
        "brakes, then freezes ({stepped} ticks)"
    );
    assert!(r.speed().abs() < STOPPED_SPEED_MPS);
    assert_eq!(ticks(&r.tick()), 0);
    // Input resumes it.
    let out = r.cmd(input());
    assert_eq!(statuses(&out), [(SessionState::Running, "resumed")]);
    assert!(out.iter().any(|o| matches!(o, Output::Trip(Trip::Resumed))));
    assert_eq!(ticks(&r.tick()), 1);
}

#[test]
fn a_driver_pause_holds_the_car_where_it_is_until_start() {
    let mut r = rig(6.0);
    r.cmd(Command::DriverJoined);
    r.cmd(Command::Control(ControlCommand::Start));
    r.drive(Duration::from_secs(1));
    let out = r.cmd(Command::Control(ControlCommand::Pause));
    assert_eq!(statuses(&out), [(SessionState::Paused, "pause")]);
    assert_eq!(r.m.pause_reason(), Some(PauseReason::Driver));
    let x = r.m.session().run().state().car.x_m;
    for _ in 0..100 {
        assert_eq!(ticks(&r.tick()), 0);
    }
    assert_eq!(r.m.session().run().state().car.x_m, x);
    // Input while paused by the driver does not resume it.
    assert!(statuses(&r.cmd(input())).is_empty());
    let out = r.cmd(Command::Control(ControlCommand::Start));
    assert_eq!(statuses(&out), [(SessionState::Running, "start")]);
    assert_eq!(r.drive(Duration::from_millis(99)), 3);
}

#[test]
fn disconnect_pauses_reconnect_resumes_and_grace_expiry_aborts() {
    let mut r = rig(5.0);
    r.cmd(Command::DriverJoined);
    r.cmd(Command::Control(ControlCommand::Start));
    r.drive(Duration::from_secs(1));
    let out = r.cmd(Command::DriverLeft);
    assert_eq!(statuses(&out), [(SessionState::Paused, "disconnected")]);
    r.now += Duration::from_secs(29);
    r.tick();
    assert_eq!(r.m.state(), SessionState::Paused, "within the 30 s grace");
    let out = r.cmd(Command::DriverJoined);
    assert_eq!(statuses(&out), [(SessionState::Running, "resumed")]);
    r.drive(Duration::from_millis(500));
    r.cmd(Command::DriverLeft);
    let left = r.now;
    let (state, reason, after) = r.until_status(left);
    assert_eq!((state, reason), (SessionState::Aborted, "grace_expired"));
    assert!(after >= Duration::from_secs(30) && after < Duration::from_millis(30_033));
    // The end carries the summary; nothing happens after it.
    assert!(ticks(&r.tick()) == 0 && r.cmd(input()).is_empty());
}

#[test]
fn reset_restarts_the_run_and_keeps_recording_time_monotonic() {
    let mut r = rig(5.0);
    r.cmd(Command::DriverJoined);
    r.cmd(Command::Control(ControlCommand::Start));
    r.drive(Duration::from_millis(330));
    let out = r.cmd(Command::Control(ControlCommand::Reset));
    assert!(out.iter().any(|o| matches!(o, Output::Reset)));
    assert_eq!(statuses(&out), [(SessionState::Created, "reset")]);
    assert_eq!(r.m.session().run().state().time.tick(), 0);
    assert_eq!(r.m.session().input(), DriverInput::RELEASED);
    r.cmd(Command::Control(ControlCommand::Start));
    r.cmd(input());
    let out = r.tick();
    let Some(Output::Tick { time, record, .. }) = out.first() else {
        panic!("no tick: {out:?}");
    };
    assert_eq!(record.tick, 0, "a new run");
    assert_eq!(
        time.tick(),
        11,
        "10 ticks, then one for the reset, then this one"
    );
}

#[test]
fn finish_ends_with_a_summary_and_shutdown_aborts() {
    let mut r = rig(5.0);
    r.cmd(Command::DriverJoined);
    r.cmd(Command::Control(ControlCommand::Start));
    r.drive(Duration::from_millis(330));
    let out = r.cmd(Command::Control(ControlCommand::Finish));
    let Some(Output::End {
        state,
        reason,
        summary,
        completed,
        ..
    }) = out.last()
    else {
        panic!("no end: {out:?}");
    };
    assert_eq!(
        (*state, *reason, *completed),
        (SessionState::Finished, "finish", false)
    );
    assert_eq!(summary.ticks, 10);
    assert!(r.m.state().is_over());

    let mut r = rig(5.0);
    let out = r.cmd(Command::Shutdown);
    assert!(matches!(
        out.last(),
        Some(Output::End {
            state: SessionState::Aborted,
            reason: "shutdown",
            ..
        })
    ));
}

#[test]
fn a_session_nobody_joins_expires_after_the_grace_period() {
    let mut r = rig(5.0);
    let (state, reason, after) = r.until_status(Duration::ZERO);
    assert_eq!((state, reason), (SessionState::Aborted, "grace_expired"));
    assert!(after >= Duration::from_secs(30));
}

#[test]
fn each_tick_is_one_output_with_its_frame_data() {
    let mut r = rig(5.0);
    r.cmd(Command::DriverJoined);
    r.cmd(Command::Control(ControlCommand::Start));
    r.cmd(input());
    let out = r.tick();
    let [
        Output::Tick {
            state,
            lap_time_s,
            cones_hit,
            record,
            ..
        },
    ] = out.as_slice()
    else {
        panic!("{out:?}");
    };
    assert_eq!((*state, *cones_hit), (SessionState::Running, 0));
    assert!((lap_time_s - 1.0 / 30.0).abs() < 1e-12);
    assert_eq!(record.input.hand_angle_rad, Some(0.05));
    assert_eq!(record.input.throttle, 0.3);
}
