//! The processes of a run, of a fault trial and of the end-to-end tests, in one place:
//! [`Child`], a child process with its log files (signalled, waited for with a limit,
//! killed and reaped on drop, so that no zombie holds iceoryx2's node lock), and
//! [`scan`], the one reader of `/proc` that finds the processes of an instance, by name
//! or by parent.
//!
//! The supervisor ([`crate::run`]), the fault suite ([`crate::faults`]) and the
//! `hil-tests` crate all start and find processes through these.

mod child;
pub mod scan;

pub use child::{Child, Ended, Options, SpawnError, Stderr};
pub use scan::{signal_pid, Process};
