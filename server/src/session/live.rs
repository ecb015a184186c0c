//! A session: a run on a course with an expert, guidance and a pilot —
//! whoever holds the wheel (nobody, a person through [`Session::set_input`],
//! or a simulated driver). Built only by [`super::spec::SessionSpec::build`].
//!
//! [`Session::step`] advances one control tick and returns its record. It
//! is pure (no clock, no I/O), so the live machine, the batch executor and
//! tests all drive the same code. A tick has two halves so that a batch
//! executor can run the CNN for many sessions at once:
//! [`Session::begin_tick`] observes and hands back the CNN's input, and
//! [`Session::end_tick`] takes the CNN's answer and steps the physics.
//! `step` is the two with the session's own inference in between.

use serde::{Deserialize, Serialize};

use super::messages::{
    Event, InputMsg, MetaRecord, RECORDING_FORMAT, SummaryRecord, TICK_RECORD_VERSION, TickRecord,
};
use super::run::Run;
use super::spec::{ExpertSlot, LabelSlot, SessionSpec, SimulatedDriver};
use crate::expert::features::{FeatureMatrix, Features, feature_matrix};
use crate::expert::{Expert, ExpertError, Observation, SpeedRange};
use crate::guidance::{Guidance, GuidanceStream};
use crate::sim::plant::{Controls, PlantState};
use crate::sim::speed_profile::SpeedProfile;
use crate::sim::time::TICK_DT_S;
use crate::sim::vehicle::Longitudinal;
use crate::sim::wheel::{Hand, WheelSource};

/// Largest |hand angle| a driver's input may hold, rad (the wheel's lock,
/// 450°, plus margin).
pub const MAX_HAND_ANGLE_RAD: f64 = 2.0 * std::f64::consts::TAU;

/// Who holds the wheel.
#[derive(Debug, Clone)]
pub enum Pilot {
    /// Nobody: only the guidance torque turns the wheel (autopilot).
    HandsOff,
    /// A person, through [`Session::set_input`].
    External,
    /// A simulated driver (expert demo or simulated novice).
    Simulated(Box<SimulatedDriver>),
}

/// How the car's speed is set, resolved from the spec's speed.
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

impl SpeedControl {
    fn initial_speed_mps(&self) -> f64 {
        match self {
            SpeedControl::Profile { profile } => profile.initial_speed_mps(),
            SpeedControl::Pedals { initial_speed_mps } => *initial_speed_mps,
        }
    }
}

/// A person's input, checked once where it enters ([`DriverInput::new`]);
/// everything downstream trusts it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DriverInput {
    hand_angle_rad: Option<f64>,
    wheel_angle_rad: Option<f64>,
    throttle: f64,
    brake: f64,
}

/// Why an input was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InputError {
    /// The hand angle is not finite or beyond the lock.
    #[error("hand_angle_rad must be finite and within ±{MAX_HAND_ANGLE_RAD:.3}, got {0}")]
    HandAngle(f64),
    /// A physical wheel's angle is not finite or beyond the lock.
    #[error("wheel_angle_rad must be finite and within ±{MAX_HAND_ANGLE_RAD:.3}, got {0}")]
    WheelAngle(f64),
    /// A pedal is outside [0, 1].
    #[error("{0} must be in [0, 1], got {1}")]
    Pedal(&'static str, f64),
}

impl DriverInput {
    /// Hands off, pedals released.
    pub const RELEASED: Self = Self {
        hand_angle_rad: None,
        wheel_angle_rad: None,
        throttle: 0.0,
        brake: 0.0,
    };

    /// A checked input: a finite hand angle within ±[`MAX_HAND_ANGLE_RAD`]
    /// (`None` = hands off), pedals in [0, 1].
    pub fn new(hand_angle_rad: Option<f64>, throttle: f64, brake: f64) -> Result<Self, InputError> {
        if let Some(a) = hand_angle_rad
            && !(a.is_finite() && a.abs() <= MAX_HAND_ANGLE_RAD)
        {
            return Err(InputError::HandAngle(a));
        }
        let pedal = |name, v: f64| {
            if (0.0..=1.0).contains(&v) {
                Ok(v)
            } else {
                Err(InputError::Pedal(name, v))
            }
        };
        Ok(Self {
            hand_angle_rad,
            wheel_angle_rad: None,
            throttle: pedal("throttle", throttle)?,
            brake: pedal("brake", brake)?,
        })
    }

    /// A checked input from a physical wheel: its measured angle, finite and
    /// within ±[`MAX_HAND_ANGLE_RAD`], pedals in [0, 1].
    pub fn measured(wheel_angle_rad: f64, throttle: f64, brake: f64) -> Result<Self, InputError> {
        if !(wheel_angle_rad.is_finite() && wheel_angle_rad.abs() <= MAX_HAND_ANGLE_RAD) {
            return Err(InputError::WheelAngle(wheel_angle_rad));
        }
        Ok(Self {
            wheel_angle_rad: Some(wheel_angle_rad),
            ..Self::new(None, throttle, brake)?
        })
    }

    /// A physical wheel's measured angle, rad.
    pub fn wheel_angle_rad(&self) -> Option<f64> {
        self.wheel_angle_rad
    }

    /// Where the hand holds the wheel, rad; `None` = hands off.
    pub fn hand_angle_rad(&self) -> Option<f64> {
        self.hand_angle_rad
    }

    /// Throttle in [0, 1].
    pub fn throttle(&self) -> f64 {
        self.throttle
    }

    /// Brake in [0, 1].
    pub fn brake(&self) -> f64 {
        self.brake
    }
}

/// What the lifecycle imposes on the pedals, whatever the driver's input.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Hold {
    /// The driver's input (or the speed profile) as it is.
    #[default]
    Free,
    /// Pedals released, the hand where it was (input went stale).
    Coast,
    /// Full brake, whatever the speed control says (a pause stopping the car).
    Brake,
}

/// The half-done tick between [`Session::begin_tick`] and [`Session::end_tick`].
#[derive(Debug, Clone, Copy)]
struct Pending {
    state: PlantState,
    features: Features,
}

/// One session.
pub struct Session {
    spec: SessionSpec,
    speed: SpeedControl,
    run: Run,
    expert: ExpertSlot,
    guidance: Guidance,
    pilot: Pilot,
    label: LabelSlot,
    input: DriverInput,
    hold: Hold,
    expert_failures: u64,
    /// The car is outside the expert's trained speeds (with hysteresis).
    outside_trained_speed: bool,
    pending: Option<Pending>,
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session")
            .field("mode", &self.spec.mode)
            .field("expert", &self.expert_name())
            .finish_non_exhaustive()
    }
}

impl Session {
    /// Put the parts together (only [`SessionSpec::build`] calls this).
    pub(super) fn assemble(
        spec: SessionSpec,
        speed: SpeedControl,
        guidance: Guidance,
        expert: ExpertSlot,
        pilot: Pilot,
        label: LabelSlot,
    ) -> Self {
        let run = Run::new(
            spec.course.clone(),
            spec.plant.clone(),
            speed.initial_speed_mps(),
        );
        Self {
            spec,
            speed,
            run,
            expert,
            guidance,
            pilot,
            label,
            input: DriverInput::RELEASED,
            hold: Hold::Free,
            expert_failures: 0,
            outside_trained_speed: false,
            pending: None,
        }
    }

    /// Back to the start line: run, guidance, expert and simulated driver
    /// forgotten; the spec is kept.
    pub fn restart(&mut self) {
        self.run = Run::new(
            self.spec.course.clone(),
            self.spec.plant.clone(),
            self.speed.initial_speed_mps(),
        );
        self.guidance.reset();
        if let ExpertSlot::Synthetic(d) = &mut self.expert {
            Expert::reset(d.as_mut());
        }
        if let Pilot::Simulated(s) = &mut self.pilot {
            Expert::reset(&mut s.driver);
        }
        if let LabelSlot::Passenger(d, _) = &mut self.label {
            Expert::reset(d.as_mut());
        }
        self.input = DriverInput::RELEASED;
        self.hold = Hold::Free;
        self.expert_failures = 0;
        self.outside_trained_speed = false;
        self.pending = None;
    }

    /// The spec this session was built from.
    pub fn spec(&self) -> &SessionSpec {
        &self.spec
    }

    /// The speed control in force.
    pub fn speed(&self) -> &SpeedControl {
        &self.speed
    }

    /// The run underneath (state, course, statistics).
    pub fn run(&self) -> &Run {
        &self.run
    }

    /// The guidance law in force.
    pub fn guidance(&self) -> &Guidance {
        &self.guidance
    }

    /// Mutable guidance, for the watchdog (`stale`/`resume`).
    pub fn guidance_mut(&mut self) -> &mut Guidance {
        &mut self.guidance
    }

    /// Ticks in which the expert failed to answer (guidance ramped out).
    pub fn expert_failures(&self) -> u64 {
        self.expert_failures
    }

    /// The person's latest input (the one copy).
    pub fn input(&self) -> DriverInput {
        self.input
    }

    /// Replace the person's input.
    pub fn set_input(&mut self, input: DriverInput) {
        self.input = input;
    }

    /// What the lifecycle imposes on the pedals.
    pub fn hold(&self) -> Hold {
        self.hold
    }

    /// Impose (or lift, with [`Hold::Free`]) a hold on the pedals.
    pub fn set_hold(&mut self, hold: Hold) {
        self.hold = hold;
    }

    /// The expert (the batch executor asks it for the CNN's model).
    pub fn expert_slot(&self) -> &ExpertSlot {
        &self.expert
    }

    /// The speeds the expert was trained on, when it says (the CNN; the
    /// synthetic experts plan for any speed).
    pub fn trained_speed_range(&self) -> Option<SpeedRange> {
        match &self.expert {
            ExpertSlot::Cnn(runner) => runner.model().speed_range(),
            _ => None,
        }
    }

    /// The trained speeds while the car is outside them (the HUD's
    /// warning), `None` while inside or with an expert that has none.
    pub fn outside_trained_speed(&self) -> Option<SpeedRange> {
        self.trained_speed_range()
            .filter(|_| self.outside_trained_speed)
    }

    /// The expert's name as recorded.
    pub fn expert_name(&self) -> String {
        match &self.expert {
            ExpertSlot::None => "none".to_owned(),
            ExpertSlot::Cnn(_) => "cnn".to_owned(),
            ExpertSlot::Synthetic(d) => d.name(),
        }
    }

    /// The first record of the recording.
    pub fn meta(&self) -> MetaRecord {
        let pilot = match &self.pilot {
            Pilot::HandsOff => serde_json::json!({ "kind": "hands_off" }),
            Pilot::External => serde_json::json!({ "kind": "external" }),
            Pilot::Simulated(d) => {
                serde_json::json!({ "kind": "simulated", "driver": d.driver.params() })
            }
        };
        let mut parameters = serde_json::json!({
            "expert": self.expert_name(),
            "guidance": self.guidance.config(),
            "speed": self.speed,
            "pilot": pilot,
            "label": self.spec.label,
            "stale_time_bound_s": self.guidance.stale_time_bound_s(),
        });
        if self.spec.wheel == WheelSource::Physical {
            parameters["wheel"] = serde_json::json!(self.spec.wheel);
        }
        MetaRecord {
            format: RECORDING_FORMAT.to_owned(),
            mode: self.spec.mode.name().to_owned(),
            course: self.spec.course.clone(),
            plant: self.spec.plant.clone(),
            seed: self.spec.seed,
            parameters,
            wall_clock_start_ns: None,
        }
    }

    /// First half of a tick: observe the state. Returns the CNN's input
    /// matrix when this session's expert is the CNN, for the caller to
    /// infer (batched or not) and pass to [`Session::end_tick`].
    pub fn begin_tick(&mut self) -> Option<FeatureMatrix> {
        let state = *self.run.state();
        let features = self.run.observe();
        self.pending = Some(Pending { state, features });
        match self.expert {
            ExpertSlot::Cnn(_) => Some(feature_matrix(&features)),
            _ => None,
        }
    }

    /// Second half of a tick: the expert's angle (`cnn` is the CNN's
    /// answer to the matrix `begin_tick` returned, ignored otherwise), the
    /// pilot's hands, guidance and 32 substeps of physics.
    pub fn end_tick(&mut self, cnn: Option<Result<f64, ExpertError>>) -> TickRecord {
        let Pending { state, features } = match self.pending.take() {
            Some(p) => p,
            None => {
                let state = *self.run.state();
                let features = self.run.observe();
                Pending { state, features }
            }
        };
        let tick = state.time.tick();
        let obs = Observation {
            course: self.run.course(),
            params: self.run.params(),
            state: &state,
            features: &features,
        };
        let expert_angle = match &mut self.expert {
            ExpertSlot::None => Ok(None),
            ExpertSlot::Cnn(runner) => match cnn {
                Some(answer) => answer,
                None => runner.infer(&feature_matrix(&features)),
            }
            .map(Some),
            ExpertSlot::Synthetic(d) => d.desired_wheel_angle_rad(&obs).map(Some),
        };
        let expert_failed = expert_angle.is_err();
        let expert_angle = match expert_angle {
            Ok(a) => a,
            Err(_) => {
                self.expert_failures += 1;
                None
            }
        };
        let physical = self.spec.wheel == WheelSource::Physical;
        // A physical wheel stays where it was until a measurement arrives.
        let measured_wheel_rad =
            physical.then(|| self.input.wheel_angle_rad.unwrap_or(state.wheel.angle_rad));
        let hand = match &mut self.pilot {
            Pilot::HandsOff => None,
            Pilot::External if physical => None,
            Pilot::External => self.input.hand_angle_rad.map(Hand::holding),
            Pilot::Simulated(s) => {
                let mut hand = s.driver.act(&obs);
                if let Some((noise, rng, true)) = &mut s.disturbance {
                    hand.target_angle_rad += noise.step(TICK_DT_S, rng);
                }
                Some(hand)
            }
        };
        let label = match &mut self.label {
            LabelSlot::Expert => expert_angle,
            LabelSlot::Driver(kind) => match &self.pilot {
                Pilot::Simulated(s) => Some(kind.of(&s.driver)),
                _ => None,
            },
            LabelSlot::Passenger(d, kind) => {
                d.act(&obs);
                Some(kind.of(d))
            }
        };
        let (throttle, brake) = match self.hold {
            Hold::Free => (self.input.throttle, self.input.brake),
            Hold::Coast => (0.0, 0.0),
            Hold::Brake => (0.0, 1.0),
        };
        let (longitudinal, speed_command) = match &self.speed {
            _ if self.hold == Hold::Brake => (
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
            SpeedControl::Pedals { .. } => (Longitudinal::Pedals { throttle, brake }, None),
        };
        // No target (no expert, or a failed one): the envelope ramps guidance out.
        self.guidance
            .set_target(expert_angle.unwrap_or(f64::NAN), tick);
        let controls = Controls {
            hand,
            longitudinal,
            measured_wheel_rad,
        };
        let guidance = &mut self.guidance;
        let mut events: Vec<Event> = self
            .run
            .advance(&controls, |_, s| guidance.torque(s, hand.as_ref()));
        if expert_failed {
            events.push(Event::Watchdog {
                state: "expert_failed".to_owned(),
            });
        }
        if let Some(range) = self.trained_speed_range() {
            let speed_mps = state.car.speed_mps;
            let outside = range.is_outside(speed_mps, self.outside_trained_speed);
            if outside != self.outside_trained_speed {
                events.push(if outside {
                    Event::OutsideTrainedSpeed { speed_mps, range }
                } else {
                    Event::InsideTrainedSpeed { speed_mps }
                });
            }
            self.outside_trained_speed = outside;
        }
        let (car, wheel) = TickRecord::state_parts(self.run.params(), &state, self.run.state());
        TickRecord {
            version: TICK_RECORD_VERSION,
            tick,
            time_s: state.time.seconds(),
            car,
            wheel,
            input: InputMsg {
                hand_angle_rad: hand.map(|h| h.target_angle_rad),
                wheel_angle_rad: measured_wheel_rad,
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
            expert_angle_rad: label,
            authority: self.guidance.authority(),
            events,
        }
    }

    /// Advance one control tick.
    pub fn step(&mut self) -> TickRecord {
        self.begin_tick();
        self.end_tick(None)
    }

    /// What a law beside a physical wheel needs after this tick; `None` in
    /// a simulated-wheel session or while guidance is not engaged.
    pub fn guidance_stream(&self) -> Option<GuidanceStream> {
        if self.spec.wheel != WheelSource::Physical {
            return None;
        }
        let params = self.run.params();
        let align_nm = params.wheel.align_torque_nm(
            self.run.state().car.front_lateral_force_n,
            params.vehicle.steering_ratio,
        );
        self.guidance.stream(align_nm)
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

#[cfg(test)]
mod tests;
