//! What the shim did: exact counts per direction and a bounded log of its actions, each
//! with the shim's tick and the frame's kind, so that a test can say which datagrams a
//! fault touched.

use std::fmt;

use dsa_protocol::{Kind, Message};

use super::config::WrongVersion;

/// A direction through the shim.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Direction {
    /// Host to board (commands, `Hello`, `Arm`, ...).
    HostToBoard,
    /// Board to host (samples, `HelloAck`, faults, ...).
    BoardToHost,
}

impl Direction {
    /// Both, host to board first.
    pub const BOTH: [Direction; 2] = [Direction::HostToBoard, Direction::BoardToHost];

    /// `host_to_board` or `board_to_host`, as in the configuration.
    pub const fn name(self) -> &'static str {
        match self {
            Direction::HostToBoard => "host_to_board",
            Direction::BoardToHost => "board_to_host",
        }
    }

    /// 0 or 1: the index of its counts, and the stream of its random numbers.
    pub const fn index(self) -> usize {
        self as usize
    }
}

/// One thing the shim did to one datagram (a datagram may see several: corrupted, then
/// delayed, then released).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Sent on at once, unchanged in timing (logged only with `log_forwarded`).
    Forwarded,
    /// Dropped by the `drop` draw.
    Dropped,
    /// Dropped because it arrived in the direction's blackout span.
    BlackedOut,
    /// One byte of its magic flipped (this byte index, 0 to 3).
    Corrupted {
        /// The flipped byte's offset.
        byte: u8,
    },
    /// A `Hello` rewritten to claim this version.
    WrongHello(WrongVersion),
    /// Held until the shim's clock reaches `due` (`None`: no `Sample` seen yet; due
    /// `delay_ticks` after the first).
    Delayed {
        /// The tick after whose `Sample` it is released.
        due: Option<u32>,
    },
    /// A delayed datagram sent (the log's tick is the release tick).
    Released,
    /// Held back to swap with the next datagram of its direction.
    HeldForReorder,
    /// A held-back datagram sent, after the next one.
    ReleasedAfterReorder,
    /// A second copy sent.
    Duplicated,
    /// Dropped: the delay queue was full.
    QueueFull,
    /// Not sent: no host has sent anything yet, so there is nowhere to send it.
    NoHost,
    /// The send failed (the kernel's error is not kept).
    SendFailed,
    /// Still held (delayed or for reorder) when the shim stopped: never sent.
    Stranded,
}

/// One log entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogEntry {
    /// The datagram's direction.
    pub direction: Direction,
    /// The datagram's place in its direction's arrival order, from 0.
    pub seq: u64,
    /// The shim's clock (the latest board `Sample` tick) when it acted; `None` before
    /// the first.
    pub tick: Option<u32>,
    /// The frame's kind as it arrived, `None` if it did not decode.
    pub kind: Option<Kind>,
    /// The tick the frame is about, as it arrived: a `Sample`'s or `Stats`' `tick`, a
    /// `Command`'s `for_tick`, a `Fault`'s `tick`; `None` for other kinds.
    pub frame_tick: Option<u32>,
    /// What the shim did.
    pub action: Action,
}

impl fmt::Display for LogEntry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let opt = |t: Option<u32>| t.map_or_else(|| "-".to_string(), |t| t.to_string());
        write!(
            f,
            "{} #{} tick {} {} (frame tick {}): {:?}",
            self.direction.name(),
            self.seq,
            opt(self.tick),
            self.kind.map_or("undecodable", Kind::name),
            opt(self.frame_tick),
            self.action
        )
    }
}

/// The tick a message is about ([`LogEntry::frame_tick`]).
pub(crate) fn frame_tick(message: &Message) -> Option<u32> {
    match message {
        Message::Sample(m) => Some(m.tick),
        Message::Command(m) => Some(m.for_tick),
        Message::Fault(m) => Some(m.tick),
        Message::Stats(m) => Some(m.tick),
        _ => None,
    }
}

/// Exact counts of one direction. Every datagram received ends in exactly one of
/// `dropped`, `blacked_out`, `queue_full`, `stranded` or a send attempt, and every send
/// attempt (with `duplicated` extra copies) in one of `forwarded`, `no_host`,
/// `send_failed` ([`DirectionCounts::balances`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DirectionCounts {
    /// Datagrams received.
    pub received: u64,
    /// Copies sent on (including duplicates and released ones).
    pub forwarded: u64,
    /// Dropped by the `drop` draw.
    pub dropped: u64,
    /// Dropped in the blackout span.
    pub blacked_out: u64,
    /// Corrupted.
    pub corrupted: u64,
    /// `Hello`s rewritten to another version.
    pub wrong_hello: u64,
    /// Put in the delay queue.
    pub delayed: u64,
    /// Taken from the delay queue and sent.
    pub released: u64,
    /// Held back for a swap.
    pub reordered: u64,
    /// Extra copies.
    pub duplicated: u64,
    /// Dropped because the delay queue was full.
    pub queue_full: u64,
    /// Not sent: no host known yet.
    pub no_host: u64,
    /// Sends the kernel refused.
    pub send_failed: u64,
    /// Held when the shim stopped.
    pub stranded: u64,
    /// Longer than the shim's slot ([`super::SLOT_LEN`]): sent on cut to it (still longer
    /// than any frame, so still refused).
    pub truncated: u64,
}

impl DirectionCounts {
    /// Whether the counts add up (see the type's documentation); true for any counts the
    /// shim reports after `stop`.
    pub fn balances(&self) -> bool {
        self.received + self.duplicated
            == self.forwarded
                + self.dropped
                + self.blacked_out
                + self.queue_full
                + self.stranded
                + self.no_host
                + self.send_failed
    }
}

/// The counts of both directions and of what was neither.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ShimCounts {
    /// Host to board.
    pub host_to_board: DirectionCounts,
    /// Board to host.
    pub board_to_host: DirectionCounts,
    /// Datagrams on the board side from another address than the board (not forwarded).
    pub foreign: u64,
    /// Receive errors other than "nothing waiting".
    pub recv_errors: u64,
    /// Log entries that did not fit in the log.
    pub log_overflow: u64,
}

impl ShimCounts {
    /// The counts of one direction.
    pub fn of(&self, direction: Direction) -> &DirectionCounts {
        match direction {
            Direction::HostToBoard => &self.host_to_board,
            Direction::BoardToHost => &self.board_to_host,
        }
    }

    pub(crate) fn of_mut(&mut self, direction: Direction) -> &mut DirectionCounts {
        match direction {
            Direction::HostToBoard => &mut self.host_to_board,
            Direction::BoardToHost => &mut self.board_to_host,
        }
    }
}

impl fmt::Display for ShimCounts {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for d in Direction::BOTH {
            let c = self.of(d);
            writeln!(
                f,
                "{}: received {}, forwarded {}, dropped {}, blacked out {}, corrupted {}, \
                 wrong hello {}, delayed {} (released {}), reordered {}, duplicated {}, \
                 queue full {}, no host {}, send failed {}, stranded {}, truncated {}",
                d.name(),
                c.received,
                c.forwarded,
                c.dropped,
                c.blacked_out,
                c.corrupted,
                c.wrong_hello,
                c.delayed,
                c.released,
                c.reordered,
                c.duplicated,
                c.queue_full,
                c.no_host,
                c.send_failed,
                c.stranded,
                c.truncated
            )?;
        }
        write!(
            f,
            "foreign {}, receive errors {}, log overflow {}",
            self.foreign, self.recv_errors, self.log_overflow
        )
    }
}

/// What [`super::ShimHandle::stop`] returns: the final counts and the log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShimReport {
    /// The counts.
    pub counts: ShimCounts,
    /// The log, in the order the actions happened (at most `log_capacity` entries).
    pub log: Vec<LogEntry>,
}

impl ShimReport {
    /// The log entries of one direction and action kind (`matches` picks the action).
    pub fn entries<'a>(
        &'a self,
        direction: Direction,
        matches: impl Fn(&Action) -> bool + 'a,
    ) -> impl Iterator<Item = &'a LogEntry> + 'a {
        self.log
            .iter()
            .filter(move |e| e.direction == direction && matches(&e.action))
    }
}
