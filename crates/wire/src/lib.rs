//! `wire`: the contract between the nodes of the hardware-in-the-loop servo, and only
//! the contract.
//!
//! - [`messages`]: the `#[repr(C)]`, fixed-size, zero-copy messages (position sample,
//!   command, servo telemetry, plant truth, seek request), with the contract version in
//!   their type names, and the one table of servo mode names ([`MODES`]).
//! - [`names`]: topics, per-instance service names, buffer depths, the node entries of
//!   an instance, [`WireError`].
//! - [`trace`]: traces as CSV, bit-exact, loadable by pandas and numpy, and the one
//!   [`csv_record!`] macro every record type uses.
//! - [`packed`]: the packed little-endian form of a record and its layout (the MCAP
//!   recording's frames), from the one [`packed_record!`] macro.
//! - [`view`]: the decimated view of a run ([`ViewSample`], [`ViewFrame`]) that the
//!   monitor sends to plotters and publishes for another desk.
//! - [`layout`]: every message's fields with their offsets, sizes and doc comments as the
//!   compiler laid them out, and every constant of the contract; [`bindings`] renders
//!   them as the C header `include/hdd_servo_wire.h`, the Python `ctypes` module
//!   `python/hdd_servo_wire.py` and the tables of `CONTRACT.md` (the servo's side of the
//!   contract, byte for byte, for a servo in another language).
//!
//! It has no transport. With the `ipc` feature (on by default) each message also derives
//! iceoryx2's `ZeroCopySend` under its type name, and nothing else: opening the services
//! with the quality of service all parties agree on, the refusal of another contract
//! version, the instance guard and the ports of each role are `loop-ipc`'s. Without
//! `ipc` the crate has no iceoryx2 anywhere: the drive model and the control law use the
//! messages as plain structs (their pure tasks speak them), and
//! `cargo tree -e normal -p servo-node --no-default-features` lists no iceoryx2. The
//! clock, the real-time knobs and the latency statistics are `node-runtime`'s.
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
//! assert_eq!(wire::mode_name(wire::MODE_VCM_ONLY), Some("vcm-only"));
//! ```
#![deny(missing_docs)]

pub mod bindings;
pub mod layout;
pub mod messages;
pub mod names;
pub mod packed;
pub mod trace;
pub mod view;

pub use messages::{
    mode_code, mode_name, safe_state_name, Command, EventBit, Message, PlantTruth, PositionSample,
    SafeStateCode, SeekRequest, ServoTelemetry, CLOCK_LOCKSTEP, CLOCK_REALTIME, CMD_RESET,
    CONTRACT_VERSION, EVENTS, EVENT_CRASH_STOP, EVENT_PARKED, EVENT_RECOVERED, EVENT_RESET,
    EVENT_WATCHDOG_TRIPPED, FLAG_HELD, FLAG_LAST, FLAG_LOCKSTEP, MODES, MODE_CONVENTIONAL,
    MODE_DECOUPLED, MODE_PROPOSED, MODE_USER, MODE_VCM_ONLY, SAFE_COAST, SAFE_HOLD, SAFE_NONE,
    SAFE_PARKED, SAFE_RETRACT, SAFE_STATES,
};
pub use names::{Instance, NodeEntry, Topic, WireError};
pub use view::{ViewFrame, ViewSample, VIEW_FRAME_SAMPLES, VIEW_MODE_UNKNOWN};
