//! The WebSocket messages (see `docs/protocol.md`): what a driver sends,
//! what the server sends back, and the checks on every incoming frame.
//! Serde + JSON Schema types, published in the OpenAPI document.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::expert::SpeedRange;
use crate::guidance::GuidanceStream;
use crate::session::live::DriverInput;
pub use crate::session::live::MAX_HAND_ANGLE_RAD;
pub use crate::session::machine::{ControlCommand, SessionState};
use crate::session::messages::{Geometry, SummaryRecord, TickRecord};
use crate::sim::wheel::WheelSource;

/// Largest client frame the protocol accepts, bytes. An input message is
/// under 100 bytes; 4 KiB leaves room for any sane client and keeps a
/// flood of large frames cheap to refuse (answered with an error frame).
pub const MAX_WS_MESSAGE_BYTES: usize = 4096;

/// Frames above this are cut off by the WebSocket layer itself (the
/// connection is closed with 1009 "message too big"); between
/// [`MAX_WS_MESSAGE_BYTES`] and this the session answers with an error frame.
pub const WS_HARD_LIMIT_BYTES: usize = 64 * 1024;

/// Read buffer of each WebSocket, bytes. The WebSocket layer zero-fills its
/// read buffer to this size on every read; at its default of 128 KiB that
/// was the server's largest single cost with 200 drivers sending 30
/// inputs a second (a 100-byte message each). Larger frames still arrive:
/// the buffer only sets how much is read per call.
pub const WS_READ_BUFFER_BYTES: usize = 4096;

/// `steer_axis` ±1 maps to this hand angle, rad: 450° lock / 2.5 = 180°,
/// a comfortable range for a mouse or gamepad axis.
pub const STEER_AXIS_RANGE_RAD: f64 = 450.0 / 2.5 * std::f64::consts::PI / 180.0;

/// Client → server.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ClientMsg {
    /// The driver's hands and feet. Give `hand_angle_rad` or `steer_axis`
    /// (neither or null = hands off).
    Input {
        /// Hand angle, rad, positive = left.
        #[serde(default)]
        hand_angle_rad: Option<f64>,
        /// Normalised steering axis in [−1, 1] (±`STEER_AXIS_RANGE_RAD`).
        #[serde(default)]
        steer_axis: Option<f64>,
        /// A physical wheel's measured angle, rad, positive = left: only in a
        /// session created with `wheel: physical`, and only there (instead
        /// of `hand_angle_rad` and `steer_axis`).
        #[serde(default)]
        wheel_angle_rad: Option<f64>,
        /// Throttle in [0, 1].
        #[serde(default)]
        throttle: f64,
        /// Brake in [0, 1].
        #[serde(default)]
        brake: f64,
    },
    /// A control command.
    Control {
        /// The command.
        command: ControlCommand,
    },
}

/// Server → client.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ServerMsg {
    /// The state after a tick (every tick while running).
    State {
        /// Lifecycle state.
        session_state: SessionState,
        /// Time since the (last) start, s.
        lap_time_s: f64,
        /// Cones hit so far.
        cones_hit: u32,
        /// The tick record (as recorded).
        tick: TickRecord,
        /// With a physical wheel: what the guidance law beside it needs
        /// (absent otherwise, and while guidance is not engaged).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        guidance: Option<GuidanceStream>,
        /// While the car's speed is outside the speeds the expert was
        /// trained on: those speeds (its θd is not validated there).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        untrained_speed: Option<SpeedRange>,
    },
    /// The lifecycle state changed (or, on connect, what it is).
    Status {
        /// New state.
        session_state: SessionState,
        /// Why: `connected`, `start`, `pause`, `reset`, `watchdog`, `disconnected`, `resumed`, `finished`, `shutdown`, …
        reason: String,
        /// `driver` or `viewer` (on connect).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        role: Option<String>,
    },
    /// On connect, after the first status: what to draw (course, cones in
    /// hit-event order, the car).
    Meta {
        /// The geometry.
        geometry: Geometry,
    },
    /// The end: the run's metrics.
    Summary {
        /// The summary record (as recorded).
        summary: SummaryRecord,
    },
    /// A frame was refused; the session goes on.
    Error {
        /// Stable code: `bad_message`, `bad_value`, `too_large`, `read_only`, `busy`, `not_allowed`.
        code: String,
        /// Words.
        message: String,
    },
}

impl ServerMsg {
    /// An error frame.
    pub fn error(code: &str, message: impl Into<String>) -> Self {
        ServerMsg::Error {
            code: code.to_owned(),
            message: message.into(),
        }
    }
}

/// Why a client frame was refused: the error frame's code and words.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    /// Stable code.
    pub code: &'static str,
    /// Words.
    pub message: String,
}

fn refuse(code: &'static str, message: impl Into<String>) -> Refusal {
    Refusal {
        code,
        message: message.into(),
    }
}

/// A checked client frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Incoming {
    /// New input.
    Input(DriverInput),
    /// A command.
    Control(ControlCommand),
}

/// Parse and check one text frame for a session whose wheel is `wheel`.
pub fn parse_client(text: &str, wheel: WheelSource) -> Result<Incoming, Refusal> {
    if text.len() > MAX_WS_MESSAGE_BYTES {
        return Err(refuse(
            "too_large",
            format!(
                "frame of {} bytes; the limit is {MAX_WS_MESSAGE_BYTES}",
                text.len()
            ),
        ));
    }
    let msg: ClientMsg =
        serde_json::from_str(text).map_err(|e| refuse("bad_message", e.to_string()))?;
    match msg {
        ClientMsg::Control { command } => Ok(Incoming::Control(command)),
        ClientMsg::Input {
            hand_angle_rad,
            steer_axis,
            wheel_angle_rad,
            throttle,
            brake,
        } => {
            if wheel == WheelSource::Physical {
                if hand_angle_rad.is_some() || steer_axis.is_some() {
                    return Err(refuse(
                        "bad_value",
                        "this session has a physical wheel: send its angle as wheel_angle_rad, not hand_angle_rad or steer_axis",
                    ));
                }
                return match wheel_angle_rad {
                    Some(a) => DriverInput::measured(a, throttle, brake),
                    None => DriverInput::new(None, throttle, brake),
                }
                .map(Incoming::Input)
                .map_err(|e| refuse("bad_value", e.to_string()));
            }
            if wheel_angle_rad.is_some() {
                return Err(refuse(
                    "bad_value",
                    "wheel_angle_rad is for a session created with wheel: physical; this one simulates the wheel (send hand_angle_rad or steer_axis)",
                ));
            }
            let hand = match (hand_angle_rad, steer_axis) {
                (Some(_), Some(_)) => {
                    return Err(refuse(
                        "bad_value",
                        "give hand_angle_rad or steer_axis, not both",
                    ));
                }
                (Some(a), None) => Some(a),
                (None, Some(s)) if (-1.0..=1.0).contains(&s) => Some(s * STEER_AXIS_RANGE_RAD),
                (None, Some(s)) => {
                    return Err(refuse(
                        "bad_value",
                        format!("steer_axis must be in [-1, 1], got {s}"),
                    ));
                }
                (None, None) => None,
            };
            // The one check of a person's input; the session trusts it.
            DriverInput::new(hand, throttle, brake)
                .map(Incoming::Input)
                .map_err(|e| refuse("bad_value", e.to_string()))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn good_frames_parse() {
        let i = parse_client(
            r#"{"type":"input","hand_angle_rad":0.1,"throttle":0.3,"brake":0}"#,
            WheelSource::Simulated,
        );
        assert_eq!(
            i,
            DriverInput::new(Some(0.1), 0.3, 0.0)
                .map(Incoming::Input)
                .map_err(|_| refuse("", ""))
        );
        let Ok(Incoming::Input(a)) = parse_client(
            r#"{"type":"input","steer_axis":-0.5}"#,
            WheelSource::Simulated,
        ) else {
            panic!("steer_axis frame refused");
        };
        assert_eq!(a.hand_angle_rad(), Some(-0.5 * STEER_AXIS_RANGE_RAD));
        assert!((STEER_AXIS_RANGE_RAD - std::f64::consts::PI).abs() < 1e-12);
        assert_eq!(
            parse_client(
                r#"{"type":"control","command":"finish"}"#,
                WheelSource::Simulated
            ),
            Ok(Incoming::Control(ControlCommand::Finish))
        );
        let hands_off = parse_client(
            r#"{"type":"input","hand_angle_rad":null}"#,
            WheelSource::Simulated,
        );
        assert_eq!(hands_off, Ok(Incoming::Input(DriverInput::RELEASED)));
    }

    #[test]
    fn bad_frames_are_refused_with_a_code() {
        let code = |t: &str| {
            parse_client(t, WheelSource::Simulated)
                .err()
                .map(|r| r.code)
        };
        assert_eq!(code("{"), Some("bad_message"));
        assert_eq!(code(r#"{"type":"warp","speed":9}"#), Some("bad_message"));
        assert_eq!(
            code(r#"{"type":"input","hand_angle_rad":NaN}"#),
            Some("bad_message")
        );
        assert_eq!(
            code(r#"{"type":"input","hand_angle_rad":1e400}"#),
            Some("bad_message")
        );
        assert_eq!(
            code(r#"{"type":"input","hand_angle_rad":1e300}"#),
            Some("bad_value")
        );
        assert_eq!(
            code(r#"{"type":"input","throttle":1.5}"#),
            Some("bad_value")
        );
        assert_eq!(
            code(r#"{"type":"input","steer_axis":2}"#),
            Some("bad_value")
        );
        assert_eq!(
            code(r#"{"type":"input","steer_axis":0,"hand_angle_rad":0}"#),
            Some("bad_value")
        );
        assert_eq!(code(r#"{"type":"input","extra":1}"#), Some("bad_message"));
        assert_eq!(
            code(r#"{"type":"control","command":"explode"}"#),
            Some("bad_message")
        );
        let big = format!(
            r#"{{"type":"input","pad":"{}"}}"#,
            "x".repeat(MAX_WS_MESSAGE_BYTES)
        );
        assert_eq!(code(&big), Some("too_large"));
    }

    /// A physical wheel's session takes `wheel_angle_rad` and nothing else
    /// steers it; a simulated one refuses `wheel_angle_rad`, naming why.
    #[test]
    fn the_wheel_decides_which_angle_is_accepted() {
        let physical = |t: &str| parse_client(t, WheelSource::Physical);
        let Ok(Incoming::Input(i)) =
            physical(r#"{"type":"input","wheel_angle_rad":-1.5,"throttle":0.2}"#)
        else {
            panic!("a physical wheel's angle was refused");
        };
        assert_eq!(i.wheel_angle_rad(), Some(-1.5));
        assert_eq!(i.hand_angle_rad(), None);
        let refused = physical(r#"{"type":"input","hand_angle_rad":0.1}"#).err();
        assert!(
            refused.is_some_and(|r| r.code == "bad_value" && r.message.contains("wheel_angle_rad"))
        );
        let refused = physical(r#"{"type":"input","wheel_angle_rad":1e9}"#).err();
        assert!(refused.is_some_and(|r| r.message.contains("wheel_angle_rad must be finite")));
        let refused = parse_client(
            r#"{"type":"input","wheel_angle_rad":0.1}"#,
            WheelSource::Simulated,
        )
        .err();
        assert!(
            refused.is_some_and(|r| r.code == "bad_value" && r.message.contains("wheel: physical"))
        );
    }
}
