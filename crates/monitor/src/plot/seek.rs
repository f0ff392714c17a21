//! One seek like the paper's Figs. 4–6.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{
    decimate, draw_err, legend_rect, padded_range, PlotError, COLOR_BAND, COLOR_MARK, COLOR_U_PZT,
    COLOR_Y, COLOR_YP, COLOR_YV, MAX_PLOT_POINTS,
};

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
    let n = p.y_um.len();
    if n == 0 {
        return Err(PlotError::NoData {
            plot: PLOT,
            reason: "the seek has no samples",
        });
    }
    let t_end = t_ms(n.saturating_sub(1), p.ts_s).max(p.ts_s * 1e3);
    let band = (
        p.y_target_um - p.band_half_width_um,
        p.y_target_um + p.band_half_width_um,
    );
    let y_range = padded_range(
        p.y_um
            .iter()
            .chain(p.yv_um)
            .chain(p.yp_um)
            .copied()
            .chain([band.0, band.1]),
    )
    .ok_or(PlotError::NoData {
        plot: PLOT,
        reason: "no finite position",
    })?;
    let u_range = padded_range(p.u_pzt_v.iter().copied()).unwrap_or((-1.0, 1.0));
    let e = draw_err(PLOT);

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (960, 720)).into_drawing_area();
        root.fill(&WHITE).map_err(&e)?;
        let root = root.titled(p.title, ("sans-serif", 18)).map_err(&e)?;
        let (upper, lower) = root.split_vertically(450);
        draw_positions(&upper, p, t_end, y_range, band)?;
        draw_pzt_command(&lower, p, t_end, u_range)?;
        root.present().map_err(&e)?;
    }
    Ok(svg)
}

const PLOT: &str = "seek response";

/// The time of sample `k`, ms after the seek instant.
fn t_ms(k: usize, ts_s: f64) -> f64 {
    k as f64 * ts_s * 1e3
}

/// A record against its time, decimated for drawing.
fn series(v: &[f64], ts_s: f64) -> Vec<(f64, f64)> {
    let pts: Vec<(f64, f64)> = v
        .iter()
        .enumerate()
        .map(|(k, &y)| (t_ms(k, ts_s), y))
        .collect();
    decimate(&pts, MAX_PLOT_POINTS)
}

/// The upper panel: y, yV and yP in µm over the ±5 % band, with the settling marks.
fn draw_positions(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    p: &SeekPlot<'_>,
    t_end: f64,
    (y_lo, y_hi): (f64, f64),
    (band_lo, band_hi): (f64, f64),
) -> Result<(), PlotError> {
    let e = draw_err(PLOT);
    let mut chart = ChartBuilder::on(area)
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
            .draw_series(LineSeries::new(
                series(values, p.ts_s),
                color.stroke_width(2),
            ))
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
        .map_err(&e)
}

/// The lower panel: the PZT command, V.
fn draw_pzt_command(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    p: &SeekPlot<'_>,
    t_end: f64,
    (u_lo, u_hi): (f64, f64),
) -> Result<(), PlotError> {
    let e = draw_err(PLOT);
    let mut chart = ChartBuilder::on(area)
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
            series(p.u_pzt_v, p.ts_s),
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
        .map_err(&e)
}
