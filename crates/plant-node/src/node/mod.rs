//! `plant-node run`: the emulated drive as the clock master of the loop, over iceoryx2.
//!
//! At tick k (t_k = k·Ts) the plant samples the head position, publishes
//! [`wire::PositionSample`] `{ seq: k, .. }` and notifies the `Sample` event; it then waits for
//! [`wire::Command`] `{ seq: k, .. }` and applies it at t_k + Td (the drive integrates the old
//! command over [t_k, t_k + Td) and the new one over [t_k + Td, t_{k+1})), and publishes
//! what really happened as [`wire::PlantTruth`].
//!
//! - [`ClockMode::Realtime`]: ticks are paced on `CLOCK_MONOTONIC` at 1/Ts from
//!   t0 = start + 1 ms, deadline_k = t0 + k·Ts (absolute: a late tick does not move the
//!   later ones; after a long preemption every tick is still processed, in order, as a run
//!   of misses). The plant sleeps until deadline − spin margin, then spins. A command not
//!   there Td after sample k was sent (normally a fraction of a µs after deadline_k; later
//!   when the plant itself woke or was preempted late, which its lateness records) is a
//!   miss: the previous command is held
//!   (`Drive::held_command_v`), counted and published. A command that comes later is
//!   stale: dropped and counted.
//! - [`ClockMode::Lockstep`]: the plant waits for every command (up to the peer timeout)
//!   and runs as fast as the two processes allow; the trace is bit-identical to the same
//!   controller run in process.
//!
//! A command with a non-finite voltage is refused: the previous command is held, the tick
//! is a miss, and `rejected_commands` counts it. In every case `ticks == answered + missed`.
//!
//! This module is a thin shell: its ports are `loop_ipc::PlantPorts` (the bridge opens
//! the same), what the plant does with a tick is [`crate::task::PlantTask`], which the
//! in-process runner calls too, and the real-time ticks are paced by `node_runtime`'s [`node_runtime::TickPacer`], the same pacer the
//! bench's timer floor measures. [`RunArgs`] is the command line itself (clap), with
//! [`RunArgs::to_args`] for launchers.
//!
//! The hot path takes no lock of ours, prints nothing and makes no system call but the
//! transport's, the clock's (vDSO) and the pacer's one `clock_nanosleep` (only when the
//! sleep target is still ahead): histograms and the trace are allocated and touched
//! before the first tick. Allocation: none of ours; iceoryx2 0.10 itself allocates once
//! in every `loan_uninit` (an `Rc` of the chunk's shared state in
//! `SampleMutUninit::new`, freed at the send), two per tick here (sample, truth), which
//! `tests/it/node_no_alloc.rs` counts.

mod args;
mod error;
mod run;
mod summary;

/// What the plant does when its servo goes away (its command publisher is gone).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    Hash,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum ServoLoss {
    /// End the run (exit 3, "servo vanished"): the old behaviour.
    #[default]
    Stop,
    /// Realtime only: keep ticking in the drive's safe state, and hand the drive to the
    /// next servo that answers (a hot restart of the controller).
    KeepRunning,
}

impl ServoLoss {
    /// `stop` or `keep-running`, as files and command lines spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            ServoLoss::Stop => "stop",
            ServoLoss::KeepRunning => "keep-running",
        }
    }
}

pub use args::{
    RunArgs, DEFAULT_PEER_TIMEOUT_S, DEFAULT_SPIN_MARGIN_US, DEFAULT_TRACE_CAPACITY,
    DURATION_MAX_S, PEER_TIMEOUT_MAX_S, SAMPLES_MAX, SPIN_MARGIN_MAX_US, TRACE_CAPACITY_MAX,
};
pub use error::NodeError;
pub use node_runtime::{ClockMode, WaitMode};
pub use run::{run, CHECK_INTERVAL_NS, RECONNECT_EVERY_TICKS, START_DELAY_NS};
pub use summary::{Outcome, PlantSummary};
