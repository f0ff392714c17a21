//! PES statistics on sequences with known moments.

use monitor::pes_stats;

use super::common::{mean_var, Noise};

#[test]
fn the_statistics_of_one_to_eight_are_the_closed_forms() {
    // 1..=n: mean (n+1)/2, population variance (n²−1)/12. All sums are exact in binary.
    let x: Vec<f64> = (1..=8).map(f64::from).collect();
    let s = pes_stats(&x).unwrap();
    assert_eq!(s.count, 8);
    assert_eq!(s.mean, 4.5);
    assert_eq!(s.std_dev, (63.0_f64 / 12.0).sqrt());
    assert_eq!(s.three_sigma, 3.0 * s.std_dev);
    assert_eq!(s.peak_abs, 8.0);
}

#[test]
fn the_peak_is_measured_from_zero_and_a_negative_sample_counts() {
    let s = pes_stats(&[0.01, -0.05, 0.02]).unwrap();
    assert_eq!(s.peak_abs, 0.05);
}

#[test]
fn a_constant_signal_has_zero_sigma_not_nan() {
    // 0.125 is exact in binary: mean exact, every deviation 0.
    let s = pes_stats(&[0.125; 1000]).unwrap();
    assert_eq!((s.mean, s.std_dev), (0.125, 0.0));
    // 0.1 is not: the mean carries rounding, the deviations are all the same tiny δ and
    // the corrected sum nδ² − (nδ)²/n may round below zero; σ must still be a finite
    // number ≥ 0 and tiny (δ ≤ 1000 roundings of 0.1, ~1e-14).
    let s = pes_stats(&[0.1; 1000]).unwrap();
    assert!(s.std_dev >= 0.0 && s.std_dev < 1e-13, "σ {}", s.std_dev);
    assert!((s.mean - 0.1).abs() < 1e-13);
}

#[test]
fn a_large_offset_with_exactly_representable_deviations_is_exact() {
    // 1e6 ± 2⁻¹⁰ needs 20 integer and 10 fraction bits, so every sample, every partial
    // sum (< 2³¹ of such values) and every deviation is exact: σ must be exactly 2⁻¹⁰.
    // The one-pass formula E[x²] − E[x]² would cancel 1e12 against 1e12 and lose
    // everything below 1e12·2⁻⁵² ≈ 2e-4, a hundred times the variance of 9.5e-7.
    let d = 2f64.powi(-10);
    let x: Vec<f64> = (0..10_000)
        .map(|k| if k % 2 == 0 { 1e6 + d } else { 1e6 - d })
        .collect();
    let s = pes_stats(&x).unwrap();
    assert_eq!(s.mean, 1e6);
    assert_eq!(s.std_dev, d);
}

#[test]
fn a_large_offset_with_small_noise_keeps_sigma_to_the_precision_of_the_samples() {
    // Adding 1e6 rounds each sample to the double spacing there, 2⁻³³ ≈ 1.2e-10, so each
    // deviation carries an error ≤ 5.8e-11 against σ = 1e-3; the squared deviations,
    // and so σ, change by at most ~1e-7 relative. Allow 1e-6.
    let noise = Noise::new(0x5eed).gaussian_vec(50_000, 1e-3);
    let offset: Vec<f64> = noise.iter().map(|v| 1e6 + v).collect();
    let (mean_ref, var_ref) = mean_var(&noise);
    let s = pes_stats(&offset).unwrap();
    assert!(
        (s.std_dev / var_ref.sqrt() - 1.0).abs() < 1e-6,
        "σ {}",
        s.std_dev
    );
    // The mean is summed with compensation: correct to about one rounding of 1e6
    // (1.2e-10), plus the mean of the samples' own roundings (≪ that). Allow 4 ulp.
    assert!(
        (s.mean - 1e6 - mean_ref).abs() < 4.0 * 1.17e-10,
        "mean {}",
        s.mean
    );
}

#[test]
fn gaussian_noise_has_the_three_sigma_it_was_drawn_with() {
    // 2e5 samples: the sample σ has a relative standard error 1/√(2n) ≈ 0.16 %; 1 %
    // is six of them.
    let x = Noise::new(99).gaussian_vec(200_000, 0.0478); // 3σ = 143.4 nm, the paper's dual stage
    let s = pes_stats(&x).unwrap();
    assert!(
        (s.three_sigma / 0.1434 - 1.0).abs() < 0.01,
        "3σ {}",
        s.three_sigma
    );
    assert_eq!(s.count, 200_000);
}
