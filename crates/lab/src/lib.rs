//! `lab`: the offline lab. The servo's task of `servo-node` and the drive's task of
//! `plant-node`, coupled sample by sample in simulated time, and what is measured on
//! them; no clock, no transport, no iceoryx2 (the bare libraries and the monitor's
//! analysis without its recorder). `launch paper`, `launch sweep` and `launch delay`
//! are its command line; `launch run` runs a scenario in process by
//! [`inproc::run_schedule`].
//!
//! - [`inproc`]: the in-process closed loop ([`inproc::ClosedLoop`]).
//! - [`seek`]: the one seek protocol of `launch paper` and `launch sweep`.
//! - [`law`]: a control law as the lab runs it ([`law::LabLaw`]: the built-in one or a
//!   law of your own).
//! - [`paper`]: the reproduction of the paper's results ([`paper::reproduce`]).
//! - [`decoupled`]: the decoupled law's loops, nominal and measured by sine injection.
//! - [`delay`]: `launch delay`, the paper's controller behind a link delay D: its loops
//!   measured by sine injection, PES and seeks, told D and not.
//! - [`sweep`]: seeks over a grid of lengths, modes, controllers, drives and drive
//!   families, in process on every core; the tuned schedule's search and goals.
//!
//! ```
//! use lab::inproc::{ClosedLoop, Trace};
//! use plant_node::DriveConfig;
//! use servo_node::ControllerConfig;
//!
//! let drive = DriveConfig::default().without_disturbances();
//! let mut cl = ClosedLoop::new(&drive, &ControllerConfig::default(), 7).unwrap();
//! cl.seek(2.0).unwrap(); // a 2 µm seek
//! let mut trace = Trace::default();
//! cl.run_into(400, &mut trace); // 10 ms at 40 kHz
//! assert!((trace.y_um.last().unwrap() - 2.0).abs() < 0.1);
//! ```
#![deny(missing_docs)]

pub mod decoupled;
pub mod delay;
pub mod inproc;
pub mod law;
pub mod paper;
pub mod seek;
pub mod sweep;
