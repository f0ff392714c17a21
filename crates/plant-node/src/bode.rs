//! Bode data of both paths from the continuous model (the `bode` command).

use std::io::Write;

use nalgebra::Complex;

use crate::drive::{Actuator, Drive};

/// Lowest frequency of the `bode` sweep, Hz.
pub const BODE_FROM_HZ: f64 = 100.0;
/// Highest frequency of the `bode` sweep, Hz (the Nyquist frequency of 40 kHz sampling).
pub const BODE_TO_HZ: f64 = 20_000.0;

/// One row of the Bode table. Magnitudes in dB of µm/V, phases unwrapped, degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodePoint {
    /// Frequency, Hz.
    pub freq_hz: f64,
    /// |G_vcm| in dB re 1 µm/V.
    pub vcm_mag_db: f64,
    /// arg G_vcm, degrees, unwrapped along the sweep.
    pub vcm_phase_deg: f64,
    /// |G_pzt| in dB re 1 µm/V.
    pub pzt_mag_db: f64,
    /// arg G_pzt, degrees, unwrapped along the sweep.
    pub pzt_phase_deg: f64,
}

/// `n` frequencies log-spaced from `from_hz` to `to_hz`, both included (n = 1 gives `from_hz`).
pub fn log_frequencies(from_hz: f64, to_hz: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![from_hz];
    }
    let ratio = (to_hz / from_hz).ln();
    (0..n)
        .map(|i| {
            if i + 1 == n {
                to_hz
            } else {
                from_hz * (ratio * i as f64 / (n - 1) as f64).exp()
            }
        })
        .collect()
}

/// Unwraps phases (degrees) so consecutive values differ by at most 180°. The first value
/// is placed in (−270°, 90°], the band of a physical strictly proper plant at low
/// frequency, so a double integrator starts at −180° rather than +180°.
pub fn unwrap_phase_deg(wrapped: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(wrapped.len());
    let mut prev: Option<f64> = None;
    for &p in wrapped {
        let v = match prev {
            None => {
                let mut v = p;
                while v > 90.0 {
                    v -= 360.0;
                }
                while v <= -270.0 {
                    v += 360.0;
                }
                v
            }
            Some(q) => p - 360.0 * ((p - q) / 360.0).round(),
        };
        out.push(v);
        prev = Some(v);
    }
    out
}

fn mag_db(g: Complex<f64>) -> f64 {
    20.0 * g.norm().log10()
}

/// Largest relative frequency step of the internal phase tracking (0.05 %): a ζ = 0.01
/// resonance turns its 180° over about 2ζ = 2 % of frequency, i.e. 40 tracking steps.
const PHASE_TRACK_STEP: f64 = 5e-4;

/// Phase of `g` at `freqs` (increasing), unwrapped by following it on a grid much finer
/// than `freqs`, so a coarse sweep still reports the continuous phase across lightly
/// damped resonances. The first value lies in (−270°, 90°] (see [`unwrap_phase_deg`]).
fn tracked_phase_deg(freqs: &[f64], g: impl Fn(f64) -> Complex<f64>) -> Vec<f64> {
    let mut out = Vec::with_capacity(freqs.len());
    let mut prev: Option<f64> = None;
    let mut follow = |f: f64| {
        let p = g(f).arg().to_degrees();
        let v = match prev {
            None => unwrap_phase_deg(&[p])[0],
            Some(q) => p - 360.0 * ((p - q) / 360.0).round(),
        };
        prev = Some(v);
        v
    };
    for (i, &f) in freqs.iter().enumerate() {
        if i > 0 {
            let ratio = (f / freqs[i - 1]).ln();
            let sub = (ratio / PHASE_TRACK_STEP).ceil().max(1.0) as usize;
            for j in 1..sub {
                follow(freqs[i - 1] * (ratio * j as f64 / sub as f64).exp());
            }
        }
        out.push(follow(f));
    }
    out
}

/// Bode table of both paths at `points` log-spaced frequencies from 100 Hz to 20 kHz; with
/// `compensated`, each path is multiplied by its resonance-compensation notches
/// ([`Drive::compensated_response`]). Phases are unwrapped continuously (tracked on an
/// internal grid of 0.05 % steps), independent of `points`.
pub fn bode(drive: &Drive, points: usize, compensated: bool) -> Vec<BodePoint> {
    let freqs = log_frequencies(BODE_FROM_HZ, BODE_TO_HZ, points);
    let response = |f: f64, a: Actuator| {
        if compensated {
            drive.compensated_response(f, a)
        } else {
            drive.frequency_response(f, a)
        }
    };
    let vcm_phase = tracked_phase_deg(&freqs, |f| response(f, Actuator::Vcm));
    let pzt_phase = tracked_phase_deg(&freqs, |f| response(f, Actuator::Pzt));
    freqs
        .iter()
        .enumerate()
        .map(|(i, &freq_hz)| BodePoint {
            freq_hz,
            vcm_mag_db: mag_db(response(freq_hz, Actuator::Vcm)),
            vcm_phase_deg: vcm_phase[i],
            pzt_mag_db: mag_db(response(freq_hz, Actuator::Pzt)),
            pzt_phase_deg: pzt_phase[i],
        })
        .collect()
}

/// The CSV header of the Bode table.
pub const BODE_HEADER: &str = "freq_hz,vcm_mag_db,vcm_phase_deg,pzt_mag_db,pzt_phase_deg";

/// Writes the Bode table as CSV (header [`BODE_HEADER`], one row per point).
pub fn write_bode_csv(mut w: impl Write, points: &[BodePoint]) -> std::io::Result<()> {
    writeln!(w, "{BODE_HEADER}")?;
    for p in points {
        writeln!(
            w,
            "{},{},{},{},{}",
            p.freq_hz, p.vcm_mag_db, p.vcm_phase_deg, p.pzt_mag_db, p.pzt_phase_deg
        )?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unwrapping_removes_jumps_and_starts_a_double_integrator_at_minus_180() {
        let u = unwrap_phase_deg(&[179.0, -179.0, 170.0, 100.0]);
        assert_eq!(u, vec![-181.0, -179.0, -190.0, -260.0]);
        assert_eq!(unwrap_phase_deg(&[-5.0])[0], -5.0);
    }

    #[test]
    fn a_coarse_sweep_reports_the_same_unwrapped_phase_as_a_fine_one() {
        // The tracking makes the phase independent of the number of points (up to the
        // rounding of the grid frequencies, 1e-9 degrees).
        let drive = Drive::new(&crate::DriveConfig::default(), 0).unwrap();
        let coarse = bode(&drive, 2, false);
        let fine = bode(&drive, 4000, false);
        assert!((coarse[1].vcm_phase_deg - fine[3999].vcm_phase_deg).abs() < 1e-9);
        assert!((coarse[1].pzt_phase_deg - fine[3999].pzt_phase_deg).abs() < 1e-9);
    }

    #[test]
    fn log_frequencies_include_both_ends_and_are_geometric() {
        let f = log_frequencies(100.0, 20_000.0, 5);
        assert_eq!(f.len(), 5);
        assert_eq!(f[0], 100.0);
        assert_eq!(f[4], 20_000.0);
        // Equal ratios to 1e-12 (rounding of exp).
        let r = f[1] / f[0];
        for w in f.windows(2) {
            assert!((w[1] / w[0] - r).abs() < 1e-12);
        }
    }
}
