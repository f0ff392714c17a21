//! `launch`: runs the servo controller against the emulated drive.
//!
//! For now it holds the in-process closed-loop runner ([`inproc::ClosedLoop`]), which
//! couples the controller of `servo-node` to the drive model of `plant-node` sample by
//! sample in simulated time, and the reproduction of the paper's results
//! ([`paper::reproduce`]) on the full emulated drive.
//!
//! ```
//! use launch::inproc::{ClosedLoop, Trace};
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

pub mod inproc;
pub mod paper;
