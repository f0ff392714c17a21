//! The seek sender's ports: a `Reference` publisher (up to 8 per instance: a launcher, a
//! CLI, tests), the `Command` service whose publisher says that the servo is ready, and,
//! for a sender that wants to know its requests were taken, a `Telemetry` subscriber.
//!
//! What to wait for and how long is the sender's (servo-node's `SeekSender`, the
//! launcher's schedule, a test): this is only the transport.

use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::service::port_factory::PortFactory as _;
use wire::{Command, Instance, SeekRequest, ServoTelemetry, Topic, WireError};

use crate::error::TransportError;
use crate::services::{open_pubsub, port_error, Ipc, PubSub, LOOP_BUFFER};

/// Whether a seek sender watches the servo's telemetry (to know its requests were
/// taken). A sender that never drains it must not subscribe: the servo would deliver
/// every telemetry to a full buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Confirm {
    /// A `Telemetry` subscriber, created before the `Reference` publisher, so that the
    /// servo's next telemetry after a request reaches it.
    Telemetry,
    /// No telemetry subscriber.
    No,
}

/// A line to the servo of one instance for seek requests.
pub struct SeekPorts {
    instance: Instance,
    // Field order is drop order: the ports before their services.
    publisher: Publisher<Ipc, SeekRequest, ()>,
    telemetry: Option<Subscriber<Ipc, ServoTelemetry, ()>>,
    reference_svc: PubSub<SeekRequest>,
    command_svc: PubSub<Command>,
    _telemetry_svc: Option<PubSub<ServoTelemetry>>,
}

impl SeekPorts {
    /// Opens the services of `instance` and creates the `Reference` publisher (and,
    /// with [`Confirm::Telemetry`], first the `Telemetry` subscriber).
    pub fn open(
        node: &Node<Ipc>,
        instance: &Instance,
        confirm: Confirm,
    ) -> Result<Self, WireError> {
        let reference_svc = open_pubsub::<SeekRequest>(node, instance)?;
        let command_svc = open_pubsub::<Command>(node, instance)?;
        let (telemetry_svc, telemetry) = match confirm {
            Confirm::Telemetry => {
                let svc = open_pubsub::<ServoTelemetry>(node, instance)?;
                let sub = svc
                    .subscriber_builder()
                    .buffer_size(LOOP_BUFFER)
                    .create()
                    .map_err(|e| port_error(instance, Topic::Telemetry, "subscriber", e))?;
                (Some(svc), Some(sub))
            }
            Confirm::No => (None, None),
        };
        let publisher = reference_svc
            .publisher_builder()
            .create()
            .map_err(|e| port_error(instance, Topic::Reference, "publisher", e))?;
        Ok(Self {
            instance: instance.clone(),
            publisher,
            telemetry,
            reference_svc,
            command_svc,
            _telemetry_svc: telemetry_svc,
        })
    }

    /// Whether a servo is ready: it creates its `Command` publisher last.
    pub fn servo_ready(&self) -> bool {
        self.command_svc.dynamic_config().number_of_publishers() > 0
    }

    /// Whether the `Reference` service has a subscriber (a servo, or a recorder).
    pub fn servo_listens(&self) -> bool {
        self.reference_svc.dynamic_config().number_of_subscribers() > 0
    }

    /// Connects the publisher and the telemetry subscriber (each tried) to the peers
    /// there now; the first failure.
    pub fn update_connections(&self) -> Result<(), TransportError> {
        let fail = |topic, e| TransportError::new("update_connections", &self.instance, topic, e);
        let publisher = self
            .publisher
            .update_connections()
            .map_err(|e| fail(Topic::Reference, e));
        let telemetry = match &self.telemetry {
            Some(t) => t
                .update_connections()
                .map_err(|e| fail(Topic::Telemetry, e)),
            None => Ok(()),
        };
        publisher.and(telemetry)
    }

    /// Sends one request.
    pub fn send(&self, request: SeekRequest) -> Result<(), TransportError> {
        self.publisher
            .send_copy(request)
            .map(|_| ())
            .map_err(|e| TransportError::new("sending a seek", &self.instance, Topic::Reference, e))
    }

    /// Drains the telemetry subscriber; whether any telemetry in it was received by the
    /// servo after `sent_ns` (its `received_ns`: proof that the servo drained its
    /// reference subscriber after a request sent at `sent_ns`). Always false without
    /// [`Confirm::Telemetry`].
    pub fn telemetry_after(&self, sent_ns: u64) -> bool {
        let mut after = false;
        if let Some(t) = &self.telemetry {
            while let Ok(Some(m)) = t.receive() {
                after |= m.received_ns > sent_ns;
            }
        }
        after
    }
}
