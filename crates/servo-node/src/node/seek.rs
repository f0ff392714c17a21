//! Seek requests to a running servo: what `servo-node seek` does, and what a launcher or
//! a test can keep open to send a whole schedule.
//!
//! iceoryx2 connects lazily: a subscriber maps a publisher's memory only when it next
//! looks at its connections while that publisher exists. A request whose publisher is
//! gone before the servo connected is lost. So a sender stays until it knows its
//! requests were taken: a `ServoTelemetry` whose `received_ns` is later than the last
//! send proves that the servo drained its reference subscriber after the request was
//! there (it does so at every sample). A servo that answers no samples (no plant yet)
//! refreshes its connections every [`super::IDLE_REFRESH`] (at most
//! [`super::EVENT_WAIT_SLICE`] with `--wait event`), after which the requests wait in its
//! subscriber even when the sender is gone; [`SEEK_LINGER`] covers that.

use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use loop_ipc::services::{create_node, Ipc};
use loop_ipc::{Confirm, SeekPorts};
use node_runtime::clock::monotonic_ns;
use wire::{Instance, SeekRequest};

use super::NodeError;

/// How long [`SeekSender::finish`] waits, at most, for the servo to take the requests
/// when it answers no samples (several times its slowest connection refresh).
pub const SEEK_LINGER: Duration = Duration::from_millis(250);

/// An open line to the servo of one instance, for seek requests.
pub struct SeekSender {
    ports: SeekPorts,
    last_sent_ns: Option<u64>,
    next_id: u64,
    _node: Node<Ipc>,
}

impl SeekSender {
    /// Waits up to `timeout` for a servo to be ready on `instance` (its `Command`
    /// publisher exists and the `Reference` service has a subscriber); no servo by then is
    /// [`NodeError::NoServo`] (exit 3).
    pub fn connect(instance: &Instance, timeout: Duration) -> Result<Self, NodeError> {
        let node = create_node("seek", instance)?;
        // The telemetry subscriber before the first request, so that the servo's next
        // telemetry reaches it.
        let ports = SeekPorts::open(&node, instance, Confirm::Telemetry)?;
        let deadline = Instant::now() + timeout;
        while !ports.servo_listens() || !ports.servo_ready() {
            if Instant::now() >= deadline {
                return Err(NodeError::NoServo {
                    instance: instance.to_string(),
                    timeout_s: timeout.as_secs_f64(),
                });
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        let _ = ports.update_connections();
        Ok(Self {
            ports,
            last_sent_ns: None,
            next_id: u64::from(std::process::id()) << 32,
            _node: node,
        })
    }

    /// Sends one request: seek to `yr_um` at the first sample with seq ≥ `at_seq` (0: the
    /// next sample). A non-finite `yr_um` is refused here ([`NodeError::Arg`]).
    pub fn send(&mut self, yr_um: f64, at_seq: u64) -> Result<(), NodeError> {
        check_target(yr_um)?;
        let request = SeekRequest {
            request_id: self.next_id,
            yr_um,
            at_seq,
        };
        self.ports.send(request)?;
        self.next_id = self.next_id.wrapping_add(1);
        self.last_sent_ns = Some(monotonic_ns());
        Ok(())
    }

    /// Whether the servo has taken every request sent so far (see the module doc).
    pub fn taken(&self) -> bool {
        let Some(sent_ns) = self.last_sent_ns else {
            return true;
        };
        self.ports.telemetry_after(sent_ns)
    }

    /// Closes the line once the servo has taken the requests, or after `linger`; says
    /// whether it saw them taken.
    pub fn finish(self, linger: Duration) -> bool {
        let deadline = Instant::now() + linger;
        loop {
            if self.taken() {
                return true;
            }
            if Instant::now() >= deadline {
                return false;
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }
}

fn check_target(yr_um: f64) -> Result<(), NodeError> {
    if yr_um.is_finite() {
        Ok(())
    } else {
        Err(node_runtime::ArgError::invalid(
            "YR_UM",
            format!("{yr_um} is not finite (allowed: any finite position in µm)"),
        )
        .into())
    }
}

/// Sends one seek request to the servo of `instance` (`servo-node seek`): move to
/// `yr_um` at the first sample with seq ≥ `at_seq` (0: the next sample). Waits up to
/// `timeout` for a servo to be ready, then until it has taken the request or for
/// [`SEEK_LINGER`].
///
/// A non-finite `yr_um` is refused ([`NodeError::Arg`], exit 2) before anything is
/// opened; no servo in time is [`NodeError::NoServo`] (exit 3).
pub fn send_seek(
    instance: &Instance,
    yr_um: f64,
    at_seq: u64,
    timeout: Duration,
) -> Result<(), NodeError> {
    check_target(yr_um)?;
    let mut sender = SeekSender::connect(instance, timeout)?;
    sender.send(yr_um, at_seq)?;
    sender.finish(SEEK_LINGER);
    Ok(())
}
