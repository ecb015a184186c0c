//! Smoothing of the 30 Hz target for the 960 Hz servo.
//!
//! The expert gives θd once per tick; fed to the PD as a staircase it would
//! put a torque step into the rim 30 times a second. Instead θd drives a
//! critically damped second-order filter
//!
//! ```text
//! θ̈r = ω²·(θd − θr) − 2ω·θ̇r
//! ```
//!
//! stepped exactly (zero-order hold on θd) every substep, so θr and θ̇r are
//! continuous (θr is C¹) and θ̇r is the consistent derivative the D term uses.
//! With x = θr − θd held, over dt: x' = e^{−ωdt}(x + (v + ωx)·dt),
//! v' = e^{−ωdt}(v − ω(v + ωx)·dt). Unconditionally stable; a finite input
//! keeps the state finite. Pure; it owns no notion of ticks or time.

/// State of the reference filter.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Reference {
    /// Smoothed target θr, rad.
    pub angle_rad: f64,
    /// Its rate θ̇r, rad/s.
    pub rate_radps: f64,
}

impl Reference {
    /// A filter at rest at `angle_rad` moving at `rate_radps` (bumpless start
    /// from the wheel's own state).
    pub fn starting_at(angle_rad: f64, rate_radps: f64) -> Self {
        Self {
            angle_rad,
            rate_radps,
        }
    }

    /// Advance by `dt_s` towards `target_rad` with natural frequency
    /// `omega_radps`.
    pub fn step(&mut self, target_rad: f64, omega_radps: f64, dt_s: f64) {
        let x = self.angle_rad - target_rad;
        let v = self.rate_radps;
        let decay = (-omega_radps * dt_s).exp();
        let c = v + omega_radps * x;
        let x_next = decay * (x + c * dt_s);
        let v_next = decay * (v - omega_radps * c * dt_s);
        self.angle_rad = target_rad + x_next;
        self.rate_radps = v_next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::time::SUBSTEP_DT_S;

    #[test]
    fn matches_the_closed_form_step_response() {
        let w = 30.0;
        let mut r = Reference::starting_at(0.0, 0.0);
        for n in 1..=960 {
            r.step(1.0, w, SUBSTEP_DT_S);
            let t = n as f64 * SUBSTEP_DT_S;
            let expected = 1.0 - (1.0 + w * t) * (-w * t).exp();
            let rate = w * w * t * (-w * t).exp();
            assert!((r.angle_rad - expected).abs() < 1e-12);
            assert!((r.rate_radps - rate).abs() < 1e-9);
            assert!(r.angle_rad <= 1.0, "critically damped: no overshoot");
        }
    }

    #[test]
    fn rate_is_continuous_across_target_steps() {
        let mut r = Reference::default();
        let mut last = r;
        let mut worst_jump: f64 = 0.0;
        for tick in 0..30 {
            let target = if tick % 2 == 0 { 0.5 } else { -0.5 };
            for _ in 0..32 {
                r.step(target, 30.0, SUBSTEP_DT_S);
                worst_jump = worst_jump.max((r.rate_radps - last.rate_radps).abs());
                last = r;
            }
        }
        // |Δθ̇r| per substep ≤ ω²·|x|·dt + … : no jump at the tick edges.
        assert!(
            worst_jump < 30.0 * 30.0 * 1.0 * SUBSTEP_DT_S * 1.01,
            "{worst_jump}"
        );
    }
}
