//! `drivecoach dataset`: synthetic expert runs → recordings + manifest.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use crate::dataset::{
    DatasetConfig, Disturbance, LabelKind, PAPER_MANEUVERS, PAPER_TEST_MANEUVERS, Split, generate,
};
use crate::sim::course::Course;
use crate::sim::course::generate::{KINDS, generated};
use crate::sim::plant::PlantParams;
use crate::sim::seed::mix_seed;

/// Arguments of `drivecoach dataset`.
#[derive(Debug, clap::Args)]
pub struct DatasetArgs {
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Number of maneuvers.
    #[arg(long, default_value_t = PAPER_MANEUVERS)]
    pub maneuvers: usize,
    /// Number of expert drivers (1–4).
    #[arg(long, default_value_t = 4)]
    pub drivers: usize,
    /// Dataset seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A course file; repeat for several (default, with no `--generated`
    /// either: the built-in slalom).
    #[arg(long)]
    pub course: Vec<PathBuf>,
    /// Add this many generated courses (`course generate` with kinds in
    /// turn — slalom, double lane change, obstacle, mixed — and seeds drawn
    /// from the dataset seed).
    #[arg(long, default_value_t = 0)]
    pub generated: u64,
    /// Hold out this many courses: only test maneuvers drive them, so the
    /// test split is of courses never seen in training (default: none with
    /// one course, else round(courses · 73/573), at least 1).
    #[arg(long)]
    pub held_out_courses: Option<usize>,
    /// Worker threads (default: available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Standard deviation of the disturbance added to the experts' hands, deg
    /// of wheel angle (0 = plain demonstrations).
    #[arg(long, default_value_t = DEFAULT_PERTURB_DEG)]
    pub perturb_deg: f64,
    /// Correlation time of that disturbance, s.
    #[arg(long, default_value_t = DEFAULT_PERTURB_TIME_S)]
    pub perturb_time_s: f64,
    /// The label: `intended` (where the expert's hand aims, after its delay,
    /// hold, lag and motor noise) or `wanted` (what the expert judges right
    /// for the state it sees, before them).
    #[arg(long, value_enum, default_value_t = LabelKind::Wanted)]
    pub label: LabelKind,
}

/// Default disturbance, deg: about a third of the experts' RMS wheel angle.
pub const DEFAULT_PERTURB_DEG: f64 = 5.0;
/// Default correlation time, s: slower than the experts' corrections.
pub const DEFAULT_PERTURB_TIME_S: f64 = 0.5;

/// Run it.
pub fn run(args: DatasetArgs) -> anyhow::Result<()> {
    let mut courses = args
        .course
        .iter()
        .map(|path| {
            Course::load(path).with_context(|| format!("loading course {}", path.display()))
        })
        .collect::<anyhow::Result<Vec<Course>>>()?;
    courses.extend((1..=args.generated).map(|k| {
        let kind = KINDS[(k - 1) as usize % KINDS.len()];
        generated(kind, mix_seed(args.seed, k))
    }));
    if courses.is_empty() {
        courses.push(Course::default_slalom()?);
    }
    let held_out_courses = args.held_out_courses.unwrap_or(if courses.len() > 1 {
        ((courses.len() * PAPER_TEST_MANEUVERS) as f64 / PAPER_MANEUVERS as f64)
            .round()
            .max(1.0) as usize
    } else {
        0
    });
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let cfg = DatasetConfig {
        out_dir: args.out.clone(),
        maneuvers: args.maneuvers,
        drivers: args.drivers,
        seed: args.seed,
        courses,
        held_out_courses,
        plant: PlantParams::default(),
        threads,
        perturbation: Disturbance {
            sigma_rad: args.perturb_deg.to_radians(),
            time_s: args.perturb_time_s,
        },
        label_kind: args.label,
    };
    let bar = ProgressBar::new(args.maneuvers as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} maneuvers ({eta} left)",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let started = Instant::now();
    let manifest = generate(&cfg, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let samples: u64 = manifest.maneuvers.iter().map(|m| m.ticks).sum();
    let test = manifest
        .maneuvers
        .iter()
        .filter(|m| m.split == Split::Test)
        .count();
    outln!(
        "{} maneuvers ({} train / {} test), {} samples, {} draws rejected, {:.1} s, in {}",
        manifest.maneuvers.len(),
        manifest.maneuvers.len() - test,
        test,
        samples,
        manifest.rejected,
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    let mut per_driver: BTreeMap<&str, (usize, u64, f64, f64, f64, f64)> = BTreeMap::new();
    for m in &manifest.maneuvers {
        let e = per_driver.entry(m.driver.as_str()).or_insert((
            0,
            0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ));
        e.0 += 1;
        e.1 += m.ticks;
        e.2 = e.2.min(m.speed_min_kmh);
        e.3 = e.3.max(m.speed_max_kmh);
        e.4 = e.4.min(m.wheel_min_deg);
        e.5 = e.5.max(m.wheel_max_deg);
    }
    if !manifest.courses.is_empty() {
        let held: Vec<&str> = manifest
            .courses
            .iter()
            .filter(|c| c.split == Some(Split::Test))
            .map(|c| c.name.as_str())
            .collect();
        outln!(
            "{} courses, {} held out for the test split{}",
            manifest.courses.len(),
            held.len(),
            if held.is_empty() {
                String::new()
            } else {
                format!(": {}", held.join(", "))
            }
        );
    }
    outln!("driver  maneuvers  samples  speed km/h      wheel angle deg");
    for (name, (n, s, vlo, vhi, wlo, whi)) in per_driver {
        outln!("{name:<7} {n:>9}  {s:>7}  {vlo:5.1} – {vhi:5.1}  {wlo:7.1} – {whi:6.1}");
    }
    Ok(())
}
