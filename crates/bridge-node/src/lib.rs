//! `bridge-node`: the DSP bridge. It takes plant-node's place on the loop's iceoryx2
//! services (`loop_ipc::PlantPorts`, the ports plant-node opens, so the unchanged
//! servo-node cannot tell; the bridge does not import plant-node) and forwards every
//! sample and command to a board over UDP in the `dsa-protocol` frames.
//!
//! - The board is the clock master: it latches at tick k, sends `Sample` k, and applies
//!   the command for tick k at t_k + Td + D·Ts. The bridge turns each sample into the
//!   loop's [`wire::PositionSample`] (seq from the board's wrapping ticks, the contract's
//!   Ts/Td/D, the board's safe state, the session as the plant's run id) and each servo
//!   command into a board `Command` at once.
//! - Before arming it measures the link (`bridge_link::run_link_test`, as libfranka's
//!   communication test does) and refuses, in real time, a D whose budget the round
//!   trip's p99.9 plus the servo's compute does not fit, naming the D that would.
//! - It pins the board's address and a random session, drops and counts anything else,
//!   and keeps LinuxCNC hm2_eth's leaky error counter (+2 per error, −1 per clean tick,
//!   a fault at 10): lost samples, refused datagrams and ticks the board held are errors.
//!   At the limit it asks the board for its safe state and stops.
//! - It publishes the link as the loop's truth: per tick, the sample's arrival, the
//!   servo's answer time, whether the board held, and the board's miss and drop counts
//!   (the physics, which only the board knows, is NaN).
//!
//! [`forward::Forwarder`] is the whole algorithm without transports; [`run::run`] is the
//! adapter; the binary parses [`BridgeArgs`] and calls it.
//!
//! ```
//! use bridge_link::{LeakyConfig, LeakyCounter};
//! use bridge_node::forward::{Contract, Forwarder};
//! use dsa_protocol::{messages::STATUS_ARMED, Sample};
//!
//! let contract = Contract { ts_ns: 25_000, td_ns: 10_000, delay_periods: 3, session_id: 7 };
//! let leaky = LeakyCounter::new(LeakyConfig::default()).unwrap();
//! let mut f = Forwarder::new(contract, false, 4_000, None, leaky);
//! let s = Sample { tick: 100, latch_time_ns: 0, y_meas_um: 1.5, status: STATUS_ARMED,
//!                  last_tick_applied: 0, miss_count: 0, error_count: 0 };
//! let fresh = f.on_sample(&s, 1_000).unwrap();
//! assert_eq!((fresh.sample.seq, fresh.sample.delay_periods, fresh.sample.y_meas_um), (0, 3, 1.5));
//! let c = wire::Command { seq: 0, u_vcm_v: 0.1, ..Default::default() };
//! assert_eq!(f.on_command(&c, 2_000).unwrap().for_tick, 100);
//! ```
#![deny(missing_docs)]

pub mod args;
pub mod error;
pub mod forward;
pub mod run;
pub mod summary;

pub use args::BridgeArgs;
pub use error::BridgeError;
pub use summary::{BridgeOutcome, BridgeSummary};

use std::process::ExitCode;

use node_shell::{Ended, Failed};

/// The binary: parse, run, write the summary, print one line, map the exit code (every
/// node's path, [`node_shell::main`]: a run stopped by SIGINT/SIGTERM ends with 0, its
/// summary's outcome `stopped-by-signal`).
pub fn main(args: impl IntoIterator<Item = std::ffi::OsString>) -> ExitCode {
    node_shell::main("bridge-node", args, |args: BridgeArgs| {
        let stop = match node_shell::stop_flag() {
            Ok(s) => s,
            Err(e) => return Ended::failed(true, &e),
        };
        loop_ipc::services::quiet_iceoryx2_log();
        let result = run::run(&args, &stop);
        let summary = match &result {
            Ok(s) => Some(s),
            Err(e) => e.summary(),
        };
        if let (Some(path), Some(s)) = (&args.summary, summary) {
            if let Err(e) = node_runtime::summary::write_json_atomic(path, s) {
                let e = Failed::other(format!("--summary {}: {e}", path.display()));
                return Ended::failed(true, &e);
            }
        }
        Ended::of(args.node.quiet, result, BridgeSummary::line)
    })
}
