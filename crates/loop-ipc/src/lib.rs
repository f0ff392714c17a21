//! `loop-ipc`: the loop's iceoryx2 side, once, for every process that joins a loop.
//!
//! - [`services`]: the node of a process (`{role}.{instance}`), the services of an
//!   instance with the quality of service all parties agree on, and the refusal of a
//!   peer built from another contract version ([`WireError::ContractMismatch`]).
//! - [`guard`]: who holds an instance, and the stale resources its dead nodes left; the
//!   loop's roles ([`PLANT_ROLE`], [`SERVO_ROLE`]).
//! - One port type per role, each the one way to set up that side of the contract:
//!   [`PlantPorts`] (publish samples and truth, read commands: plant-node, bridge-node),
//!   [`ServoPorts`] (read samples and seeks, publish commands and telemetry: servo-node),
//!   [`RecorderPorts`] and its [`Tap`]s (a subscriber on each topic: the monitor, a
//!   probe), [`SeekPorts`] (send seek requests: servo-node's `seek`, the launcher),
//!   [`ViewPublisher`] and [`open_view_reader`] (the decimated view the monitor
//!   publishes for readers here or across a link tunnel).
//!   They hold the mechanics (loan, send, notify, drain, wait); what a node does about a
//!   missing peer or a late message is the node's.
//! - [`IpcError`], [`TransportError`]: why a port could not be set up or failed, with
//!   the exit code of each class.
//! - [`fakes`] (feature `fakes`, for tests): a fake plant and a fake servo on these ports.
//!
//! The messages and names themselves are `wire`'s, which has no transport of its own.
//!
//! ```no_run
//! use loop_ipc::{create_node, RecorderPorts};
//!
//! let inst = wire::Instance::new("bench-a").unwrap();
//! let node = create_node("probe", &inst).unwrap();
//! let ports = RecorderPorts::open(&node, &inst).unwrap();
//! while let Ok(Some(sample)) = ports.sample.receive() {
//!     println!("tick {}", sample.seq);
//! }
//! ```
#![deny(missing_docs)]

mod error;
#[cfg(feature = "fakes")]
pub mod fakes;
pub mod guard;
mod plant;
mod recorder;
mod seek;
pub mod services;
mod servo;
mod view;

pub use error::{wire_exit_code, IpcError, TransportError};
pub use guard::{LOOP_NODE_ROLES, PLANT_ROLE, SERVO_ROLE};
pub use plant::{PlantPorts, MIN_EVENT_WAIT};
pub use recorder::{RecorderPorts, Tap};
pub use seek::{Confirm, SeekPorts};
pub use services::{
    create_node, instance_services_exist, open_pubsub, service_speaks, Ipc, LOOP_BUFFER,
};
pub use servo::{Drained, ServoPorts};
pub use view::{open_view_reader, ViewPublisher, VIEW_BUFFER};
pub use wire::WireError;
