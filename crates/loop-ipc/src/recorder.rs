//! The recorder's ports: one subscriber ([`Tap`]) on each topic of an instance, deep
//! enough to be drained in batches, which never slows the loop (safe overflow: a
//! recorder that falls behind loses its oldest messages and sees the gap in `seq`).
//!
//! The monitor opens all five ([`RecorderPorts`]); a probe that only counts the plant's
//! ticks opens the one [`Tap`] it reads, so that the loop's publishers deliver to no
//! subscriber nobody drains.

use iceoryx2::node::Node;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::ReceiveError;
use iceoryx2::sample::Sample;
use iceoryx2::service::port_factory::PortFactory as _;
use wire::{
    Command, Instance, Message, PlantTruth, PositionSample, SeekRequest, ServoTelemetry, WireError,
};

use crate::services::{open_pubsub, port_error, Ipc, PubSub, RECORDER_BUFFER, REFERENCE_BUFFER};

/// A subscriber of message `T` on one instance, with its service.
pub struct Tap<T: Message> {
    // Field order is drop order: the port before its service.
    sub: Subscriber<Ipc, T, ()>,
    svc: PubSub<T>,
}

impl<T: Message> Tap<T> {
    /// Opens the service of `T` on `instance` and a subscriber holding up to `buffer`
    /// messages (at most the topic's [`wire::Topic::max_buffer`]).
    pub fn open(node: &Node<Ipc>, instance: &Instance, buffer: usize) -> Result<Self, WireError> {
        Self::subscribe(open_pubsub::<T>(node, instance)?, instance, buffer)
    }

    fn subscribe(svc: PubSub<T>, instance: &Instance, buffer: usize) -> Result<Self, WireError> {
        let sub = svc
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| port_error(instance, T::TOPIC, "subscriber", e))?;
        Ok(Self { sub, svc })
    }

    /// The next message waiting, if any (iceoryx2's sample: read it in place).
    #[inline]
    pub fn receive(&self) -> Result<Option<Sample<Ipc, T, ()>>, ReceiveError> {
        self.sub.receive()
    }

    /// How many publishers the service has now (a plant on `sample`: it publishes one).
    #[inline]
    pub fn publishers(&self) -> usize {
        self.svc.dynamic_config().number_of_publishers()
    }
}

/// Every subscriber of a recorder: what the monitor drains.
pub struct RecorderPorts {
    /// `Sample` ([`RECORDER_BUFFER`] deep).
    pub sample: Tap<PositionSample>,
    /// `Command` ([`RECORDER_BUFFER`] deep).
    pub command: Tap<Command>,
    /// `Telemetry` ([`RECORDER_BUFFER`] deep).
    pub telemetry: Tap<ServoTelemetry>,
    /// `Truth` ([`RECORDER_BUFFER`] deep).
    pub truth: Tap<PlantTruth>,
    /// `Reference` ([`REFERENCE_BUFFER`] deep).
    pub reference: Tap<SeekRequest>,
    plant_was_there: bool,
}

impl RecorderPorts {
    /// Opens the five services of `instance`, then creates the subscribers.
    pub fn open(node: &Node<Ipc>, instance: &Instance) -> Result<Self, WireError> {
        let sample_svc = open_pubsub::<PositionSample>(node, instance)?;
        let command_svc = open_pubsub::<Command>(node, instance)?;
        let telemetry_svc = open_pubsub::<ServoTelemetry>(node, instance)?;
        let truth_svc = open_pubsub::<PlantTruth>(node, instance)?;
        let reference_svc = open_pubsub::<SeekRequest>(node, instance)?;
        // Before the subscribers exist: see `plant_was_there`.
        let plant_was_there = sample_svc.dynamic_config().number_of_publishers() > 0;
        Ok(Self {
            sample: Tap::subscribe(sample_svc, instance, RECORDER_BUFFER)?,
            command: Tap::subscribe(command_svc, instance, RECORDER_BUFFER)?,
            telemetry: Tap::subscribe(telemetry_svc, instance, RECORDER_BUFFER)?,
            truth: Tap::subscribe(truth_svc, instance, RECORDER_BUFFER)?,
            reference: Tap::subscribe(reference_svc, instance, REFERENCE_BUFFER)?,
            plant_was_there,
        })
    }

    /// Whether a plant published samples before the subscribers existed. Without one,
    /// every tick from 0 on is the recorder's to record, and one it misses is lost (a
    /// launcher starts the plant once it sees the subscribers).
    pub fn plant_was_there(&self) -> bool {
        self.plant_was_there
    }
}
