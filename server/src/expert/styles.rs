//! The four synthetic expert drivers and the simulated novice: documented
//! parameter sets for [`HumanDriver`](super::driver::HumanDriver), and the
//! per-maneuver variation a real driver shows from run to run.
//!
//! | driver | style | shape | start delay | lead | clearance | preview | delay | hold | lag | noise |
//! |---|---|---|---|---|---|---|---|---|---|---|
//! | d1 | smooth, textbook | quintic | 6 m | 4.0 m | 0.85 m | 1.10 s | 0.14 s | 0.10 s | 0.10 s | 0.4° |
//! | d2 | brisk, late | septic | 14 m | 2.0 m | 0.75 m | 0.90 s | 0.12 s | 0.07 s | 0.08 s | 0.6° |
//! | d3 | cautious, early | quintic | 0 m | 7.0 m | 1.00 m | 1.25 s | 0.17 s | 0.13 s | 0.12 s | 0.3° |
//! | d4 | sporty, tight | septic | 10 m | 3.0 m | 0.70 m | 1.00 s | 0.15 s | 0.10 s | 0.11 s | 0.5° |
//! | novice | hesitant | quintic | 20 m | 0.5 m | 0.40 m | 0.90 s | 0.25 s | 0.20 s | 0.15 s | 1.5° |
//!
//! Paths are planned through the course's free corridor (`expert::route`):
//! `clearance` is the margin kept from cones; at low speed the driver keeps
//! the previous pass lane `start delay` past a set and reaches the next
//! one `lead` before it (how late it commits; both shrink to zero at
//! 60 km/h); `shape` names the QP's smoothing length (quintic 2 m, septic
//! 4 m: the septic driver smooths its curvature rate more). Experts
//! predict the car's motion over their own delays (`prediction` 1); the
//! novice does not (0).
//!
//! Delays and lags are in the range reported for drivers in lane changes
//! (reaction 0.1–0.2 s, neuromuscular time constant ≈ 0.1 s); the novice has
//! a longer delay, shorter preview, coarser and noisier corrections, a late
//! start and a weaker grip. Per maneuver, lane-change aggression, lead and
//! clearance vary by a few per cent ([`vary`]).

use rand::Rng;

use super::driver::DriverParams;
use super::path::Polynomial;

/// How many synthetic experts there are.
pub const EXPERT_COUNT: usize = 4;

#[allow(clippy::too_many_arguments)]
fn driver(
    name: &str,
    shape: Polynomial,
    start_delay_m: f64,
    lead_m: f64,
    clearance_m: f64,
    preview_time_s: f64,
    reaction_delay_s: f64,
    correction_interval_s: f64,
    neuromuscular_lag_s: f64,
    motor_noise_deg: f64,
) -> DriverParams {
    DriverParams {
        name: name.to_owned(),
        shape,
        start_delay_m,
        lead_m,
        clearance_m,
        preview_time_s,
        min_preview_m: 4.0,
        reaction_delay_s,
        correction_interval_s,
        correction_threshold_rad: 4f64.to_radians(),
        neuromuscular_lag_s,
        motor_noise_rad: motor_noise_deg.to_radians(),
        motor_noise_time_s: 0.4,
        torque_compensation: 0.9,
        prediction: 1.0,
        anticipation_share: super::driver::ANTICIPATION_SHARE,
        response_share: super::driver::VEHICLE_RESPONSE_SHARE,
        grip_stiffness_nm_per_rad: 12.0,
        grip_damping_nms_per_rad: 0.5,
    }
}

/// Expert `index` (0-based; wraps around).
pub fn expert(index: usize) -> DriverParams {
    match index % EXPERT_COUNT {
        0 => driver(
            "d1",
            Polynomial::Quintic,
            6.0,
            4.0,
            0.85,
            1.10,
            0.14,
            0.10,
            0.10,
            0.4,
        ),
        1 => driver(
            "d2",
            Polynomial::Septic,
            14.0,
            2.0,
            0.75,
            0.90,
            0.12,
            0.07,
            0.08,
            0.6,
        ),
        2 => driver(
            "d3",
            Polynomial::Quintic,
            0.0,
            7.0,
            1.00,
            1.25,
            0.17,
            0.13,
            0.12,
            0.3,
        ),
        _ => driver(
            "d4",
            Polynomial::Septic,
            10.0,
            3.0,
            0.70,
            1.00,
            0.15,
            0.10,
            0.11,
            0.5,
        ),
    }
}

/// The simulated novice.
pub fn novice() -> DriverParams {
    DriverParams {
        correction_threshold_rad: 8f64.to_radians(),
        torque_compensation: 0.3,
        prediction: 0.0,
        // The anticipation every driver had before the experts learned
        // the car's speed-dependent lag (docs/experts.md, Tracking at the
        // limit): with the experts' 0.6 and 1.4 the novice hit 654 cones
        // on ISO 3888-2 unguided (586 with these) and guidance left 27–31 %
        // of them (19–23 % with these).
        anticipation_share: 0.8,
        response_share: 0.84,
        grip_stiffness_nm_per_rad: 6.0,
        grip_damping_nms_per_rad: 0.3,
        ..driver(
            "novice",
            Polynomial::Quintic,
            20.0,
            0.5,
            0.40,
            0.90,
            0.25,
            0.20,
            0.15,
            1.5,
        )
    }
}

/// Look a driver up by name: "d1" … "d4" or "novice".
pub fn by_name(name: &str) -> Option<DriverParams> {
    match name {
        "novice" => Some(novice()),
        _ => (0..EXPERT_COUNT).map(expert).find(|d| d.name == name),
    }
}

/// One maneuver's version of a driver: start delay ±2 m, lead ±1 m,
/// clearance ±0.08 m, preview ±5 %, drawn uniformly.
pub fn vary(base: &DriverParams, rng: &mut impl Rng) -> DriverParams {
    let mut d = base.clone();
    let mut jitter =
        |value: &mut f64, half_width: f64| *value += half_width * (2.0 * rng.random::<f64>() - 1.0);
    jitter(&mut d.start_delay_m, 2.0);
    jitter(&mut d.lead_m, 1.0);
    jitter(&mut d.clearance_m, 0.08);
    let pv = base.preview_time_s * 0.05;
    jitter(&mut d.preview_time_s, pv);
    d.lead_m = d.lead_m.max(0.0);
    d.start_delay_m = d.start_delay_m.max(0.0);
    d
}
