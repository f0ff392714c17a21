//! A fake plant: the plant's ports ([`PlantPorts`]) in the test's own thread, for tests of
//! the servo that must not depend on the drive model (servo-node never sees one).

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use wire::{Command, Instance, PositionSample, SeekRequest};

use crate::plant::PlantPorts;
use crate::seek::{Confirm, SeekPorts};
use crate::services::{create_node, Ipc};

/// The plant side of the contract, as a test needs it.
pub struct FakePlant {
    ports: PlantPorts,
    seek: SeekPorts,
    pending: VecDeque<Command>,
    _node: Node<Ipc>,
}

impl FakePlant {
    /// Opens the plant's services and ports on `inst` (its own node, `testplant`), with
    /// the command event listener, and a seek sender's.
    pub fn new(inst: &Instance) -> Self {
        let node = create_node("testplant", inst).unwrap();
        let ports = PlantPorts::open(&node, inst, true).unwrap();
        let seek = SeekPorts::open(&node, inst, Confirm::No).unwrap();
        Self {
            ports,
            seek,
            pending: VecDeque::new(),
            _node: node,
        }
    }

    /// Waits until the servo's `Command` publisher exists (it creates it last).
    pub fn wait_ready(&self, timeout: Duration) {
        let t0 = Instant::now();
        while !self.ports.servo_present() {
            assert!(t0.elapsed() < timeout, "the servo never became ready");
            std::thread::sleep(Duration::from_millis(2));
        }
        self.ports.update_connections().unwrap();
        self.seek.update_connections().unwrap();
    }

    /// Publishes a sample as it is (no stamp) without notifying the event.
    pub fn publish_silent(&self, s: PositionSample) {
        self.ports.sample_pub.send_copy(s).unwrap();
    }

    /// Notifies the sample event.
    pub fn notify(&self) {
        self.ports.sample_notifier.notify().unwrap();
    }

    /// Publishes a sample and notifies the event.
    pub fn publish(&self, s: PositionSample) {
        self.publish_silent(s);
        self.notify();
    }

    /// Sends a seek request (the plant's node also has a reference publisher).
    pub fn seek(&self, yr_um: f64, at_seq: u64) {
        self.seek
            .send(SeekRequest {
                request_id: 0,
                yr_um,
                at_seq,
            })
            .unwrap();
    }

    /// Whether no command waits now (none pending, none in the subscriber).
    pub fn no_command_waiting(&mut self) -> bool {
        while let Some(c) = self.ports.receive_command().unwrap() {
            self.pending.push_back(c);
        }
        self.pending.is_empty()
    }

    /// The next command, waiting on the command event.
    pub fn next_command(&mut self, timeout: Duration) -> Option<Command> {
        let t0 = Instant::now();
        loop {
            while let Some(c) = self.ports.receive_command().unwrap() {
                self.pending.push_back(c);
            }
            if let Some(c) = self.pending.pop_front() {
                return Some(c);
            }
            if t0.elapsed() > timeout {
                return None;
            }
            self.ports
                .wait_command_event(Duration::from_millis(5))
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
