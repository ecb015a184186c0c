//! Authority: how much of the PD torque reaches the wheel, and its
//! performance-based fading.
//!
//! Fading ("assist as needed"): the trainee's tracking error e = θr − θ (the
//! smoothed expert angle minus the wheel angle; the filter's own lag is not
//! the trainee's fault) feeds an exponentially weighted mean square
//!
//! ```text
//! m ← m + α·(e² − m),  α = 1 − exp(−dt/T)        (T = window_s, 2 s)
//! r = √m                                          (RMS error, rad)
//! x = clamp((r − e_low)/(e_high − e_low), 0, 1)   (e_low 3°, e_high 12°)
//! a* = a_min + (a_max − a_min)·x²(3 − 2x)         (smoothstep; 0.2 … 1)
//! a ← a + clamp(a* − a, −fall·dt, +rise·dt)       (fall 0.1/s, rise 0.5/s)
//! ```
//!
//! So authority falls while the error stays small and comes back when it
//! grows, never faster than the rate limits: help is withdrawn over ≥ 8 s and
//! returns within 1.6 s (0.2 → 1). It starts at a_max with m = e_high² ("needs help
//! until shown otherwise"). Errors are clamped to ±`ERROR_CLAMP_RAD` before
//! squaring so a corrupt angle cannot overflow the average. Pure: the caller
//! decides when a sample is valid.

use super::config::{AuthorityMode, FadingParams};

/// Errors are clamped to this before averaging, rad (twice the 450° lock:
/// no real error is larger, and e² stays finite).
pub const ERROR_CLAMP_RAD: f64 = 2.0 * 450.0 * std::f64::consts::PI / 180.0;

/// Smoothstep on [0, 1]: 0 and 1 with zero slope at both ends.
pub fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// The authority fading aims for at RMS error `rms_rad` (before rate limits).
pub fn target_authority(p: &FadingParams, rms_rad: f64) -> f64 {
    let x = (rms_rad - p.error_low_rad) / (p.error_high_rad - p.error_low_rad);
    p.authority_min + (p.authority_max - p.authority_min) * smoothstep(x)
}

/// Running state of authority.
#[derive(Debug, Clone, PartialEq)]
pub struct Authority {
    mode: AuthorityMode,
    /// Weighted mean square error, rad².
    mean_square_rad2: f64,
    /// Authority in force.
    value: f64,
}

impl Authority {
    /// Authority at the start of a run in `mode` (assumed valid).
    pub fn new(mode: AuthorityMode) -> Self {
        let (mean_square_rad2, value) = match &mode {
            AuthorityMode::Off => (0.0, 0.0),
            AuthorityMode::Fixed { authority } => (0.0, *authority),
            AuthorityMode::Fading(p) => (p.error_high_rad * p.error_high_rad, p.authority_max),
        };
        Self {
            mode,
            mean_square_rad2,
            value,
        }
    }

    /// Switch mode mid-run. Fading keeps the error average and starts from
    /// the authority now in force, so the switch itself is smooth.
    pub fn set_mode(&mut self, mode: AuthorityMode) {
        self.value = match &mode {
            AuthorityMode::Off => 0.0,
            AuthorityMode::Fixed { authority } => *authority,
            AuthorityMode::Fading(p) => self.value.clamp(p.authority_min, p.authority_max),
        };
        self.mode = mode;
    }

    /// The mode.
    pub fn mode(&self) -> &AuthorityMode {
        &self.mode
    }

    /// Authority in force, in [0, 1].
    pub fn value(&self) -> f64 {
        self.value
    }

    /// RMS tracking error over the window, rad (kept in every mode: a metric).
    pub fn rms_error_rad(&self) -> f64 {
        self.mean_square_rad2.sqrt()
    }

    /// Account one substep of tracking error `error_rad` lasting `dt_s`.
    /// The average uses the fading window, or 2 s outside fading.
    pub fn update(&mut self, error_rad: f64, dt_s: f64) {
        if !error_rad.is_finite() {
            return;
        }
        let e = error_rad.clamp(-ERROR_CLAMP_RAD, ERROR_CLAMP_RAD);
        let window_s = match &self.mode {
            AuthorityMode::Fading(p) => p.window_s,
            _ => FadingParams::default().window_s,
        };
        let alpha = 1.0 - (-dt_s / window_s).exp();
        self.mean_square_rad2 += alpha * (e * e - self.mean_square_rad2);
        if let AuthorityMode::Fading(p) = &self.mode {
            let goal = target_authority(p, self.rms_error_rad());
            let step = (goal - self.value).clamp(-p.fall_per_s * dt_s, p.rise_per_s * dt_s);
            self.value = (self.value + step).clamp(p.authority_min, p.authority_max);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::time::SUBSTEP_DT_S;

    fn fading() -> Authority {
        Authority::new(AuthorityMode::Fading(FadingParams::default()))
    }

    fn run(a: &mut Authority, error_deg: f64, seconds: f64) {
        let n = (seconds * 960.0).round() as usize;
        for _ in 0..n {
            a.update(error_deg.to_radians(), SUBSTEP_DT_S);
        }
    }

    #[test]
    fn target_authority_by_hand() {
        let p = FadingParams::default();
        let at = |deg: f64| target_authority(&p, f64::to_radians(deg));
        assert_eq!(at(0.0), 0.2);
        assert_eq!(at(3.0), 0.2);
        // Midpoint 7.5°: x = 0.5, smoothstep = 0.5 → 0.2 + 0.8·0.5.
        assert!((at(7.5) - 0.6).abs() < 1e-12);
        // 6°: x = 1/3, smoothstep = 1/9·(3 − 2/3) = 7/27.
        assert!((at(6.0) - (0.2 + 0.8 * 7.0 / 27.0)).abs() < 1e-12);
        assert_eq!(at(12.0), 1.0);
        assert_eq!(at(90.0), 1.0);
    }

    /// Zero error from the start: m = e_high²·exp(−t/T), so r = 12°·e^{−t/4}.
    /// Near r = e_high the smoothstep is flat (a* ≈ 1 − 0.27·t²), so for the
    /// first ~0.19 s a follows a* down; after that a* falls faster than the
    /// limit (at 2 s: r = 7.28°, a* = 0.57; at 4 s: r = 4.41°, a* = 0.25)
    /// and a falls at exactly 0.1/s until it meets a_min = 0.2 (~8.1 s).
    #[test]
    fn authority_falls_at_the_rate_limit_while_error_is_small() {
        let mut a = fading();
        assert_eq!(a.value(), 1.0);
        run(&mut a, 0.0, 2.0);
        let at_2 = a.value();
        assert!((0.8..0.82).contains(&at_2), "{at_2}");
        assert!((a.rms_error_rad().to_degrees() - 12.0 * (-0.5f64).exp()).abs() < 1e-9);
        run(&mut a, 0.0, 2.0);
        assert!((a.value() - (at_2 - 0.2)).abs() < 1e-9, "{}", a.value());
        run(&mut a, 0.0, 6.0);
        assert_eq!(a.value(), 0.2);
        // r after 10 s: 12°·e^{−2.5} = 0.985°.
        assert!((a.rms_error_rad().to_degrees() - 12.0 * (-2.5f64).exp()).abs() < 1e-9);
    }

    /// From there a 60° error: m = 3600 − (3600 − 0.97)·e^{−t/2} deg², so r
    /// passes e_low after ≈ 2·8.03/3599 s = 4.5 ms (5 substeps, a holds at
    /// 0.2) and e_high after 0.08 s; from then a* = 1 and the rise-rate limit
    /// binds: a(1 s) = 0.2 + 0.5·(1 − ~0.005) ≈ 0.6975, a(1.6 s + 5 ms) = 1.
    #[test]
    fn authority_returns_when_error_grows() {
        let mut a = fading();
        run(&mut a, 0.0, 10.0);
        assert_eq!(a.value(), 0.2);
        run(&mut a, 60.0, 1.0);
        assert!(
            a.value() <= 0.7 && a.value() > 0.695,
            "a(1 s) = {}",
            a.value()
        );
        run(&mut a, 60.0, 0.61);
        assert_eq!(a.value(), 1.0);
        // A moderate error holds authority in between: 7.5° for long enough
        // that r → 7.5° gives a* = 0.6.
        run(&mut a, 7.5, 30.0);
        assert!((a.value() - 0.6).abs() < 1e-4, "{}", a.value());
    }

    #[test]
    fn corrupt_errors_do_not_poison_the_average() {
        let mut a = fading();
        a.update(f64::NAN, SUBSTEP_DT_S);
        a.update(f64::INFINITY, SUBSTEP_DT_S);
        a.update(1e300, SUBSTEP_DT_S);
        assert!(a.value().is_finite() && a.rms_error_rad().is_finite());
    }

    #[test]
    fn fixed_and_off_do_not_fade() {
        let mut a = Authority::new(AuthorityMode::Fixed { authority: 0.7 });
        run(&mut a, 0.0, 10.0);
        assert_eq!(a.value(), 0.7);
        a.set_mode(AuthorityMode::Off);
        assert_eq!(a.value(), 0.0);
    }
}
