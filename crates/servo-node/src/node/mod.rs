//! The controller as a 40 kHz iceoryx2 node: [`run`] answers every position sample of a
//! plant with a command, [`send_seek`] (or a [`SeekSender`] kept open) asks a running
//! servo for a seek.
//!
//! The timing contract (`shared/DESIGN.md`): the plant is the clock master and publishes
//! sample k on `Topic::Sample`; the servo answers with command k on `Topic::Command`,
//! notifies the `Topic::Command` event, then publishes its `ServoTelemetry`. Seeks arrive
//! as `SeekRequest`s on `Topic::Reference` and take effect at the first sample with
//! seq ≥ `at_seq`.
//!
//! This module is a thin shell: what the servo does with a sample is
//! [`crate::task::ServoTask`], which the in-process runner calls too; the shell receives,
//! sends and records. [`RunArgs`] is the command line itself (clap), with
//! [`RunArgs::to_args`] for launchers.
//!
//! Readiness: [`run`] creates all its ports (`loop_ipc::ServoPorts`) and its `Command`
//! publisher last, so "a servo is ready" is "the `Command` service has a publisher"; its
//! sample and reference subscribers exist by then.
//!
//! Failing safely: what the servo does with bad samples, restarted plants and safe
//! outputs is the task's (`crate::task`); the node adds the plant's loss, whose policy is
//! [`crate::liveness::PlantLiveness`] (pure, tested on its own). No sample for
//! `--plant-timeout-ms` (default [`DEFAULT_PLANT_TIMEOUT_MS`]), or for
//! [`PLANT_GONE_AFTER`] with no sample publisher left, and the plant is lost:
//! `--plant-loss stop` ends the run ([`EndedBy::PlantGone`]), `--plant-loss wait` says
//! so once on stderr and waits for the next plant, which the task resynchronises to at
//! its first sample. A plant killed with SIGKILL and not yet reaped keeps its publisher,
//! so only the timeout notices it; a plant restarted faster than either is noticed by
//! its samples alone (another run id, or seq going back).
//!
//! Everything the loop needs (histograms, the trace buffer, the pending-seek queue) is
//! allocated and touched before the `Command` publisher exists; a period takes no lock of
//! ours, prints nothing and makes no system call but those of the transport and the
//! clock. Allocation in a period: none of ours; iceoryx2 0.10 itself allocates inside
//! `loan_uninit` (measured by `tests/it/node_no_alloc.rs`, see `docs/reference.md`, "What one
//! period costs besides the law").

mod error;
mod options;
mod run;
mod seek;
mod summary;

use std::time::Duration;

pub use error::NodeError;
pub use options::{timeout_from_s, RunArgs, ServoNodeArgs};
pub use run::{run, run_with};
pub use seek::{send_seek, SeekSender, SEEK_LINGER};
pub use summary::{EndedBy, SafetyCounts, ServoSummary};

pub use crate::liveness::PlantLoss;
pub use crate::seeks::{SeekQueue, SeekRefused};
pub use crate::task::{MAX_COAST_SAMPLES, SEEK_QUEUE_CAPACITY};
/// Default of `--peer-timeout-s`, s (a servo waits for a plant started after it).
pub const DEFAULT_PEER_TIMEOUT_S: f64 = ServoNodeArgs::DEFAULT_PEER_TIMEOUT_S;
/// Largest `--peer-timeout-s`, s; default and largest `--trace-capacity` (every node's).
pub use node_shell::args::{
    DEFAULT_TRACE_CAPACITY, PEER_TIMEOUT_MAX_S as MAX_PEER_TIMEOUT_S,
    TRACE_CAPACITY_MAX as MAX_TRACE_CAPACITY,
};
/// Default of `seek --timeout-s`, s.
pub const DEFAULT_SEEK_TIMEOUT_S: f64 = 2.0;
/// Default of `--plant-timeout-ms`: 20 000 samples at 40 kHz. A plant that runs never
/// goes quiet (realtime: a sample every 25 µs; lockstep: one per command), so this only
/// has to outlast the worst stall of a plant descheduled on a loaded machine (tens of ms
/// on the project's shared 2-core VM) with a wide margin, while a lost plant is still
/// reported in human time.
pub const DEFAULT_PLANT_TIMEOUT_MS: u64 = 500;
/// Largest `--plant-timeout-ms` (an hour).
pub const MAX_PLANT_TIMEOUT_MS: u64 = 3_600_000;
/// With no sample for this long, the servo checks whether the plant is still there.
pub const PLANT_GONE_AFTER: Duration = Duration::from_millis(100);
/// With no sample for this long, the servo refreshes its reference subscriber's
/// connections this often, so that a seek sender that appears while no sample flows is
/// connected (and its requests kept) before it goes away.
pub const IDLE_REFRESH: Duration = Duration::from_millis(1);
/// `--wait event` blocks in slices of this length, so that the stop flag and a vanished
/// plant are noticed.
pub const EVENT_WAIT_SLICE: Duration = Duration::from_millis(50);
