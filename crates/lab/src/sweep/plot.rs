//! The sweep's plots, as SVG (plotters' SVG backend with its built-in font metrics, as
//! the monitor's plots: the same rows give the same bytes on every machine).
//!
//! - [`settling_svg`]: settling time against |seek length| on a log axis, one colour per
//!   series (controller and mode): the worst case over the other axes as a solid line,
//!   the best as a thin one where they differ, a cross at the top where some case did not
//!   settle within the record or settled off the scale (above 1.5 × the 90th percentile).
//! - The same drawing against the common resonance shift (linear axis) for a family that
//!   shifts the resonances.

use monitor::plot::{PlotError, COLOR_MARK, SERIES_COLORS};
use plotters::prelude::*;

use super::summary::Series;

fn draw_err<E: std::fmt::Debug>(plot: &'static str) -> impl Fn(E) -> PlotError {
    move |e| PlotError::Draw {
        plot,
        reason: format!("{e:?}"),
    }
}

/// Runs of consecutive points with a value (a line breaks where a case did not settle).
fn runs(points: &[(f64, Option<f64>)]) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for &(x, y) in points {
        match y {
            Some(y) => out.last_mut().expect("never empty").push((x, y)),
            None => {
                if !out.last().expect("never empty").is_empty() {
                    out.push(Vec::new());
                }
            }
        }
    }
    out.retain(|r| !r.is_empty());
    out
}

/// What to draw.
#[derive(Clone, Copy, Debug)]
pub struct SettlingPlot<'a> {
    /// Title line.
    pub title: &'a str,
    /// Label of the x axis.
    pub x_desc: &'a str,
    /// Log x axis (lengths) or linear (shifts).
    pub log_x: bool,
    /// The series (at most as many as [`SERIES_COLORS`]; further ones are left out and
    /// said so in the title).
    pub series: &'a [Series],
}

/// Settling time against x for each series, as SVG.
///
/// # Errors
/// [`PlotError::NoData`] without a point; [`PlotError::Draw`] if plotters fails.
pub fn settling_svg(p: &SettlingPlot<'_>) -> Result<String, PlotError> {
    const PLOT: &str = "settling time";
    let xs: Vec<f64> = p
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|q| q.x))
        .collect();
    if xs.is_empty() {
        return Err(PlotError::NoData {
            plot: PLOT,
            reason: "the sweep has no case",
        });
    }
    let (x_lo, x_hi) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    // The axis ends at 1.5 × the 90th percentile of the settled times, so that a few
    // slow cases (a seek that rings for milliseconds) do not flatten the rest; those are
    // drawn as crosses at the top, like the unsettled ones (summary.txt has their values).
    let mut settled: Vec<f64> = p
        .series
        .iter()
        .flat_map(|s| s.points.iter().flat_map(|q| [q.worst_ms, q.best_ms]))
        .flatten()
        .collect();
    settled.sort_by(f64::total_cmp);
    let p90 = settled
        .get((settled.len() * 9) / 10)
        .copied()
        .unwrap_or(0.0);
    let y_max = settled.last().copied().unwrap_or(0.0).min(1.5 * p90);
    // Room above the highest point for the "not settled" crosses.
    let y_top = if y_max > 0.0 { y_max * 1.15 } else { 1.0 };
    let cross_y = y_max * 1.07 + if y_max > 0.0 { 0.0 } else { 0.5 };
    let shown = p.series.len().min(SERIES_COLORS.len());
    let title = if shown < p.series.len() {
        format!("{} (first {shown} of {} series)", p.title, p.series.len())
    } else {
        p.title.to_owned()
    };
    let e = draw_err(PLOT);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (960, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(&e)?;
        let root = root.titled(&title, ("sans-serif", 18)).map_err(&e)?;
        if p.log_x {
            let mut chart = ChartBuilder::on(&root)
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(64)
                .build_cartesian_2d((x_lo / 1.1..x_hi * 1.1).log_scale(), 0.0..y_top)
                .map_err(&e)?;
            chart
                .configure_mesh()
                .x_desc(p.x_desc)
                .y_desc("settling time, ms")
                .light_line_style(WHITE)
                .draw()
                .map_err(&e)?;
            draw_series(&mut chart, p.series, shown, cross_y, &e)?;
        } else {
            let pad = ((x_hi - x_lo) * 0.05).max(0.5);
            let mut chart = ChartBuilder::on(&root)
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(64)
                .build_cartesian_2d(x_lo - pad..x_hi + pad, 0.0..y_top)
                .map_err(&e)?;
            chart
                .configure_mesh()
                .x_desc(p.x_desc)
                .y_desc("settling time, ms")
                .light_line_style(WHITE)
                .draw()
                .map_err(&e)?;
            draw_series(&mut chart, p.series, shown, cross_y, &e)?;
        }
        root.present().map_err(&e)?;
    }
    Ok(svg)
}

fn draw_series<'a, X>(
    chart: &mut ChartContext<
        'a,
        SVGBackend<'a>,
        Cartesian2d<X, plotters::coord::types::RangedCoordf64>,
    >,
    series: &[Series],
    shown: usize,
    cross_y: f64,
    e: &impl Fn(DrawingAreaErrorKind<<SVGBackend<'a> as DrawingBackend>::ErrorType>) -> PlotError,
) -> Result<(), PlotError>
where
    X: Ranged<ValueType = f64>,
{
    let mut any_unsettled = false;
    let on_scale = |v: Option<f64>| v.filter(|&t| t <= cross_y);
    for (i, s) in series.iter().take(shown).enumerate() {
        let color = SERIES_COLORS[i];
        let worst: Vec<(f64, Option<f64>)> = s
            .points
            .iter()
            .map(|q| (q.x, on_scale(q.worst_ms)))
            .collect();
        let best: Vec<(f64, Option<f64>)> = s
            .points
            .iter()
            .map(|q| (q.x, on_scale(q.best_ms)))
            .collect();
        let mut labelled = false;
        for run in runs(&worst) {
            let a = chart
                .draw_series(LineSeries::new(run, color.stroke_width(2)))
                .map_err(e)?;
            if !labelled {
                a.label(s.name.clone()).legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 14, y + 5)], color.filled())
                });
                labelled = true;
            }
        }
        if best != worst {
            for run in runs(&best) {
                chart
                    .draw_series(LineSeries::new(run, color.mix(0.6).stroke_width(1)))
                    .map_err(e)?;
            }
        }
        let unsettled: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter(|q| on_scale(q.worst_ms).is_none())
            .map(|q| (q.x, cross_y))
            .collect();
        if !unsettled.is_empty() {
            any_unsettled = true;
            let a = chart
                .draw_series(
                    unsettled
                        .into_iter()
                        .map(|pt| Cross::new(pt, 5, color.stroke_width(2))),
                )
                .map_err(e)?;
            if !labelled {
                a.label(s.name.clone()).legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 14, y + 5)], color.filled())
                });
            }
        }
    }
    if any_unsettled {
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(e)?
            .label("× some case not settled within the record, or off the scale")
            .legend(|(x, y)| Cross::new((x + 7, y), 5, COLOR_MARK.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    Ok(())
}
