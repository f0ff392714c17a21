//! Latency percentiles as HdrHistogram's plotter draws them.

use hdrhistogram::Histogram;
use plotters::prelude::*;

use super::{draw_err, legend_rect, padded_range, PlotError, COLOR_MARK, SERIES_COLORS};
use crate::hgrm::percentile_rows;

/// The percentile label of a 1/(1 − p) tick: `90%`, `99.9%`, …; empty between the
/// powers of ten.
fn percentile_label(inverse: f64) -> String {
    let decade = inverse.log10();
    if (decade - decade.round()).abs() > 1e-9 {
        return String::new();
    }
    if inverse <= 1.0 {
        return "0%".to_string();
    }
    let p = 100.0 * (1.0 - 1.0 / inverse);
    let digits = (inverse.log10().round() as i32 - 2).max(0) as usize;
    format!("{p:.digits$}%")
}

/// Latency percentile plot of `series` (name, histogram in ns), as HdrHistogram's
/// plotter draws `.hgrm` files: value in µs over 1/(1 − percentile) on a log axis
/// labelled in percent, from the percentile ticks of the `.hgrm` (5 per half
/// distance). `bar_us`, when given, is drawn as a horizontal line with its name.
///
/// # Errors
/// [`PlotError::NoData`] when every histogram is empty; [`PlotError::Draw`] if plotters
/// fails.
pub fn latency_svg(
    title: &str,
    series: &[(&str, &Histogram<u64>)],
    bar_us: Option<(&str, f64)>,
) -> Result<String, PlotError> {
    const PLOT: &str = "latency percentiles";
    let lines: Vec<(&str, Vec<(f64, f64)>)> = series
        .iter()
        .filter(|(_, h)| !h.is_empty())
        .take(SERIES_COLORS.len())
        .map(|(name, h)| {
            let mut pts: Vec<(f64, f64)> = percentile_rows(h, 5)
                .into_iter()
                .filter(|r| r.percentile_level < 100.0)
                .map(|r| {
                    (
                        1.0 / (1.0 - r.percentile_level / 100.0),
                        r.value as f64 / 1e3,
                    )
                })
                .collect();
            // The maximum sits at percentile 100 (1/(1 − p) infinite): draw it where n
            // values put the last resolvable percentile, 1 − 1/n, so that the tail ends
            // at the maximum.
            let last_x = pts.last().map_or(1.0, |p| p.0);
            pts.push((last_x.max(h.len() as f64), h.max() as f64 / 1e3));
            (*name, pts)
        })
        .collect();
    if lines.is_empty() {
        return Err(PlotError::NoData {
            plot: PLOT,
            reason: "every histogram is empty",
        });
    }
    let e = draw_err(PLOT);
    let x_hi = lines
        .iter()
        .flat_map(|(_, p)| p.iter().map(|q| q.0))
        .fold(10.0_f64, f64::max);
    // Up to the next power of ten (at least 99.9 %), as the plotter's axis.
    let x_hi = 10f64.powf(x_hi.log10().ceil()).max(1e3);
    let (_, y_hi) = padded_range(
        lines
            .iter()
            .flat_map(|(_, p)| p.iter().map(|q| q.1))
            .chain(bar_us.map(|b| b.1))
            .chain([0.0]),
    )
    .expect("there is at least one point");

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (960, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(&e)?;
        let root = root.titled(title, ("sans-serif", 18)).map_err(&e)?;
        let x_axis = (1.0..x_hi).log_scale();
        let mut chart = ChartBuilder::on(&root)
            .margin(14)
            .margin_right(40)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(x_axis, 0.0..y_hi)
            .map_err(&e)?;
        chart
            .configure_mesh()
            .x_desc("percentile")
            .y_desc("latency, µs")
            .x_label_formatter(&|v: &f64| percentile_label(*v))
            .light_line_style(WHITE)
            .draw()
            .map_err(&e)?;
        if let Some((name, us)) = bar_us {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(1.0, us), (x_hi, us)],
                    COLOR_MARK.stroke_width(2),
                )))
                .map_err(&e)?
                .label(name)
                .legend(legend_rect(COLOR_MARK.to_rgba()));
        }
        for (i, (name, pts)) in lines.iter().enumerate() {
            let color = SERIES_COLORS[i];
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                .map_err(&e)?
                .label(*name)
                .legend(legend_rect(color.to_rgba()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(&e)?;
        root.present().map_err(&e)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentile_labels_read_like_the_plotters() {
        assert_eq!(percentile_label(1.0), "0%");
        assert_eq!(percentile_label(10.0), "90%");
        assert_eq!(percentile_label(100.0), "99%");
        assert_eq!(percentile_label(1000.0), "99.9%");
        assert_eq!(percentile_label(10000.0), "99.99%");
        assert_eq!(percentile_label(20.0), "");
    }
}
