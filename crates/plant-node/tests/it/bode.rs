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
fn each_default_resonance_shows_its_peak_at_its_frequency() {
    // Default 400 points from 100 Hz to 20 kHz: 1.3 % spacing, so the grid point nearest a
    // peak is within 0.7 % (where a ζp = 0.004, ζz = 0.05 pair still stands 16 dB over its
    // shoulders); the nominal part's slope shifts the peak by well under 1 %. ±2 % as asked.
    let cfg = DriveConfig::default();
    let table = bode(&default_drive(), 400, false);
    assert_eq!(table.len(), 400);
    for r in &cfg.vcm.resonances {
        let f = local_peak_hz(&table, r.freq_hz, |p| p.vcm_mag_db).expect("VCM peak");
        assert!(
            (f / r.freq_hz - 1.0).abs() < 0.02,
            "VCM peak {f} vs {}",
            r.freq_hz
        );
    }
    for r in &cfg.pzt.resonances {
        let f = local_peak_hz(&table, r.freq_hz, |p| p.pzt_mag_db).expect("PZT peak");
        assert!(
            (f / r.freq_hz - 1.0).abs() < 0.02,
            "PZT peak {f} vs {}",
            r.freq_hz
        );
    }
}

#[test]
fn the_vcm_resonance_peaks_22_db_over_the_rigid_body_line() {
    // At s = jω the series resonance is (j2ζzω²)/(j2ζpω²) = ζz/ζp = 12.5 → 21.94 dB over
    // b1/s², and that is its maximum up to the (1 ± Δω/ω) factors of a 0.01 % grid: scan
    // the model on that grid around 4.2 kHz; 21.94 ± 0.05 dB.
    let d = default_drive();
    let peak = (-500..=500)
        .map(|i| 4200.0 * (1.0 + 1e-4 * f64::from(i)))
        .map(|f| {
            let rigid = 1.7e8 / (2.0 * PI * f).powi(2);
            20.0 * (d.frequency_response(f, Actuator::Vcm).norm() / rigid).log10()
        })
        .fold(f64::MIN, f64::max);
    assert!((21.89..=21.99).contains(&peak), "{peak} dB");
}

/// The series resonance (s² + 2ζz ω s + ω²)/(s² + 2ζp ω s + ω²) at s.
fn resonance(s: Complex<f64>, f0: f64, zp: f64, zz: f64) -> Complex<f64> {
    let w = 2.0 * PI * f0;
    (s * s + s * (2.0 * zz * w) + w * w) / (s * s + s * (2.0 * zp * w) + w * w)
}

#[test]
fn the_frequency_response_is_the_nominal_part_times_the_resonances() {
    // The drive runs the product as parallel blocks (partial fractions); an independent
    // evaluation of the product from 100 Hz to 19 kHz, across the resonances, agrees to
    // 1e-9 relative (the expansion is exact; its residues carry rounding of the roots).
    let d = default_drive();
    for i in 0..=200 {
        let f = 100.0 * 190.0_f64.powf(f64::from(i) / 200.0);
        let s = Complex::new(0.0, 2.0 * PI * f);
        let vcm = Complex::new(1.7e8, 0.0) / (s * s) * resonance(s, 4200.0, 0.004, 0.05);
        let pzt = Complex::new(4.3e8, 0.0) / (s * s + s * 3.1e4 + 1.0e9)
            * resonance(s, 6800.0, 0.004, 0.05)
            * resonance(s, 8800.0, 0.004, 0.05);
        let (gv, gp) = (
            d.frequency_response(f, Actuator::Vcm),
            d.frequency_response(f, Actuator::Pzt),
        );
        assert!(
            (gv - vcm).norm() < 1e-9 * vcm.norm(),
            "VCM {f} Hz: {gv} vs {vcm}"
        );
        assert!(
            (gp - pzt).norm() < 1e-9 * pzt.norm(),
            "PZT {f} Hz: {gp} vs {pzt}"
        );
    }
}

#[test]
fn behind_its_notches_the_default_drive_is_the_papers_identified_model() {
    // The paper's Fig. 2: the identified model (eq. 2–7) matches the compensated drive.
    // The default notches cancel the series resonances exactly, so from 100 Hz to 19 kHz
    // the compensated response is b1/s² and b2/(s² − a2 s − a1) to 1e-9 relative.
    let d = default_drive();
    for i in 0..=200 {
        let f = 100.0 * 190.0_f64.powf(f64::from(i) / 200.0);
        let s = Complex::new(0.0, 2.0 * PI * f);
        let vcm = Complex::new(1.7e8, 0.0) / (s * s);
        let pzt = Complex::new(4.3e8, 0.0) / (s * s + s * 3.1e4 + 1.0e9);
        let (gv, gp) = (
            d.compensated_response(f, Actuator::Vcm),
            d.compensated_response(f, Actuator::Pzt),
        );
        assert!(
            (gv - vcm).norm() < 1e-9 * vcm.norm(),
            "VCM {f} Hz: {gv} vs {vcm}"
        );
        assert!(
            (gp - pzt).norm() < 1e-9 * pzt.norm(),
            "PZT {f} Hz: {gp} vs {pzt}"
        );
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
fn behind_its_notch_each_resonance_peak_drops_by_at_least_20_db() {
    // At a resonance's own frequency the drive stands ζz/ζp over its nominal part and the
    // notch multiplies it by ζ1/ζ2 = ζp/ζz: the peak falls by exactly 21.9 dB (the other
    // notches of the PZT move the two sides alike). 20 dB is the bound.
    let d = default_drive();
    let cfg = DriveConfig::default();
    for (path, res) in [
        (Actuator::Vcm, &cfg.vcm.resonances),
        (Actuator::Pzt, &cfg.pzt.resonances),
    ] {
        for r in res {
            let open = d.frequency_response(r.freq_hz, path).norm();
            let comp = d.compensated_response(r.freq_hz, path).norm();
            let drop_db = 20.0 * (open / comp).log10();
            assert!(drop_db >= 20.0, "{path:?} {} Hz: {drop_db} dB", r.freq_hz);
        }
    }
}

#[test]
fn the_phase_starts_physically_and_is_unwrapped() {
    // At 100 Hz: VCM = double integrator, −180°, PZT = its nominal low-pass,
    // −atan(3.1e4·ω/(1e9 − ω²)) = −1.12°, each plus the small lead of its resonances
    // (about 2(ζz − ζp)·f/f0 rad: 0.13° VCM, 0.14° PZT), evaluated in closed form: 0.01°.
    let table = bode(&default_drive(), 400, false);
    let w = 2.0 * PI * 100.0;
    let s = Complex::new(0.0, w);
    let lead = |fs: &[f64]| -> f64 {
        fs.iter()
            .map(|&f0| resonance(s, f0, 0.004, 0.05).arg().to_degrees())
            .sum()
    };
    let vcm_want = -180.0 + lead(&[4200.0]);
    let pzt_want = -(3.1e4 * w).atan2(1e9 - w * w).to_degrees() + lead(&[6800.0, 8800.0]);
    assert!(
        (table[0].vcm_phase_deg - vcm_want).abs() < 0.01,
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
    // Past its resonance the VCM is back on the rigid-body line, −180° (the resonance's
    // zeros are in the left half-plane); 2° covers its residual lag at 20 kHz,
    // 2(ζz − ζp)·f0/f rad = 1.2°.
    assert!(
        (table[399].vcm_phase_deg + 180.0).abs() < 2.0,
        "{}",
        table[399].vcm_phase_deg
    );
}
