//! Integration tests of the drive model and the `plant-node` binary: one test binary, a
//! module per concern (one link instead of one per file). The node's modules (feature
//! `node`) run the real process or its loop against loop-ipc's fake servo and hold the
//! one serial lock (test-support's) for their whole length; `node_no_alloc` installs the
//! binary's counting allocator, which counts only the threads it marks.

mod bode;
mod cli;
#[cfg(feature = "node")]
mod common;
mod disturbances;
mod dynamics;
mod family;
mod files;
#[cfg(feature = "node")]
mod node;
#[cfg(feature = "node")]
mod node_no_alloc;
mod quiet_start;
#[cfg(feature = "node")]
mod safety;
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

/// A unique, empty temporary directory, removed when dropped (test-support's).
pub use test_support::Scratch as TempDir;
