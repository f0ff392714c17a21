//! The servo's ports, created in the order the readiness contract needs, and the few
//! operations the loop makes on them: servo-node's, the fake servo's of the plant's
//! tests and the echo side of the bench's raw ping-pong.

use std::time::Duration;

use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::service::port_factory::PortFactory as _;
use wire::{Command, Instance, PositionSample, SeekRequest, ServoTelemetry, Topic};

use crate::error::{IpcError, TransportError};
use crate::services::{
    open_event, open_pubsub, port_error, Event, Ipc, PubSub, LOOP_BUFFER, REFERENCE_BUFFER,
};

/// What one drain of the sample subscriber found.
#[derive(Debug, Default, Clone, Copy)]
pub struct Drained {
    /// The sample to answer.
    pub newest: Option<PositionSample>,
    /// The first new sample received before it, if any (passed over).
    pub first_passed_over: Option<PositionSample>,
    /// Samples that were not new.
    pub stale: u64,
}

/// Every service and port of the servo, and its node. The `Command` publisher is created
/// last ([`ServoPorts::become_ready`]): its existence tells the plant and the launcher
/// that the servo is ready, its subscribers exist by then.
pub struct ServoPorts {
    instance: Instance,
    // Field order is drop order: the command publisher first (not ready any more), the
    // node last.
    command_pub: Option<Publisher<Ipc, Command, ()>>,
    sample_listener: Option<Listener<Ipc>>,
    command_notifier: Notifier<Ipc>,
    telemetry_pub: Publisher<Ipc, ServoTelemetry, ()>,
    sample_sub: Subscriber<Ipc, PositionSample, ()>,
    reference_sub: Subscriber<Ipc, SeekRequest, ()>,
    _events: (Option<Event>, Event),
    command_svc: PubSub<Command>,
    _telemetry_svc: PubSub<ServoTelemetry>,
    sample_svc: PubSub<PositionSample>,
    _reference_svc: PubSub<SeekRequest>,
    node: Node<Ipc>,
}

impl ServoPorts {
    /// Takes the servo's `node` (`servo.{instance}` for servo-node: see
    /// [`crate::services::create_node`]), opens the services and creates every port but
    /// the `Command` publisher. `listen`: also the sample event listener.
    pub fn open(node: Node<Ipc>, instance: &Instance, listen: bool) -> Result<Self, IpcError> {
        let inst = instance;
        let reference_svc = open_pubsub::<SeekRequest>(&node, inst)?;
        let sample_svc = open_pubsub::<PositionSample>(&node, inst)?;
        let telemetry_svc = open_pubsub::<ServoTelemetry>(&node, inst)?;
        let command_svc = open_pubsub::<Command>(&node, inst)?;
        let command_event = open_event(&node, inst, Topic::Command)?;
        let sample_event = if listen {
            Some(open_event(&node, inst, Topic::Sample)?)
        } else {
            None
        };
        let reference_sub = reference_svc
            .subscriber_builder()
            .buffer_size(REFERENCE_BUFFER)
            .create()
            .map_err(|e| port_error(inst, Topic::Reference, "subscriber", e))?;
        let sample_sub = sample_svc
            .subscriber_builder()
            .buffer_size(LOOP_BUFFER)
            .create()
            .map_err(|e| port_error(inst, Topic::Sample, "subscriber", e))?;
        let telemetry_pub = telemetry_svc
            .publisher_builder()
            .create()
            .map_err(|e| port_error(inst, Topic::Telemetry, "publisher", e))?;
        let command_notifier = command_event
            .notifier_builder()
            .create()
            .map_err(|e| port_error(inst, Topic::Command, "event notifier", e))?;
        let sample_listener = match &sample_event {
            Some(ev) => Some(
                ev.listener_builder()
                    .create()
                    .map_err(|e| port_error(inst, Topic::Sample, "event listener", e))?,
            ),
            None => None,
        };
        Ok(Self {
            instance: inst.clone(),
            command_pub: None,
            sample_listener,
            command_notifier,
            telemetry_pub,
            sample_sub,
            reference_sub,
            _events: (sample_event, command_event),
            command_svc,
            _telemetry_svc: telemetry_svc,
            sample_svc,
            _reference_svc: reference_svc,
            node,
        })
    }

    /// Creates the `Command` publisher (the servo is ready from now on) and connects
    /// every port to the peers already there.
    pub fn become_ready(&mut self) -> Result<(), IpcError> {
        let p = self
            .command_svc
            .publisher_builder()
            .create()
            .map_err(|e| port_error(&self.instance, Topic::Command, "publisher", e))?;
        let _ = self.reference_sub.update_connections();
        let _ = self.sample_sub.update_connections();
        let _ = self.telemetry_pub.update_connections();
        let _ = p.update_connections();
        self.command_pub = Some(p);
        Ok(())
    }

    /// Drains the sample subscriber: the last sample received for which `is_new` holds
    /// (the task's `is_new_sample`: newer than the last seen, or of a restarted plant),
    /// the first such one if it is another (passed over: the task counts the samples
    /// passed over from the seq gap, and needs the first for a plant's first sample), and
    /// how many others were stale (a repeat of the last seen).
    #[inline]
    pub fn newest_sample(
        &self,
        is_new: impl Fn(&PositionSample) -> bool,
    ) -> Result<Drained, TransportError> {
        let mut d = Drained::default();
        loop {
            match self.sample_sub.receive() {
                Ok(Some(s)) => {
                    let s = *s;
                    if is_new(&s) {
                        if let Some(prev) = d.newest {
                            d.first_passed_over.get_or_insert(prev);
                        }
                        d.newest = Some(s);
                    } else {
                        d.stale += 1;
                    }
                }
                Ok(None) => return Ok(d),
                Err(e) => {
                    return Err(TransportError::new(
                        "receiving a sample",
                        &self.instance,
                        Topic::Sample,
                        e,
                    ))
                }
            }
        }
    }

    /// The next sample in the subscriber's buffer, if any (a peer that answers every
    /// sample in order, as the fake servo does; the servo answers the newest:
    /// [`ServoPorts::newest_sample`]).
    #[inline]
    pub fn receive_sample(&self) -> Result<Option<PositionSample>, TransportError> {
        match self.sample_sub.receive() {
            Ok(s) => Ok(s.map(|s| *s)),
            Err(e) => Err(TransportError::new(
                "receiving a sample",
                &self.instance,
                Topic::Sample,
                e,
            )),
        }
    }

    /// The `Sample` subscriber itself, for a peer that measures iceoryx2 bare (the
    /// bench's raw ping-pong); the loop uses [`ServoPorts::newest_sample`].
    #[inline]
    pub fn sample_subscriber(&self) -> &Subscriber<Ipc, PositionSample, ()> {
        &self.sample_sub
    }

    /// The `Command` publisher itself once [`ServoPorts::become_ready`] created it, for a
    /// peer that measures iceoryx2 bare (no event notified); the loop uses
    /// [`ServoPorts::send_command`].
    #[inline]
    pub fn command_publisher(&self) -> Option<&Publisher<Ipc, Command, ()>> {
        self.command_pub.as_ref()
    }

    /// The next seek request waiting, if any.
    #[inline]
    pub fn receive_seek(&self) -> Result<Option<SeekRequest>, TransportError> {
        match self.reference_sub.receive() {
            Ok(r) => Ok(r.map(|r| *r)),
            Err(e) => Err(TransportError::new(
                "receiving a seek",
                &self.instance,
                Topic::Reference,
                e,
            )),
        }
    }

    /// Blocks on the sample event for at most `timeout` (only with a listener).
    #[inline]
    pub fn wait_sample_event(&self, timeout: Duration) -> Result<(), TransportError> {
        if let Some(l) = &self.sample_listener {
            l.timed_wait(|_| {}, timeout).map_err(|e| {
                TransportError::new(
                    "waiting for a sample event",
                    &self.instance,
                    Topic::Sample,
                    e,
                )
            })?;
        }
        Ok(())
    }

    /// Whether the servo waits on events (else it busy-polls).
    #[inline]
    pub fn listens(&self) -> bool {
        self.sample_listener.is_some()
    }

    /// Sends `command` and notifies the command event. The first thing done with a
    /// computed sample: telemetry follows.
    #[inline]
    pub fn send_command(&self, command: Command) -> Result<(), TransportError> {
        let inst = &self.instance;
        let p = self
            .command_pub
            .as_ref()
            .expect("become_ready creates the command publisher before the loop");
        let loan = p
            .loan_uninit()
            .map_err(|e| TransportError::new("loaning a command", inst, Topic::Command, e))?;
        loan.write_payload(command)
            .send()
            .map_err(|e| TransportError::new("sending a command", inst, Topic::Command, e))?;
        self.command_notifier
            .notify()
            .map_err(|e| TransportError::new("notifying a command", inst, Topic::Command, e))?;
        Ok(())
    }

    /// Sends the telemetry of one answered sample.
    #[inline]
    pub fn send_telemetry(&self, t: ServoTelemetry) -> Result<(), TransportError> {
        let inst = &self.instance;
        let loan = self
            .telemetry_pub
            .loan_uninit()
            .map_err(|e| TransportError::new("loaning telemetry", inst, Topic::Telemetry, e))?;
        loan.write_payload(t)
            .send()
            .map_err(|e| TransportError::new("sending telemetry", inst, Topic::Telemetry, e))?;
        Ok(())
    }

    /// Refreshes the reference subscriber's connections (a seek sender that appeared
    /// while no sample flows).
    #[inline]
    pub fn refresh_reference(&self) {
        let _ = self.reference_sub.update_connections();
    }

    /// Whether a plant still publishes samples (dead nodes are cleaned first: a plant
    /// that died holds its publisher until then).
    #[inline]
    pub fn plant_present(&self) -> bool {
        let _ = self.node.try_cleanup_dead_nodes();
        self.sample_svc.dynamic_config().number_of_publishers() > 0
    }
}
