//! RRO/NRRO split of a periodic signal plus seeded noise.

use std::f64::consts::PI;

use monitor::rro_nrro_split;

use super::common::{mean_var, Noise};

const SAMPLES_PER_REV: usize = 100;
const REVOLUTIONS: usize = 1000;
const NOISE_SIGMA_UM: f64 = 0.01;

/// The repeatable part: a once-around and a third harmonic, µm.
fn runout_um(i: usize) -> f64 {
    let theta = 2.0 * PI * (i % SAMPLES_PER_REV) as f64 / SAMPLES_PER_REV as f64;
    0.05 * theta.sin() + 0.02 * (3.0 * theta + 0.4).cos()
}

#[test]
fn a_periodic_signal_plus_noise_splits_into_its_parts() {
    // 37 trailing samples do not fill a revolution and must be ignored.
    let n = REVOLUTIONS * SAMPLES_PER_REV + 37;
    let noise = Noise::new(2024).gaussian_vec(n, NOISE_SIGMA_UM);
    let pes: Vec<f64> = (0..n).map(|i| runout_um(i) + noise[i]).collect();
    let split = rro_nrro_split(&pes, SAMPLES_PER_REV).unwrap();
    assert_eq!(split.revolutions, REVOLUTIONS);
    assert_eq!(split.samples_per_rev, SAMPLES_PER_REV);
    assert_eq!(split.rro_profile.len(), SAMPLES_PER_REV);

    // Each sector's mean carries noise of σ/√R = 3.2e-4 µm. Pointwise within 5 of those
    // (100 sectors: a 5σ excursion anywhere has probability ~6e-5).
    let profile_sigma_um = NOISE_SIGMA_UM / (REVOLUTIONS as f64).sqrt();
    for (s, &r) in split.rro_profile.iter().enumerate() {
        assert!(
            (r - runout_um(s)).abs() < 5.0 * profile_sigma_um,
            "sector {s}"
        );
    }

    // Peak-to-peak of the true sampled profile, by brute force over one revolution.
    let truth: Vec<f64> = (0..SAMPLES_PER_REV).map(runout_um).collect();
    let true_pp = truth.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - truth.iter().cloned().fold(f64::INFINITY, f64::min);
    // The estimate moves by at most twice the largest sector error, ≲ 2·4.5·σ/√R
    // = 2.8e-3 µm, i.e. 2.2 % of the ≈ 0.13 µm peak-to-peak: 3 % holds it.
    assert!(
        (split.rro_peak_to_peak / true_pp - 1.0).abs() < 0.03,
        "{} vs {true_pp}",
        split.rro_peak_to_peak
    );
    let (_, true_var) = mean_var(&truth);
    assert!((split.rro_three_sigma / (3.0 * true_var.sqrt()) - 1.0).abs() < 0.03);

    // The remainder is the noise less its per-sector mean: its variance is σ²(1 − 1/R)
    // in expectation. The brief's bound is 5 % of 3σ; against the sample σ of the noise
    // actually drawn, times √(1 − 1/R), the relative standard error is ≈ 1/√(2nR)
    // ≈ 7e-5 (only the profile noise differs), so 0.1 % is a sharp check.
    assert!((split.nrro_three_sigma / (3.0 * NOISE_SIGMA_UM) - 1.0).abs() < 0.05);
    let (_, drawn_var) = mean_var(&noise[..REVOLUTIONS * SAMPLES_PER_REV]);
    let expected = 3.0 * (drawn_var * (1.0 - 1.0 / REVOLUTIONS as f64)).sqrt();
    assert!(
        (split.nrro_three_sigma / expected - 1.0).abs() < 1e-3,
        "{} vs {expected}",
        split.nrro_three_sigma
    );
}

#[test]
fn a_purely_periodic_signal_has_no_non_repeatable_part() {
    let pes: Vec<f64> = (0..10 * SAMPLES_PER_REV).map(runout_um).collect();
    let split = rro_nrro_split(&pes, SAMPLES_PER_REV).unwrap();
    // Ten equal values averaged: rounding only.
    assert!(split.nrro_three_sigma < 1e-15, "{}", split.nrro_three_sigma);
}

#[test]
fn pure_noise_has_almost_no_repeatable_part() {
    // The profile is noise of σ/√R per sector: its 3σ is ≈ 3σ/√R, not 0. Within 20 %
    // (100 sectors: the sample σ of 100 values has a relative standard error of 7 %).
    let noise = Noise::new(77).gaussian_vec(REVOLUTIONS * SAMPLES_PER_REV, NOISE_SIGMA_UM);
    let split = rro_nrro_split(&noise, SAMPLES_PER_REV).unwrap();
    let expected = 3.0 * NOISE_SIGMA_UM / (REVOLUTIONS as f64).sqrt();
    assert!(
        (split.rro_three_sigma / expected - 1.0).abs() < 0.2,
        "{}",
        split.rro_three_sigma
    );
}
