//! Why a port could not be set up, or failed mid-run, and the exit code of each class.

use node_runtime::ExitCode;
use wire::{Instance, Topic, WireError};

/// A port failed mid-run: a loan, send, receive, notify, wait or connection update.
/// Built only on the failure path (the hot path never formats anything).
#[derive(Debug, thiserror::Error)]
#[error("{operation} on `{service}` failed: {reason}")]
pub struct TransportError {
    /// What was attempted (`send`, `receiving a sample`, …).
    pub operation: &'static str,
    /// The service.
    pub service: String,
    /// iceoryx2's reason.
    pub reason: String,
}

impl TransportError {
    /// `operation` on `topic` of `instance` failed with iceoryx2's `e`.
    pub fn new(
        operation: &'static str,
        instance: &Instance,
        topic: Topic,
        e: impl core::fmt::Debug,
    ) -> Self {
        TransportError {
            operation,
            service: instance.service_name(topic),
            reason: format!("{e:?}"),
        }
    }
}

/// Why a role's ports could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// Setting up the node, a service or a port failed, or the service speaks another
    /// contract version.
    #[error(transparent)]
    Wire(#[from] WireError),
    /// Another plant already runs on the instance (the sample service takes one
    /// publisher).
    #[error("another plant-node is already running on instance `{instance}`: stop it, or use another --instance")]
    PlantBusy {
        /// The instance.
        instance: String,
    },
}

impl IpcError {
    /// The process exit code of this failure class: a contract mismatch, a busy
    /// instance, a bad instance name, or failure. (A [`TransportError`] is a failure.)
    pub fn exit_code(&self) -> ExitCode {
        match self {
            IpcError::Wire(w) => wire_exit_code(w),
            IpcError::PlantBusy { .. } => ExitCode::InstanceBusy,
        }
    }
}

/// The process exit code of a setup failure: contract mismatch (4), bad instance name
/// (2), busy instance, or failure (1).
pub fn wire_exit_code(e: &WireError) -> ExitCode {
    match e {
        WireError::ContractMismatch { .. } => ExitCode::Contract,
        WireError::BadInstance { .. } => ExitCode::BadInput,
        WireError::InstanceBusy { .. } => ExitCode::InstanceBusy,
        WireError::Service { .. } | WireError::Port { .. } | WireError::Node { .. } => {
            ExitCode::Failure
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_class_has_its_exit_code() {
        let inst = Instance::new("x").unwrap();
        let t = TransportError::new("send", &inst, Topic::Sample, "gone");
        assert_eq!(
            t.to_string(),
            "send on `hdd-servo/x/sample` failed: \"gone\""
        );
        let port = IpcError::from(WireError::Port {
            service: inst.service_name(Topic::Sample),
            port: "publisher",
            reason: "?".into(),
        });
        assert_eq!(port.exit_code(), ExitCode::Failure);
        let busy = IpcError::PlantBusy {
            instance: "x".into(),
        };
        assert_eq!(busy.exit_code(), ExitCode::InstanceBusy);
        let bad = IpcError::from(Instance::new("a b").unwrap_err());
        assert_eq!(bad.exit_code(), ExitCode::BadInput);
    }
}
