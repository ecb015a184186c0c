//! A session: a run on a course with an expert, guidance and a pilot —
//! whoever holds the wheel (nobody, a person through the API, or a
//! simulated driver). [`Session::step`] advances one control tick and
//! returns its record; it is pure (no clock, no I/O), so the server's
//! real-time loop, headless automated runs and tests all drive the same
//! code.

use serde::{Deserialize, Serialize};

use super::messages::{Event, InputMsg, MetaRecord, RECORDING_FORMAT, SummaryRecord, TickRecord};
use super::run::Run;
use crate::expert::driver::HumanDriver;
use crate::expert::{Expert, Observation};
use crate::guidance::{Guidance, GuidanceConfig, GuidanceConfigError};
use crate::sim::course::Course;
use crate::sim::plant::{Controls, PlantParams};
use crate::sim::speed_profile::SpeedProfile;
use crate::sim::vehicle::Longitudinal;
use crate::sim::wheel::Hand;

/// Who holds the wheel.
#[derive(Debug, Clone)]
pub enum Pilot {
    /// Nobody: only the guidance torque turns the wheel (autopilot).
    HandsOff,
    /// A person, through [`Session::set_input`].
    External,
    /// A simulated driver (expert demo or simulated novice).
    Simulated(Box<HumanDriver>),
}

/// How the car's speed is set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SpeedControl {
    /// A speed profile over time (cruise control; the paper's trials).
    Profile {
        /// The profile.
        profile: SpeedProfile,
    },
    /// The driver's throttle and brake.
    Pedals {
        /// Speed at the start, m/s.
        initial_speed_mps: f64,
    },
}

/// The driver's latest input from outside (sanitised on entry).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DriverInput {
    /// Where the hand holds the wheel, rad; `None` = hands off.
    pub hand_angle_rad: Option<f64>,
    /// Throttle in [0, 1].
    pub throttle: f64,
    /// Brake in [0, 1].
    pub brake: f64,
}

/// Everything a session is made from (recorded in its meta record).
#[derive(Debug, Clone)]
pub struct SessionSetup {
    /// "trainee", "autopilot", "demo".
    pub mode: String,
    /// The course.
    pub course: Course,
    /// Physics.
    pub plant: PlantParams,
    /// Guidance.
    pub guidance: GuidanceConfig,
    /// Speed.
    pub speed: SpeedControl,
    /// Seed of the run's randomness (recorded).
    pub seed: u64,
}

/// One session.
pub struct Session {
    setup: SessionSetup,
    run: Run,
    expert: Box<dyn Expert>,
    guidance: Guidance,
    pilot: Pilot,
    input: DriverInput,
    expert_failures: u64,
    /// Brakes fully whatever the speed control says (a paused session
    /// stopping the car); set by the server's watchdog.
    braking: bool,
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session")
            .field("mode", &self.setup.mode)
            .field("expert", &self.expert.name())
            .finish()
    }
}

fn unit(v: f64) -> f64 {
    if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    }
}

impl Session {
    /// A session at the course's start.
    pub fn new(
        setup: SessionSetup,
        expert: Box<dyn Expert>,
        pilot: Pilot,
    ) -> Result<Self, GuidanceConfigError> {
        let guidance = Guidance::new(setup.guidance.clone(), &setup.plant)?;
        let initial = match &setup.speed {
            SpeedControl::Profile { profile } => profile.initial_speed_mps(),
            SpeedControl::Pedals { initial_speed_mps } => *initial_speed_mps,
        };
        let run = Run::new(setup.course.clone(), setup.plant.clone(), initial);
        Ok(Self {
            setup,
            run,
            expert,
            guidance,
            pilot,
            input: DriverInput::default(),
            expert_failures: 0,
            braking: false,
        })
    }

    /// Back to the start line: run, guidance, expert and simulated driver
    /// forgotten; the setup is kept.
    pub fn restart(&mut self) {
        let initial = match &self.setup.speed {
            SpeedControl::Profile { profile } => profile.initial_speed_mps(),
            SpeedControl::Pedals { initial_speed_mps } => *initial_speed_mps,
        };
        self.run = Run::new(self.setup.course.clone(), self.setup.plant.clone(), initial);
        self.guidance.reset();
        self.expert.reset();
        if let Pilot::Simulated(driver) = &mut self.pilot {
            Expert::reset(driver.as_mut());
        }
        self.input = DriverInput::default();
        self.expert_failures = 0;
        self.braking = false;
    }

    /// Brake fully (and ignore the throttle and any speed profile) until
    /// called with `false`: how a paused session brings the car to a stop.
    pub fn set_braking(&mut self, braking: bool) {
        self.braking = braking;
    }

    /// The setup this session was made from.
    pub fn setup(&self) -> &SessionSetup {
        &self.setup
    }

    /// The run underneath (state, course, statistics).
    pub fn run(&self) -> &Run {
        &self.run
    }

    /// The guidance law in force.
    pub fn guidance(&self) -> &Guidance {
        &self.guidance
    }

    /// Mutable guidance, for the watchdog (`stale`/`resume`) and mode changes.
    pub fn guidance_mut(&mut self) -> &mut Guidance {
        &mut self.guidance
    }

    /// Ticks in which the expert failed to answer (guidance ramped out).
    pub fn expert_failures(&self) -> u64 {
        self.expert_failures
    }

    /// Replace the external driver's input; non-finite values count as
    /// "hands off" / "pedal released".
    pub fn set_input(&mut self, input: DriverInput) {
        self.input = DriverInput {
            hand_angle_rad: input.hand_angle_rad.filter(|a| a.is_finite()),
            throttle: unit(input.throttle),
            brake: unit(input.brake),
        };
    }

    /// The first record of the recording.
    pub fn meta(&self) -> MetaRecord {
        let pilot = match &self.pilot {
            Pilot::HandsOff => serde_json::json!({ "kind": "hands_off" }),
            Pilot::External => serde_json::json!({ "kind": "external" }),
            Pilot::Simulated(d) => serde_json::json!({ "kind": "simulated", "driver": d.params() }),
        };
        MetaRecord {
            format: RECORDING_FORMAT.to_owned(),
            mode: self.setup.mode.clone(),
            course: self.setup.course.clone(),
            plant: self.setup.plant.clone(),
            seed: self.setup.seed,
            parameters: serde_json::json!({
                "expert": self.expert.name(),
                "guidance": self.setup.guidance,
                "speed": self.setup.speed,
                "pilot": pilot,
                "stale_time_bound_s": self.guidance.stale_time_bound_s(),
            }),
        }
    }

    /// Advance one control tick.
    pub fn step(&mut self) -> TickRecord {
        let state = *self.run.state();
        let tick = state.time.tick();
        let features = self.run.observe();
        let obs = Observation {
            course: self.run.course(),
            params: self.run.params(),
            state: &state,
            features: &features,
        };
        let expert_angle = match self.expert.desired_wheel_angle_rad(&obs) {
            Ok(angle) => Some(angle),
            Err(_) => {
                self.expert_failures += 1;
                None
            }
        };
        let hand = match &mut self.pilot {
            Pilot::HandsOff => None,
            Pilot::External => self.input.hand_angle_rad.map(Hand::holding),
            Pilot::Simulated(driver) => Some(driver.act(&obs)),
        };
        let (longitudinal, speed_command) = match &self.setup.speed {
            _ if self.braking => (
                Longitudinal::Pedals {
                    throttle: 0.0,
                    brake: 1.0,
                },
                None,
            ),
            SpeedControl::Profile { profile } => {
                let target = profile.speed_at(state.time.seconds());
                (Longitudinal::Speed { target_mps: target }, Some(target))
            }
            SpeedControl::Pedals { .. } => (
                Longitudinal::Pedals {
                    throttle: self.input.throttle,
                    brake: self.input.brake,
                },
                None,
            ),
        };
        // A failed expert gives no target: the envelope ramps guidance out.
        self.guidance
            .set_target(expert_angle.unwrap_or(f64::NAN), tick);
        let controls = Controls { hand, longitudinal };
        let guidance = &mut self.guidance;
        let mut events: Vec<Event> = self
            .run
            .advance(&controls, |_, s| guidance.torque(s, hand.as_ref()));
        if expert_angle.is_none() {
            events.push(Event::Watchdog {
                state: "expert_failed".to_owned(),
            });
        }
        let (car, wheel) = TickRecord::state_parts(self.run.params(), &state);
        TickRecord {
            tick,
            time_s: state.time.seconds(),
            car,
            wheel,
            input: InputMsg {
                hand_angle_rad: hand.map(|h| h.target_angle_rad),
                throttle: match longitudinal {
                    Longitudinal::Pedals { throttle, .. } => throttle,
                    _ => 0.0,
                },
                brake: match longitudinal {
                    Longitudinal::Pedals { brake, .. } => brake,
                    _ => 0.0,
                },
                speed_command_mps: speed_command,
            },
            features,
            expert_angle_rad: expert_angle,
            authority: self.guidance.authority(),
            events,
        }
    }

    /// The car crossed the finish line.
    pub fn finished(&self) -> bool {
        self.run.finished()
    }

    /// The summary record so far.
    pub fn summary(&self) -> SummaryRecord {
        let mut s = self.run.summary();
        let g = self.guidance.stats();
        s.metrics
            .insert("torque_limit_hits".into(), g.limit_hits as f64);
        s.metrics
            .insert("expert_failures".into(), self.expert_failures as f64);
        s
    }
}
