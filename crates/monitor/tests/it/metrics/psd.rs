//! Welch PSD: hand-computed tiny cases (scipy's conventions), a sine's power, white
//! noise's level and Parseval.

use std::f64::consts::PI;

use monitor::welch_psd;

use super::common::{mean_var, Noise};

fn assert_close(actual: &[f64], expected: &[f64], rel: f64) {
    assert_eq!(actual.len(), expected.len());
    for (k, (a, e)) in actual.iter().zip(expected).enumerate() {
        assert!((a - e).abs() <= rel * e.abs(), "bin {k}: {a} vs {e}");
    }
}

// Tolerance of the hand cases: a handful of roundings in an FFT of 3 to 5 points,
// ~1e-15 relative; 1e-12 leaves room and still catches any convention error, which
// would change the values by a rational factor.

#[test]
fn a_tiny_even_segment_matches_the_hand_computation() {
    // x = [1, 2, 0, −1, 3, 1], nperseg 4 → step 2, segments [1,2,0,−1] and [0,−1,3,1].
    // Periodic Hann of 4: w = [0, ½, 1, ½], Σw² = 1.5.
    // Segment 1: mean ½, detrended and windowed [0, ¾, −½, −¾]:
    //   X0 = −½, X1 = ½ − 1.5i, X2 = −½ → |X|² = [¼, 2.5, ¼].
    // Segment 2: mean ¾, windowed [0, −⅞, 9/4, ⅛]:
    //   X0 = 3/2, X1 = −9/4 + i, X2 = 3 → |X|² = [9/4, 97/16, 9].
    // Density = c·|X|²/(fs·Σw²), c = [1, 2, 1], mean of the two:
    //   DC (¼ + 9/4)/3 = 5/6, bin 1 (5 + 97/8)/3 = 137/24, Nyquist (¼ + 9)/3 = 37/12.
    // scipy.signal.welch(x, fs=1, nperseg=4) prints the same
    // (0.8333333333333338, 5.708333333333335, 3.083333333333334).
    let x = [1.0, 2.0, 0.0, -1.0, 3.0, 1.0];
    let psd = welch_psd(&x, 1.0, 4).unwrap();
    assert_close(&psd.freq_hz, &[0.0, 0.25, 0.5], 0.0);
    assert_close(&psd.density, &[5.0 / 6.0, 137.0 / 24.0, 37.0 / 12.0], 1e-12);

    // The density is per Hz: doubling fs halves it and doubles the frequencies.
    let psd2 = welch_psd(&x, 2.0, 4).unwrap();
    assert_close(&psd2.freq_hz, &[0.0, 0.5, 1.0], 0.0);
    assert_close(
        &psd2.density,
        &[5.0 / 12.0, 137.0 / 48.0, 37.0 / 24.0],
        1e-12,
    );
}

#[test]
fn a_tiny_odd_segment_has_no_nyquist_bin_and_matches_the_hand_computation() {
    // x = [1, 2, 0, −1, 3, 1, 4], nperseg 3 → noverlap 1, step 2, segments starting at
    // 0, 2, 4. Periodic Hann of 3: w = [0, ¾, ¾], Σw² = 9/8. With X1 of a windowed
    // segment [0, a, b] equal to a·e^{−2πi/3} + b·e^{+2πi/3}:
    //   [1,2,0]:  mean 1,   windowed [0, ¾, −¾]    → |X0|² = 0,    |X1|² = 27/16
    //   [0,−1,3]: mean ⅔,   windowed [0, −5/4, 7/4] → |X0|² = ¼,    |X1|² = 109/16
    //   [3,1,4]:  mean 8/3, windowed [0, −5/4, 1]   → |X0|² = 1/16, |X1|² = 61/16
    // DC: (0 + ¼ + 1/16)/(9/8)/3 = 5/54; bin 1 doubled: 2·(197/16)/(9/8)/3 = 197/27.
    // scipy prints (0.09259259259259268, 7.296296296296297).
    let x = [1.0, 2.0, 0.0, -1.0, 3.0, 1.0, 4.0];
    let psd = welch_psd(&x, 1.0, 3).unwrap();
    assert_close(&psd.freq_hz, &[0.0, 1.0 / 3.0], 1e-15);
    assert_close(&psd.density, &[5.0 / 54.0, 197.0 / 27.0], 1e-12);
}

#[test]
fn a_five_point_segment_matches_scipy() {
    // scipy.signal.welch([1, 2, 0, -1, 3, 1, 4], fs=10, nperseg=5) (scipy 1.17.1):
    // a single segment (step 3 leaves no room for a second), irrational Hann weights.
    let x = [1.0, 2.0, 0.0, -1.0, 3.0, 1.0, 4.0];
    let psd = welch_psd(&x, 10.0, 5).unwrap();
    assert_close(&psd.freq_hz, &[0.0, 2.0, 4.0], 1e-15);
    assert_close(
        &psd.density,
        &[0.15000000000000002, 0.6793988670416702, 0.42060113295832985],
        1e-12,
    );
}

#[test]
fn a_sine_at_a_bin_frequency_puts_half_its_squared_amplitude_in_its_peak_bins() {
    // f0 = 64·fs/1024 = 2.5 kHz. The periodic Hann window turns a bin-centred line into
    // bins k−1, k, k+1 with amplitudes ¼, ½, ¼ and nothing elsewhere, so those three
    // bins hold Σ(w·x)²/Σw² = A²/2 exactly (the window's cos² terms average to zero over
    // 64 whole periods); 1 % is the brief's bound, met here to rounding. The DC offset
    // is a whole-period mean of each segment and is removed exactly by the detrend.
    let (fs_hz, nperseg, amp_um) = (40_000.0, 1024, 0.05);
    let f0_hz = 64.0 * fs_hz / nperseg as f64;
    let x: Vec<f64> = (0..16_384)
        .map(|n| 0.3 + amp_um * (2.0 * PI * f0_hz * n as f64 / fs_hz + 0.7).sin())
        .collect();
    let psd = welch_psd(&x, fs_hz, nperseg).unwrap();
    let df_hz = psd.df_hz();
    assert_eq!(df_hz, 39.0625);
    let peak = psd
        .density
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .unwrap()
        .0;
    assert_eq!(psd.freq_hz[peak], f0_hz);
    let line = psd.band_power(f0_hz - df_hz, f0_hz + df_hz);
    let half_a2 = amp_um * amp_um / 2.0;
    assert!((line / half_a2 - 1.0).abs() < 0.01, "{line} vs {half_a2}");
    // Everything else is rounding: below 1e-12 of the line.
    assert!(psd.total_power() - line < 1e-12 * half_a2);
}

#[test]
fn white_noise_has_a_flat_density_of_two_sigma_squared_over_fs() {
    // One-sided level 2σ²/fs. With 2¹⁸ samples and nperseg 256 there are 2047 segments;
    // at 50 % overlap with Hann the per-bin estimate has a relative standard error of
    // about √((1 + 2·0.167²)/2047) ≈ 2.3 %. The mean over the 126 bins 2 ..= 127 is then
    // within ≈ 0.2 %: 10 % is the brief's bound, 50 standard errors. Each single bin
    // within 15 % is 6.5 standard errors.
    let (fs_hz, sigma_um, nperseg) = (40_000.0, 0.01, 256);
    let x = Noise::new(0xfeed_beef).gaussian_vec(1 << 18, sigma_um);
    let psd = welch_psd(&x, fs_hz, nperseg).unwrap();
    assert_eq!(psd.freq_hz.len(), nperseg / 2 + 1);
    let level = 2.0 * sigma_um * sigma_um / fs_hz;
    let flat = &psd.density[2..nperseg / 2];
    let mean = flat.iter().sum::<f64>() / flat.len() as f64;
    assert!(
        (mean / level - 1.0).abs() < 0.10,
        "mean density {mean} vs {level}"
    );
    for (k, p) in flat.iter().enumerate() {
        assert!(
            (p / level - 1.0).abs() < 0.15,
            "bin {}: {p} vs {level}",
            k + 2
        );
    }

    // The constant detrend removes x̄·w from each segment, and the Hann window's DFT W
    // is nonzero at bins 0 and ±1 only (W0 = N/2, W±1 = −N/4). For white noise
    // E|X_k|² = σ²(Σw² − |W_k|²/N), Σw² = 3N/8: bin 1 sits at (3/8 − 1/16)/(3/8) = 5/6
    // of the level, DC (not doubled) at ½·(3/8 − 1/4)/(3/8) = 1/6. DC and Nyquist are
    // real-valued bins (one degree of freedom, not two), so their relative standard
    // error is √2 larger, ≈ 3.3 %: 15 % is still 4.5 of them.
    assert!(
        (psd.density[1] / (level * 5.0 / 6.0) - 1.0).abs() < 0.15,
        "bin 1: {}",
        psd.density[1]
    );
    assert!(
        (psd.density[0] / (level / 6.0) - 1.0).abs() < 0.15,
        "DC: {}",
        psd.density[0]
    );
    // Nyquist is a real bin, not doubled: half the level.
    let nyquist = psd.density[nperseg / 2];
    assert!(
        (nyquist / (level / 2.0) - 1.0).abs() < 0.15,
        "Nyquist: {nyquist}"
    );
}

#[test]
fn the_integral_of_the_density_is_the_variance() {
    // ∫PSD df over [0, fs/2] is the mean over segments of Σ(w·(x − x̄_seg))²/Σw²: the
    // variance, weighted by the window, less the segment means (bias −1/nperseg ≈
    // −0.4 %). Its random difference from the record's variance is well under 1 % for
    // 2¹⁸ samples (relative standard error of a variance estimate √(2/n) ≈ 0.3 % even
    // if the two shared no samples). 2 % is the brief's bound.
    let fs_hz = 40_000.0;
    let x = Noise::new(31337).gaussian_vec(1 << 18, 0.02);
    let (_, var) = mean_var(&x);
    let psd = welch_psd(&x, fs_hz, 256).unwrap();
    assert!((psd.total_power() / var - 1.0).abs() < 0.02);
    assert_eq!(psd.band_power(0.0, fs_hz / 2.0), psd.total_power());
    // Band power adds up over a split band and is zero for an inverted one.
    let split =
        psd.band_power(0.0, 5_000.0) + psd.band_power(5_000.0 + psd.df_hz() / 2.0, fs_hz / 2.0);
    assert!((split / psd.total_power() - 1.0).abs() < 1e-12);
    assert_eq!(psd.band_power(3_000.0, 2_000.0), 0.0);
}

#[test]
fn a_psd_serializes_to_json() {
    let psd = welch_psd(&[1.0, 2.0, 0.0, -1.0], 1.0, 4).unwrap();
    let json = serde_json::to_string(&psd).unwrap();
    assert!(
        json.starts_with("{\"freq_hz\":[0.0,0.25,0.5],\"density\":["),
        "{json}"
    );
}
