//! What the [`Board`](super::Board) hands out and keeps: its outbox, its setup, its
//! session and link, and the records and counts its summary lists.

use std::net::SocketAddr;

use dsa_protocol::messages::{FAULT_COMMAND_MISSES, FAULT_HOST_REQUEST, FAULT_WATCHDOG};
use dsa_protocol::Message;
use plant_node::Drive;
use serde::Serialize;

use super::OUTBOX_CAPACITY;

/// The datagrams one call produced, with their destinations, in order.
#[derive(Debug)]
pub struct Outbox {
    items: [Option<(Message, SocketAddr)>; OUTBOX_CAPACITY],
    len: usize,
    overflow: u64,
}

impl Default for Outbox {
    fn default() -> Self {
        Outbox {
            items: [None; OUTBOX_CAPACITY],
            len: 0,
            overflow: 0,
        }
    }
}

impl Outbox {
    /// An empty outbox.
    pub fn new() -> Outbox {
        Outbox::default()
    }

    pub(super) fn push(&mut self, message: Message, to: SocketAddr) {
        if self.len < OUTBOX_CAPACITY {
            self.items[self.len] = Some((message, to));
            self.len += 1;
        } else {
            self.overflow += 1;
        }
    }

    /// The datagrams in order, emptying the outbox.
    pub fn drain(&mut self) -> impl Iterator<Item = (Message, SocketAddr)> + '_ {
        let n = self.len;
        self.len = 0;
        self.items[..n].iter_mut().filter_map(Option::take)
    }

    /// How many are waiting.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether none is waiting.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Replies that did not fit (not sent).
    pub fn overflow(&self) -> u64 {
        self.overflow
    }
}

/// What a [`Board`](super::Board) is made of.
#[derive(Debug)]
pub struct BoardSetup {
    /// The drive (its protection gives M and the safe output).
    pub drive: Drive,
    /// Quiet before sample N ([`PlantTask::set_disturbances_from`](plant_node::task::PlantTask::set_disturbances_from)).
    pub disturbances_from_sample: u64,
    /// `HelloAck.board_id`.
    pub board_id: [u8; 16],
    /// The board tick of the first armed tick.
    pub first_tick: u32,
    /// W: armed ticks in a row without a valid datagram that trip the link watchdog.
    pub watchdog_ticks: u32,
    /// Virtual clock: the truth rows are marked lockstep.
    pub virtual_clock: bool,
}

/// The contract of an acknowledged `Hello`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Session {
    /// The host's address.
    pub peer: SocketAddr,
    /// Its session id.
    pub session_id: u64,
    /// The D it asked for.
    pub delay_periods: u32,
}

/// Where the board's session stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Link {
    /// No `Hello` accepted yet.
    Idle,
    /// A `Hello` accepted, not armed (also after `Disarm` and `Reset`).
    Acked(Session),
    /// Armed: ticking, pinned to the session's peer and id.
    Armed(Session),
}

/// Why the board stopped ticking.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Stopped {
    /// The host sent `Disarm`.
    Disarm,
    /// The host sent `Reset` (the latches cleared).
    Reset,
}

/// A latched fault, as the summary lists it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct FaultRecord {
    /// `FAULT_*` code.
    pub code: u16,
    /// Its name (`command-misses`, `watchdog`, `host-request`).
    pub name: &'static str,
    /// The board tick it latched at.
    pub tick: u32,
    /// The task's tick k (from 0 at the first Arm).
    pub k: u64,
}

/// A refused frame, as the summary lists it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Refusal {
    /// Who sent it.
    pub from: SocketAddr,
    /// The session it named (0 if none could be read).
    pub session_id: u64,
    /// The `Reject` reason code sent.
    pub reason_code: u16,
    /// What was asked (Ts or Td, ns; D, periods; the major or schema hash found; the
    /// session for `UnknownSession` and `Busy`).
    pub asked: u64,
    /// What the board runs (Ts or Td, ns; the largest D, or the D it already runs; its
    /// major or schema hash; its session, 0 if none).
    pub supported: u64,
}

/// The summary's name of a `Fault` code.
pub(super) fn fault_name(code: u16) -> &'static str {
    match code {
        FAULT_COMMAND_MISSES => "command-misses",
        FAULT_WATCHDOG => "watchdog",
        FAULT_HOST_REQUEST => "host-request",
        _ => "other",
    }
}

/// The board's own counts (the task keeps the tick counts).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct BoardCounts {
    /// Commands for a tick before the first armed tick, dropped.
    pub stale: u64,
    /// Commands received while the outputs were forced safe (link watchdog, host
    /// request) until `Reset`, not applied.
    pub withheld: u64,
    /// Commands for a tick older than one already received.
    pub out_of_order: u64,
    /// Frames a host never sends (`HelloAck`, `Sample`, `Fault`) received while armed.
    pub unexpected_kind: u64,
    /// Commands received while not armed, dropped.
    pub unarmed_commands: u64,
    /// Link-watchdog trips (W ticks without a valid datagram).
    pub link_watchdog_trips: u64,
    /// `SAFE_STATE_REQUEST` commands.
    pub host_requests: u64,
    /// `HelloAck`s sent.
    pub hello_acks: u64,
    /// `Reject`s sent.
    pub rejects: u64,
    /// `Fault`s sent.
    pub faults_sent: u64,
    /// `Stats` sent.
    pub stats_sent: u64,
    /// Arms (ticking started).
    pub arms: u64,
    /// Faults beyond [`FAULT_LOG_CAPACITY`](super::FAULT_LOG_CAPACITY).
    pub faults_dropped: u64,
    /// Refusals beyond [`REFUSAL_LOG_CAPACITY`](super::REFUSAL_LOG_CAPACITY).
    pub refusals_dropped: u64,
}
