//! The PES of track-following stretches (Fig. 7) and their PSDs (Fig. 8).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{
    decimate, draw_err, legend_rect, padded_range, PlotError, MAX_PLOT_POINTS, SERIES_COLORS,
};
use crate::metrics::Psd;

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
    let pes_range = padded_range(series.iter().flat_map(|s| s.pes_um.iter().map(|v| v * 1e3)))
        .ok_or(PlotError::NoData {
            plot: PLOT,
            reason: "no finite PES sample",
        })?;
    let psd_points: Vec<Vec<(f64, f64)>> = series.iter().map(|s| psd_db(s.psd)).collect();

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (960, 760)).into_drawing_area();
        root.fill(&WHITE).map_err(&e)?;
        let root = root.titled(title, ("sans-serif", 18)).map_err(&e)?;
        let (upper, lower) = root.split_vertically(360);
        let panels = upper.split_evenly((1, series.len()));
        for (i, (s, panel)) in series.iter().zip(panels.iter()).enumerate() {
            draw_pes_panel(panel, s, SERIES_COLORS[i], pes_range)?;
        }
        draw_psds(&lower, &series, &psd_points)?;
        root.present().map_err(&e)?;
    }
    Ok(svg)
}

const PLOT: &str = "PES";

/// A PSD's positive frequencies and densities as (Hz, dB re 1 µm²/Hz), decimated for
/// drawing (none without a PSD).
fn psd_db(psd: Option<&Psd>) -> Vec<(f64, f64)> {
    psd.map_or_else(Vec::new, |psd| {
        let pts: Vec<(f64, f64)> = psd
            .freq_hz
            .iter()
            .zip(&psd.density)
            .filter(|(&f, &d)| f > 0.0 && d > 0.0)
            .map(|(&f, &d)| (f, 10.0 * d.log10()))
            .collect();
        decimate(&pts, MAX_PLOT_POINTS)
    })
}

/// One stretch's PES over time, nm, on the range every panel shares.
fn draw_pes_panel(
    panel: &DrawingArea<SVGBackend<'_>, Shift>,
    s: &PesSeries<'_>,
    color: RGBColor,
    (p_lo, p_hi): (f64, f64),
) -> Result<(), PlotError> {
    let e = draw_err(PLOT);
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
        .map_err(&e)
}

/// The stretches' PSDs over a log frequency axis (nothing drawn when none has one).
fn draw_psds(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    series: &[&PesSeries<'_>],
    psd_points: &[Vec<(f64, f64)>],
) -> Result<(), PlotError> {
    let e = draw_err(PLOT);
    let f_range = padded_range(psd_points.iter().flatten().map(|p| p.0.log10()));
    let d_range = padded_range(psd_points.iter().flatten().map(|p| p.1));
    let (Some((f_lo, f_hi)), Some((d_lo, d_hi))) = (f_range, d_range) else {
        return Ok(());
    };
    let mut chart = ChartBuilder::on(area)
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
    for (i, (s, pts)) in series.iter().zip(psd_points).enumerate() {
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
        .map_err(&e)
}
