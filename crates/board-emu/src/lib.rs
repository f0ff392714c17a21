//! `board-emu`: the DSP board of the bridge, emulated in a process of its own, doing
//! what a C implementer's board does with `crates/dsa-protocol/PROTOCOL.md`: the drive
//! (plant-node's [`PlantTask`](plant_node::task::PlantTask), its safety machine as is)
//! behind the protocol over UDP.
//!
//! As copper-rs splits a task from its runtime, the board is two layers:
//!
//! - [`board`]: [`Board`], a socket-free state machine: a datagram in
//!   ([`Board::on_datagram`]), replies out in an [`Outbox`]; a tick in
//!   ([`Board::begin_tick`], [`Board::end_tick`]), its `Sample`, `Fault`, `Stats` out.
//!   Sessions (`Hello`/`HelloAck`/`Reject`, `Arm`, `Disarm`, `Reset`), pinning, the
//!   command pipeline of delay D, the amplifier watchdog (M misses) and the link watchdog
//!   (W silent ticks), the status bits.
//! - [`run`](mod@run): the UDP adapter and the clock loop around it: real time (the shared
//!   `TickPacer`, commands polled until t_k + Td) or virtual (each tick waits for its
//!   due command, so a lossless run is deterministic), `truth.csv` and `summary.json`.
//!
//! [`config`] is the TOML file, [`cli`] the `board-emu` binary.
//!
//! A board answers a `Hello` without any socket:
//!
//! ```
//! use board_emu::{Board, BoardSetup, Outbox};
//! use dsa_protocol::{encode, Frame, Hello, Message, SoftwareVersion, MAX_FRAME_LEN};
//! use plant_node::{Drive, DriveConfig};
//!
//! let drive = Drive::new(&DriveConfig::default().without_disturbances(), 1)?;
//! let mut board = Board::new(BoardSetup {
//!     drive,
//!     disturbances_from_sample: 0,
//!     board_id: *b"DSP-BOARD-000042",
//!     first_tick: 0,
//!     watchdog_ticks: 200,
//!     virtual_clock: true,
//! });
//! let hello = Hello {
//!     session_id: 7,
//!     ts_ns: 25_000,
//!     td_ns: 10_000,
//!     delay_periods: 3,
//!     software: SoftwareVersion::default(),
//! };
//! let mut buf = [0u8; MAX_FRAME_LEN];
//! let len = encode(&Frame::new(Message::Hello(hello)), &mut buf)?.len();
//! let host = "127.0.0.1:9".parse()?;
//! let mut out = Outbox::new();
//! board.on_datagram(&buf, len, host, 0, &mut out);
//! let (reply, to) = out.drain().next().expect("a reply");
//! assert!(matches!(reply, Message::HelloAck(a) if a.session_id == 7 && a.delay_periods == 3));
//! assert_eq!(to, host);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod board;
pub mod cli;
pub mod config;
pub mod run;
pub mod summary;

pub use board::{Board, BoardSetup, Link, Outbox, Session, Stopped};
pub use config::{BoardClock, BoardConfig, ConfigError, Plan};
pub use run::{run, BoundBoard, RunError};
pub use summary::{BoardSummary, Outcome};
