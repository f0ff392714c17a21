//! The plant's ports, opened before the first tick and dropped after the last:
//! plant-node's, bridge-node's (which takes the plant's place in front of a board), the
//! fake plant's of the servo's tests and the ping side of the bench's raw ping-pong (one
//! implementation of the plant side of the contract).

use core::time::Duration;

use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::PortFactory;
use wire::{Command, Instance, PlantTruth, PositionSample, Topic};

use crate::error::{IpcError, TransportError};
use crate::services::{open_event, open_pubsub, port_error, Ipc, PubSub, LOOP_BUFFER};

/// The shortest wait handed to iceoryx2's `timed_wait` (see
/// [`PlantPorts::wait_command_event`]).
pub const MIN_EVENT_WAIT: Duration = Duration::from_micros(1);

/// Every port of the plant: `Sample` and `Truth` publishers, the `Command` subscriber, the
/// `Sample` event notifier and, when waiting on events, the `Command` event listener.
pub struct PlantPorts {
    instance: Instance,
    /// `Sample` publisher (one per instance: the plant).
    pub sample_pub: Publisher<Ipc, PositionSample, ()>,
    /// `Truth` publisher.
    pub truth_pub: Publisher<Ipc, PlantTruth, ()>,
    /// `Command` subscriber.
    pub command_sub: Subscriber<Ipc, Command, ()>,
    /// `Sample` event notifier.
    pub sample_notifier: Notifier<Ipc>,
    /// `Command` event listener, when waiting on events.
    pub command_listener: Option<Listener<Ipc>>,
    command_service: PubSub<Command>,
}

impl PlantPorts {
    /// Opens the services of `instance` and creates the plant's ports.
    pub fn open(
        node: &iceoryx2::node::Node<Ipc>,
        instance: &Instance,
        listen: bool,
    ) -> Result<Self, IpcError> {
        let sample_service = open_pubsub::<PositionSample>(node, instance)?;
        let truth_service = open_pubsub::<PlantTruth>(node, instance)?;
        let command_service = open_pubsub::<Command>(node, instance)?;
        let sample_event = open_event(node, instance, Topic::Sample)?;
        let sample_pub = sample_service
            .publisher_builder()
            .create()
            .map_err(|e| match e {
                // The sample service takes one publisher: the plant of the instance.
                PublisherCreateError::ExceedsMaxSupportedPublishers => IpcError::PlantBusy {
                    instance: instance.to_string(),
                },
                e => port_error(instance, Topic::Sample, "publisher", e).into(),
            })?;
        let truth_pub = truth_service
            .publisher_builder()
            .create()
            .map_err(|e| port_error(instance, Topic::Truth, "publisher", e))?;
        let command_sub = command_service
            .subscriber_builder()
            .buffer_size(LOOP_BUFFER)
            .create()
            .map_err(|e| port_error(instance, Topic::Command, "subscriber", e))?;
        let sample_notifier = sample_event
            .notifier_builder()
            .create()
            .map_err(|e| port_error(instance, Topic::Sample, "event notifier", e))?;
        let command_listener = if listen {
            let command_event = open_event(node, instance, Topic::Command)?;
            Some(
                command_event
                    .listener_builder()
                    .create()
                    .map_err(|e| port_error(instance, Topic::Command, "event listener", e))?,
            )
        } else {
            None
        };
        Ok(Self {
            instance: instance.clone(),
            sample_pub,
            truth_pub,
            command_sub,
            sample_notifier,
            command_listener,
            command_service,
        })
    }

    /// Whether a servo is ready: it creates its command publisher last, so one publisher
    /// on `Command` means all its ports exist.
    #[inline]
    pub fn servo_present(&self) -> bool {
        self.command_service.dynamic_config().number_of_publishers() >= 1
    }

    /// Connects every port to the peers that appeared since it was created.
    #[inline]
    pub fn update_connections(&self) -> Result<(), TransportError> {
        let inst = &self.instance;
        let fail = |topic, e| TransportError::new("update_connections", inst, topic, e);
        self.sample_pub
            .update_connections()
            .map_err(|e| fail(Topic::Sample, e))?;
        self.truth_pub
            .update_connections()
            .map_err(|e| fail(Topic::Truth, e))?;
        self.command_sub
            .update_connections()
            .map_err(|e| fail(Topic::Command, e))?;
        self.sample_notifier
            .update_connections()
            .map_err(|e| fail(Topic::Sample, e))?;
        // A listener has no connections to update: notifiers reach it.
        Ok(())
    }

    /// Sends sample `msg`, stamping `published_ns` just before the send; notifies the
    /// sample event. Returns the stamp.
    #[inline]
    pub fn publish_sample(&self, mut msg: PositionSample) -> Result<(u64, u64), TransportError> {
        let inst = &self.instance;
        let uninit = self
            .sample_pub
            .loan_uninit()
            .map_err(|e| TransportError::new("loan", inst, Topic::Sample, e))?;
        let published_ns = node_runtime::clock::monotonic_ns();
        msg.published_ns = published_ns;
        uninit
            .write_payload(msg)
            .send()
            .map_err(|e| TransportError::new("send", inst, Topic::Sample, e))?;
        let sent_ns = node_runtime::clock::monotonic_ns();
        self.sample_notifier
            .notify()
            .map_err(|e| TransportError::new("notify", inst, Topic::Sample, e))?;
        Ok((published_ns, sent_ns))
    }

    /// Sends the truth of one tick.
    #[inline]
    pub fn publish_truth(&self, truth: PlantTruth) -> Result<(), TransportError> {
        let inst = &self.instance;
        self.truth_pub
            .loan_uninit()
            .map_err(|e| TransportError::new("loan", inst, Topic::Truth, e))?
            .write_payload(truth)
            .send()
            .map_err(|e| TransportError::new("send", inst, Topic::Truth, e))?;
        Ok(())
    }

    /// The next command in the subscriber's buffer, if any.
    #[inline]
    pub fn receive_command(&self) -> Result<Option<Command>, TransportError> {
        match self.command_sub.receive() {
            Ok(Some(sample)) => Ok(Some(*sample)),
            Ok(None) => Ok(None),
            Err(e) => Err(TransportError::new(
                "receive",
                &self.instance,
                Topic::Command,
                e,
            )),
        }
    }

    /// Blocks on the command event for at most `timeout` (returns early on a notification
    /// or a signal). Only called when the listener exists.
    ///
    /// iceoryx2 0.10 waits with `SO_RCVTIMEO`, whose timeout is whole microseconds
    /// (truncated) and where 0 means "no timeout": a wait shorter than 1 µs would block
    /// until the next notification, maybe forever. Such a wait returns at once instead
    /// (the caller polls again).
    #[inline]
    pub fn wait_command_event(&self, timeout: Duration) -> Result<(), TransportError> {
        let Some(listener) = &self.command_listener else {
            return Ok(());
        };
        if timeout < MIN_EVENT_WAIT {
            core::hint::spin_loop();
            return Ok(());
        }
        match listener.timed_wait(|_| {}, timeout) {
            Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(()),
            Err(e) => Err(TransportError::new(
                "timed_wait",
                &self.instance,
                Topic::Command,
                e,
            )),
        }
    }
}
