//! A drive kept quiet until sample N: no runout, force or sensor noise before N, and from
//! N on exactly the disturbances of a drive that had them from the start.

use plant_node::{Drive, DriveConfig};

#[test]
fn before_the_start_sample_the_drive_is_quiet_and_after_it_is_the_full_drive() {
    let cfg = DriveConfig::default();
    let n = 400u64;
    let mut quiet = Drive::new(&cfg, 9).unwrap();
    quiet.set_disturbances_from(n);
    let mut full = Drive::new(&cfg, 9).unwrap();
    let mut quiet_only = Drive::new(&cfg.clone().without_disturbances(), 9).unwrap();
    for k in 0..2 * n {
        let (q, f, z) = (quiet.sample(), full.sample(), quiet_only.sample());
        if k < n {
            assert_eq!(q.d_um, 0.0, "runout at sample {k}");
            // No noise: the measurement is the quantized true position.
            assert_eq!(q.y_meas_um, z.y_meas_um, "sample {k}");
            assert_eq!(q.y_um, z.y_um, "sample {k}");
        } else {
            assert_eq!(q.d_um.to_bits(), f.d_um.to_bits(), "sample {k}");
            assert_ne!(q.d_um, 0.0);
        }
        // An open-loop command history, the same for all three drives.
        let u = 0.05 * ((k as f64) * 0.01).sin();
        quiet.step(u, -u);
        full.step(u, -u);
        quiet_only.step(u, -u);
    }
    assert_eq!(quiet.disturbances_from(), n);
}

#[test]
fn a_quiet_start_at_zero_changes_nothing() {
    let cfg = DriveConfig::default();
    let mut a = Drive::new(&cfg, 3).unwrap();
    a.set_disturbances_from(0);
    let mut b = Drive::new(&cfg, 3).unwrap();
    for k in 0..1000 {
        assert_eq!(a.sample(), b.sample(), "sample {k}");
        a.step(0.01, 0.02);
        b.step(0.01, 0.02);
    }
}
