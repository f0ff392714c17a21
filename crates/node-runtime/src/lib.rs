//! `node-runtime`: what every node of the servo shares, so that it exists once.
//!
//! plant-node, servo-node, the monitor, `launch bench` and the coming DSP bridge are
//! thin shells over their libraries; everything a shell needs beside its transport and
//! its task is here:
//!
//! - [`clock`]: the monotonic clock every stamp uses, an absolute sleep that never
//!   sleeps on a past target, and a spin.
//! - [`pacer`]: the one 40 kHz [`TickPacer`] (the plant's real-time clock and the
//!   bench's timer floor are the same code).
//! - [`rt`]: the real-time knobs ([`RtArgs`], the struct every CLI flattens), what took
//!   effect ([`RtReport`]).
//! - [`config_file`]: the one TOML loader of every configuration file (errors with the
//!   file, line and column) and the built-in-name-or-a-file [`config_file::Source`].
//! - [`exit`]: the exit codes of every process ([`ExitCode`]).
//! - [`summary`]: result-file checks and atomic JSON summaries.
//! - [`safety`]: the amplifier watchdog and the safe outputs (hold, coast, retract) of a
//!   drive, one state machine for the emulated drive and the coming board emulator.
//! - [`stats`]: latency histograms and their percentiles ([`LatencyStats`]).
//! - [`timing`]: Ts and Td in whole nanoseconds, the link delay D, and the one
//!   plant/controller check.
//! - [`modes`]: [`ClockMode`] (realtime, lockstep) and [`WaitMode`] (spin, event).
//! - [`fmt`], [`host`], [`error`]: durations as text, the machine and where a thread's
//!   time went, argument errors.
//! - [`procs`]: the one child-process type ([`procs::Child`]: log files, a wait with a
//!   limit, killed and reaped on drop) and the one `/proc` scanner ([`procs::scan`]), of
//!   the launcher's supervisor, its fault suite and every crate's process tests.
//!
//! What a host can do for the loop (`launch doctor`) is the `host-doctor` tool, over
//! this crate's clock, pacer, knobs and [`host`] readers.
//!
//! It never imports iceoryx2: the transport is the shells' business (it uses `wire`'s
//! contract constants only, without its `ipc` feature). Nor a CLI framework or a signal
//! handler: the command line (clap) and the SIGINT/SIGTERM stop flag (ctrlc) are
//! `node-shell`'s, the one shell of every node binary; this crate's optional `clap`
//! feature, which only node-shell turns on, derives clap's traits for [`RtArgs`] and the
//! enums the command lines take ([`ClockMode`], [`WaitMode`], [`safety::SafeOutput`],
//! [`rt::Sched`]).
//!
//! ```
//! use node_runtime::{fmt::fmt_ns, stats::LatencyStats, timing::Timing};
//!
//! let t = Timing::from_seconds(25e-6, 10e-6).unwrap();
//! assert_eq!((t.ts_ns, t.td_ns), (25_000, 10_000));
//! let s = LatencyStats::of_values([1_000, 1_200, 1_500]).unwrap();
//! assert_eq!(fmt_ns(s.p50_ns), "1.20 µs");
//! ```
#![deny(missing_docs)]

pub mod clock;
pub mod config_file;
pub mod error;
pub mod exit;
pub mod fmt;
pub mod host;
pub mod modes;
pub mod pacer;
pub mod procs;
pub mod rt;
pub mod safety;
pub mod stats;
pub mod summary;
pub mod timing;

pub use error::ArgError;
pub use exit::ExitCode;
pub use modes::{ClockMode, WaitMode};
pub use pacer::{Tick, TickPacer};
pub use rt::{RtArgs, RtReport};
pub use stats::LatencyStats;
pub use timing::{check_timing, LoopDelay, Timing, TimingMismatch, MAX_DELAY_PERIODS};
