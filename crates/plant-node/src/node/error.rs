//! Why a plant run could not start or did not end normally, with the exit code of each
//! class.

use std::path::PathBuf;

use loop_ipc::{IpcError, TransportError};
use node_runtime::{ArgError, ExitCode};
use wire::WireError;

use crate::error::DriveModelError;
use crate::node::summary::PlantSummary;

/// A failed plant run. Each variant is one failure class; [`NodeError::exit_code`] gives
/// the process exit code of the class.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// A knob is outside its allowed range or unusable; the text names the flag or
    /// field and what would be accepted.
    #[error(transparent)]
    Arg(#[from] ArgError),
    /// The drive description could not be loaded or validated.
    #[error("--drive {}: {source}", path.as_ref().map_or_else(|| "(built-in default)".to_string(), |p| p.display().to_string()))]
    Drive {
        /// The drive file, if one was given.
        path: Option<PathBuf>,
        /// What is wrong with it (names the field and the allowed range).
        #[source]
        source: DriveModelError,
    },
    /// No servo became ready before the first tick.
    #[error("no servo-node is ready on instance `{instance}` after {timeout_s} s")]
    NoServo {
        /// The instance waited on.
        instance: String,
        /// How long the plant waited, s.
        timeout_s: f64,
    },
    /// Lockstep: the servo did not answer one sample within the peer timeout.
    #[error("servo-node on instance `{instance}` stopped answering at sample {seq} (no command within {timeout_s} s)")]
    ServoStoppedAnswering {
        /// The instance.
        instance: String,
        /// The sample left unanswered.
        seq: u64,
        /// The peer timeout, s.
        timeout_s: f64,
        /// The run up to the failure (also written to `--summary`).
        summary: Box<PlantSummary>,
    },
    /// The servo's command publisher disappeared mid-run without answering.
    #[error("servo-node on instance `{instance}` vanished at sample {seq}: its command publisher is gone")]
    ServoVanished {
        /// The instance.
        instance: String,
        /// The sample left unanswered.
        seq: u64,
        /// The run up to the failure (also written to `--summary`).
        summary: Box<PlantSummary>,
    },
    /// Setting up the iceoryx2 side failed (contract mismatch, service or port refused).
    #[error("{0}")]
    Wire(#[from] WireError),
    /// The plant's ports were refused: another plant already runs on the instance (the
    /// sample service takes one publisher), or the setup failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The transport failed mid-run (loan, send, receive, notify, wait).
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// A result file (trace, summary) could not be written.
    #[error("cannot write {}: {reason}", path.display())]
    Output {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// Something else the process needs was refused (the signal handler, a histogram).
    #[error("{0}")]
    Setup(String),
}

/// The node shell's view: the message, the code, and the summary line of the ticks
/// that ran before a mid-run failure.
impl node_shell::Failure for NodeError {
    fn exit_code(&self) -> ExitCode {
        NodeError::exit_code(self)
    }

    fn partial_summary_line(&self) -> Option<String> {
        self.partial_summary().map(|s| s.line())
    }
}

impl NodeError {
    /// The process exit code of this failure class: bad input, peer missing or gone,
    /// contract mismatch, or failure.
    pub fn exit_code(&self) -> ExitCode {
        match self {
            NodeError::Arg(_) | NodeError::Drive { .. } => ExitCode::BadInput,
            NodeError::NoServo { .. }
            | NodeError::ServoStoppedAnswering { .. }
            | NodeError::ServoVanished { .. } => ExitCode::Peer,
            NodeError::Wire(e) => loop_ipc::wire_exit_code(e),
            NodeError::Ipc(e) => e.exit_code(),
            NodeError::Transport(_) => ExitCode::Failure,
            NodeError::Output { .. } | NodeError::Setup(_) => ExitCode::Failure,
        }
    }

    /// The summary of the ticks that ran before a mid-run failure, if the run got that far.
    pub fn partial_summary(&self) -> Option<&PlantSummary> {
        match self {
            NodeError::ServoStoppedAnswering { summary, .. }
            | NodeError::ServoVanished { summary, .. } => Some(summary),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_class_has_its_exit_code() {
        let range = NodeError::from(ArgError::range("--spin-margin-us", 30000, "0..=25000"));
        assert_eq!(range.exit_code(), ExitCode::BadInput);
        assert_eq!(
            range.to_string(),
            "--spin-margin-us 30000 is outside 0..=25000"
        );
        let no = NodeError::NoServo {
            instance: "bench".into(),
            timeout_s: 10.0,
        };
        assert_eq!(no.exit_code(), ExitCode::Peer);
        assert_eq!(
            no.to_string(),
            "no servo-node is ready on instance `bench` after 10 s"
        );
        let bad = wire::Instance::new("a/b").unwrap_err();
        assert_eq!(NodeError::from(bad).exit_code(), ExitCode::BadInput);
        let mismatch = WireError::ContractMismatch {
            service: "s".into(),
            ours: 1,
            theirs: "v2".into(),
            our_type: "a".into(),
            their_type: "b".into(),
        };
        assert_eq!(NodeError::from(mismatch).exit_code(), ExitCode::Contract);
        assert_eq!(NodeError::Setup("x".into()).exit_code(), ExitCode::Failure);
    }
}
