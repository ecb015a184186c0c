//! The report's figures as PNG, drawn with plotters: steering angle of
//! the CNN vs the synthetic experts on a shared speed trace (paper fig. 8),
//! the paths of the paper trials through the cone sets (figs. 9–10), and
//! their speed and steering angle over time (figs. 11–12).
//!
//! Data are SI and radians; degrees and km/h appear only on the axes. The
//! text font (DejaVu Sans, license in `assets/`) is compiled in, so the
//! figures look the same on every machine and need no system font.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use super::Evaluation;
use crate::session::messages::TickRecord;
use crate::sim::course::Course;

/// Fig. 8 file name.
pub const FIG08: &str = "fig08_steering_cnn_vs_experts.png";
/// Figs. 9–10 file name.
pub const FIG09_10: &str = "fig09_10_paths.png";
/// Figs. 11–12 file name.
pub const FIG11_12: &str = "fig11_12_speed_angle.png";
/// Size of every figure, px.
pub const FIGURE_SIZE_PX: (u32, u32) = (1600, 900);

/// The family plotters looks fonts up by; ours is registered under it.
const FONT_FAMILY: &str = "sans-serif";
static FONT_TTF: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
/// Colours of d1–d4 (fig. 8); the CNN is black.
const EXPERT_COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
];
/// Cone sets are drawn as translucent red areas, like the paper's figures.
const SET_FILL: RGBColor = RGBColor(220, 40, 40);

/// A figure could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("drawing {file}: {reason}")]
pub struct PlotError {
    /// The figure.
    pub file: PathBuf,
    /// What went wrong.
    pub reason: String,
}

type Drawn = Result<(), Box<dyn std::error::Error + Send + Sync>>;
type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
/// One line of a chart: legend label, style, points.
type Series = (String, ShapeStyle, Vec<(f64, f64)>);
/// A figure: draws itself from the evaluation into a file.
type Figure = fn(&Path, &Evaluation) -> Result<(), PlotError>;

fn register() -> Result<(), String> {
    register_font(FONT_FAMILY, FontStyle::Normal, FONT_TTF)
        .map_err(|_| "the compiled-in font is not a valid TrueType font".to_owned())
}

fn draw(path: &Path, f: impl FnOnce(&Area<'_>) -> Drawn) -> Result<(), PlotError> {
    let fail = |reason: String| PlotError {
        file: path.to_owned(),
        reason,
    };
    register().map_err(fail)?;
    let root = BitMapBackend::new(path, FIGURE_SIZE_PX).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string()).map_err(fail)?;
    f(&root).map_err(|e| fail(e.to_string()))?;
    root.present().map_err(|e| fail(e.to_string()))
}

/// Range of the values with a margin (and a non-empty span).
fn range(values: impl Iterator<Item = f64>, margin: f64) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return -1.0..1.0;
    }
    let pad = ((hi - lo) * margin).max(1e-3);
    (lo - pad)..(hi + pad)
}

fn font(size: u32) -> (&'static str, u32) {
    (FONT_FAMILY, size)
}

/// One panel of a quantity over time, one line per labelled series.
fn time_panel(
    area: &Area<'_>,
    caption: &str,
    y_desc: &str,
    series: &[Series],
    legend: bool,
) -> Drawn {
    let points = || series.iter().flat_map(|(_, _, p)| p.iter());
    let x = range(points().map(|p| p.0), 0.0);
    let y = range(points().map(|p| p.1), 0.05);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, font(24))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(x, y)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc(y_desc)
        .label_style(font(16))
        .axis_desc_style(font(18))
        .draw()?;
    for (label, style, pts) in series {
        let style = *style;
        let drawn = chart.draw_series(LineSeries::new(pts.iter().copied(), style))?;
        if legend {
            drawn
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        }
    }
    if legend {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(font(16))
            .draw()?;
    }
    Ok(())
}

fn angle_deg(ticks: &[TickRecord]) -> Vec<(f64, f64)> {
    ticks
        .iter()
        .map(|t| (t.time_s, t.wheel.angle_rad.to_degrees()))
        .collect()
}

fn speed_kmh(ticks: &[TickRecord]) -> Vec<(f64, f64)> {
    ticks
        .iter()
        .map(|t| (t.time_s, t.car.speed_mps * 3.6))
        .collect()
}

fn trial_style(i: usize) -> ShapeStyle {
    Palette99::pick(i).stroke_width(2)
}

/// Fig. 8: per trace, the CNN's wheel angle and each expert's.
pub fn fig08(path: &Path, eval: &Evaluation) -> Result<(), PlotError> {
    let traces = eval
        .expert_ticks
        .iter()
        .map(|(_, t)| t.len())
        .chain([eval.paper_ticks.len()])
        .min()
        .unwrap_or(0)
        .max(1);
    // The time axis ends where the experts finish: fig. 8 compares their
    // steering while all are on the course (figs. 11–12 show the CNN's whole runs).
    let end_s = eval
        .expert_ticks
        .iter()
        .flat_map(|(_, runs)| runs.iter().take(traces))
        .filter_map(|ticks| ticks.last().map(|t| t.time_s))
        .fold(0.0, f64::max);
    let until = |ticks: &[TickRecord]| -> Vec<(f64, f64)> {
        angle_deg(ticks)
            .into_iter()
            .filter(|p| end_s <= 0.0 || p.0 <= end_s)
            .collect()
    };
    draw(path, |root| {
        for (k, area) in root.split_evenly((traces, 1)).iter().enumerate() {
            let mut series = Vec::new();
            if let Some(ticks) = eval.paper_ticks.get(k) {
                series.push(("CNN".to_owned(), BLACK.stroke_width(3), until(ticks)));
            }
            for (i, (name, runs)) in eval.expert_ticks.iter().enumerate() {
                if let Some(ticks) = runs.get(k) {
                    let colour = EXPERT_COLOURS[i % EXPERT_COLOURS.len()];
                    series.push((name.clone(), colour.stroke_width(2), until(ticks)));
                }
            }
            let seed = eval
                .report
                .paper
                .trials
                .get(k)
                .map_or_else(String::new, |l| format!(", seed {}", l.seed));
            let caption =
                format!("Steering wheel angle on speed trace {k}{seed}: CNN vs synthetic experts");
            time_panel(area, &caption, "wheel angle (°)", &series, true)?;
        }
        Ok(())
    })
}

fn course_layer(
    chart: &mut ChartContext<'_, BitMapBackend<'_>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    course: &Course,
    cone_px: i32,
) -> Drawn {
    let r = &course.road;
    for y in [r.y_min_m, r.y_max_m] {
        chart.draw_series(LineSeries::new(
            [(r.x_start_m, y), (r.x_end_m, y)],
            BLACK.stroke_width(2),
        ))?;
    }
    chart
        .draw_series(course.cone_sets.iter().map(|s| {
            Rectangle::new(
                [(s.x_start_m, s.y_min_m), (s.x_end_m, s.y_max_m)],
                SET_FILL.mix(0.25).filled(),
            )
        }))?
        .label("cone set area")
        .legend(|(x, y)| {
            Rectangle::new([(x, y - 6), (x + 24, y + 6)], SET_FILL.mix(0.25).filled())
        });
    chart
        .draw_series(
            course
                .cones()
                .into_iter()
                .map(|c| Circle::new((c.x_m, c.y_m), cone_px, SET_FILL.filled())),
        )?
        .label("cone")
        .legend(|(x, y)| Circle::new((x + 12, y), 5, SET_FILL.filled()));
    let finish = course.finish_x_m;
    chart.draw_series(LineSeries::new(
        [(finish, r.y_min_m), (finish, r.y_max_m)],
        BLACK.mix(0.5).stroke_width(1),
    ))?;
    Ok(())
}

/// The pieces of a polyline that lie inside the plotted area (plotters
/// would pin points outside it to the border and draw lines along it).
pub(super) fn inside(
    points: impl Iterator<Item = (f64, f64)>,
    x: &std::ops::Range<f64>,
    y: &std::ops::Range<f64>,
) -> Vec<Vec<(f64, f64)>> {
    let mut pieces: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for p in points {
        if x.contains(&p.0) && y.contains(&p.1) {
            if let Some(piece) = pieces.last_mut() {
                piece.push(p);
            }
        } else if pieces.last().is_some_and(|piece| !piece.is_empty()) {
            pieces.push(Vec::new());
        }
    }
    pieces.retain(|piece| piece.len() > 1);
    pieces
}

/// Figs. 9–10: the paper trials' paths over the course.
pub fn fig09_10(path: &Path, eval: &Evaluation) -> Result<(), PlotError> {
    let course = &eval.course;
    let r = &course.road;
    draw(path, |root| {
        let x = r.x_start_m..r.x_end_m;
        let path_y = eval
            .paper_ticks
            .iter()
            .flatten()
            .map(|t| t.car.y_m)
            .chain([r.y_min_m, r.y_max_m]);
        // Paths that leave the road far behind are clipped at half a road
        // width beyond its edges, so the course stays readable.
        let half = 0.5 * (r.y_max_m - r.y_min_m);
        let full = range(path_y, 0.05);
        let y = full.start.max(r.y_min_m - half)..full.end.min(r.y_max_m + half);
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "Paths of the {} CNN autopilot trials on course {}",
                    eval.paper_ticks.len(),
                    course.name
                ),
                font(26),
            )
            .margin(14)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(x.clone(), y.clone())?;
        chart
            .configure_mesh()
            .x_desc("x along the course (m)")
            .y_desc("y, left positive (m)")
            .label_style(font(16))
            .axis_desc_style(font(18))
            .draw()?;
        let plot_w = f64::from(FIGURE_SIZE_PX.0.saturating_sub(110));
        let px_per_m = plot_w / (x.end - x.start).max(1e-3);
        let cone_px = ((course.cone_radius_m * px_per_m).round() as i32).max(3);
        for (i, ticks) in eval.paper_ticks.iter().enumerate() {
            let style = trial_style(i);
            let points = ticks.iter().map(|t| (t.car.x_m, t.car.y_m));
            let pieces = inside(points, &x, &y);
            let drawn =
                chart.draw_series(pieces.into_iter().map(|p| PathElement::new(p, style)))?;
            if i == 0 {
                drawn
                    .label("CNN paths (one colour per trial)")
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
            }
        }
        // One expert's path on the first trace, for comparison (paper fig. 9).
        if let Some((name, ticks)) = eval
            .expert_ticks
            .first()
            .and_then(|(name, runs)| runs.first().map(|t| (name, t)))
        {
            let style = BLACK.stroke_width(3);
            let points = ticks.iter().map(|t| (t.car.x_m, t.car.y_m));
            chart
                .draw_series(
                    inside(points, &x, &y)
                        .into_iter()
                        .map(|p| PathElement::new(p, style)),
                )?
                .label(format!("expert {name}, trace 0"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        }
        // The course on top, so cones stay visible under many paths.
        course_layer(&mut chart, course, cone_px)?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(font(16))
            .draw()?;
        Ok(())
    })
}

/// Figs. 11–12: speed (top) and wheel angle (bottom) of the paper trials.
pub fn fig11_12(path: &Path, eval: &Evaluation) -> Result<(), PlotError> {
    let n = eval.paper_ticks.len();
    let series = |f: fn(&[TickRecord]) -> Vec<(f64, f64)>| {
        eval.paper_ticks
            .iter()
            .enumerate()
            .map(|(i, t)| (format!("trial {i}"), trial_style(i), f(t)))
            .collect::<Vec<_>>()
    };
    draw(path, |root| {
        let panels = root.split_evenly((2, 1));
        if let [top, bottom] = panels.as_slice() {
            time_panel(
                top,
                &format!("Speed of the {n} trials"),
                "speed (km/h)",
                &series(speed_kmh),
                false,
            )?;
            time_panel(
                bottom,
                &format!("Steering wheel angle of the {n} CNN autopilot trials"),
                "wheel angle (°)",
                &series(angle_deg),
                false,
            )?;
        }
        Ok(())
    })
}

/// Draw every figure into `dir`; returns the files written.
pub fn draw_all(dir: &Path, eval: &Evaluation) -> Result<Vec<PathBuf>, PlotError> {
    let figures: [(&str, Figure); 3] = [(FIG08, fig08), (FIG09_10, fig09_10), (FIG11_12, fig11_12)];
    let mut written = Vec::with_capacity(figures.len());
    for (name, f) in figures {
        let path = dir.join(name);
        f(&path, eval)?;
        written.push(path);
    }
    Ok(written)
}
