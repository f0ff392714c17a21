//! The exit codes of every process of the project, in one table.
//!
//! The nodes (plant-node, servo-node, monitor, the coming bridge) use 0–4; the launcher
//! adds 11–14 (which child failed, or what was left behind) and 130 (interrupted, as a
//! shell reports SIGINT). 15 (instance busy) is anyone's refusal of an instance that live
//! processes hold; 16 is a loop that diverged. A node stopped by SIGINT/SIGTERM ended as
//! asked: 0 (node-shell's one main path); 130 is the launcher's alone.

/// How a process ended. `code()` is the process exit status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ExitCode {
    /// The run ended normally.
    Ok = 0,
    /// Anything no other code covers (transport, files, setup).
    Failure = 1,
    /// Bad input: an argument, a drive, controller or scenario file, the timing.
    BadInput = 2,
    /// The peer never appeared within its timeout, stopped answering or vanished.
    Peer = 3,
    /// A service was created by a node of another contract version.
    Contract = 4,
    /// Launcher: the plant-node failed; the other processes were stopped.
    PlantFailed = 11,
    /// Launcher: the servo-node failed; the other processes were stopped.
    ServoFailed = 12,
    /// Launcher: the monitor failed; the loop ran to its end and the report is complete.
    MonitorFailed = 13,
    /// Launcher: shared-memory resources of the instance were left behind.
    Leftovers = 14,
    /// The instance is in use by live processes (a running loop, a second plant or
    /// servo); nothing was started and nothing of theirs touched.
    InstanceBusy = 15,
    /// The closed loop diverged (a position, command or metric became non-finite or
    /// left the drive's range); the run's report names what.
    Diverged = 16,
    /// Launcher: interrupted by SIGINT/SIGTERM; every process was stopped.
    Interrupted = 130,
}

impl ExitCode {
    /// Every code, in numeric order.
    pub const ALL: [ExitCode; 12] = [
        ExitCode::Ok,
        ExitCode::Failure,
        ExitCode::BadInput,
        ExitCode::Peer,
        ExitCode::Contract,
        ExitCode::PlantFailed,
        ExitCode::ServoFailed,
        ExitCode::MonitorFailed,
        ExitCode::Leftovers,
        ExitCode::InstanceBusy,
        ExitCode::Diverged,
        ExitCode::Interrupted,
    ];

    /// The process exit status.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The code of an exit status, if it is one of ours.
    pub fn from_code(code: i32) -> Option<ExitCode> {
        Self::ALL.into_iter().find(|c| i32::from(c.code()) == code)
    }

    /// What the code means, in a few words (for `--help` texts and `docs/reference.md`).
    pub fn meaning(self) -> &'static str {
        match self {
            ExitCode::Ok => "done",
            ExitCode::Failure => "other failure",
            ExitCode::BadInput => "bad input",
            ExitCode::Peer => "peer missing or gone",
            ExitCode::Contract => "contract version mismatch",
            ExitCode::PlantFailed => "the plant failed",
            ExitCode::ServoFailed => "the servo failed",
            ExitCode::MonitorFailed => "the monitor failed (the loop's report is complete)",
            ExitCode::Leftovers => "shared memory left behind",
            ExitCode::InstanceBusy => "instance busy (in use by live processes)",
            ExitCode::Diverged => "the loop diverged",
            ExitCode::Interrupted => "interrupted",
        }
    }
}

impl From<ExitCode> for std::process::ExitCode {
    fn from(c: ExitCode) -> Self {
        std::process::ExitCode::from(c.code())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_distinct_and_read_back() {
        for c in ExitCode::ALL {
            assert_eq!(ExitCode::from_code(i32::from(c.code())), Some(c));
        }
        assert_eq!(ExitCode::from_code(5), None);
        assert_eq!(ExitCode::BadInput.code(), 2);
        assert_eq!(ExitCode::InstanceBusy.code(), 15);
        assert_eq!(ExitCode::Diverged.code(), 16);
        assert_eq!(ExitCode::Interrupted.code(), 130);
    }
}
