//! The shim's decisions, apart from its sockets: datagrams in (with their direction),
//! datagrams out through a [`Sink`], every buffer preallocated. Deterministic: the same
//! datagrams in the same order give the same output and the same log.

use dsa_protocol::{decode, tick_delta, Kind, Message};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::config::{Faults, ShimConfig, WrongVersion};
use super::log::{frame_tick, Action, Direction, LogEntry, ShimCounts};
use super::SLOT_LEN;

/// Where the engine's datagrams go.
pub(crate) trait Sink {
    /// Sends one datagram in `direction`.
    fn send(&mut self, direction: Direction, datagram: &[u8]) -> Result<(), SendFailure>;
}

/// Why a [`Sink`] did not send.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SendFailure {
    /// No host address known yet.
    NoHost,
    /// The kernel refused it.
    Failed,
}

/// One datagram as the shim holds it.
#[derive(Clone)]
struct Slot {
    bytes: [u8; SLOT_LEN],
    len: usize,
    direction: Direction,
    seq: u64,
    kind: Option<Kind>,
    frame_tick: Option<u32>,
    duplicate: bool,
}

/// A delayed datagram.
struct Held {
    slot: Slot,
    due: Option<u32>,
}

/// The decisions of one datagram, drawn in this order.
struct Draws {
    drop: bool,
    corrupt: bool,
    wrong_hello: bool,
    delay: bool,
    reorder: bool,
    duplicate: bool,
    corrupt_byte: u8,
}

impl Draws {
    fn draw(rng: &mut ChaCha8Rng, f: &Faults) -> Draws {
        // Every draw is made whatever the rates, so the stream stays aligned.
        let mut p = |rate: f64| rng.gen::<f64>() < rate;
        let drop = p(f.drop);
        let corrupt = p(f.corrupt);
        let wrong_hello = p(f.wrong_hello);
        let delay = p(f.delay);
        let reorder = p(f.reorder);
        let duplicate = p(f.duplicate);
        let corrupt_byte = (rng.next_u32() % 4) as u8;
        Draws {
            drop,
            corrupt,
            wrong_hello,
            delay,
            reorder,
            duplicate,
            corrupt_byte,
        }
    }
}

/// The random stream of a direction: ChaCha8 seeded with the seed, stream 0 for host to
/// board and 1 for board to host.
pub(crate) fn stream(seed: u64, direction: Direction) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(direction.index() as u64);
    rng
}

pub(crate) struct Engine {
    faults: [Faults; 2],
    rng: [ChaCha8Rng; 2],
    next_seq: [u64; 2],
    reorder: [Option<Slot>; 2],
    held: Vec<Held>,
    queue_capacity: usize,
    clock: Option<u32>,
    counts: ShimCounts,
    log: Vec<LogEntry>,
    log_capacity: usize,
    log_forwarded: bool,
}

impl Engine {
    /// An engine for a validated `config`; allocates its log and queue here, once.
    pub(crate) fn new(config: &ShimConfig) -> Engine {
        Engine {
            faults: [config.host_to_board, config.board_to_host],
            rng: Direction::BOTH.map(|d| stream(config.seed, d)),
            next_seq: [0; 2],
            reorder: [None, None],
            held: Vec::with_capacity(config.queue_capacity),
            queue_capacity: config.queue_capacity,
            clock: None,
            counts: ShimCounts::default(),
            log: Vec::with_capacity(config.log_capacity),
            log_capacity: config.log_capacity,
            log_forwarded: config.log_forwarded,
        }
    }

    pub(crate) fn counts(&self) -> &ShimCounts {
        &self.counts
    }

    /// A datagram arrived from `direction`'s sender; `len` is its length as sent (the
    /// first `min(len, SLOT_LEN)` bytes are in `bytes`).
    pub(crate) fn on_datagram(
        &mut self,
        direction: Direction,
        bytes: &[u8],
        len: usize,
        sink: &mut impl Sink,
    ) {
        let d = direction.index();
        let seq = self.next_seq[d];
        self.next_seq[d] += 1;
        let counts = self.counts.of_mut(direction);
        counts.received += 1;
        let kept = len.min(SLOT_LEN).min(bytes.len());
        if len > SLOT_LEN {
            counts.truncated += 1;
        }
        let decoded = if len <= SLOT_LEN {
            decode(&bytes[..kept]).ok()
        } else {
            None
        };
        let mut slot = Slot {
            bytes: [0; SLOT_LEN],
            len: kept,
            direction,
            seq,
            kind: decoded.map(|f| f.message.kind()),
            frame_tick: decoded.and_then(|f| frame_tick(&f.message)),
            duplicate: false,
        };
        slot.bytes[..kept].copy_from_slice(&bytes[..kept]);
        let sample_tick = match (direction, decoded.map(|f| f.message)) {
            (Direction::BoardToHost, Some(Message::Sample(s))) => Some(s.tick),
            _ => None,
        };
        if let Some(tick) = sample_tick {
            self.advance_clock(tick);
        }
        let faults = self.faults[d];
        let draws = Draws::draw(&mut self.rng[d], &faults);
        let waiting = self.reorder[d].take();
        self.handle(slot, &faults, &draws, waiting.is_none(), sink);
        if let Some(earlier) = waiting {
            self.send(earlier, Action::ReleasedAfterReorder, sink);
        }
        if sample_tick.is_some() {
            self.release_due(sink);
        }
    }

    fn handle(
        &mut self,
        mut slot: Slot,
        faults: &Faults,
        draws: &Draws,
        may_hold: bool,
        sink: &mut impl Sink,
    ) {
        let direction = slot.direction;
        if let (Some(blackout), Some(tick)) = (faults.blackout, self.clock) {
            if blackout.covers(tick) {
                self.counts.of_mut(direction).blacked_out += 1;
                self.log(&slot, Action::BlackedOut);
                return;
            }
        }
        if draws.drop {
            self.counts.of_mut(direction).dropped += 1;
            self.log(&slot, Action::Dropped);
            return;
        }
        if draws.wrong_hello && slot.kind == Some(Kind::Hello) {
            rewrite_version(&mut slot.bytes, faults.wrong_hello_as);
            self.counts.of_mut(direction).wrong_hello += 1;
            self.log(&slot, Action::WrongHello(faults.wrong_hello_as));
        }
        if draws.corrupt && slot.len > 0 {
            let byte = usize::from(draws.corrupt_byte).min(slot.len - 1);
            slot.bytes[byte] ^= 0xFF;
            self.counts.of_mut(direction).corrupted += 1;
            self.log(&slot, Action::Corrupted { byte: byte as u8 });
        }
        slot.duplicate = draws.duplicate;
        if draws.delay {
            if self.held.len() >= self.queue_capacity {
                self.counts.of_mut(direction).queue_full += 1;
                self.log(&slot, Action::QueueFull);
                return;
            }
            let due = self.clock.map(|t| t.wrapping_add(faults.delay_ticks));
            self.counts.of_mut(direction).delayed += 1;
            self.log(&slot, Action::Delayed { due });
            self.held.push(Held { slot, due });
            return;
        }
        if draws.reorder && may_hold {
            self.counts.of_mut(direction).reordered += 1;
            self.log(&slot, Action::HeldForReorder);
            self.reorder[direction.index()] = Some(slot);
            return;
        }
        self.send(slot, Action::Forwarded, sink);
    }

    /// The clock moves to `tick`; delayed datagrams that waited for a first clock get
    /// their due tick.
    fn advance_clock(&mut self, tick: u32) {
        if self.clock.is_none() {
            for held in &mut self.held {
                if held.due.is_none() {
                    let ticks = self.faults[held.slot.direction.index()].delay_ticks;
                    held.due = Some(tick.wrapping_add(ticks));
                }
            }
        }
        self.clock = Some(tick);
    }

    /// Sends every delayed datagram whose tick has come, in arrival order.
    fn release_due(&mut self, sink: &mut impl Sink) {
        let Some(now) = self.clock else { return };
        let mut i = 0;
        while i < self.held.len() {
            let due = self.held[i]
                .due
                .is_some_and(|due| tick_delta(now, due) >= 0);
            if due {
                let held = self.held.remove(i);
                self.counts.of_mut(held.slot.direction).released += 1;
                self.send(held.slot, Action::Released, sink);
            } else {
                i += 1;
            }
        }
    }

    /// Sends `slot` (twice if it drew a duplicate), logging `action` first.
    fn send(&mut self, slot: Slot, action: Action, sink: &mut impl Sink) {
        if action != Action::Forwarded || self.log_forwarded {
            self.log(&slot, action);
        }
        let copies = if slot.duplicate { 2 } else { 1 };
        for copy in 0..copies {
            if copy == 1 {
                self.counts.of_mut(slot.direction).duplicated += 1;
                self.log(&slot, Action::Duplicated);
            }
            let result = sink.send(slot.direction, &slot.bytes[..slot.len]);
            let counts = self.counts.of_mut(slot.direction);
            match result {
                Ok(()) => counts.forwarded += 1,
                Err(SendFailure::NoHost) => {
                    counts.no_host += 1;
                    self.log(&slot, Action::NoHost);
                }
                Err(SendFailure::Failed) => {
                    counts.send_failed += 1;
                    self.log(&slot, Action::SendFailed);
                }
            }
        }
    }

    /// Ends the run: whatever is still held is counted and logged as stranded.
    pub(crate) fn finish(mut self) -> (ShimCounts, Vec<LogEntry>) {
        let reordered = [self.reorder[0].take(), self.reorder[1].take()];
        for slot in reordered.into_iter().flatten() {
            self.counts.of_mut(slot.direction).stranded += 1;
            self.log(&slot, Action::Stranded);
        }
        let held = std::mem::take(&mut self.held);
        for h in held {
            self.counts.of_mut(h.slot.direction).stranded += 1;
            self.log(&h.slot, Action::Stranded);
        }
        (self.counts, self.log)
    }

    fn log(&mut self, slot: &Slot, action: Action) {
        if self.log.len() >= self.log_capacity {
            self.counts.log_overflow += 1;
            return;
        }
        self.log.push(LogEntry {
            direction: slot.direction,
            seq: slot.seq,
            tick: self.clock,
            kind: slot.kind,
            frame_tick: slot.frame_tick,
            action,
        });
    }
}

/// Writes `version` into a frame's header (PROTOCOL.md, "Header": major at byte 4, the
/// schema hash at bytes 6..10, little-endian); the rest of the frame stays as it was.
pub(crate) fn rewrite_version(frame: &mut [u8], version: WrongVersion) {
    match version {
        WrongVersion::Major(major) => frame[4] = major,
        WrongVersion::SchemaHash(hash) => frame[6..10].copy_from_slice(&hash.to_le_bytes()),
    }
}
