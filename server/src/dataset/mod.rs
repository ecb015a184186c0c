//! Synthetic expert runs → one MCAP recording per maneuver plus a manifest,
//! the training data of the CNN (the paper's 573 maneuvers by four experts,
//! split 500 train / 73 test by maneuver).
//!
//! Each maneuver is a pure function of (course, driver, dataset seed, index):
//! its RNG seed is derived from those, so the dataset is the same whatever
//! the number of worker threads. A draw in which the expert would touch a
//! cone, enter a set or leave the road is rejected, counted, and redrawn.

pub mod dagger;
mod maneuver;

use std::fs;
use std::io::BufWriter;
use std::num::NonZeroUsize;
use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::expert::driver::DriverParams;
pub use crate::expert::driver::LabelKind;
use crate::expert::features::{FEATURE_NAMES, FEATURE_UNITS, PERMUTATIONS};
use crate::expert::styles;
use crate::recording::recorder::{RecordError, Recorder};
use crate::session::batch::{Executor, Job, Next, Ran, StopReason, TickSink};
pub use crate::session::spec::Disturbance;
use crate::sim::course::Course;
use crate::sim::plant::PlantParams;
use crate::sim::seed::mix_seed;

pub use maneuver::{Maneuver, maneuver_spec, simulate_maneuver};

/// Identifies the manifest format.
pub const DATASET_FORMAT: &str = "drivecoach-dataset/1";
/// The paper's maneuver count.
pub const PAPER_MANEUVERS: usize = 573;
/// The paper's test-split size.
pub const PAPER_TEST_MANEUVERS: usize = 73;
/// Attempts per maneuver before giving up (each rejected draw is counted).
pub const MAX_ATTEMPTS: u32 = 50;

/// What to generate.
#[derive(Debug, Clone)]
pub struct DatasetConfig {
    /// Output directory (created).
    pub out_dir: PathBuf,
    /// Maneuvers in all.
    pub maneuvers: usize,
    /// Distinct expert drivers (1–4), assigned round-robin.
    pub drivers: usize,
    /// Dataset seed.
    pub seed: u64,
    /// The courses (at least one). Maneuvers take them in turn.
    pub courses: Vec<Course>,
    /// How many of the courses are held out: every maneuver on them is a
    /// test maneuver and no train maneuver uses them (0: every course is
    /// in both splits, which are then by maneuver only).
    pub held_out_courses: usize,
    /// Physical parameters.
    pub plant: PlantParams,
    /// Worker threads.
    pub threads: usize,
    /// Disturbance of the experts' hands (see [`Disturbance`]).
    pub perturbation: Disturbance,
    /// Which of the expert's angles becomes the label.
    pub label_kind: LabelKind,
}

/// The tick field the CNN is trained to predict: the angle the expert
/// wants the wheel at (see [`Disturbance`] for why not the wheel's angle).
pub const LABEL_FIELD: &str = "expert_angle_rad";

/// Train or test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// Used for training.
    Train,
    /// Held out.
    Test,
}

/// Where a maneuver's ticks come from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// A synthetic expert drove (a demonstration).
    #[default]
    Demo,
    /// The CNN drove, an expert labelled ([`dagger`]).
    Dagger,
}

/// One maneuver in the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManeuverEntry {
    /// Index, 0-based.
    pub index: usize,
    /// Recording file name within the dataset directory.
    pub file: String,
    /// Driver name.
    pub driver: String,
    /// Seed of the accepted draw.
    pub seed: u64,
    /// Split.
    pub split: Split,
    /// Lowest speed in the run, km/h.
    pub speed_min_kmh: f64,
    /// Highest speed in the run, km/h.
    pub speed_max_kmh: f64,
    /// Lowest wheel angle, deg.
    pub wheel_min_deg: f64,
    /// Highest wheel angle, deg.
    pub wheel_max_deg: f64,
    /// Ticks recorded (= training samples).
    pub ticks: u64,
    /// Draws rejected before this one was accepted.
    pub rejected: u32,
    /// Demonstration or DAgger rollout.
    #[serde(default)]
    pub source: Source,
    /// The course's name (absent in one-course datasets made before:
    /// the manifest's `course`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub course: Option<String>,
}

/// A course of a dataset and where its maneuvers went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CourseEntry {
    /// The course's name.
    pub name: String,
    /// `test`: held out (only test maneuvers drive it); `train`: only
    /// train maneuvers; absent: both (a split by maneuver).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub split: Option<Split>,
    /// Maneuvers on it.
    pub maneuvers: usize,
}

/// The dataset's index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`DATASET_FORMAT`].
    pub format: String,
    /// Dataset seed.
    pub seed: u64,
    /// Course name (the first course's, with several).
    pub course: String,
    /// Every course with its split (absent in datasets made before several
    /// courses were possible).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub courses: Vec<CourseEntry>,
    /// Feature names in order.
    pub feature_names: Vec<String>,
    /// Feature units in order.
    pub feature_units: Vec<String>,
    /// The five permutations of the 5×7 matrix.
    pub permutations: Vec<Vec<usize>>,
    /// The drivers' base parameters.
    pub drivers: Vec<DriverParams>,
    /// Every maneuver.
    pub maneuvers: Vec<ManeuverEntry>,
    /// Draws rejected in all.
    pub rejected: u32,
    /// The tick field that is the training target ([`LABEL_FIELD`]);
    /// manifests written before it existed trained on `wheel.angle_rad`.
    #[serde(default = "legacy_label")]
    pub label: String,
    /// The disturbance of the experts' hands.
    #[serde(default = "no_perturbation")]
    pub perturbation: Disturbance,
    /// Which of the expert's angles the label is (DAgger rollouts added
    /// later use the same); older manifests used the intended angle.
    #[serde(default)]
    pub label_kind: LabelKind,
}

fn legacy_label() -> String {
    "wheel.angle_rad".to_owned()
}

fn no_perturbation() -> Disturbance {
    Disturbance::NONE
}

/// Why the dataset could not be made.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// File system trouble.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// Recording trouble.
    #[error("recording {file}: {source}")]
    Record {
        /// The file.
        file: String,
        /// The error.
        source: RecordError,
    },
    /// A maneuver could not be drawn cone-free.
    #[error(
        "maneuver {index} (driver {driver}): no cone-free draw in {attempts} attempts; last: {last}"
    )]
    NoCleanDraw {
        /// Index.
        index: usize,
        /// Driver.
        driver: String,
        /// Attempts made.
        attempts: u32,
        /// Why the last draw was rejected.
        last: StopReason,
    },
    /// Bad configuration.
    #[error("bad dataset configuration: {0}")]
    Config(String),
}

/// Which of `courses` are held out: a seeded choice of `held_out` of
/// them, sorted.
pub fn held_out_courses(courses: usize, held_out: usize, seed: u64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..courses).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(mix_seed(seed, u64::MAX - 1)));
    let mut test: Vec<usize> = order.into_iter().take(held_out).collect();
    test.sort_unstable();
    test
}

/// The course of every maneuver: with no course held out, the courses in
/// turn; else the test maneuvers (`test`, sorted) take the held-out
/// courses in turn and the train maneuvers the others.
pub fn course_of_maneuvers(
    maneuvers: usize,
    test: &[usize],
    courses: usize,
    held_out: &[usize],
) -> Vec<usize> {
    let train_courses: Vec<usize> = (0..courses).filter(|c| !held_out.contains(c)).collect();
    let (mut n_test, mut n_train) = (0, 0);
    (0..maneuvers)
        .map(|i| {
            if held_out.is_empty() {
                i % courses
            } else if test.binary_search(&i).is_ok() {
                n_test += 1;
                held_out[(n_test - 1) % held_out.len()]
            } else {
                n_train += 1;
                train_courses[(n_train - 1) % train_courses.len()]
            }
        })
        .collect()
}

/// Which maneuvers are held out: a seeded shuffle, ≈ 73/573 of them.
pub fn test_indices(maneuvers: usize, seed: u64) -> Vec<usize> {
    let count = if maneuvers == PAPER_MANEUVERS {
        PAPER_TEST_MANEUVERS
    } else {
        ((maneuvers * PAPER_TEST_MANEUVERS) as f64 / PAPER_MANEUVERS as f64).round() as usize
    }
    .min(maneuvers.saturating_sub(1));
    let mut order: Vec<usize> = (0..maneuvers).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(mix_seed(seed, u64::MAX)));
    let mut test: Vec<usize> = order.into_iter().take(count).collect();
    test.sort_unstable();
    test
}

fn write_recording(path: &Path, m: &Maneuver) -> Result<(), DatasetError> {
    let io = |source| DatasetError::Io {
        path: path.to_owned(),
        source,
    };
    let file = fs::File::create(path).map_err(io)?;
    let name = path.display().to_string();
    let rec = |source| DatasetError::Record {
        file: name.clone(),
        source,
    };
    let recorder = Recorder::new(BufWriter::new(file)).map_err(rec)?;
    let mut out = m.record(recorder).map_err(rec)?;
    std::io::Write::flush(&mut out).map_err(io)?;
    Ok(())
}

impl From<std::convert::Infallible> for DatasetError {
    fn from(never: std::convert::Infallible) -> Self {
        match never {}
    }
}

/// Which draw of its maneuver a demonstration is (its ticks go nowhere
/// but the executor's list).
#[derive(Debug, Clone, Copy)]
struct Attempt(u32);

impl TickSink for Attempt {
    type Error = std::convert::Infallible;
    fn tick(&mut self, _: &crate::session::messages::TickRecord) -> Result<(), Self::Error> {
        Ok(())
    }
}

fn executor(threads: usize) -> Executor {
    Executor {
        threads: NonZeroUsize::new(threads).unwrap_or(NonZeroUsize::MIN),
        ..Executor::default()
    }
}

fn write_manifest(dir: &Path, manifest: &Manifest) -> Result<(), DatasetError> {
    let path = dir.join("manifest.json");
    let json =
        serde_json::to_vec_pretty(manifest).map_err(|e| DatasetError::Config(e.to_string()))?;
    fs::write(&path, json).map_err(|source| DatasetError::Io { path, source })
}

/// Read a dataset's manifest.
pub fn read_manifest(dir: &Path) -> Result<Manifest, DatasetError> {
    let path = dir.join("manifest.json");
    let bytes = fs::read(&path).map_err(|source| DatasetError::Io {
        path: path.clone(),
        source,
    })?;
    serde_json::from_slice(&bytes)
        .map_err(|e| DatasetError::Config(format!("{}: {e}", path.display())))
}

/// Add `rollouts` DAgger rollouts of `model` to the dataset in `dir`
/// (train split, files `r<index>.mcap`, drivers round-robin) and rewrite
/// its manifest; returns the new manifest.
pub fn add_rollouts(
    dir: &Path,
    model: &std::sync::Arc<crate::expert::cnn::CnnModel>,
    rollouts: usize,
    threads: usize,
    progress: &(dyn Fn() + Sync),
) -> Result<Manifest, DatasetError> {
    let mut manifest = read_manifest(dir)?;
    if manifest.courses.len() > 1 {
        return Err(DatasetError::Config(format!(
            "this dataset drives {} courses: rollouts need a one-course dataset on a built-in course",
            manifest.courses.len()
        )));
    }
    let course = match Course::builtin(&manifest.course) {
        Some(Ok(c)) => c,
        Some(Err(e)) => {
            return Err(DatasetError::Config(format!(
                "course {}: {e}",
                manifest.course
            )));
        }
        None => {
            return Err(DatasetError::Config(format!(
                "course {} is not built in: rollouts need one of the built-in courses",
                manifest.course
            )));
        }
    };
    let plant = PlantParams::default();
    let first = manifest
        .maneuvers
        .iter()
        .map(|m| m.index + 1)
        .max()
        .unwrap_or(0);
    let drivers = manifest.drivers.clone();
    if drivers.is_empty() {
        return Err(DatasetError::Config("manifest lists no drivers".into()));
    }
    let open = |i: usize| -> Result<Job<()>, DatasetError> {
        let index = first + i;
        let driver = &drivers[i % drivers.len()];
        let (spec, _) = dagger::rollout_spec(
            &course,
            &plant,
            driver,
            manifest.label_kind,
            dagger::rollout_seed(manifest.seed, index),
        );
        Ok(Job {
            session: spec
                .build(Some(model))
                .map_err(|e| DatasetError::Config(format!("rollout {index}: {e}")))?,
            stop: dagger::ROLLOUT,
            sink: (),
        })
    };
    let close = |i: usize, ran: Ran<()>| -> Result<Next<ManeuverEntry, ()>, DatasetError> {
        let index = first + i;
        let driver = &drivers[i % drivers.len()];
        let m = dagger::maneuver(ran, driver, model);
        let file = format!("r{index:04}.mcap");
        write_recording(&dir.join(&file), &m)?;
        progress();
        Ok(Next::Done(dagger::entry(&m, index, file)))
    };
    let entries = executor(threads).run(rollouts, &open, &close)?;
    manifest.maneuvers.extend(entries);
    write_manifest(dir, &manifest)?;
    Ok(manifest)
}

/// Generate the dataset; `progress` is called once per finished maneuver.
pub fn generate(
    cfg: &DatasetConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<Manifest, DatasetError> {
    let p = cfg.perturbation;
    if !(p.sigma_rad.is_finite() && p.sigma_rad >= 0.0 && p.time_s.is_finite() && p.time_s > 0.0) {
        return Err(DatasetError::Config(format!(
            "perturbation needs a finite sigma ≥ 0 and a correlation time > 0 (got {} rad, {} s)",
            p.sigma_rad, p.time_s
        )));
    }
    if cfg.maneuvers == 0 || !(1..=styles::EXPERT_COUNT).contains(&cfg.drivers) {
        return Err(DatasetError::Config(format!(
            "need at least one maneuver and 1..={} drivers (got {} maneuvers, {} drivers)",
            styles::EXPERT_COUNT,
            cfg.maneuvers,
            cfg.drivers
        )));
    }
    fs::create_dir_all(&cfg.out_dir).map_err(|source| DatasetError::Io {
        path: cfg.out_dir.clone(),
        source,
    })?;
    let n_courses = cfg.courses.len();
    if n_courses == 0 || (cfg.held_out_courses > 0 && cfg.held_out_courses >= n_courses) {
        return Err(DatasetError::Config(format!(
            "need at least one course, and fewer held-out courses than courses (got {n_courses} courses, {} held out)",
            cfg.held_out_courses
        )));
    }
    let mut names: Vec<&str> = cfg.courses.iter().map(|c| c.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(DatasetError::Config(format!(
            "two courses are named {:?}: a dataset's courses need distinct names",
            w[0]
        )));
    }
    let drivers: Vec<DriverParams> = (0..cfg.drivers).map(styles::expert).collect();
    let test = test_indices(cfg.maneuvers, cfg.seed);
    let held_out = held_out_courses(n_courses, cfg.held_out_courses, cfg.seed);
    let course_of = course_of_maneuvers(cfg.maneuvers, &test, n_courses, &held_out);
    // A draw is (maneuver index, attempt); a rejected draw is redrawn in
    // its slot with the next attempt's seed.
    let draw = |index: usize, attempt: u32| -> Result<Job<Attempt>, DatasetError> {
        let driver = &drivers[index % drivers.len()];
        let seed = mix_seed(mix_seed(cfg.seed, index as u64), u64::from(attempt));
        let (spec, _) = maneuver_spec(
            &cfg.courses[course_of[index]],
            &cfg.plant,
            driver,
            cfg.perturbation,
            cfg.label_kind,
            seed,
        );
        Ok(Job {
            session: spec
                .build(None)
                .map_err(|e| DatasetError::Config(format!("maneuver {index}: {e}")))?,
            stop: maneuver::DEMONSTRATION,
            sink: Attempt(attempt),
        })
    };
    let close =
        |index: usize, ran: Ran<Attempt>| -> Result<Next<ManeuverEntry, Attempt>, DatasetError> {
            let Attempt(attempt) = ran.sink;
            let driver = &drivers[index % drivers.len()];
            if ran.reason != StopReason::Finished {
                if attempt + 1 >= MAX_ATTEMPTS {
                    return Err(DatasetError::NoCleanDraw {
                        index,
                        driver: driver.name.clone(),
                        attempts: MAX_ATTEMPTS,
                        last: ran.reason,
                    });
                }
                return Ok(Next::Again(Box::new(draw(index, attempt + 1)?)));
            }
            let varied = match &ran.session.spec().driver {
                Some(d) => d.params.clone(),
                None => driver.clone(),
            };
            let m = maneuver::accepted(ran, driver, &varied);
            let split = if test.binary_search(&index).is_ok() {
                Split::Test
            } else {
                Split::Train
            };
            let file = format!("m{index:04}.mcap");
            write_recording(&cfg.out_dir.join(&file), &m)?;
            progress();
            let mut entry = m.entry(index, file, split, attempt);
            if n_courses > 1 {
                entry.course = Some(cfg.courses[course_of[index]].name.clone());
            }
            Ok(Next::Done(entry))
        };
    let maneuvers = executor(cfg.threads).run(cfg.maneuvers, &|i| draw(i, 0), &close)?;
    let courses = if n_courses > 1 {
        cfg.courses
            .iter()
            .enumerate()
            .map(|(c, course)| CourseEntry {
                name: course.name.clone(),
                split: match (held_out.is_empty(), held_out.contains(&c)) {
                    (true, _) => None,
                    (false, true) => Some(Split::Test),
                    (false, false) => Some(Split::Train),
                },
                maneuvers: course_of.iter().filter(|&&k| k == c).count(),
            })
            .collect()
    } else {
        Vec::new()
    };
    let manifest = Manifest {
        format: DATASET_FORMAT.to_owned(),
        seed: cfg.seed,
        course: cfg.courses[0].name.clone(),
        courses,
        feature_names: FEATURE_NAMES.iter().map(|s| (*s).to_owned()).collect(),
        feature_units: FEATURE_UNITS.iter().map(|s| (*s).to_owned()).collect(),
        permutations: PERMUTATIONS.iter().map(|p| p.to_vec()).collect(),
        drivers,
        rejected: maneuvers.iter().map(|m| m.rejected).sum(),
        maneuvers,
        label: LABEL_FIELD.to_owned(),
        perturbation: cfg.perturbation,
        label_kind: cfg.label_kind,
    };
    write_manifest(&cfg.out_dir, &manifest)?;
    Ok(manifest)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_split_is_73_of_573_whole_maneuvers_and_seeded() {
        let test = test_indices(PAPER_MANEUVERS, 1);
        assert_eq!(test.len(), PAPER_TEST_MANEUVERS);
        assert!(test.windows(2).all(|w| w[0] < w[1]), "distinct, sorted");
        assert!(test.iter().all(|&i| i < PAPER_MANEUVERS));
        assert_eq!(test, test_indices(PAPER_MANEUVERS, 1));
        assert_ne!(test, test_indices(PAPER_MANEUVERS, 2));
        assert_eq!(test_indices(16, 5).len(), 2, "round(16·73/573)");
    }

    /// Held-out courses carry every test maneuver and no train maneuver;
    /// the other courses share the train maneuvers in turn.
    #[test]
    fn a_course_split_keeps_test_courses_unseen() {
        let test = test_indices(PAPER_MANEUVERS, 1);
        let held = held_out_courses(20, 3, 1);
        assert_eq!(held.len(), 3);
        assert_eq!(held, held_out_courses(20, 3, 1));
        let of = course_of_maneuvers(PAPER_MANEUVERS, &test, 20, &held);
        for (i, c) in of.iter().enumerate() {
            let is_test = test.binary_search(&i).is_ok();
            assert_eq!(held.contains(c), is_test, "maneuver {i} on course {c}");
        }
        // 73 test maneuvers over 3 courses: 25, 24, 24; 500 over 17: 29 or 30.
        let count = |c: usize| of.iter().filter(|&&k| k == c).count();
        let mut per_test: Vec<usize> = held.iter().map(|&c| count(c)).collect();
        per_test.sort_unstable();
        assert_eq!(per_test, vec![24, 24, 25]);
        assert!(
            (0..20)
                .filter(|c| !held.contains(c))
                .all(|c| (29..=30).contains(&count(c)))
        );
        // No course held out: the courses in turn, in both splits.
        assert_eq!(course_of_maneuvers(5, &[1], 2, &[]), vec![0, 1, 0, 1, 0]);
    }
}
