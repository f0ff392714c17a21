//! `wire`: the contract between the nodes of the hardware-in-the-loop servo.
//!
//! - [`messages`]: the `#[repr(C)]`, fixed-size, zero-copy messages (position sample,
//!   command, servo telemetry, plant truth, seek request), with the contract version in
//!   their iceoryx2 type names.
//! - [`services`]: per-instance service names, the quality of service all parties open
//!   with, and the refusal of a peer built from another contract version.
//! - [`clock`]: the monotonic clock every timestamp uses, and absolute sleeps.
//! - [`trace`]: traces as CSV, bit-exact, loadable by pandas and numpy.
//! - [`stats`]: the latency percentiles every node's summary reports.
//! - [`rt`]: the real-time knobs (affinity, mlockall, SCHED_FIFO, timer slack) and the
//!   SIGINT/SIGTERM stop flag.
//!
//! The timing contract it serves (from the design): the plant is the clock master; at
//! tick k it publishes sample k; the servo answers with command k; the plant applies
//! command k at t_k + Td, or holds the previous one and counts a deadline miss.
//!
//! ```
//! use wire::{Instance, PositionSample, Topic};
//! use wire::trace::CsvRecord;
//!
//! let inst = Instance::new("bench-a").unwrap();
//! assert_eq!(inst.service_name(Topic::Sample), "hdd-servo/bench-a/sample");
//! assert_eq!(PositionSample::COLUMNS[0], "seq");
//! ```
#![deny(missing_docs)]

pub mod clock;
pub mod messages;
pub mod rt;
pub mod services;
pub mod stats;
pub mod trace;

pub use messages::{
    Command, Message, PlantTruth, PositionSample, SeekRequest, ServoTelemetry, CLOCK_LOCKSTEP,
    CLOCK_REALTIME, CONTRACT_VERSION, FLAG_LAST, FLAG_LOCKSTEP, MODE_CONVENTIONAL, MODE_PROPOSED,
    MODE_VCM_ONLY,
};
pub use services::{Instance, Topic, WireError};
