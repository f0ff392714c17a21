//! Why the servo node stopped with an error, and the exit code of each class.

use std::path::PathBuf;

use loop_ipc::{IpcError, TransportError};
use node_runtime::config_file::Source;
use node_runtime::{ArgError, ExitCode, TimingMismatch};
use wire::WireError;

use crate::ControllerConfigError;

/// Why the node stopped with an error. [`NodeError::exit_code`] gives the process exit
/// status.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// An argument is out of its range or unusable (exit 2); the text names it.
    #[error(transparent)]
    Arg(#[from] ArgError),
    /// The controller configuration was refused (exit 2).
    #[error("{}: {source}", controller_origin(.controller))]
    Controller {
        /// The `--controller` name or file, if one was given.
        controller: Option<Source>,
        /// What is wrong with it.
        #[source]
        source: ControllerConfigError,
    },
    /// The plant's first sample says another Ts or Td than the controller's (exit 2).
    #[error(transparent)]
    TimingMismatch(#[from] TimingMismatch),
    /// No sample came within `--peer-timeout-s` (exit 3).
    #[error("no plant-node published on instance `{instance}` in {timeout_s} s")]
    NoPlant {
        /// The instance.
        instance: String,
        /// The timeout, s.
        timeout_s: f64,
    },
    /// No servo listened within `seek --timeout-s` (exit 3).
    #[error("no servo-node listens on instance `{instance}` (waited {timeout_s} s)")]
    NoServo {
        /// The instance.
        instance: String,
        /// The timeout, s.
        timeout_s: f64,
    },
    /// Setting up the contract failed (exit 4 for a contract mismatch, 2 for a bad
    /// instance name, 1 otherwise).
    #[error(transparent)]
    Wire(#[from] WireError),
    /// The servo's ports were refused (exit codes as for [`NodeError::Wire`]).
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The transport failed mid-run: receive, send, notify, wait (exit 1).
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The trace or the summary could not be written (exit 1).
    #[error("cannot write the {what} {}: {reason}", .path.display())]
    Output {
        /// `trace` or `summary`.
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// Anything else (exit 1).
    #[error("{0}")]
    Other(String),
}

/// The node shell's view: the message and the code.
impl node_shell::Failure for NodeError {
    fn exit_code(&self) -> ExitCode {
        NodeError::exit_code(self)
    }
}

impl NodeError {
    /// The process exit status: bad input, peer absent, contract mismatch, or failure.
    pub fn exit_code(&self) -> ExitCode {
        match self {
            NodeError::Arg(_) | NodeError::Controller { .. } | NodeError::TimingMismatch(_) => {
                ExitCode::BadInput
            }
            NodeError::NoPlant { .. } | NodeError::NoServo { .. } => ExitCode::Peer,
            NodeError::Wire(e) => loop_ipc::wire_exit_code(e),
            NodeError::Ipc(e) => e.exit_code(),
            NodeError::Transport(_) => ExitCode::Failure,
            NodeError::Output { .. } | NodeError::Other(_) => ExitCode::Failure,
        }
    }
}

fn controller_origin(controller: &Option<Source>) -> String {
    match controller {
        Some(c) => format!("--controller {c}"),
        None => "controller".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wire::Instance;

    #[test]
    fn exit_codes_follow_the_contract() {
        let no_plant = NodeError::NoPlant {
            instance: "x".into(),
            timeout_s: 0.5,
        };
        assert_eq!(no_plant.exit_code(), ExitCode::Peer);
        let busy = NodeError::Wire(WireError::InstanceBusy {
            instance: "x".into(),
            holders: vec![],
        });
        assert_eq!(busy.exit_code(), ExitCode::InstanceBusy);
        assert_eq!(
            no_plant.to_string(),
            "no plant-node published on instance `x` in 0.5 s"
        );
        let mismatch = NodeError::Wire(WireError::ContractMismatch {
            service: "s".into(),
            ours: 1,
            theirs: "v2".into(),
            our_type: "a".into(),
            their_type: "b".into(),
        });
        assert_eq!(mismatch.exit_code(), ExitCode::Contract);
        assert_eq!(NodeError::Other("x".into()).exit_code(), ExitCode::Failure);
        assert_eq!(
            NodeError::Wire(Instance::new("a b").unwrap_err()).exit_code(),
            ExitCode::BadInput
        );
        let (plant, ctrl) = (
            node_runtime::LoopDelay::new(20e-6, 10e-6),
            node_runtime::LoopDelay::new(25e-6, 10e-6),
        );
        let t = NodeError::from(node_runtime::check_timing(plant, ctrl).unwrap_err());
        assert_eq!(t.exit_code(), ExitCode::BadInput);
    }
}
