//! Frequency responses and the Bode table against closed forms.

use std::f64::consts::PI;

use plant_node::bode::{bode, BodePoint};
use plant_node::{Actuator, Complex, Drive, DriveConfig};

fn default_drive() -> Drive {
    Drive::new(&DriveConfig::default(), 0).unwrap()
}

/// Frequency of the local maximum of `mag` nearest to `f_hz` within ±10 %.
fn local_peak_hz(table: &[BodePoint], f_hz: f64, mag: impl Fn(&BodePoint) -> f64) -> Option<f64> {
    table
        .windows(3)
        .filter(|w| mag(&w[1]) > mag(&w[0]) && mag(&w[1]) > mag(&w[2]))
        .map(|w| w[1].freq_hz)
        .filter(|f| (f / f_hz - 1.0).abs() < 0.1)
        .min_by(|a, b| (a - f_hz).abs().total_cmp(&(b - f_hz).abs()))
}

#[test]
fn each_default_mode_shows_its_resonance_peak_at_its_frequency() {
    // Default 400 points from 100 Hz to 20 kHz: 1.3 % spacing, so the grid point nearest a
    // peak is within 0.7 %; the nominal part shifts a ζ = 0.01–0.02 peak by well under
    // 1 %. ±2 % as asked.
    let cfg = DriveConfig::default();
    let table = bode(&default_drive(), 400, false);
    assert_eq!(table.len(), 400);
    for m in &cfg.vcm.modes {
        let f = local_peak_hz(&table, m.freq_hz, |p| p.vcm_mag_db).expect("VCM peak");
        assert!(
            (f / m.freq_hz - 1.0).abs() < 0.02,
            "VCM peak {f} vs {}",
            m.freq_hz
        );
    }
    for m in &cfg.pzt.modes {
        let f = local_peak_hz(&table, m.freq_hz, |p| p.pzt_mag_db).expect("PZT peak");
        assert!(
            (f / m.freq_hz - 1.0).abs() < 0.02,
            "PZT peak {f} vs {}",
            m.freq_hz
        );
    }
}

#[test]
fn the_vcm_mode_peaks_about_28_db_over_the_rigid_body_line() {
    // Closed form at the mode: |−b1/ω² + κ/(j 2ζω²)| over b1/ω² = √(1 + (κ/(2ζ b1))²) =
    // √(1 + 25²) → 27.97 dB. A ζ = 0.004 peak is 34 Hz wide, narrower than the Bode grid,
    // so scan the model itself on a 0.01 % grid around 4.2 kHz: the scan misses the true
    // maximum by < 0.01 dB; the rigid body and the DC offset of the mode shift it by
    // < 0.1 dB. Hence 27.97 ± 0.2 dB.
    let d = default_drive();
    let peak = (-500..=500)
        .map(|i| 4200.0 * (1.0 + 1e-4 * f64::from(i)))
        .map(|f| {
            let rigid = 1.7e8 / (2.0 * PI * f).powi(2);
            20.0 * (d.frequency_response(f, Actuator::Vcm).norm() / rigid).log10()
        })
        .fold(f64::MIN, f64::max);
    assert!((27.77..=28.17).contains(&peak), "{peak} dB");
}

#[test]
fn the_frequency_response_is_the_sum_of_the_parts() {
    // Independent evaluation of eq. 1 at 1 kHz and 7 kHz, to 1e-12 relative.
    let d = default_drive();
    for &f in &[1000.0, 7000.0] {
        let s = Complex::new(0.0, 2.0 * PI * f);
        let mode = |f0: f64, z: f64, g: f64| {
            let w = 2.0 * PI * f0;
            Complex::new(g, 0.0) / (s * s + s * (2.0 * z * w) + w * w)
        };
        let vcm = Complex::new(1.7e8, 0.0) / (s * s) + mode(4200.0, 0.004, -3.4e7);
        let pzt = Complex::new(4.3e8, 0.0) / (s * s + s * 3.1e4 + 1.0e9)
            + mode(6800.0, 0.004, 1.5e7)
            + mode(8800.0, 0.004, -1.5e7 * (8800.0_f64 / 6800.0).powi(2));
        assert!((d.frequency_response(f, Actuator::Vcm) - vcm).norm() < 1e-12 * vcm.norm());
        assert!((d.frequency_response(f, Actuator::Pzt) - pzt).norm() < 1e-12 * pzt.norm());
    }
}

#[test]
fn a_notch_at_its_own_frequency_is_the_damping_ratio_zeta1_over_zeta2() {
    // At s = jω the notch is (2jζ1ω²)/(2jζ2ω²) = ζ1/ζ2; the other notches of the PZT are
    // far enough that their product is checked through the closed form of each.
    let d = default_drive();
    let n = d.notch_response(4200.0, Actuator::Vcm);
    assert!((n - Complex::new(0.004 / 0.05, 0.0)).norm() < 1e-12);
    let s = Complex::new(0.0, 2.0 * PI * 6800.0);
    let w2 = 2.0 * PI * 8800.0;
    let other =
        (s * s + s * (2.0 * 0.004 * w2) + w2 * w2) / (s * s + s * (2.0 * 0.05 * w2) + w2 * w2);
    let want = other * (0.004 / 0.05);
    assert!((d.notch_response(6800.0, Actuator::Pzt) - want).norm() < 1e-12);
}

#[test]
fn behind_its_notch_each_mode_peak_drops_by_at_least_18_db() {
    // At a mode's own frequency the notch multiplies the rest of the path by ζ1/ζ2 and the
    // mode becomes κ/(j 2ζ2 ω²): the peak falls by about ζ2/ζ1 = 12.5 (21.9 dB) less what
    // the nominal part adds back (VCM: |−0.08 + 2j| against 25, 22 dB; the PZT modes
    // sit near the nominal's own roll-off, about 19 dB). 18 dB leaves 1 dB of margin.
    let d = default_drive();
    let cfg = DriveConfig::default();
    for (path, modes) in [
        (Actuator::Vcm, &cfg.vcm.modes),
        (Actuator::Pzt, &cfg.pzt.modes),
    ] {
        for m in modes {
            let open = d.frequency_response(m.freq_hz, path).norm();
            let comp = d.compensated_response(m.freq_hz, path).norm();
            let drop_db = 20.0 * (open / comp).log10();
            assert!(drop_db >= 18.0, "{path:?} {} Hz: {drop_db} dB", m.freq_hz);
        }
    }
}

#[test]
fn the_compensated_pzt_never_rises_3_db_over_its_nominal_part_from_3_to_12_khz() {
    // Behind its notches a parallel mode keeps its zeros but its poles become
    // s² + 2ζ2ωs + ω² (ζ2 = 0.05); with the reconstructed PZT gains the residue is small
    // against the nominal part (0.6 dB above it at most; the notches dip below it), while the uncompensated plant stands 11–16 dB above it at the modes.
    let d = default_drive();
    let mut nominal_cfg = DriveConfig::default();
    nominal_cfg.vcm.modes.clear();
    nominal_cfg.pzt.modes.clear();
    let nominal = Drive::new(&nominal_cfg, 0).unwrap();
    for p in bode(&d, 400, true)
        .iter()
        .filter(|p| (3000.0..12000.0).contains(&p.freq_hz))
    {
        let f = p.freq_hz;
        let z = 20.0 * nominal.frequency_response(f, Actuator::Pzt).norm().log10();
        assert!(
            p.pzt_mag_db - z < 3.0,
            "PZT {f} Hz: {} vs {z}",
            p.pzt_mag_db
        );
    }
}

#[test]
fn the_phase_starts_physically_and_is_unwrapped() {
    // VCM ≈ double integrator at 100 Hz: −180° (the mode adds < 1e-4°); PZT ≈ its nominal
    // low-pass, −atan(3.1e4·ω/(1e9 − ω²)) = −1.12° (the modes add ~1e-6°): 0.01°.
    let table = bode(&default_drive(), 400, false);
    let w = 2.0 * PI * 100.0;
    let pzt_want = -(3.1e4 * w).atan2(1e9 - w * w).to_degrees();
    assert!(
        (table[0].vcm_phase_deg + 180.0).abs() < 0.01,
        "{}",
        table[0].vcm_phase_deg
    );
    assert!(
        (table[0].pzt_phase_deg - pzt_want).abs() < 0.01,
        "{}",
        table[0].pzt_phase_deg
    );
    let d = default_drive();
    for w in table.windows(2) {
        assert!((w[1].vcm_phase_deg - w[0].vcm_phase_deg).abs() < 180.0);
        assert!((w[1].pzt_phase_deg - w[0].pzt_phase_deg).abs() < 180.0);
    }
    // Unwrapping only adds whole turns to the principal value.
    for p in &table {
        for (unwrapped, a) in [
            (p.vcm_phase_deg, Actuator::Vcm),
            (p.pzt_phase_deg, Actuator::Pzt),
        ] {
            let turns = (unwrapped - d.frequency_response(p.freq_hz, a).arg().to_degrees()) / 360.0;
            assert!((turns - turns.round()).abs() < 1e-9);
        }
    }
    // Past its mode the VCM is back on the rigid-body line, −180° (the mode's zeros are in
    // the left half-plane); 1° covers the mode's residual phase at 20 kHz.
    assert!(
        (table[399].vcm_phase_deg + 180.0).abs() < 1.0,
        "{}",
        table[399].vcm_phase_deg
    );
}
