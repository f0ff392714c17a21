//! The plots of a run, as SVG text (plotters' SVG backend, its built-in font metrics: no
//! system font is read, so the same data gives the same bytes on every machine).
//!
//! - [`seek_response_svg`]: one seek like the paper's Figs. 4–6: y, yV and yP in µm
//!   over time in ms with the ±5 % band and the settling instant marked; below, the PZT
//!   command in V.
//! - [`pes_svg`]: the PES of track-following stretches over time (Fig. 7), one panel per
//!   stretch side by side (VCM-only beside dual-stage when both ran), and their Welch
//!   PSDs over a log frequency axis in dB (Fig. 8).
//! - [`latency_svg`]: latency percentile plot as HdrHistogram's plotter draws it: value
//!   over 1/(1 − percentile) on a log axis, one line per figure, with a bar (LinuxCNC's
//!   20 µs) when given.
//!
//! Every data series is one `<polyline>` with its own colour ([`SERIES_COLORS`] or the
//! seek colours), and every legend entry is a filled `<rect>` and a `<text>` with the
//! series' name; long records are decimated to at most [`MAX_PLOT_POINTS`] points per
//! series by keeping each bucket's minimum and maximum, so the envelope stays.

use hdrhistogram::Histogram;
use plotters::prelude::*;

use crate::hgrm::percentile_rows;
use crate::metrics::Psd;

/// Why a plot could not be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlotError {
    /// plotters refused.
    #[error("drawing {plot}: {reason}")]
    Draw {
        /// Which plot.
        plot: &'static str,
        /// plotters' reason.
        reason: String,
    },
    /// Nothing to draw.
    #[error("{plot}: {reason}")]
    NoData {
        /// Which plot.
        plot: &'static str,
        /// What is missing.
        reason: &'static str,
    },
}

/// The most points a series is drawn with.
pub const MAX_PLOT_POINTS: usize = 4000;

/// Colour of the head position y.
pub const COLOR_Y: RGBColor = RGBColor(0x1f, 0x77, 0xb4);
/// Colour of the VCM position yV.
pub const COLOR_YV: RGBColor = RGBColor(0xd6, 0x27, 0x28);
/// Colour of the PZT position yP.
pub const COLOR_YP: RGBColor = RGBColor(0x2c, 0xa0, 0x2c);
/// Colour of the PZT command.
pub const COLOR_U_PZT: RGBColor = RGBColor(0x94, 0x67, 0xbd);
/// Colour of the ±5 % band.
pub const COLOR_BAND: RGBColor = RGBColor(0xff, 0xbb, 0x33);
/// Colour of the settling-instant markers and of a bar.
pub const COLOR_MARK: RGBColor = RGBColor(0x55, 0x55, 0x55);
/// Colours of the series of the PES and latency plots, in order.
pub const SERIES_COLORS: [RGBColor; 6] = [
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0xd6, 0x27, 0x28),
    RGBColor(0x2c, 0xa0, 0x2c),
    RGBColor(0x94, 0x67, 0xbd),
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x8c, 0x56, 0x4b),
];

/// `#rrggbb` of a colour, as the SVG has it.
pub fn hex(c: RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

fn draw_err<E: std::fmt::Debug>(plot: &'static str) -> impl Fn(E) -> PlotError {
    move |e| PlotError::Draw {
        plot,
        reason: format!("{e:?}"),
    }
}

/// At most `max` points of `(x, y)` keeping, per bucket of consecutive points, the
/// first, the minimum, the maximum and the last (in their order): the envelope of the
/// record survives. Non-finite points are dropped.
pub fn decimate(points: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    let finite: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    if finite.len() <= max || max < 4 {
        return finite;
    }
    let buckets = max / 4;
    let per = finite.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(max);
    for chunk in finite.chunks(per) {
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = i;
            }
            if p.1 > chunk[hi].1 {
                hi = i;
            }
        }
        let mut idx = [0, lo, hi, chunk.len() - 1];
        idx.sort_unstable();
        let mut last = usize::MAX;
        for i in idx {
            if i != last {
                out.push(chunk[i]);
                last = i;
            }
        }
    }
    out
}

/// `[lo, hi]` of the finite values, widened by 5 % on each side (and to a non-empty
/// span).
fn padded_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return None;
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        0.05 * span
    } else {
        lo.abs().max(1.0) * 0.05
    };
    Some((lo - pad, hi + pad))
}

fn legend_rect(c: RGBAColor) -> impl Fn((i32, i32)) -> Rectangle<(i32, i32)> {
    move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.filled())
}

/// What [`seek_response_svg`] draws.
#[derive(Debug, Clone, Copy)]
pub struct SeekPlot<'a> {
    /// Title line.
    pub title: &'a str,
    /// Sample period, s; sample k is drawn at k·ts (sample 0 is the seek instant).
    pub ts_s: f64,
    /// Head position y, µm.
    pub y_um: &'a [f64],
    /// VCM position yV, µm.
    pub yv_um: &'a [f64],
    /// PZT position yP, µm.
    pub yp_um: &'a [f64],
    /// PZT command, V.
    pub u_pzt_v: &'a [f64],
    /// Target position, µm.
    pub y_target_um: f64,
    /// Half-width of the ±5 % band, µm.
    pub band_half_width_um: f64,
    /// Settling time into the band, s after the seek instant.
    pub settling_s: Option<f64>,
    /// Settling time into the track-pitch window, s, marked too when given.
    pub track_settling_s: Option<f64>,
}

/// The response of one seek (Figs. 4–6 of the paper), as SVG.
///
/// # Errors
/// [`PlotError::NoData`] for an empty record; [`PlotError::Draw`] if plotters fails.
pub fn seek_response_svg(p: &SeekPlot<'_>) -> Result<String, PlotError> {
    const PLOT: &str = "seek response";
    let n = p.y_um.len();
    if n == 0 {
        return Err(PlotError::NoData {
            plot: PLOT,
            reason: "the seek has no samples",
        });
    }
    let t_ms = |k: usize| k as f64 * p.ts_s * 1e3;
    let series = |v: &[f64]| -> Vec<(f64, f64)> {
        let pts: Vec<(f64, f64)> = v.iter().enumerate().map(|(k, &y)| (t_ms(k), y)).collect();
        decimate(&pts, MAX_PLOT_POINTS)
    };
    let t_end = t_ms(n.saturating_sub(1)).max(p.ts_s * 1e3);
    let band_lo = p.y_target_um - p.band_half_width_um;
    let band_hi = p.y_target_um + p.band_half_width_um;
    let (y_lo, y_hi) = padded_range(
        p.y_um
            .iter()
            .chain(p.yv_um)
            .chain(p.yp_um)
            .copied()
            .chain([band_lo, band_hi]),
    )
    .ok_or(PlotError::NoData {
        plot: PLOT,
        reason: "no finite position",
    })?;
    let (u_lo, u_hi) = padded_range(p.u_pzt_v.iter().copied()).unwrap_or((-1.0, 1.0));
    let e = draw_err(PLOT);

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (960, 720)).into_drawing_area();
        root.fill(&WHITE).map_err(&e)?;
        let root = root.titled(p.title, ("sans-serif", 18)).map_err(&e)?;
        let (upper, lower) = root.split_vertically(450);

        let mut chart = ChartBuilder::on(&upper)
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..t_end, y_lo..y_hi)
            .map_err(&e)?;
        chart
            .configure_mesh()
            .x_desc("time after the seek, ms")
            .y_desc("position, µm")
            .light_line_style(WHITE)
            .draw()
            .map_err(&e)?;
        let band = COLOR_BAND.mix(0.35);
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(0.0, band_lo), (t_end, band_hi)],
                band.filled(),
            )))
            .map_err(&e)?
            .label("±5 % band")
            .legend(legend_rect(band));
        for (name, values, color) in [
            ("y (head)", p.y_um, COLOR_Y),
            ("yV (VCM)", p.yv_um, COLOR_YV),
            ("yP (PZT)", p.yp_um, COLOR_YP),
        ] {
            chart
                .draw_series(LineSeries::new(series(values), color.stroke_width(2)))
                .map_err(&e)?
                .label(name)
                .legend(legend_rect(color.to_rgba()));
        }
        for (label, at_s, width) in [
            ("settled (±5 %)", p.settling_s, 2),
            ("settled (track window)", p.track_settling_s, 1),
        ] {
            if let Some(s) = at_s {
                let x = s * 1e3;
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(x, y_lo), (x, y_hi)],
                        COLOR_MARK.stroke_width(width),
                    )))
                    .map_err(&e)?
                    .label(format!("{label} at {x:.3} ms"))
                    .legend(legend_rect(COLOR_MARK.to_rgba()));
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(&e)?;

        let mut chart = ChartBuilder::on(&lower)
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..t_end, u_lo..u_hi)
            .map_err(&e)?;
        chart
            .configure_mesh()
            .x_desc("time after the seek, ms")
            .y_desc("PZT command, V")
            .light_line_style(WHITE)
            .draw()
            .map_err(&e)?;
        chart
            .draw_series(LineSeries::new(
                series(p.u_pzt_v),
                COLOR_U_PZT.stroke_width(2),
            ))
            .map_err(&e)?
            .label("u_PZT")
            .legend(legend_rect(COLOR_U_PZT.to_rgba()));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(&e)?;
        root.present().map_err(&e)?;
    }
    Ok(svg)
}

/// One track-following stretch for [`pes_svg`].
#[derive(Debug, Clone)]
pub struct PesSeries<'a> {
    /// Legend name, e.g. `dual stage, seq 2000..82000`.
    pub label: String,
    /// Sample period, s.
    pub ts_s: f64,
    /// PES = y − d − yr, µm, one value per sample.
    pub pes_um: &'a [f64],
    /// Its PSD (µm²/Hz), when computed.
    pub psd: Option<&'a Psd>,
}

/// The PES over time of each stretch, side by side, and their PSDs in dB re 1 µm²/Hz
/// over a log frequency axis (Figs. 7–8 of the paper), as SVG. At most
/// [`SERIES_COLORS`]`.len()` stretches are drawn.
///
/// # Errors
/// [`PlotError::NoData`] without a stretch with samples; [`PlotError::Draw`] if plotters
/// fails.
pub fn pes_svg(title: &str, series: &[PesSeries<'_>]) -> Result<String, PlotError> {
    const PLOT: &str = "PES";
    let series: Vec<&PesSeries<'_>> = series
        .iter()
        .filter(|s| !s.pes_um.is_empty())
        .take(SERIES_COLORS.len())
        .collect();
    if series.is_empty() {
        return Err(PlotError::NoData {
            plot: PLOT,
            reason: "no track-following stretch with samples",
        });
    }
    let e = draw_err(PLOT);
    // One PES range for every panel, so that the stretches compare at a glance (nm).
    let (p_lo, p_hi) = padded_range(series.iter().flat_map(|s| s.pes_um.iter().map(|v| v * 1e3)))
        .ok_or(PlotError::NoData {
        plot: PLOT,
        reason: "no finite PES sample",
    })?;
    let db = |d: f64| 10.0 * d.log10();
    let psd_points: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|s| {
            s.psd.map_or_else(Vec::new, |psd| {
                let pts: Vec<(f64, f64)> = psd
                    .freq_hz
                    .iter()
                    .zip(&psd.density)
                    .filter(|(&f, &d)| f > 0.0 && d > 0.0)
                    .map(|(&f, &d)| (f, db(d)))
                    .collect();
                decimate(&pts, MAX_PLOT_POINTS)
            })
        })
        .collect();
    let f_range = padded_range(psd_points.iter().flatten().map(|p| p.0.log10()));
    let d_range = padded_range(psd_points.iter().flatten().map(|p| p.1));

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (960, 760)).into_drawing_area();
        root.fill(&WHITE).map_err(&e)?;
        let root = root.titled(title, ("sans-serif", 18)).map_err(&e)?;
        let (upper, lower) = root.split_vertically(360);
        let panels = upper.split_evenly((1, series.len()));
        for (i, (s, panel)) in series.iter().zip(panels.iter()).enumerate() {
            let color = SERIES_COLORS[i];
            let pts: Vec<(f64, f64)> = s
                .pes_um
                .iter()
                .enumerate()
                .map(|(k, &v)| (k as f64 * s.ts_s * 1e3, v * 1e3))
                .collect();
            let t_end = (s.pes_um.len().saturating_sub(1) as f64 * s.ts_s * 1e3).max(s.ts_s * 1e3);
            let mut chart = ChartBuilder::on(panel)
                .margin(10)
                .caption(&s.label, ("sans-serif", 13))
                .x_label_area_size(34)
                .y_label_area_size(56)
                .build_cartesian_2d(0.0..t_end, p_lo..p_hi)
                .map_err(&e)?;
            chart
                .configure_mesh()
                .x_desc("time, ms")
                .y_desc("PES = y − d − yr, nm")
                .x_labels(4)
                .light_line_style(WHITE)
                .draw()
                .map_err(&e)?;
            chart
                .draw_series(LineSeries::new(
                    decimate(&pts, MAX_PLOT_POINTS),
                    color.stroke_width(1),
                ))
                .map_err(&e)?
                .label(format!("PES {}", s.label))
                .legend(legend_rect(color.to_rgba()));
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(&e)?;
        }

        if let (Some((f_lo, f_hi)), Some((d_lo, d_hi))) = (f_range, d_range) {
            let mut chart = ChartBuilder::on(&lower)
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(64)
                .build_cartesian_2d((10f64.powf(f_lo)..10f64.powf(f_hi)).log_scale(), d_lo..d_hi)
                .map_err(&e)?;
            chart
                .configure_mesh()
                .x_desc("frequency, Hz")
                .y_desc("PSD of the PES, dB re 1 µm²/Hz")
                .light_line_style(WHITE)
                .draw()
                .map_err(&e)?;
            for (i, (s, pts)) in series.iter().zip(&psd_points).enumerate() {
                if pts.is_empty() {
                    continue;
                }
                let color = SERIES_COLORS[i];
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(1)))
                    .map_err(&e)?
                    .label(format!("PSD {}", s.label))
                    .legend(legend_rect(color.to_rgba()));
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(&e)?;
        }
        root.present().map_err(&e)?;
    }
    Ok(svg)
}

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
    fn decimation_keeps_the_envelope_and_bounds_the_count() {
        let pts: Vec<(f64, f64)> = (0..100_000)
            .map(|k| (k as f64, ((k * 7919) % 1000) as f64 - 500.0))
            .collect();
        let d = decimate(&pts, 4000);
        assert!(d.len() <= 4000, "{}", d.len());
        let max = d.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        let min = d.iter().map(|p| p.1).fold(f64::MAX, f64::min);
        assert_eq!((min, max), (-500.0, 499.0));
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0), "x stays increasing");
        assert_eq!(d.first(), pts.first());
        assert_eq!(d.last(), pts.last());
    }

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
