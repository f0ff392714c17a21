//! `plant-node`: the emulated dual-stage hard-disk drive of Zheng, Fu, Wang and Du (IEEE
//! TCST 2008), as a library (this crate) and the `plant-node` binary.
//!
//! The drive has two actuators, a voice-coil motor (VCM) and a piezo-electric
//! micro-actuator (PZT), whose head-position contributions add: y = yV + yP
//! (`docs/paper-notes.md`, eq. 2–7). Each actuator is an optional nominal part (the paper's b1/s² and
//! b2/(s² − a2 s − a1)) plus any number of modes κ/(s² + 2ζω s + ω²) (eq. 1; the rigid
//! body may be a 0 Hz mode, modes may lie above the Nyquist frequency), times any number
//! of series resonances (s² + 2ζz ω s + ω²)/(s² + 2ζp ω s + ω²) (the default drive's form:
//! its notches leave exactly the paper's identified model), run as a sum of parallel
//! 2-state blocks (the product by partial fractions) discretized exactly (zero-order hold through the matrix
//! exponential). Each sample is split by the computation delay Td: the previous command
//! acts on [t_k, t_k + Td), the new one on [t_k + Td, t_{k+1}). Commands are clipped at the
//! amplifiers (±3.5 V VCM, ±1.5 V PZT) and optionally DAC-quantized; the sensor reports
//! y − d + noise through an ADC, d being the track runout (RRO + NRRO). Every random number
//! comes from ChaCha8 seeded with a `u64`, so runs repeat bit for bit.
//!
//! The drive is configured by a [`DriveConfig`] (TOML, `drives/paper.toml` is the default
//! written out), validated into a [`Drive`], and run by alternating [`Drive::sample`] and
//! [`Drive::step`]:
//!
//! ```
//! use plant_node::{Actuator, Drive, DriveConfig};
//!
//! let cfg = DriveConfig::default().without_disturbances();
//! let mut drive = Drive::new(&cfg, 7).unwrap();
//! // Hold the PZT at 1 V for 20 ms: it settles at its DC gain, 0.43 µm/V.
//! for _ in 0..800 {
//!     let _measured = drive.sample().y_meas_um;
//!     drive.step(0.0, 1.0);
//! }
//! assert!((drive.sample().yp_um - 0.43).abs() < 0.005);
//! // The continuous model's frequency response, µm/V.
//! let g = drive.frequency_response(100.0, Actuator::Vcm);
//! assert!((g.norm() - 1.7e8 / (2.0 * std::f64::consts::PI * 100.0_f64).powi(2)).abs() < 0.1);
//! ```
//!
//! [`task::PlantTask`] wraps the drive as the pure task every runner calls: a tick begins
//! with a `wire::PositionSample` and ends with a `wire::PlantTruth` (the messages as
//! plain structs: `wire` without its `ipc` feature, so the bare library still has no
//! iceoryx2).
//!
//! [`family`] describes variations around a drive (resonance shifts, damping, gain
//! spread, Td) and expands them into drive cases, for sweeps and robustness checks.
//!
//! With the default `node` feature the crate also holds the node: [`node::run`] runs the
//! drive as the clock master of a 40 kHz servo loop over iceoryx2 (realtime or lockstep),
//! and [`cli::main`] is the whole `plant-node` command line (`run`, `replay`, `bode`).
//! Without it (`--no-default-features`) the crate is the bare model, with no iceoryx2
//! anywhere.

#![deny(missing_docs)]

pub mod bode;
#[cfg(feature = "node")]
pub mod cli;
pub mod config;
mod disturbance;
mod drive;
mod error;
pub mod family;
mod model;
#[cfg(feature = "node")]
pub mod node;
pub mod protection;
pub mod replay;
pub mod task;
mod zoh;

pub use config::{
    DacConfig, DisturbanceConfig, DriveConfig, ModeConfig, NrroConfig, NrroSectionConfig, ParkAt,
    ProtectionConfig, PztConfig, PztNominalConfig, ResonanceConfig, RroConfig, RroHarmonicConfig,
    SensorConfig, TimingConfig, VcmConfig, VcmForceConfig, VcmNominalConfig,
};
pub use drive::{Actuator, Applied, Drive, Sample, Stop, STOP_TOLERANCE_UM};
pub use error::DriveModelError;
/// Complex numbers of the frequency responses (re-exported from nalgebra).
pub use nalgebra::Complex;
