//! Repeatable / non-repeatable split of a PES record.
//!
//! The disturbance in the paper's track-following test (§III-B) is repeatable runout
//! (RRO, locked to the spindle) plus non-repeatable runout (NRRO). The repeatable part
//! of the PES is its synchronous average: the mean, over whole revolutions, of the
//! samples at one sector position. What remains is the non-repeatable PES.

use serde::Serialize;

use super::check;
use super::moments::mean_and_population_sigma;
use super::MetricsError;

/// The synchronous-average split of a PES record, in the unit of the input.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunoutSplit {
    /// Samples per revolution (sectors), as given.
    pub samples_per_rev: usize,
    /// Whole revolutions used; trailing samples that do not fill one are ignored.
    pub revolutions: usize,
    /// Repeatable profile: the mean PES at each sector position, `samples_per_rev` values.
    pub rro_profile: Vec<f64>,
    /// `max − min` of `rro_profile`.
    pub rro_peak_to_peak: f64,
    /// 3 × the population standard deviation of `rro_profile`.
    pub rro_three_sigma: f64,
    /// 3 × the population standard deviation of the remainder `pes − rro_profile`
    /// (the non-repeatable PES) over the samples used.
    ///
    /// Averaging over `R` revolutions leaves `1/R` of the non-repeatable variance in
    /// the profile, so for non-repeatable noise of standard deviation σ this is about
    /// `3σ·√(1 − 1/R)`; no correction is applied.
    pub nrro_three_sigma: f64,
}

/// Splits `pes` into its repeatable part (synchronous average over whole revolutions)
/// and the non-repeatable remainder.
///
/// `samples_per_rev` must be an integer: a record whose revolution is not a whole
/// number of samples must be resampled onto the sector grid first (a servo's PES is
/// sampled once per servo sector, so the count is an integer on a real drive). Sample
/// `i` belongs to sector `i mod samples_per_rev`; sample 0 starts a revolution.
///
/// # Errors
/// [`MetricsError`] when `pes` is empty, holds a non-finite sample or is shorter than
/// two revolutions of two samples, or `samples_per_rev` is outside
/// `2 ..= pes.len()/2` (at least two revolutions are needed to tell what repeats).
///
/// # Examples
/// ```
/// use monitor::rro_nrro_split;
/// // Two revolutions of four sectors; the second is the first plus a 0.01 step.
/// let pes = [0.0, 0.1, 0.0, -0.1, 0.01, 0.11, 0.01, -0.09];
/// let s = rro_nrro_split(&pes, 4).unwrap();
/// assert_eq!(s.revolutions, 2);
/// assert!((s.rro_peak_to_peak - 0.2).abs() < 1e-12);
/// assert!((s.nrro_three_sigma - 0.015).abs() < 1e-12); // remainder is ±0.005
/// ```
pub fn rro_nrro_split(pes: &[f64], samples_per_rev: usize) -> Result<RunoutSplit, MetricsError> {
    check::finite_signal("pes", pes)?;
    if pes.len() < 4 {
        return Err(MetricsError::TooShort {
            argument: "pes",
            len: pes.len(),
            min: 4,
            why: "two revolutions of at least two sectors",
        });
    }
    if samples_per_rev < 2 || samples_per_rev > pes.len() / 2 {
        return Err(MetricsError::CountOutOfRange {
            argument: "samples_per_rev",
            value: samples_per_rev,
            min: 2,
            max: pes.len() / 2,
            why: "at least two sectors and two whole revolutions in `pes`",
        });
    }
    let revolutions = pes.len() / samples_per_rev;
    let used = &pes[..revolutions * samples_per_rev];

    let mut rro_profile = vec![0.0; samples_per_rev];
    for rev in used.chunks_exact(samples_per_rev) {
        for (acc, &x) in rro_profile.iter_mut().zip(rev) {
            *acc += x;
        }
    }
    for acc in &mut rro_profile {
        *acc /= revolutions as f64;
    }

    let (min, max) = rro_profile
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });

    let remainder = used
        .chunks_exact(samples_per_rev)
        .flat_map(|rev| rev.iter().zip(&rro_profile).map(|(&x, &r)| x - r));
    let (_, remainder_sigma) = mean_and_population_sigma(remainder, used.len());
    let (_, profile_sigma) =
        mean_and_population_sigma(rro_profile.iter().copied(), samples_per_rev);

    Ok(RunoutSplit {
        samples_per_rev,
        revolutions,
        rro_peak_to_peak: max - min,
        rro_three_sigma: 3.0 * profile_sigma,
        nrro_three_sigma: 3.0 * remainder_sigma,
        rro_profile,
    })
}
