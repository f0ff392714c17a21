//! Power spectral density by Welch's method, the paper's Fig. 8 (PSD of the PES).
//!
//! The conventions are those of `scipy.signal.welch(x, fs, nperseg=nperseg)` with every
//! other argument at its default, so a user can cross-check a result in Python:
//! periodic Hann window (`scipy.signal.get_window("hann", nperseg)`, i.e. `sym=False`),
//! `noverlap = nperseg / 2` (floor), `nfft = nperseg`, the mean of each segment removed
//! (`detrend="constant"`), one-sided spectrum (`return_onesided=True`: every bin doubled
//! but DC and, for an even `nperseg`, Nyquist), `scaling="density"` and
//! `average="mean"`. Unlike scipy, `nperseg > x.len()` is an error, not a warning.

use rustfft::num_complex::Complex;
use rustfft::FftPlanner;
use serde::Serialize;

use super::check;
use super::MetricsError;

/// A one-sided power spectral density.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Psd {
    /// Bin frequencies `k·fs/nperseg`, `k = 0 ..= nperseg/2`, Hz.
    pub freq_hz: Vec<f64>,
    /// One-sided density at each bin, (unit of the signal)² per Hz, e.g. µm²/Hz.
    pub density: Vec<f64>,
}

impl Psd {
    /// Bin spacing `fs/nperseg`, Hz.
    pub fn df_hz(&self) -> f64 {
        // Welch needs nperseg >= 2, so there are always at least two bins.
        self.freq_hz[1] - self.freq_hz[0]
    }

    /// Power in the band `[f_lo_hz, f_hi_hz]`, (unit of the signal)².
    ///
    /// Rectangle rule on the bins: `Σ density[k]·df` over the bins whose frequency lies
    /// in the closed band. Over the whole spectrum this is exactly the mean over
    /// segments of `Σ(w·x)²/Σw²` (Parseval for the DFT), i.e. the window-weighted
    /// variance of the signal: `band_power(0, fs/2) ≈ variance`. An empty or inverted
    /// band gives 0.
    pub fn band_power(&self, f_lo_hz: f64, f_hi_hz: f64) -> f64 {
        let df_hz = self.df_hz();
        self.freq_hz
            .iter()
            .zip(&self.density)
            .filter(|(&f, _)| f >= f_lo_hz && f <= f_hi_hz)
            .map(|(_, &p)| p * df_hz)
            .sum()
    }

    /// Power over the whole one-sided spectrum, `band_power(0, fs/2)`.
    pub fn total_power(&self) -> f64 {
        self.density.iter().sum::<f64>() * self.df_hz()
    }
}

/// Welch PSD of `x` sampled at `fs_hz`, with segments of `nperseg` samples.
///
/// Segment `j` covers `x[j·step .. j·step + nperseg]` with `step = nperseg − nperseg/2`,
/// for every `j` such that the segment fits (trailing samples that do not fill a
/// segment are unused, as in scipy). Each segment is detrended by its mean, multiplied
/// by the periodic Hann window `w[n] = ½ − ½·cos(2πn/nperseg)` and transformed; the
/// density at bin `k` is `c_k·|X_k|²/(fs·Σw²)` averaged over the segments, with
/// `c_k = 1` at DC and at Nyquist (even `nperseg`), 2 elsewhere.
///
/// # Errors
/// [`MetricsError`] when `x` is empty or holds a non-finite sample, `fs_hz` is not
/// finite and > 0, or `nperseg` is outside `2 ..= x.len()`.
///
/// # Examples
/// ```
/// use monitor::welch_psd;
/// // A 1 kHz sine of amplitude 0.1 µm, sampled at 40 kHz; 1 kHz is bin 10 of 400.
/// let fs_hz = 40_000.0;
/// let x: Vec<f64> = (0..8000)
///     .map(|n| 0.1 * (2.0 * std::f64::consts::PI * 1000.0 * n as f64 / fs_hz).sin())
///     .collect();
/// let psd = welch_psd(&x, fs_hz, 400).unwrap();
/// // The Hann window spreads the line over bins 9..=11; their power is A²/2.
/// let p = psd.band_power(900.0, 1100.0);
/// assert!((p - 0.005).abs() < 1e-9);
/// ```
pub fn welch_psd(x: &[f64], fs_hz: f64, nperseg: usize) -> Result<Psd, MetricsError> {
    check::finite_signal("x", x)?;
    check::positive("fs_hz", fs_hz)?;
    if nperseg < 2 || nperseg > x.len() {
        return Err(MetricsError::CountOutOfRange {
            argument: "nperseg",
            value: nperseg,
            min: 2,
            max: x.len(),
            why: "a segment needs two samples and must fit in `x`",
        });
    }

    let noverlap = nperseg / 2;
    let step = nperseg - noverlap;
    let segments = (x.len() - nperseg) / step + 1;
    let bins = nperseg / 2 + 1;

    let window: Vec<f64> = (0..nperseg)
        .map(|n| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * n as f64 / nperseg as f64).cos())
        .collect();
    let window_power: f64 = window.iter().map(|w| w * w).sum();

    let fft = FftPlanner::<f64>::new().plan_fft_forward(nperseg);
    let mut buffer = vec![Complex::new(0.0, 0.0); nperseg];
    let mut scratch = vec![Complex::new(0.0, 0.0); fft.get_inplace_scratch_len()];
    let mut sum_power = vec![0.0; bins];

    for j in 0..segments {
        let segment = &x[j * step..j * step + nperseg];
        let mean = segment.iter().sum::<f64>() / nperseg as f64;
        for ((b, &v), &w) in buffer.iter_mut().zip(segment).zip(&window) {
            *b = Complex::new((v - mean) * w, 0.0);
        }
        fft.process_with_scratch(&mut buffer, &mut scratch);
        for (acc, b) in sum_power.iter_mut().zip(&buffer) {
            *acc += b.norm_sqr();
        }
    }

    let scale = 1.0 / (fs_hz * window_power * segments as f64);
    let nyquist_bin = nperseg.is_multiple_of(2).then_some(nperseg / 2);
    let density = sum_power
        .iter()
        .enumerate()
        .map(|(k, &p)| {
            let one_sided = if k == 0 || Some(k) == nyquist_bin {
                1.0
            } else {
                2.0
            };
            one_sided * p * scale
        })
        .collect();
    let freq_hz = (0..bins)
        .map(|k| k as f64 * fs_hz / nperseg as f64)
        .collect();
    Ok(Psd { freq_hz, density })
}
