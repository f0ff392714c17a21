//! Integration tests of the drive model and the `plant-node` binary, one module per concern.

mod bode;
mod cli;
mod disturbances;
mod dynamics;
mod family;
mod files;
mod validation;

use plant_node::{Drive, DriveConfig};

/// The paper's drive without disturbances and without ADC quantization, so `y_um`,
/// `y_meas_um` and the closed forms can be compared to rounding.
pub fn quiet_config() -> DriveConfig {
    let mut cfg = DriveConfig::default().without_disturbances();
    cfg.sensor.adc_step_nm = 0.0;
    cfg
}

/// A drive from `cfg` (seed 0), panicking on an invalid config.
pub fn drive(cfg: &DriveConfig) -> Drive {
    Drive::new(cfg, 0).expect("valid test drive")
}

/// A unique, empty temporary directory, removed when dropped.
pub struct TempDir(pub std::path::PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> Self {
        use std::sync::atomic::{AtomicU32, Ordering};
        static COUNTER: AtomicU32 = AtomicU32::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let dir = std::env::temp_dir().join(format!(
            "plant-node-test-{tag}-{}-{n}-{nanos}",
            std::process::id()
        ));
        std::fs::create_dir_all(&dir).expect("create temp dir");
        TempDir(dir)
    }

    pub fn path(&self, name: &str) -> std::path::PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
