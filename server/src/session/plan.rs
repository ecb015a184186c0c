//! Trial plans of the evaluation report: one [`TrialPlan`] (who drives,
//! which expert gives θd, which guidance, which speed) turned into a seeded
//! [`Session`] per trial, run on all cores if asked, and summarised
//! ([`BatchSummary`]). It builds the same sessions as `session::batch` (used
//! by `drivecoach run` and the API's runs), which the report's black-box
//! test checks against `drivecoach run` on the same seeds; the two were
//! written in parallel and are to be merged into one.
//!
//! Owns no I/O except an optional recorder handed in by the caller; seeds
//! are given by the caller (one per trial), so results do not depend on the
//! thread count.

use std::io::{Seek, Write};
use std::num::NonZeroUsize;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::live::Session;
use super::recorder::{RecordError, Recorder};
use super::trial::{MAX_TRIAL_S, TrialOutcome, run_trial};
use crate::expert::cnn::{CnnExpert, CnnModel};
use crate::expert::driver::{DriverParams, HumanDriver};
use crate::expert::{Expert, ExpertError};
use crate::guidance::{GuidanceConfig, GuidanceConfigError};
use crate::sim::course::Course;
use crate::sim::plant::PlantParams;
use crate::sim::speed_profile::{RandomProfileSpec, SpeedProfile};

pub use super::batch::{BatchSummary, GuidanceChoice, TrialMode as Mode, is_clean, mean};
use super::batch::{TrialParts, guidance_for};

/// Where the desired angle θd comes from.
#[derive(Debug, Clone)]
pub enum ExpertSource {
    /// The ONNX CNN (shared optimised plan).
    Cnn(Arc<CnnModel>),
    /// A synthetic driver's intended angle.
    Synthetic(DriverParams),
}

/// Where each trial's speed profile comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum SpeedSource {
    /// A fresh random profile per trial, drawn from the trial's seed.
    Random(RandomProfileSpec),
    /// The same profile for every trial.
    Given(SpeedProfile),
}

/// Why a trial could not be run.
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    /// The guidance configuration was refused.
    #[error("guidance configuration: {0}")]
    Guidance(#[from] GuidanceConfigError),
    /// The expert could not be set up.
    #[error("expert: {0}")]
    Expert(#[from] ExpertError),
    /// The recording failed.
    #[error("recording: {0}")]
    Record(#[from] RecordError),
}

/// Everything that makes the trials of a batch, except their seeds.
#[derive(Debug, Clone)]
pub struct TrialPlan {
    /// Who drives.
    pub mode: Mode,
    /// The course.
    pub course: Course,
    /// Physics.
    pub plant: PlantParams,
    /// Who gives θd.
    pub expert: ExpertSource,
    /// The simulated driver of trainee and demo trials.
    pub driver: DriverParams,
    /// Guidance of trainee trials.
    pub guidance: GuidanceChoice,
    /// Speed.
    pub speed: SpeedSource,
}

impl TrialPlan {
    /// The guidance in force: autopilot steers with full authority (the
    /// paper's trials), a demo is the driver alone, a trainee gets the
    /// chosen authority.
    pub fn guidance_config(&self) -> GuidanceConfig {
        guidance_for(self.mode, self.guidance)
    }

    /// The speed profile of the trial with this seed.
    pub fn speed_profile(&self, seed: u64) -> SpeedProfile {
        match &self.speed {
            SpeedSource::Random(spec) => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                SpeedProfile::random(spec, MAX_TRIAL_S, &mut rng)
            }
            SpeedSource::Given(profile) => profile.clone(),
        }
    }

    /// The session of the trial with this seed, at the course's start.
    pub fn session(&self, seed: u64) -> Result<Session, BatchError> {
        let profile = self.speed_profile(seed);
        let expert: Box<dyn Expert> = match &self.expert {
            ExpertSource::Cnn(model) => Box::new(CnnExpert::new(model)?),
            ExpertSource::Synthetic(params) => Box::new(HumanDriver::new(params.clone(), seed)),
        };
        let parts = TrialParts {
            mode: self.mode,
            course: &self.course,
            plant: &self.plant,
            driver: &self.driver,
            guidance: self.guidance,
        };
        Ok(parts.session(profile, expert, seed)?)
    }

    /// Run the trial with this seed to the finish (or the time limit).
    pub fn run<W: Write + Seek>(
        &self,
        seed: u64,
        recorder: Option<Recorder<W>>,
    ) -> Result<TrialOutcome, BatchError> {
        Ok(run_trial(self.session(seed)?, recorder)?)
    }

    /// Run one trial per seed, unrecorded, on `threads` threads. Outcomes
    /// come back in seed order; with `keep_ticks` false their tick lists
    /// are dropped (metrics and summary stay) to bound memory.
    /// `on_done` is called once per finished trial, from any thread.
    pub fn run_many(
        &self,
        seeds: &[u64],
        threads: NonZeroUsize,
        keep_ticks: bool,
        on_done: &(dyn Fn() + Sync),
    ) -> Result<Vec<TrialOutcome>, BatchError> {
        let next = AtomicUsize::new(0);
        let worker = || {
            let mut done = Vec::new();
            loop {
                let index = next.fetch_add(1, Ordering::Relaxed);
                let Some(&seed) = seeds.get(index) else { break };
                let outcome = self
                    .run::<std::io::Cursor<Vec<u8>>>(seed, None)
                    .map(|mut o| {
                        if !keep_ticks {
                            o.ticks = Vec::new();
                        }
                        o
                    });
                on_done();
                done.push((index, outcome));
            }
            done
        };
        let workers = threads.get().min(seeds.len()).max(1);
        let mut all: Vec<(usize, Result<TrialOutcome, BatchError>)> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..workers).map(|_| s.spawn(worker)).collect();
            handles
                .into_iter()
                .flat_map(|h| {
                    h.join()
                        .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
                })
                .collect()
        });
        all.sort_by_key(|(index, _)| *index);
        all.into_iter().map(|(_, outcome)| outcome).collect()
    }
}

/// How many threads to use by default: every core.
pub fn default_threads() -> NonZeroUsize {
    std::thread::available_parallelism().unwrap_or(NonZeroUsize::MIN)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::expert::styles;
    use crate::guidance::AuthorityMode;
    use crate::session::metrics::TrialMetrics;

    fn plan(mode: Mode) -> TrialPlan {
        TrialPlan {
            mode,
            course: Course::default_slalom().unwrap_or_else(|e| panic!("{e}")),
            plant: PlantParams::default(),
            expert: ExpertSource::Synthetic(styles::expert(0)),
            driver: styles::novice(),
            guidance: GuidanceChoice::Fixed,
            speed: SpeedSource::Random(RandomProfileSpec::default()),
        }
    }

    #[test]
    fn guidance_follows_the_mode() {
        assert!(matches!(
            plan(Mode::Autopilot).guidance_config().mode,
            AuthorityMode::Fixed { authority } if authority == 1.0
        ));
        assert!(matches!(
            plan(Mode::Demo).guidance_config().mode,
            AuthorityMode::Off
        ));
        let fading = TrialPlan {
            guidance: GuidanceChoice::Fading,
            ..plan(Mode::Trainee)
        };
        assert!(matches!(
            fading.guidance_config().mode,
            AuthorityMode::Fading(_)
        ));
    }

    #[test]
    fn parallel_runs_equal_sequential_runs_in_seed_order() {
        let p = plan(Mode::Autopilot);
        let seeds = [3, 1, 2];
        let one = NonZeroUsize::MIN;
        let two = NonZeroUsize::new(2).unwrap_or(one);
        let seq = p
            .run_many(&seeds, one, false, &|| {})
            .unwrap_or_else(|e| panic!("{e}"));
        let par = p
            .run_many(&seeds, two, false, &|| {})
            .unwrap_or_else(|e| panic!("{e}"));
        let direct = p
            .run::<std::io::Cursor<Vec<u8>>>(1, None)
            .unwrap_or_else(|e| panic!("{e}"));
        let metrics = |v: &[TrialOutcome]| v.iter().map(|o| o.metrics.clone()).collect::<Vec<_>>();
        assert_eq!(metrics(&seq), metrics(&par));
        assert_eq!(seq[1].metrics, direct.metrics);
        assert!(seq.iter().all(|o| o.ticks.is_empty()));
    }

    /// Hand-made metrics of one trial.
    pub(crate) fn metrics(
        completed: bool,
        cones_hit: u32,
        peak_deg: f64,
        reversals: f64,
    ) -> TrialMetrics {
        TrialMetrics {
            completed,
            cones_hit,
            sets_entered: 0,
            duration_s: 20.0,
            speed_min_kmh: 15.0,
            speed_max_kmh: 60.0,
            peak_wheel_angle_deg: peak_deg,
            rms_steering_rate_degps: 10.0,
            reversal_rate_per_min: reversals,
            peak_lateral_accel_mps2: 3.0,
            peak_lateral_jerk_mps3: 5.0,
            rms_error_vs_expert_deg: 1.0,
            mean_authority: 1.0,
        }
    }

    #[test]
    fn summary_counts_clean_trials_and_averages() {
        let dirty = metrics(true, 2, 10.0, 6.0);
        let clean = metrics(true, 0, 30.0, 12.0);
        let unfinished = TrialMetrics {
            sets_entered: 0,
            ..metrics(false, 0, 20.0, 9.0)
        };
        let s = BatchSummary::of(&[&dirty, &clean, &unfinished]);
        assert_eq!((s.completed, s.cone_free, s.total_cones_hit), (2, 1, 2));
        assert!((s.success_rate - 1.0 / 3.0).abs() < 1e-12);
        assert!((s.mean_peak_wheel_angle_deg - 20.0).abs() < 1e-12);
        assert!((s.mean_reversal_rate_per_min - 9.0).abs() < 1e-12);
        let entered = TrialMetrics {
            sets_entered: 1,
            ..metrics(true, 0, 5.0, 1.0)
        };
        assert!(!is_clean(&entered) && is_clean(&clean));
        assert_eq!(BatchSummary::of::<&TrialMetrics>(&[]).success_rate, 0.0);
    }
}
