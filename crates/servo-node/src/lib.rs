//! The dual-stage servo controller of Zheng, Fu, Wang and Du, "Nonlinear Tracking
//! Control for a Hard Disk Drive Dual-Stage Actuator System" (IEEE TCST 2008), as a
//! plain library with no transport.
//!
//! One module per block of the paper's Fig. 3:
//!
//! - [`notch`]: the resonance compensators F_V, F_P (eq. 1), discretized biquads that sit
//!   between the saturated law outputs and the actuators;
//! - [`estimator`]: the 4-state estimator (eq. 8) of the compensated plant, implemented as
//!   an exact discrete current estimator that models the computation delay Td;
//! - [`ptos`]: the proximate time-optimal servo law for the VCM (eq. 9–14);
//! - [`cnf`]: the composite nonlinear feedback law for the PZT (eq. 15–23, 35, 40);
//! - [`schedule`]: the damping schedule ζ1(yr) (eq. 36), or a tuned table of ζ1 and β
//!   over the seek length;
//! - [`adaptive`]: adaptive notches (not the paper's, off by default): each resonance
//!   identified online and its notch placed on it;
//! - [`controller`]: the whole loop, one [`Controller::step`] per 25 µs sample;
//! - [`config`]: the TOML parameters ([`ControllerConfig`]) and their validation.
//!
//! Around the controller, still without a transport:
//!
//! - [`law`]: the [`law::ControlLaw`] trait, what any control law does with a sample
//!   (the paper's [`Controller`] is one implementation; a law of your own is another),
//!   and [`law::BuiltinLaw`], the built-in law a controller file's `mode` picks;
//! - [`decoupled`]: the second built-in law, the linear decoupled master–slave loop
//!   (`mode = "decoupled"`), the industry's dual-stage baseline;
//! - [`task`]: the servo as a pure task around any law ([`task::ServoTask`]: a
//!   `wire::PositionSample` in, a `wire::Command` and `wire::ServoTelemetry` out), which
//!   every runner calls;
//! - [`seeks`]: the queue of seek requests waiting for their sample;
//! - [`liveness`]: whether the plant is alive, lost or back, and how long to wait
//!   for it ([`liveness::PlantLiveness`], `--plant-loss`), as a pure policy the node's
//!   loop asks.
//!
//! With the default feature `node`, the crate is also the node that runs this controller
//! against a plant over iceoryx2 (the `servo-node` binary):
//!
//! - `node`: the 40 kHz loop (`node::run`) and the seek request (`node::send_seek`);
//! - `cli`: the command line (`servo-node run`, `servo-node seek`).
//!
//! Only those two modules touch the transport, through `loop-ipc`'s port types
//! (`ServoPorts`, `SeekPorts`). The control law imports neither iceoryx2
//! nor `wire`; the task speaks `wire`'s messages as plain structs (without its `ipc`
//! feature, so `cargo tree -e normal -p servo-node --no-default-features` lists no
//! iceoryx2).
//! The controller sees only the measured head position, as on hardware: it never
//! depends on a plant model crate. Every gain is computed at construction (and, for
//! the ζ1-dependent ones, at each [`Controller::seek`]); a step allocates nothing.
//!
//! Units: position µm, velocity µm/s, voltage V, time s.
//!
//! # Example
//!
//! ```
//! use servo_node::{Controller, ControllerConfig, Mode};
//!
//! // An empty TOML file is the paper's controller.
//! let cfg = ControllerConfig::from_toml_str("")?;
//! assert_eq!(cfg.mode, Mode::Proposed);
//! let mut ctl = Controller::new(&cfg)?;
//!
//! // A 2 µm seek: the schedule (eq. 36) picks ζ1 ≈ 0.527 for it.
//! ctl.seek(2.0);
//! let out = ctl.step(0.0); // measured head position at this sample, µm
//! assert!((out.telemetry.zeta1 - 0.527).abs() < 1e-3);
//! // Far from the target the VCM pushes at its saturation level.
//! assert!(out.u_vcm_v > 0.0);
//! # Ok::<(), servo_node::ControllerConfigError>(())
//! ```
#![deny(missing_docs)]

pub mod adaptive;
#[cfg(feature = "node")]
pub mod cli;
pub mod cnf;
pub mod config;
pub mod controller;
pub mod decoupled;
pub mod estimator;
pub mod law;
pub mod liveness;
#[cfg(feature = "node")]
pub mod node;
pub mod notch;
pub mod ptos;
pub mod schedule;
pub mod seeks;
pub mod task;

pub use config::{
    AdaptiveConfig, CnfConfig, ControllerConfig, ControllerConfigError, DecoupledConfig,
    DecoupledSeek, EdgeConfig, EstimatorConfig, Mode, NominalPlantConfig, NotchSpec, NotchesConfig,
    PtosConfig, ScheduleConfig, ScheduleRow, TimingConfig, WriteGateConfig, MAX_NOTCH_SPLIT_PCT,
    MAX_SCHEDULE_ROWS,
};
pub use controller::{ControlOutput, Controller, Gains, SeekError, Telemetry};
pub use notch::{NotchDiscretization, MAX_NOTCHES};

/// Complex numbers as used for poles (re-exported from nalgebra).
pub use nalgebra::Complex;
