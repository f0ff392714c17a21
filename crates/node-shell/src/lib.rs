//! `node-shell`: the one shell of every node binary (plant-node, servo-node, the monitor,
//! bridge-node, board-emu, dsa-shim), everything they share that needs clap or ctrlc, so
//! that the bare libraries (the drive model, the control law, `node_runtime`) need
//! neither.
//!
//! - [`args`]: the node flags the nodes share, one type, one range and one spelling
//!   each ([`NodeArgs`]: `--instance`, `--peer-timeout-s`, `--quiet`; [`TraceArgs`]:
//!   `--trace`, `--trace-capacity`), and the real-time knobs' flags ([`RtArgs`], the
//!   runtime's struct as a clap struct).
//! - [`stop_flag`]: the SIGINT/SIGTERM stop flag.
//! - [`shell`]: the one `main` path: clap errors to exit codes, the command's summary
//!   line, its error on stderr, its exit code; a stop by SIGINT/SIGTERM ends with 0 in
//!   every node.
//!
//! ```
//! use clap::Parser;
//! use node_shell::{Ended, NodeArgs};
//!
//! #[derive(Parser)]
//! struct Cli {
//!     #[command(flatten)]
//!     node: NodeArgs<10>,
//! }
//!
//! let code = node_shell::main("demo", ["demo", "--instance", "lab", "--quiet"], |c: Cli| {
//!     assert_eq!((c.node.instance.as_str(), c.node.peer_timeout_s), ("lab", 10.0));
//!     Ended::with_line(c.node.quiet, || "demo: done".into())
//! });
//! assert_eq!(code, std::process::ExitCode::SUCCESS);
//! ```
#![deny(missing_docs)]

pub mod args;
pub mod shell;
mod stop;

pub use args::{timeout_from_s, NodeArgs, TraceArgs, PEER_TIMEOUT_MAX_S};
pub use node_runtime::{ExitCode, RtArgs};
pub use shell::{main, parse, Ended, Failed, Failure};
pub use stop::{stop_flag, StopFlagError};

#[cfg(test)]
mod tests;
