//! The names a session spec is made of, one type per domain word: who
//! drives ([`Mode`]), how much guidance ([`GuidanceChoice`]), who gives
//! θd ([`ExpertChoice`]) and which simulated driver ([`DriverChoice`]),
//! each with the serde, JSON Schema and clap derives the CLI, the API and
//! the index share. Pure data.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::expert::driver::DriverParams;
use crate::expert::styles;

/// Who drives.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema, clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// A person (or a simulated trainee) drives with guidance.
    Trainee,
    /// Hands off: the expert + PD guidance steer alone (the paper's trials).
    Autopilot,
    /// A synthetic expert drives without guidance.
    Demo,
}

impl Mode {
    /// The name as recorded and stored.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Trainee => "trainee",
            Mode::Autopilot => "autopilot",
            Mode::Demo => "demo",
        }
    }

    /// The mode of a stored name.
    pub fn parse(name: &str) -> Option<Self> {
        [Mode::Trainee, Mode::Autopilot, Mode::Demo]
            .into_iter()
            .find(|m| m.name() == name)
    }
}

/// How much guidance a trainee gets.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    Default,
    Serialize,
    Deserialize,
    JsonSchema,
    clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum GuidanceChoice {
    /// No guidance torque.
    Off,
    /// A constant authority (1 unless given).
    #[default]
    Fixed,
    /// Performance-based fading.
    Fading,
}

impl GuidanceChoice {
    /// Lower-case name for tables.
    pub fn name(self) -> &'static str {
        match self {
            Self::Off => "off",
            Self::Fixed => "fixed",
            Self::Fading => "fading",
        }
    }
}

/// Who says which angle an expert would hold (θd).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema, clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum ExpertChoice {
    /// The shipped CNN (the server's or the command's `--model`).
    Cnn,
    /// Synthetic expert d1.
    D1,
    /// Synthetic expert d2.
    D2,
    /// Synthetic expert d3.
    D3,
    /// Synthetic expert d4.
    D4,
}

impl ExpertChoice {
    /// The synthetic expert, as a driver (`None` for the CNN).
    pub fn driver(self) -> Option<DriverChoice> {
        match self {
            Self::Cnn => None,
            Self::D1 => Some(DriverChoice::D1),
            Self::D2 => Some(DriverChoice::D2),
            Self::D3 => Some(DriverChoice::D3),
            Self::D4 => Some(DriverChoice::D4),
        }
    }

    /// Its name: `cnn`, `d1` … `d4`.
    pub fn name(self) -> &'static str {
        self.driver().map_or("cnn", DriverChoice::name)
    }

    /// The synthetic expert's parameters (`None` for the CNN).
    pub fn synthetic(self) -> Option<DriverParams> {
        self.driver().map(DriverChoice::params)
    }
}

/// A simulated driver by name.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    Default,
    Serialize,
    Deserialize,
    JsonSchema,
    clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum DriverChoice {
    /// The simulated novice.
    #[default]
    Novice,
    /// Synthetic expert d1.
    D1,
    /// Synthetic expert d2.
    D2,
    /// Synthetic expert d3.
    D3,
    /// Synthetic expert d4.
    D4,
}

impl DriverChoice {
    /// Which synthetic expert it is (`None` for the novice).
    fn expert_index(self) -> Option<usize> {
        match self {
            Self::Novice => None,
            Self::D1 => Some(0),
            Self::D2 => Some(1),
            Self::D3 => Some(2),
            Self::D4 => Some(3),
        }
    }

    /// Its name: `novice`, `d1` … `d4`.
    pub fn name(self) -> &'static str {
        const EXPERTS: [&str; 4] = ["d1", "d2", "d3", "d4"];
        self.expert_index().map_or("novice", |i| EXPERTS[i])
    }

    /// Its parameters.
    pub fn params(self) -> DriverParams {
        self.expert_index()
            .map_or_else(styles::novice, styles::expert)
    }
}
