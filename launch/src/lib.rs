//! `launch`: runs the servo controller against the emulated drive.
//!
//! - [`scenario`]: scenario files (drive, controller, clock, transport, seek schedule,
//!   track-following stretches, real-time knobs, CPU placement).
//! - [`run`]: runs a scenario, in process or as separate node processes over iceoryx2,
//!   supervising the children (Ctrl-C forwarded, first failure stops all, nothing left in
//!   shared memory).
//! - [`report`]: settling times, PES and timing of a run, from its traces, by the monitor
//!   library's analysis ([`monitor::report::analyze_traces`]).
//! - [`inproc`]: the in-process closed loop ([`inproc::ClosedLoop`]), which couples the
//!   controller of `servo-node` to the drive model of `plant-node` sample by sample in
//!   simulated time.
//! - [`seek`]: the one seek protocol of `launch paper` and `launch sweep`.
//! - [`paper`]: the reproduction of the paper's results ([`paper::reproduce`]).
//! - [`delay`]: `launch delay`, the paper's controller behind a link delay D: its loops
//!   measured by sine injection, PES and seeks, told D and not.
//! - [`bench`]: the loop against raw iceoryx2 and the machine's timer floor.
//! - [`doctor`]: `launch doctor`, what this host can do for a 40 kHz loop, and the quick
//!   doctor before a real-time run ([`host_doctor`] is the library).
//! - [`sweep`]: seeks over a grid of lengths, modes, controllers, drives and drive
//!   families, in process on every core; the tuned schedule's search and goals.
//! - [`cli`]: the `launch` command line, which is also every node process of a run.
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

pub mod bench;
pub mod bridge;
pub mod cli;
pub mod delay;
pub mod doctor;
pub mod faults;
pub mod inproc;
pub mod paper;
pub mod report;
pub mod run;
pub mod safety;
pub mod scenario;
pub mod seek;
pub mod sweep;
