//! What the node tests share: the fake servo (loop-ipc's), unique instance names,
//! temporary folders and the lock that keeps spinning runs from sharing the two cores
//! (test-support's), and the real binary as a child process (node-runtime's `Child`).
#![allow(dead_code, unused_imports)]

use std::path::Path;
use std::process::ExitStatus;
use std::time::{Duration, Instant};

pub use loop_ipc::fakes::{Answer, FakeServo, ServoLog};
use node_runtime::procs::Child;
pub use test_support::{serial, Scratch as TempDir};

/// The `plant-node` binary.
pub const BIN: &str = env!("CARGO_BIN_EXE_plant-node");

/// `plant-node ARGS…` running in the background, its stdout and stderr in a folder of
/// its own; killed and reaped on drop.
pub struct Plant {
    /// The process.
    pub child: Child,
    _logs: TempDir,
}

/// How a plant ended, and what it printed.
pub struct Finished {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
    /// From [`Plant::finish`] to its end.
    pub elapsed: Duration,
}

impl Plant {
    /// Starts `plant-node args…`.
    pub fn start(args: &[&str]) -> Plant {
        let logs = TempDir::new("plant-logs");
        let args: Vec<String> = args.iter().map(|a| a.to_string()).collect();
        let child = Child::spawn(Path::new(BIN), &args, &logs.0, "plant-node").unwrap();
        Plant { child, _logs: logs }
    }

    /// Waits at most `limit` for the plant to end (killing it and failing past that).
    pub fn finish(mut self, limit: Duration) -> Finished {
        let t = Instant::now();
        let status = self
            .child
            .wait(limit)
            .unwrap_or_else(|e| panic!("{e}; stderr: {}", self.child.stderr()));
        Finished {
            status,
            elapsed: t.elapsed(),
            stdout: self.child.stdout(),
            stderr: self.child.stderr(),
        }
    }
}

/// An instance name no other test uses.
pub fn unique(tag: &str) -> wire::Instance {
    test_support::unique_instance(&format!("pn-{tag}"))
}
