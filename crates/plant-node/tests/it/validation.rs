//! Every rejection path names the field (dotted TOML path), the value and the range.

use plant_node::{Drive, DriveConfig, DriveModelError, ModeConfig, ResonanceConfig};

use crate::TempDir;

/// Validates through both entry points (Drive::new and DriveConfig::validate) and
/// returns the error text.
fn reject(cfg: &DriveConfig) -> String {
    let a = Drive::new(cfg, 0)
        .expect_err("must be rejected")
        .to_string();
    let b = cfg.validate().expect_err("must be rejected").to_string();
    assert_eq!(a, b);
    a
}

fn assert_names(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "`{msg}` should contain `{p}`");
    }
}

/// A well-formed parallel mode.
fn mode(freq_hz: f64, damping: f64, gain: f64) -> ModeConfig {
    ModeConfig {
        freq_hz,
        damping,
        gain,
    }
}

fn paper_toml() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/drives/paper.toml")).unwrap()
}

#[test]
fn a_non_finite_number_is_rejected_with_its_field() {
    let mut cfg = DriveConfig::default();
    cfg.vcm.nominal.as_mut().unwrap().b1 = f64::NAN;
    assert_names(&reject(&cfg), &["vcm.nominal.b1", "NaN", "finite"]);
    let mut cfg = DriveConfig::default();
    cfg.pzt.modes = vec![mode(12e3, 0.01, f64::INFINITY)];
    assert_names(&reject(&cfg), &["pzt.modes[0].gain", "inf", "finite"]);
    let mut cfg = DriveConfig::default();
    cfg.pzt.resonances[1].zero_damping = f64::NAN;
    assert_names(
        &reject(&cfg),
        &["pzt.resonances[1].zero_damping", "NaN", ">= 0"],
    );
    // The same through TOML (which has nan and inf literals).
    let text = paper_toml().replace("a2 = -3.1e4", "a2 = nan");
    let e = DriveConfig::from_toml_str(&text).unwrap_err().to_string();
    assert_names(&e, &["pzt.nominal.a2", "NaN"]);
}

#[test]
fn a_negative_damping_is_rejected_with_its_field() {
    let mut cfg = DriveConfig::default();
    cfg.pzt.modes = vec![mode(12e3, 0.01, 1e7), mode(14e3, -0.01, 1e7)];
    assert_names(&reject(&cfg), &["pzt.modes[1].damping", "-0.01", ">= 0"]);
    let mut cfg = DriveConfig::default();
    cfg.vcm.resonances[0].zero_damping = -0.05;
    assert_names(
        &reject(&cfg),
        &["vcm.resonances[0].zero_damping", "-0.05", ">= 0"],
    );
}

#[test]
fn a_resonance_pole_damping_outside_zero_to_one_is_rejected_with_its_field() {
    // The series resonance is a lightly damped complex pole pair: 0 <= ζp < 1.
    for zeta in [-0.01, 1.0, 2.0, f64::NAN] {
        let mut cfg = DriveConfig::default();
        cfg.pzt.resonances[0].damping = zeta;
        assert_names(
            &reject(&cfg),
            &["pzt.resonances[0].damping", "0 <= damping < 1"],
        );
    }
}

#[test]
fn a_resonance_sharing_a_pole_with_another_part_is_rejected_with_its_actuator() {
    // The partial-fraction expansion needs distinct poles: a mode exactly on the 6.8 kHz
    // resonance's poles (or a second copy of the resonance) has none to give.
    let mut cfg = DriveConfig::default();
    cfg.pzt.modes = vec![mode(6800.0, 0.004, 1e7)];
    assert_names(&reject(&cfg), &["pzt", "resonances[0]", "share a pole"]);
    let mut cfg = DriveConfig::default();
    cfg.vcm.resonances.push(ResonanceConfig {
        freq_hz: 4200.0,
        damping: 0.004,
        zero_damping: 0.02,
    });
    assert_names(&reject(&cfg), &["vcm", "resonances[1]", "share a pole"]);
}

#[test]
fn a_negative_frequency_is_rejected_with_its_field() {
    let mut cfg = DriveConfig::default();
    cfg.vcm.modes = vec![mode(-4200.0, 0.004, -3.4e7)];
    assert_names(&reject(&cfg), &["vcm.modes[0].freq_hz", "-4200", ">= 0"]);
    for f in [0.0, -4200.0] {
        let mut cfg = DriveConfig::default();
        cfg.vcm.resonances[0].freq_hz = f;
        assert_names(&reject(&cfg), &["vcm.resonances[0].freq_hz", "> 0"]);
    }
}

#[test]
fn a_zero_or_negative_amplifier_limit_is_rejected_with_its_field() {
    let mut cfg = DriveConfig::default();
    cfg.vcm.amplifier_limit_v = 0.0;
    assert_names(&reject(&cfg), &["vcm.amplifier_limit_v", "= 0", "> 0"]);
    let mut cfg = DriveConfig::default();
    cfg.pzt.amplifier_limit_v = -1.5;
    assert_names(&reject(&cfg), &["pzt.amplifier_limit_v", "-1.5", "> 0"]);
}

#[test]
fn a_zero_notch_damping_is_rejected_with_its_field() {
    let mut cfg = DriveConfig::default();
    cfg.pzt.notch_damping = 0.0;
    assert_names(&reject(&cfg), &["pzt.notch_damping", "> 0"]);
}

#[test]
fn td_outside_zero_to_ts_is_rejected_with_its_field() {
    for td in [25e-6, 30e-6, -1e-6, f64::NAN] {
        let mut cfg = DriveConfig::default();
        cfg.timing.td_s = td;
        assert_names(&reject(&cfg), &["timing.td_s", "0 <= td_s < ts_s"]);
    }
}

#[test]
fn a_non_positive_ts_is_rejected_with_its_field() {
    for ts in [0.0, -25e-6] {
        let mut cfg = DriveConfig::default();
        cfg.timing.ts_s = ts;
        assert_names(&reject(&cfg), &["timing.ts_s", "> 0"]);
    }
}

#[test]
fn an_actuator_without_dynamics_is_rejected_with_its_name() {
    let mut cfg = DriveConfig::default();
    cfg.vcm.nominal = None;
    cfg.vcm.modes.clear();
    // Resonances alone multiply nothing.
    assert!(!cfg.vcm.resonances.is_empty());
    assert_names(&reject(&cfg), &["vcm", "no dynamics"]);
}

#[test]
fn an_actuator_whose_gains_are_all_zero_is_rejected_with_its_name() {
    let mut cfg = DriveConfig::default();
    cfg.pzt.nominal.as_mut().unwrap().b2 = 0.0;
    cfg.pzt.modes = vec![mode(12e3, 0.01, 0.0)];
    assert_names(&reject(&cfg), &["pzt", "every gain is zero"]);
    // One zero-gain mode among others is fine.
    let mut cfg = DriveConfig::default();
    cfg.vcm.modes.push(ModeConfig {
        freq_hz: 9000.0,
        damping: 0.01,
        gain: 0.0,
    });
    assert!(cfg.validate().is_ok());
}

#[test]
fn a_negative_standard_deviation_is_rejected_with_its_field() {
    let mut cfg = DriveConfig::default();
    cfg.sensor.noise_std_nm = -3.0;
    assert_names(&reject(&cfg), &["sensor.noise_std_nm", "-3", ">= 0"]);
    let mut cfg = DriveConfig::default();
    cfg.disturbance.nrro.std_nm = -1.0;
    assert_names(&reject(&cfg), &["disturbance.nrro.std_nm", ">= 0"]);
    let mut cfg = DriveConfig::default();
    cfg.disturbance.vcm_force.std_v = -0.1;
    assert_names(&reject(&cfg), &["disturbance.vcm_force.std_v", ">= 0"]);
}

#[test]
fn a_negative_adc_step_is_rejected_with_its_field() {
    let mut cfg = DriveConfig::default();
    cfg.sensor.adc_step_nm = -1.0;
    assert_names(&reject(&cfg), &["sensor.adc_step_nm", ">= 0"]);
}

#[test]
fn bad_nrro_sections_are_rejected_with_their_field() {
    let mut cfg = DriveConfig::default();
    cfg.disturbance.nrro.sections[0].damping = 0.0;
    assert_names(
        &reject(&cfg),
        &["disturbance.nrro.sections[0].damping", "> 0"],
    );
    let mut cfg = DriveConfig::default();
    cfg.disturbance.nrro.sections.clear();
    assert_names(
        &reject(&cfg),
        &["disturbance.nrro.sections", "no shaping section"],
    );
    let mut cfg = DriveConfig::default();
    for section in &mut cfg.disturbance.nrro.sections {
        section.weight = 0.0;
    }
    assert_names(
        &reject(&cfg),
        &["disturbance.nrro.sections", "zero output variance"],
    );
}

#[test]
fn a_bad_rpm_is_rejected_with_its_field() {
    for rpm in [0.0, -7200.0, f64::NAN, 1e6] {
        let mut cfg = DriveConfig::default();
        cfg.disturbance.rro.rpm = rpm;
        assert_names(&reject(&cfg), &["disturbance.rro.rpm", "0 < rpm <= 60000"]);
    }
}

#[test]
fn a_bad_rro_harmonic_is_rejected_with_its_field() {
    let mut cfg = DriveConfig::default();
    cfg.disturbance.rro.harmonics[2].harmonic = 0;
    assert_names(
        &reject(&cfg),
        &["disturbance.rro.harmonics[2].harmonic", ">= 1"],
    );
    let mut cfg = DriveConfig::default();
    cfg.disturbance.rro.harmonics[3].amplitude_nm = -5.0;
    assert_names(
        &reject(&cfg),
        &["disturbance.rro.harmonics[3].amplitude_nm", ">= 0"],
    );
}

#[test]
fn dac_bits_outside_1_to_24_are_rejected_with_their_field() {
    for bits in [0, 25] {
        let mut cfg = DriveConfig::default();
        cfg.dac.bits = bits;
        assert_names(&reject(&cfg), &["dac.bits", &bits.to_string(), "1..=24"]);
    }
}

fn table_config(dir: &TempDir, csv: &str) -> DriveConfig {
    std::fs::write(dir.path("rro.csv"), csv).unwrap();
    let mut cfg = DriveConfig::default();
    cfg.disturbance.rro.harmonics.clear();
    cfg.disturbance.rro.table_csv = Some(dir.path("rro.csv"));
    cfg
}

#[test]
fn an_rro_table_with_fewer_than_two_values_is_rejected() {
    let dir = TempDir::new("rro-short");
    let msg = reject(&table_config(&dir, "rro_nm\n12.5\n"));
    assert_names(
        &msg,
        &[
            "disturbance.rro.table_csv",
            "rro.csv",
            "line 2",
            "at least 2",
        ],
    );
    assert!(table_config(&dir, "1\n2\n").validate().is_ok());
}

#[test]
fn an_rro_table_with_a_non_numeric_cell_is_rejected_with_its_line_number() {
    let dir = TempDir::new("rro-nan");
    let msg = reject(&table_config(
        &dir,
        "rro_nm\n1.0\n2.0\n# comment\nabc\n3.0\n",
    ));
    assert_names(
        &msg,
        &[
            "disturbance.rro.table_csv",
            "line 5",
            "`abc` is not a number",
        ],
    );
    let msg = reject(&table_config(&dir, "1.0\n2.0,3.0\n"));
    assert_names(&msg, &["line 2", "one value"]);
}

#[test]
fn an_rro_table_and_harmonics_together_are_rejected() {
    let dir = TempDir::new("rro-both");
    let mut cfg = table_config(&dir, "1\n2\n");
    cfg.disturbance.rro.harmonics = DriveConfig::default().disturbance.rro.harmonics;
    assert_names(&reject(&cfg), &["disturbance.rro", "not both"]);
}

#[test]
fn a_missing_rro_table_file_is_an_io_error_naming_the_file() {
    let mut cfg = DriveConfig::default();
    cfg.disturbance.rro.harmonics.clear();
    cfg.disturbance.rro.table_csv = Some("/nonexistent/plant-node/rro.csv".into());
    let e = Drive::new(&cfg, 0).unwrap_err();
    assert!(matches!(e, DriveModelError::Io { .. }));
    assert_names(&e.to_string(), &["/nonexistent/plant-node/rro.csv"]);
}

#[test]
fn an_unknown_field_is_rejected_with_its_name() {
    let text = paper_toml().replace("b1 = 1.7e8", "b1 = 1.7e8\nb3 = 1.0");
    let e = DriveConfig::from_toml_str(&text).unwrap_err();
    assert!(matches!(e, DriveModelError::Parse { .. }));
    assert_names(&e.to_string(), &["unknown field", "b3"]);
}

#[test]
fn a_missing_field_is_rejected_with_its_name() {
    let text = paper_toml().replace("td_s = 10e-6", "");
    let e = DriveConfig::from_toml_str(&text).unwrap_err().to_string();
    assert_names(&e, &["missing field", "td_s"]);
}

#[test]
fn a_negative_dac_bits_in_toml_is_a_parse_error_naming_the_key() {
    let text = paper_toml().replace("bits = 16", "bits = -3");
    let e = DriveConfig::from_toml_str(&text).unwrap_err().to_string();
    assert_names(&e, &["bits"]);
}

#[test]
fn load_names_the_file_it_could_not_read() {
    let e = DriveConfig::load(std::path::Path::new("/nonexistent/drive.toml")).unwrap_err();
    assert_names(&e.to_string(), &["/nonexistent/drive.toml"]);
}

#[test]
fn the_protection_table_is_checked_key_by_key() {
    let text = paper_toml().replace("safe_output = \"coast\"", "safe_output = \"brake\"");
    let e = DriveConfig::from_toml_str(&text).unwrap_err().to_string();
    assert_names(&e, &["safe_output", "brake", "coast"]);
    let text = paper_toml().replace("retract_v = 0.05", "retract_v = 0.05\nretract_a = 1.0");
    let e = DriveConfig::from_toml_str(&text).unwrap_err().to_string();
    assert_names(&e, &["unknown field", "retract_a"]);
    let text = paper_toml().replace("stroke_outer_um = 30000.0", "stroke_outer_um = -5.0");
    let e = DriveConfig::from_toml_str(&text).unwrap_err().to_string();
    assert_names(&e, &["protection.stroke_outer_um", "-5", "> 0"]);
    let mut cfg = DriveConfig::default();
    cfg.protection.trip_after_misses = 0;
    assert_names(
        &reject(&cfg),
        &["protection.trip_after_misses", "1..=40000"],
    );
    // A drive file without the table gets the defaults.
    let start = paper_toml()
        .find("\n# The drive's own protections")
        .unwrap();
    let cfg = DriveConfig::from_toml_str(&paper_toml()[..start]).unwrap();
    assert_eq!(cfg, DriveConfig::default());
}

#[test]
fn a_resonance_too_low_to_have_two_poles_is_rejected_not_a_panic() {
    // Found by launch's property tests: at 2.2e-308 Hz the pole pair rounds to a double
    // root, which the series expansion indexed as a block and panicked on.
    for f in [f64::MIN_POSITIVE, 1e-300, 1e-14] {
        let mut cfg = DriveConfig::default();
        cfg.pzt.resonances[0].freq_hz = f;
        let msg = reject(&cfg);
        assert_names(&msg, &["pzt.resonances[0].freq_hz", "distinct"]);
    }
    let mut cfg = DriveConfig::default();
    cfg.pzt.resonances[0].freq_hz = 1e-3;
    assert!(
        Drive::new(&cfg, 0).is_ok(),
        "a low but distinct pole pair is a model"
    );
}

#[test]
fn a_sample_period_beyond_u32_nanoseconds_is_rejected_with_its_field() {
    // Found by launch's property tests: Ts = 1e300 s was refused by the NRRO filter's
    // variance ("disturbance.nrro.sections"), not as the period; Ts = 2.5e-14 s ran as
    // 0 ns and the run's analysis refused "--ts-s 0".
    for ts in [1e300, f64::MAX, 4.3, 2.5e-14, 0.9e-9] {
        let mut cfg = DriveConfig::default();
        cfg.timing.ts_s = ts;
        assert_names(&reject(&cfg), &["timing.ts_s", "u32 nanoseconds"]);
    }
}
