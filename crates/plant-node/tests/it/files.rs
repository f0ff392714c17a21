//! The shipped drive files.

use std::path::Path;

use plant_node::{Actuator, Drive, DriveConfig};

fn drives(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("drives")
        .join(name)
}

#[test]
fn the_shipped_paper_toml_is_the_default_drive() {
    let cfg = DriveConfig::load(&drives("paper.toml")).unwrap();
    assert_eq!(cfg, DriveConfig::default());
}

#[test]
fn the_default_drive_round_trips_through_toml() {
    let text = toml::to_string(&DriveConfig::default()).unwrap();
    assert_eq!(
        DriveConfig::from_toml_str(&text).unwrap(),
        DriveConfig::default()
    );
}

#[test]
fn the_modal_drive_loads_and_steps() {
    let cfg = DriveConfig::load(&drives("modal.toml")).unwrap();
    assert!(cfg.vcm.nominal.is_none() && cfg.pzt.nominal.is_none());
    assert!(cfg
        .vcm
        .modes
        .iter()
        .any(|m| m.freq_hz == 0.0 && m.damping == 0.0));
    assert!(cfg.vcm.modes.iter().any(|m| m.freq_hz > 20_000.0));
    let mut d = Drive::new(&cfg, 4).unwrap();
    for _ in 0..4000 {
        d.step(0.0, 1.0);
    }
    let s = d.sample();
    assert!(s.y_um.is_finite() && s.y_meas_um.is_finite());
    // PZT DC: the nominal-as-mode gives 0.43 µm/V, the 6.8/8.8 kHz modes cancel, the
    // 30 kHz mode adds 5e7/(2π·30e3)² = 0.0014 µm/V: 0.4314 within 0.1 %.
    assert!((s.yp_um - 0.4314).abs() < 0.0005, "{}", s.yp_um);
}

#[test]
fn the_modal_drive_matches_the_paper_drive_at_low_frequency() {
    // The 0 Hz rigid body equals the nominal b1/s²; the extra 30 kHz mode adds its static
    // 1.4e-3 µm/V to 430 µm/V at 100 Hz (3e-6 relative), the modal drive's 4.2 kHz mode
    // 1e-4 and the paper drive's series resonance a lead of 2(ζz − ζp)·f/f0 = 2.2e-3:
    // 5e-3 relative. For the PZT the nominal-as-mode is the same rational function, the
    // 30 kHz mode adds 0.3 % and the two series resonances a lead of 2.4e-3: 6e-3.
    let modal = Drive::new(&DriveConfig::load(&drives("modal.toml")).unwrap(), 0).unwrap();
    let paper = Drive::new(&DriveConfig::default(), 0).unwrap();
    let (a, b) = (
        modal.frequency_response(100.0, Actuator::Vcm),
        paper.frequency_response(100.0, Actuator::Vcm),
    );
    assert!((a - b).norm() / b.norm() < 5e-3);
    let (a, b) = (
        modal.frequency_response(100.0, Actuator::Pzt),
        paper.frequency_response(100.0, Actuator::Pzt),
    );
    assert!((a - b).norm() / b.norm() < 6e-3);
}
