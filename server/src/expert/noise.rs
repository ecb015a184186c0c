//! Coloured noise for the driver models and the dataset's perturbations: an
//! Ornstein–Uhlenbeck process sampled exactly at the control tick, so its
//! stationary standard deviation is `sigma` whatever the step.

use rand::Rng;
use rand_distr::StandardNormal;

/// An OU process x' = −x/τ + σ·√(2/τ)·w, started at 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OuNoise {
    /// Stationary standard deviation.
    pub sigma: f64,
    /// Correlation time, s.
    pub time_s: f64,
    value: f64,
}

impl OuNoise {
    /// A process at rest.
    pub fn new(sigma: f64, time_s: f64) -> Self {
        Self {
            sigma,
            time_s,
            value: 0.0,
        }
    }

    /// The current value.
    pub fn value(&self) -> f64 {
        self.value
    }

    /// Advance by `dt_s` (exact discretisation) and return the new value.
    /// A correlation time shorter than the step degenerates to white noise.
    pub fn step<R: Rng>(&mut self, dt_s: f64, rng: &mut R) -> f64 {
        let b = (-dt_s / self.time_s.max(dt_s)).exp();
        let z: f64 = rng.sample(StandardNormal);
        self.value = b * self.value + self.sigma * (1.0 - b * b).sqrt() * z;
        self.value
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Stationary variance σ² and lag-k autocorrelation exp(−k·dt/τ),
    /// the process's analytic moments.
    #[test]
    fn moments_match_the_analytic_process() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (sigma, tau, dt) = (0.1, 0.5, 1.0 / 30.0);
        let mut ou = OuNoise::new(sigma, tau);
        for _ in 0..1000 {
            ou.step(dt, &mut rng);
        }
        let xs: Vec<f64> = (0..200_000).map(|_| ou.step(dt, &mut rng)).collect();
        let n = xs.len() as f64;
        let var = xs.iter().map(|x| x * x).sum::<f64>() / n;
        assert!(
            (var.sqrt() / sigma - 1.0).abs() < 0.03,
            "std {}",
            var.sqrt()
        );
        let k = 15;
        let cov = xs.windows(k + 1).map(|w| w[0] * w[k]).sum::<f64>() / (n - k as f64);
        let expected = (-(k as f64) * dt / tau).exp();
        assert!(
            (cov / var - expected).abs() < 0.03,
            "rho {} vs {expected}",
            cov / var
        );
    }
}
