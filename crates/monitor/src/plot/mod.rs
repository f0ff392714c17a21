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

use plotters::prelude::*;

mod latency;
mod pes;
mod seek;

pub use latency::latency_svg;
pub use pes::{pes_svg, PesSeries};
pub use seek::{seek_response_svg, SeekPlot};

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

pub(super) fn draw_err<E: std::fmt::Debug>(plot: &'static str) -> impl Fn(E) -> PlotError {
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
pub(super) fn padded_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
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

pub(super) fn legend_rect(c: RGBAColor) -> impl Fn((i32, i32)) -> Rectangle<(i32, i32)> {
    move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.filled())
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
}
