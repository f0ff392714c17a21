//! The processes of a run, of a fault trial and of the end-to-end tests, in one place:
//! [`Child`], a child process with its log files (signalled, waited for with a limit,
//! killed and reaped on drop, so that no zombie holds iceoryx2's node lock), and
//! [`scan`], the one reader of `/proc` that finds the processes of an instance, by name
//! or by parent.
//!
//! The launcher's supervisor (`launch::run`) and fault suite (`launch::faults`), and the
//! process tests of every crate (`hil-tests`, the nodes', the monitor's, the board's and
//! the shim's), start and find processes through these. It lives here, in the base every
//! one of them already depends on, so that a node's tests need not depend on the
//! launcher that depends on the node.

mod child;
pub mod scan;

pub use child::{Child, Ended, Options, SpawnError, Stderr};
pub use scan::{signal_pid, Process};
