//! Seek-response metrics: settling time, overshoot, rise time, PZT stroke.
//!
//! The settling time is the paper's (§III, the definition above Table I): the time for
//! the head position `y` to enter and remain within ±5 % of the seek length around the
//! target. On a sampled record that is `(k + 1)·ts` where `k` is the index of the last
//! sample outside the band: the first instant from which every sample is inside.

use serde::{Deserialize, Serialize};

use super::check;
use super::MetricsError;

/// What a control engineer reads off one seek response.
///
/// Positions are in µm, times in s. Every value is measured from sample 0, the sample
/// at which the reference changed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeekMetrics {
    /// Signed seek length `y_target_um − y_start_um`, µm (negative for a seek downwards).
    pub length_um: f64,
    /// Time to enter and stay inside the band `y_target_um ± band_fraction·|length_um|`,
    /// s: `(k + 1)·ts_s` with `k` the last sample outside the band, `0` if no sample is
    /// outside. `None` if the last sample of the record is outside (not settled within
    /// the record).
    pub settling_time_s: Option<f64>,
    /// Largest excursion past the target in the direction of the seek, µm; `0` if the
    /// response never passes the target. Never negative.
    pub overshoot_um: f64,
    /// `overshoot_um` in percent of `|length_um|`.
    pub overshoot_pct: f64,
    /// Time from the first 10 % crossing to the first 90 % crossing of the seek length,
    /// s, each crossing located by linear interpolation between the two samples that
    /// bracket it. `None` if the response never reaches 90 %.
    pub rise_time_s: Option<f64>,
    /// PZT stroke used, `max |yp_um|` over the record, µm; `None` when no PZT record was
    /// given (a VCM-only run).
    pub pzt_stroke_um: Option<f64>,
}

/// Computes the metrics of one seek response.
///
/// - `y_um`: head position, uniformly sampled, sample 0 at the seek instant.
/// - `yp_um`: PZT displacement over the same samples, if the run has a PZT.
/// - `ts_s`: sample period (finite, > 0); 25 µs in the paper's setup.
/// - `y_start_um`, `y_target_um`: position before the seek and the target (finite,
///   different from each other). Either direction works: every metric is measured in
///   the direction of the seek.
/// - `band_fraction`: half-width of the settling band as a fraction of `|length|`, in
///   (0, 1) exclusive; the paper uses 0.05.
///
/// # Errors
/// [`MetricsError`] when `y_um` is empty, `yp_um` has another length than `y_um`, a
/// sample or position is not finite, `ts_s <= 0`, `band_fraction` is outside (0, 1) or
/// the seek has zero length.
///
/// # Examples
/// ```
/// use monitor::seek_metrics;
/// // A 2 µm seek sampled at 40 kHz that overshoots by 0.2 µm and then settles.
/// let y_um = [0.0, 1.0, 1.9, 2.2, 2.05, 2.0, 2.0];
/// let m = seek_metrics(&y_um, None, 25e-6, 0.0, 2.0, 0.05).unwrap();
/// assert_eq!(m.settling_time_s, Some(4.0 * 25e-6)); // sample 3 is the last outside ±0.1 µm
/// assert!((m.overshoot_pct - 10.0).abs() < 1e-9);
/// ```
pub fn seek_metrics(
    y_um: &[f64],
    yp_um: Option<&[f64]>,
    ts_s: f64,
    y_start_um: f64,
    y_target_um: f64,
    band_fraction: f64,
) -> Result<SeekMetrics, MetricsError> {
    check::finite_signal("y_um", y_um)?;
    if let Some(yp) = yp_um {
        if yp.len() != y_um.len() {
            return Err(MetricsError::LengthMismatch {
                argument: "yp_um",
                reference: "y_um",
                expected: y_um.len(),
                actual: yp.len(),
            });
        }
        check::finite_samples("yp_um", yp)?;
    }
    check::positive("ts_s", ts_s)?;
    check::finite("y_start_um", y_start_um)?;
    check::finite("y_target_um", y_target_um)?;
    if !(band_fraction > 0.0 && band_fraction < 1.0) {
        return Err(MetricsError::OutOfRange {
            argument: "band_fraction",
            value: band_fraction,
            allowed: "0 < band_fraction < 1",
        });
    }
    let length_um = y_target_um - y_start_um;
    if length_um == 0.0 {
        return Err(MetricsError::ZeroLengthSeek {
            y_start_um,
            y_target_um,
        });
    }
    let abs_length_um = length_um.abs();
    let direction = length_um.signum();

    let settling_time_s = settling_scan(y_um, ts_s, y_target_um, band_fraction * abs_length_um);

    // Excursion past the target, measured in the direction of the seek so that a
    // downward seek overshoots when it goes below its target.
    let overshoot_um = y_um
        .iter()
        .map(|&y| direction * (y - y_target_um))
        .fold(0.0_f64, f64::max);

    // Progress 0 at the start, 1 at the target, whatever the direction.
    let progress = |y: f64| (y - y_start_um) / length_um;
    let rise_time_s = match (
        first_crossing_s(y_um, ts_s, 0.1, progress),
        first_crossing_s(y_um, ts_s, 0.9, progress),
    ) {
        (Some(t10_s), Some(t90_s)) => Some(t90_s - t10_s),
        _ => None,
    };

    let pzt_stroke_um = yp_um.map(|yp| yp.iter().fold(0.0_f64, |m, &v| m.max(v.abs())));

    Ok(SeekMetrics {
        length_um,
        settling_time_s,
        overshoot_um,
        overshoot_pct: 100.0 * overshoot_um / abs_length_um,
        rise_time_s,
        pzt_stroke_um,
    })
}

/// Settling time into an absolute band `y_target_um ± half_width_um`, s.
///
/// For a window that is not a fraction of the seek length, e.g. ±10 % of a track pitch.
/// Same rule as [`SeekMetrics::settling_time_s`]: `(k + 1)·ts_s` with `k` the last
/// sample outside the band (a sample exactly on the band edge is inside), `Some(0.0)`
/// if none is outside, `None` if the last sample is outside or `y_um` is empty. A NaN
/// sample is never inside the band. [`try_settling_time_abs_s`] is the checked form.
///
/// # Panics
/// If `ts_s` is not finite and > 0, or `half_width_um` is not finite and >= 0 (these
/// are configuration constants, not data).
///
/// # Examples
/// ```
/// use monitor::settling_time_abs_s;
/// let y_um = [0.0, 0.2, 0.25, 0.21, 0.2];
/// // Track pitch 0.2 µm, window ±10 % of it = ±0.02 µm: sample 2 is the last outside.
/// assert_eq!(settling_time_abs_s(&y_um, 25e-6, 0.2, 0.02), Some(3.0 * 25e-6));
/// ```
pub fn settling_time_abs_s(
    y_um: &[f64],
    ts_s: f64,
    y_target_um: f64,
    half_width_um: f64,
) -> Option<f64> {
    assert!(
        ts_s.is_finite() && ts_s > 0.0,
        "`ts_s` is {ts_s}; allowed: finite and > 0"
    );
    assert!(
        half_width_um.is_finite() && half_width_um >= 0.0,
        "`half_width_um` is {half_width_um}; allowed: finite and >= 0"
    );
    settling_scan(y_um, ts_s, y_target_um, half_width_um)
}

/// Checked form of [`settling_time_abs_s`]: the same result, or an error for an empty
/// record, a non-finite sample or target, `ts_s <= 0` or `half_width_um < 0`.
///
/// # Errors
/// [`MetricsError`] naming the offending argument.
pub fn try_settling_time_abs_s(
    y_um: &[f64],
    ts_s: f64,
    y_target_um: f64,
    half_width_um: f64,
) -> Result<Option<f64>, MetricsError> {
    check::finite_signal("y_um", y_um)?;
    check::positive("ts_s", ts_s)?;
    check::finite("y_target_um", y_target_um)?;
    if !(half_width_um.is_finite() && half_width_um >= 0.0) {
        return Err(MetricsError::OutOfRange {
            argument: "half_width_um",
            value: half_width_um,
            allowed: "finite and >= 0",
        });
    }
    Ok(settling_scan(y_um, ts_s, y_target_um, half_width_um))
}

/// The settling rule on already-checked parameters.
fn settling_scan(y_um: &[f64], ts_s: f64, y_target_um: f64, half_width_um: f64) -> Option<f64> {
    // Test for "inside" and negate it, rather than test `e > w`: a NaN sample is not
    // inside, so it counts as outside.
    let last_outside = y_um.iter().rposition(|&y| {
        let inside = (y - y_target_um).abs() <= half_width_um;
        !inside
    });
    match last_outside {
        None if y_um.is_empty() => None,
        None => Some(0.0),
        Some(k) if k + 1 == y_um.len() => None,
        Some(k) => Some((k + 1) as f64 * ts_s),
    }
}

/// Time of the first sample-interpolated crossing of `level` by `progress(y)`, s.
///
/// If sample 0 is already at or past `level` the crossing is at 0.
fn first_crossing_s(
    y_um: &[f64],
    ts_s: f64,
    level: f64,
    progress: impl Fn(f64) -> f64,
) -> Option<f64> {
    let i = y_um.iter().position(|&y| progress(y) >= level)?;
    if i == 0 {
        return Some(0.0);
    }
    let p_before = progress(y_um[i - 1]);
    let p_at = progress(y_um[i]);
    // p_before < level <= p_at, so the denominator is positive and the fraction in (0, 1].
    let fraction = (level - p_before) / (p_at - p_before);
    Some(((i - 1) as f64 + fraction) * ts_s)
}
