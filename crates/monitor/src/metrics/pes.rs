//! Position error signal (PES) statistics: the track-following figure of merit.
//!
//! The paper judges track following by the PES 3σ (§III-B, Fig. 7: 167.1 nm VCM-only,
//! 143.4 nm dual-stage), with PES = y − d.

use serde::Serialize;

use super::check;
use super::moments::mean_and_population_sigma;
use super::MetricsError;

/// Summary statistics of a PES record, in the unit of the input (µm for PES in µm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PesStats {
    /// Number of samples.
    pub count: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// Population standard deviation (divisor `count`, not `count − 1`): the RMS
    /// deviation from the mean of this record, as the PES 3σ of the servo literature.
    pub std_dev: f64,
    /// `3 · std_dev`.
    pub three_sigma: f64,
    /// Largest absolute value, `max |pes|` (measured from zero, not from the mean).
    pub peak_abs: f64,
}

/// Mean, population σ, 3σ, peak |PES| and sample count of `pes`.
///
/// Corrected two-pass algorithm (Chan, Golub & LeVeque, 1983): the mean first (by
/// compensated summation), then `σ² = (Σd² − (Σd)²/n)/n` with `d = x − mean`; the
/// second term removes the rounding error of the mean, so a large common offset (1e6 µm
/// with nm noise) costs no accuracy beyond that of the samples themselves.
///
/// # Errors
/// [`MetricsError`] when `pes` is empty or holds a non-finite sample.
///
/// # Examples
/// ```
/// use monitor::pes_stats;
/// let s = pes_stats(&[-0.02, 0.01, 0.03, -0.02]).unwrap();
/// assert_eq!(s.count, 4);
/// assert!((s.mean - 0.0).abs() < 1e-15);
/// assert!((s.std_dev - 0.0212132034).abs() < 1e-9); // sqrt(0.0018 / 4)
/// assert_eq!(s.peak_abs, 0.03);
/// ```
pub fn pes_stats(pes: &[f64]) -> Result<PesStats, MetricsError> {
    check::finite_signal("pes", pes)?;
    let (mean, std_dev) = mean_and_population_sigma(pes.iter().copied(), pes.len());
    Ok(PesStats {
        count: pes.len(),
        mean,
        std_dev,
        three_sigma: 3.0 * std_dev,
        peak_abs: pes.iter().fold(0.0_f64, |m, &x| m.max(x.abs())),
    })
}
