//! A fake plant: the plant side of the contract in the test's own thread, for tests of
//! the servo that must not depend on the drive model (servo-node never sees one).

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use wire::services::{create_node, open_event, open_pubsub, Event, Ipc, PubSub, LOOP_BUFFER};
use wire::{Command, Instance, PositionSample, SeekRequest, Topic};

/// The plant side of the contract, as a test needs it.
pub struct FakePlant {
    command_svc: PubSub<Command>,
    sample_pub: Publisher<Ipc, PositionSample, ()>,
    sample_notifier: Notifier<Ipc>,
    command_sub: Subscriber<Ipc, Command, ()>,
    command_listener: Listener<Ipc>,
    seek_pub: Publisher<Ipc, SeekRequest, ()>,
    pending: VecDeque<Command>,
    _services: (PubSub<PositionSample>, PubSub<SeekRequest>, Event, Event),
    _node: Node<Ipc>,
}

impl FakePlant {
    /// Opens the plant's services and ports on `inst` (its own node, `testplant`).
    pub fn new(inst: &Instance) -> Self {
        let node = create_node("testplant", inst).unwrap();
        let sample_svc = open_pubsub::<PositionSample>(&node, inst).unwrap();
        let command_svc = open_pubsub::<Command>(&node, inst).unwrap();
        let reference_svc = open_pubsub::<SeekRequest>(&node, inst).unwrap();
        let sample_event = open_event(&node, inst, Topic::Sample).unwrap();
        let command_event = open_event(&node, inst, Topic::Command).unwrap();
        let command_sub = command_svc
            .subscriber_builder()
            .buffer_size(LOOP_BUFFER)
            .create()
            .unwrap();
        let command_listener = command_event.listener_builder().create().unwrap();
        let sample_pub = sample_svc.publisher_builder().create().unwrap();
        let sample_notifier = sample_event.notifier_builder().create().unwrap();
        let seek_pub = reference_svc.publisher_builder().create().unwrap();
        Self {
            command_svc,
            sample_pub,
            sample_notifier,
            command_sub,
            command_listener,
            seek_pub,
            pending: VecDeque::new(),
            _services: (sample_svc, reference_svc, sample_event, command_event),
            _node: node,
        }
    }

    /// Waits until the servo's `Command` publisher exists (it creates it last).
    pub fn wait_ready(&self, timeout: Duration) {
        let t0 = Instant::now();
        while self.command_svc.dynamic_config().number_of_publishers() == 0 {
            assert!(t0.elapsed() < timeout, "the servo never became ready");
            std::thread::sleep(Duration::from_millis(2));
        }
        self.sample_pub.update_connections().unwrap();
        self.seek_pub.update_connections().unwrap();
        self.sample_notifier.update_connections().unwrap();
    }

    /// Publishes a sample without notifying the event.
    pub fn publish_silent(&self, s: PositionSample) {
        self.sample_pub.send_copy(s).unwrap();
    }

    /// Notifies the sample event.
    pub fn notify(&self) {
        self.sample_notifier.notify().unwrap();
    }

    /// Publishes a sample and notifies the event.
    pub fn publish(&self, s: PositionSample) {
        self.publish_silent(s);
        self.notify();
    }

    /// Sends a seek request (the plant's node also has a reference publisher).
    pub fn seek(&self, yr_um: f64, at_seq: u64) {
        self.seek_pub
            .send_copy(SeekRequest {
                request_id: 0,
                yr_um,
                at_seq,
            })
            .unwrap();
    }

    /// Whether no command waits now (none pending, none in the subscriber).
    pub fn no_command_waiting(&mut self) -> bool {
        while let Some(c) = self.command_sub.receive().unwrap() {
            self.pending.push_back(*c);
        }
        self.pending.is_empty()
    }

    /// The next command, waiting on the command event.
    pub fn next_command(&mut self, timeout: Duration) -> Option<Command> {
        let t0 = Instant::now();
        loop {
            while let Some(c) = self.command_sub.receive().unwrap() {
                self.pending.push_back(*c);
            }
            if let Some(c) = self.pending.pop_front() {
                return Some(c);
            }
            if t0.elapsed() > timeout {
                return None;
            }
            self.command_listener
                .timed_wait(|_| {}, Duration::from_millis(5))
                .unwrap();
        }
    }

    /// The next command, which must answer sample `seq` (panics after 5 s).
    pub fn command_for(&mut self, seq: u64) -> Command {
        let c = self
            .next_command(Duration::from_secs(5))
            .unwrap_or_else(|| panic!("no command for sample {seq}"));
        assert_eq!(c.seq, seq, "the command does not answer its own sample");
        c
    }
}
