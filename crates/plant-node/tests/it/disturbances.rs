//! The seeded disturbances: repeatability, variances, RRO against direct evaluation.

use std::f64::consts::PI;

use plant_node::{Drive, DriveConfig, Sample};

use crate::{quiet_config, TempDir};

fn run(cfg: &DriveConfig, seed: u64, n: usize) -> Vec<Sample> {
    let mut d = Drive::new(cfg, seed).unwrap();
    (0..n)
        .map(|k| {
            let s = d.sample();
            d.step(1e-3 * (k % 7) as f64, -2e-3 * (k % 5) as f64);
            s
        })
        .collect()
}

fn bits(s: &Sample) -> [u64; 7] {
    [
        s.k,
        s.t_s.to_bits(),
        s.y_um.to_bits(),
        s.yv_um.to_bits(),
        s.yp_um.to_bits(),
        s.d_um.to_bits(),
        s.y_meas_um.to_bits(),
    ]
}

fn variance(x: impl Iterator<Item = f64> + Clone) -> f64 {
    let n = x.clone().count() as f64;
    let mean = x.clone().sum::<f64>() / n;
    x.map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)
}

#[test]
fn the_same_seed_gives_bit_identical_samples() {
    let mut cfg = DriveConfig::default();
    cfg.disturbance.vcm_force.enabled = true;
    cfg.disturbance.vcm_force.std_v = 0.01;
    let a = run(&cfg, 42, 5000);
    let b = run(&cfg, 42, 5000);
    assert!(a.iter().zip(&b).all(|(x, y)| bits(x) == bits(y)));
}

#[test]
fn sample_is_pure_between_steps() {
    let d = Drive::new(&DriveConfig::default(), 9).unwrap();
    assert_eq!(bits(&d.sample()), bits(&d.sample()));
}

#[test]
fn a_different_seed_gives_different_noise_and_nrro() {
    let a = run(&DriveConfig::default(), 1, 1000);
    let b = run(&DriveConfig::default(), 2, 1000);
    // Every one of 1000 continuous-valued draws differs (equality has probability 0).
    assert!(a.iter().zip(&b).all(|(x, y)| x.d_um != y.d_um));
    assert!(a.iter().zip(&b).any(|(x, y)| x.y_meas_um != y.y_meas_um));
}

#[test]
fn the_nrro_has_its_configured_variance_over_a_long_run() {
    // 400k samples of a 1.5 kHz Butterworth-shaped noise: its autocorrelation decays with
    // 1/(ζω) = 0.15 ms = 6 samples, so the integrated correlation time is under ~10
    // samples, N_eff > 40k and the relative std of the variance estimate is
    // √(2/N_eff) < 0.7 %. ±5 % is beyond 7σ (tighter than the ±10 % asked, still safe).
    // The NRRO starts stationary, so no transient is discarded.
    let mut cfg = quiet_config();
    cfg.disturbance.nrro.enabled = true;
    let std_um = cfg.disturbance.nrro.std_nm * 1e-3;
    let mut d = Drive::new(&cfg, 11).unwrap();
    let mut x = Vec::with_capacity(400_000);
    for _ in 0..400_000 {
        x.push(d.sample().d_um);
        d.step(0.0, 0.0);
    }
    let var = variance(x.iter().copied());
    let want = std_um * std_um;
    assert!(
        (var / want - 1.0).abs() < 0.05,
        "NRRO variance {var} vs {want}"
    );
}

#[test]
fn the_measurement_noise_has_its_configured_variance_over_a_long_run() {
    // White: 400k independent draws, relative std of the variance estimate √(2/N) = 0.22 %;
    // ±2 % is 9σ.
    let mut cfg = quiet_config();
    cfg.sensor.noise_std_nm = 3.0;
    let std_um = 3e-3;
    let mut d = Drive::new(&cfg, 12).unwrap();
    let mut n = Vec::with_capacity(400_000);
    for _ in 0..400_000 {
        let s = d.sample();
        n.push(s.y_meas_um - (s.y_um - s.d_um));
        d.step(0.0, 0.0);
    }
    let var = variance(n.iter().copied());
    assert!(
        (var / (std_um * std_um) - 1.0).abs() < 0.02,
        "noise variance {var}"
    );
}

#[test]
fn switching_the_nrro_off_does_not_change_the_measurement_noise_draws() {
    // Each generator has its own ChaCha8 stream. Noise recovered as y_meas − (y − d) is
    // the draw up to one rounding of d (|d| < 1 µm → 1e-15), so 1e-12 µm.
    let mut with = quiet_config();
    with.sensor.noise_std_nm = 3.0;
    with.disturbance.nrro.enabled = true;
    let mut without = with.clone();
    without.disturbance.nrro.enabled = false;
    let a = run(&with, 5, 2000);
    let b = run(&without, 5, 2000);
    for (x, y) in a.iter().zip(&b) {
        let nx = x.y_meas_um - (x.y_um - x.d_um);
        let ny = y.y_meas_um - (y.y_um - y.d_um);
        assert!((nx - ny).abs() < 1e-12);
    }
}

#[test]
fn the_adc_rounds_the_measurement_to_whole_steps() {
    let a = run(&DriveConfig::default(), 3, 2000);
    for s in &a {
        let steps = s.y_meas_um / 1e-3;
        // A multiple of 1 nm up to the rounding of the final multiply (1e-9 steps).
        assert!((steps - steps.round()).abs() < 1e-9, "{}", s.y_meas_um);
        assert!((s.y_meas_um - (s.y_um - s.d_um)).abs() <= 0.5e-3 + 6.0 * 3e-3);
    }
}

#[test]
fn rro_harmonics_equal_their_direct_evaluation_at_every_sample() {
    // The phasors are rotated each sample and re-evaluated exactly every 1024 samples;
    // 5000 samples span several re-evaluations. The direct sum of sines has an argument of
    // up to 2π·960 Hz·0.125 s ≈ 750 rad, whose rounding is ~1e-13 rad; 1e-12 µm bounds
    // both sides against amplitudes of 0.04 µm.
    let mut cfg = quiet_config();
    cfg.disturbance.rro.enabled = true;
    let harmonics = cfg.disturbance.rro.harmonics.clone();
    let f_rev = cfg.disturbance.rro.rpm / 60.0;
    let mut d = Drive::new(&cfg, 0).unwrap();
    for k in 0..5000u64 {
        let t = k as f64 * d.ts_s();
        let want: f64 = harmonics
            .iter()
            .map(|h| {
                h.amplitude_nm
                    * 1e-3
                    * (2.0 * PI * h.harmonic as f64 * f_rev * t + h.phase_deg.to_radians()).sin()
            })
            .sum();
        assert!((d.sample().d_um - want).abs() < 1e-12, "k={k}");
        d.step(0.0, 0.0);
    }
}

#[test]
fn an_rro_table_is_interpolated_periodically_from_the_rotation_angle() {
    // 360 sectors of 50 nm · sin(2π i/360), path relative to the TOML file. Linear
    // interpolation of a sine departs from it by at most A(2π/N)²/8 = 1.9e-3 nm, so the
    // runout must equal 50 nm · sin(2π f_rev t) within 2e-6 µm, over 2.5 revolutions.
    let dir = TempDir::new("rro-table");
    let mut csv = String::from("rro_nm\n# one value per servo sector\n");
    for i in 0..360 {
        csv.push_str(&format!("{}\n", 50.0 * (2.0 * PI * i as f64 / 360.0).sin()));
    }
    std::fs::write(dir.path("rro.csv"), csv).unwrap();
    let base =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/drives/paper.toml")).unwrap();
    // Replace the harmonics by the table and switch NRRO and noise off.
    let mut cfg: DriveConfig = DriveConfig::from_toml_str(&base).unwrap();
    cfg.disturbance.rro.harmonics.clear();
    cfg.disturbance.rro.table_csv = Some("rro.csv".into());
    cfg.disturbance.nrro.enabled = false;
    cfg.sensor.noise_std_nm = 0.0;
    std::fs::write(dir.path("drive.toml"), toml::to_string(&cfg).unwrap()).unwrap();
    let loaded = DriveConfig::load(&dir.path("drive.toml")).unwrap();
    assert_eq!(loaded.disturbance.rro.table_csv, Some(dir.path("rro.csv")));
    let mut d = Drive::new(&loaded, 0).unwrap();
    let f_rev = 120.0;
    for k in 0..(2.5 / (f_rev * d.ts_s())) as u64 {
        let t = k as f64 * d.ts_s();
        let want = 50e-3 * (2.0 * PI * f_rev * t).sin();
        assert!((d.sample().d_um - want).abs() < 2e-6, "k={k}");
        d.step(0.0, 0.0);
    }
}
