//! Why a bridge run failed, and its exit code.

use node_runtime::{ArgError, ExitCode};

/// Why a bridge run failed.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// A knob is out of range (names the flag and the allowed range).
    #[error(transparent)]
    Arg(#[from] ArgError),
    /// The loop's ports (the plant side: the same ports plant-node opens) were refused.
    #[error(transparent)]
    Loop(#[from] loop_ipc::IpcError),
    /// A port of the loop failed mid-run.
    #[error(transparent)]
    Transport(#[from] loop_ipc::TransportError),
    /// The contract's services could not be opened.
    #[error(transparent)]
    Wire(#[from] wire::WireError),
    /// The UDP socket could not be bound.
    #[error(transparent)]
    Endpoint(#[from] bridge_link::EndpointError),
    /// UDP send or receive failed.
    #[error("UDP {op} to/from the board at {board}: {source}")]
    Udp {
        /// `send` or `recv`.
        op: &'static str,
        /// The board's address.
        board: std::net::SocketAddr,
        /// The kernel's error.
        source: std::io::Error,
    },
    /// No servo became ready within the peer timeout.
    #[error("no servo-node is ready on instance `{instance}` after {timeout_s} s")]
    NoServo {
        /// The instance.
        instance: String,
        /// The timeout, s.
        timeout_s: f64,
    },
    /// The board refused our Hello or a later frame (names its reason and both protocol
    /// versions).
    #[error(transparent)]
    LinkTest(#[from] bridge_link::LinkTestError),
    /// The board answered none of the link test's pings.
    #[error("the board at {board} answered none of {pings} Hellos (each waited {timeout_ms} ms)")]
    BoardSilent {
        /// The board's address.
        board: std::net::SocketAddr,
        /// Pings sent.
        pings: u32,
        /// Per-ping timeout, ms.
        timeout_ms: u64,
    },
    /// The link cannot carry the asked D (realtime); says which D would fit.
    #[error("the link to {board} cannot meet the contract: {verdict} ({})", too_slow_hint(*.required))]
    LinkTooSlow {
        /// The board's address.
        board: std::net::SocketAddr,
        /// The verdict, with the numbers.
        verdict: String,
        /// The smallest D that fits.
        required: u32,
    },
    /// The board sent no sample for the peer timeout while armed.
    #[error("the board at {board} sent no sample for {timeout_s} s after tick seq {last_seq:?}")]
    BoardStopped {
        /// The board's address.
        board: std::net::SocketAddr,
        /// The timeout, s.
        timeout_s: f64,
        /// The last sample's seq.
        last_seq: Option<u64>,
        /// The run so far.
        summary: Box<crate::BridgeSummary>,
    },
    /// The servo's command publisher disappeared mid-run; the board was asked for its
    /// safe state.
    #[error("servo-node on instance `{instance}` vanished at sample {seq}; the board was asked for its safe state")]
    ServoVanished {
        /// The instance.
        instance: String,
        /// The newest sample.
        seq: u64,
        /// The run so far.
        summary: Box<crate::BridgeSummary>,
    },
    /// The leaky error counter passed its limit: the bridge asked the board for its safe
    /// state and stopped (hm2_eth's `io_error`).
    #[error("link error counter passed its limit {limit} at sample {seq} ({errors} errors charged: lost samples, refused datagrams, held ticks); the board was asked for its safe state")]
    LinkFaulted {
        /// The limit.
        limit: u32,
        /// The newest sample.
        seq: u64,
        /// Errors charged so far.
        errors: u64,
        /// The run so far.
        summary: Box<crate::BridgeSummary>,
    },
    /// The link trace (`--trace`) could not be written.
    #[error("--trace {path}: {reason}")]
    Trace {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// The summary could not be written.
    #[error("--summary {path}: {source}")]
    Summary {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
}

/// The node shell's view: the message and the code.
impl node_shell::Failure for BridgeError {
    fn exit_code(&self) -> ExitCode {
        BridgeError::exit_code(self)
    }
}

impl BridgeError {
    /// The process exit status (`node_runtime::exit`'s table).
    pub fn exit_code(&self) -> ExitCode {
        match self {
            BridgeError::Arg(_) | BridgeError::LinkTooSlow { .. } => ExitCode::BadInput,
            BridgeError::Loop(e) => e.exit_code(),
            BridgeError::Wire(wire::WireError::ContractMismatch { .. }) => ExitCode::Contract,
            BridgeError::LinkTest(bridge_link::LinkTestError::Rejected(_)) => ExitCode::Contract,
            BridgeError::NoServo { .. }
            | BridgeError::BoardSilent { .. }
            | BridgeError::BoardStopped { .. }
            | BridgeError::ServoVanished { .. } => ExitCode::Peer,
            _ => ExitCode::Failure,
        }
    }

    /// The run's summary, for the failures that happened mid-run.
    pub fn summary(&self) -> Option<&crate::BridgeSummary> {
        match self {
            BridgeError::BoardStopped { summary, .. }
            | BridgeError::ServoVanished { summary, .. }
            | BridgeError::LinkFaulted { summary, .. } => Some(summary),
            _ => None,
        }
    }
}

/// What to do about a link that cannot carry the asked D: the D that would fit, if the
/// contract allows one.
fn too_slow_hint(required: u32) -> String {
    if required <= node_runtime::timing::MAX_DELAY_PERIODS {
        format!(
            "measure again, or run with --delay-periods {required} and the controller's \
             timing.delay_periods = {required}; --arm-anyway arms regardless"
        )
    } else {
        "measure again, or improve the link or the host (README: \"A tuned host\"); \
         --arm-anyway arms regardless"
            .to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_too_slow_link_names_a_d_to_run_only_when_the_contract_has_one() {
        let board = "127.0.0.1:7401".parse().unwrap();
        let e = |required| {
            BridgeError::LinkTooSlow {
                board,
                verdict: "D = 2 does not fit".into(),
                required,
            }
            .to_string()
        };
        assert!(e(3).contains("--delay-periods 3 and the controller's timing.delay_periods = 3"));
        let beyond = e(10);
        assert!(!beyond.contains("--delay-periods"), "{beyond}");
        assert!(beyond.contains("A tuned host") && beyond.contains("--arm-anyway"));
    }
}
