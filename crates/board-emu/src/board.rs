//! [`Board`]: the board's protocol and drive as a socket-free state machine. A datagram
//! goes in ([`Board::on_datagram`]) and replies come out in an [`Outbox`]; a tick goes
//! in ([`Board::begin_tick`], [`Board::end_tick`]) and its `Sample`, `Fault` and `Stats`
//! come out. The clock and the socket are the adapter's ([`crate::run`](mod@crate::run)).
//!
//! Its parts: the session ([`Link`], `Hello`/`Arm`/`Disarm`/`Reset` in `session`),
//! the host's commands (`commands`), the drive ([`PlantTask`], with the drive's own
//! `node_runtime::safety` machine), the board's safety latches and link watchdog as one
//! state beside it (`latches`: why they compose the drive's machine and do not extend
//! it), the round trip and clock offset (`clock`), and the counts and records its frames
//! and summary report (`records`).
//!
//! Nothing here allocates after [`Board::new`], prints or locks.

use std::net::SocketAddr;

use bridge_link::{decode_received, PinCounts, PinFilter, Verdict};
use dsa_protocol::messages::{
    FAULT_COMMAND_MISSES, FAULT_HOST_REQUEST, FAULT_WATCHDOG, FLAG_SAFE_STATE_REQUEST,
    STATUS_APPLIED_VALID, STATUS_ARMED, STATUS_FAULT_LATCHED, STATUS_HELD, STATUS_SAFE_STATE,
    STATUS_SAFE_STATE_CODE_MASK, STATUS_SAFE_STATE_CODE_SHIFT, STATUS_WATCHDOG_TRIPPED,
};
use dsa_protocol::{
    tick_delta, Command, DecodeError, Fault, Frame, Hello, HelloAck, Message, ProtocolId, Reject,
    RejectReason, Sample, SoftwareVersion, Stats, MAX_FRAME_LEN,
};
use node_runtime::MAX_DELAY_PERIODS;
use plant_node::task::{PlantCounts, PlantTask, TickStamps};
use plant_node::Drive;
use wire::{PlantTruth, CMD_RESET, EVENT_WATCHDOG_TRIPPED, SAFE_NONE};

/// The most replies one call can leave in an [`Outbox`] before it is drained.
pub const OUTBOX_CAPACITY: usize = 8;
/// Faults kept for the summary (preallocated); later ones are only counted.
pub const FAULT_LOG_CAPACITY: usize = 256;
/// Refusals kept for the summary (preallocated); later ones are only counted.
pub const REFUSAL_LOG_CAPACITY: usize = 256;
/// The board firmware's version, as `HelloAck` carries it: this crate's.
pub const SOFTWARE: SoftwareVersion = SoftwareVersion {
    major: 0,
    minor: 1,
    patch: 0,
};

mod clock;
mod commands;
mod latches;
mod records;
mod session;

use clock::RoundTrip;
use latches::{Latches, LinkWatchdog, Outputs};
use records::fault_name;
pub use records::{BoardCounts, BoardSetup, FaultRecord, Link, Outbox, Refusal, Session, Stopped};

/// Cumulative counts at the last Arm, so that the frames report counts since Arm.
#[derive(Debug, Clone, Copy, Default)]
struct Base {
    missed: u64,
    errors: u64,
    accepted: u64,
    refused: u64,
    late: u64,
    unexpected: u64,
    dropped: u64,
    out_of_order: u64,
}

/// What a board is, fixed at [`Board::new`]: its timing, identity and first tick, and
/// how its task is made at the first `Arm`.
#[derive(Debug, Clone, Copy)]
struct Fixed {
    ts_ns: u32,
    td_ns: u32,
    ticks_per_second: u64,
    board_id: [u8; 16],
    first_tick: u32,
    disturbances_from_sample: u64,
    virtual_clock: bool,
}

/// Where the board is in its tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Between two ticks (or not armed).
    Between,
    /// Sample k sent, tick k not ended; `stop`: a `Disarm` or `Reset` for its end.
    InTick { stop: Option<Stopped> },
}

/// What the host's commands told so far, as the status and `Sample` report it.
#[derive(Debug, Clone, Copy, Default)]
struct Answers {
    /// The newest seq a command came for (only ticks already sampled count).
    newest_seen: Option<u64>,
    /// The seq of the newest command applied.
    last_applied: Option<u64>,
    /// The last tick ended without its command (status `HELD`).
    last_miss: bool,
}

/// What the summary lists (preallocated at [`Board::new`]).
#[derive(Debug)]
struct Records {
    faults: Vec<FaultRecord>,
    refusals: Vec<Refusal>,
    first_session: Option<u64>,
}

/// The emulated board (see the [module documentation](self)).
#[derive(Debug)]
pub struct Board {
    link: Link,
    filter: PinFilter,
    /// The drive, until the first `Arm` makes the task of it.
    drive: Option<Drive>,
    task: Option<PlantTask>,
    fixed: Fixed,
    phase: Phase,
    stopped: Option<Stopped>,
    latches: Latches,
    link_watchdog: LinkWatchdog,
    answers: Answers,
    round_trip: RoundTrip,
    counts: BoardCounts,
    base: Base,
    records: Records,
}

impl Board {
    /// A board, idle (no session), its drive at rest.
    pub fn new(setup: BoardSetup) -> Board {
        let ts_ns = (setup.drive.ts_s() * 1e9).round() as u32;
        let td_ns = (setup.drive.td_s() * 1e9).round() as u32;
        Board {
            link: Link::Idle,
            filter: PinFilter::new(),
            drive: Some(setup.drive),
            task: None,
            fixed: Fixed {
                ts_ns,
                td_ns,
                ticks_per_second: (1e9 / f64::from(ts_ns.max(1))).round().max(1.0) as u64,
                board_id: setup.board_id,
                first_tick: setup.first_tick,
                disturbances_from_sample: setup.disturbances_from_sample,
                virtual_clock: setup.virtual_clock,
            },
            phase: Phase::Between,
            stopped: None,
            latches: Latches::default(),
            link_watchdog: LinkWatchdog::new(setup.watchdog_ticks),
            answers: Answers::default(),
            round_trip: RoundTrip::default(),
            counts: BoardCounts::default(),
            base: Base::default(),
            records: Records {
                faults: Vec::with_capacity(FAULT_LOG_CAPACITY),
                refusals: Vec::with_capacity(REFUSAL_LOG_CAPACITY),
                first_session: None,
            },
        }
    }

    /// The session state.
    pub fn link(&self) -> Link {
        self.link
    }

    /// Whether it is armed (ticking).
    pub fn armed(&self) -> bool {
        matches!(self.link, Link::Armed(_))
    }

    /// Why it last stopped ticking, taken once (the adapter ends a bounded run on
    /// [`Stopped::Disarm`]).
    pub fn take_stopped(&mut self) -> Option<Stopped> {
        self.stopped.take()
    }

    /// The drive task, once the first `Arm` made it.
    pub fn task(&self) -> Option<&PlantTask> {
        self.task.as_ref()
    }

    /// The task's counts (all 0 before the first `Arm`).
    pub fn plant_counts(&self) -> PlantCounts {
        self.task
            .as_ref()
            .map(PlantTask::counts)
            .unwrap_or_default()
    }

    /// The board's own counts.
    pub fn counts(&self) -> BoardCounts {
        self.counts
    }

    /// The pin filter's counts per class, since the board started.
    pub fn pin_counts(&self) -> PinCounts {
        self.filter.counts()
    }

    /// The faults latched so far (at most [`FAULT_LOG_CAPACITY`]).
    pub fn faults(&self) -> &[FaultRecord] {
        &self.records.faults
    }

    /// The frames refused so far (at most [`REFUSAL_LOG_CAPACITY`]).
    pub fn refusals(&self) -> &[Refusal] {
        &self.records.refusals
    }

    /// The session of the first `Arm`.
    pub fn first_session(&self) -> Option<u64> {
        self.records.first_session
    }

    /// The board's configured first tick.
    pub fn first_tick(&self) -> u32 {
        self.fixed.first_tick
    }

    /// Whether a fault is latched.
    pub fn fault_latched(&self) -> bool {
        self.latches.fault_latched()
    }

    /// The board tick of task tick `k`.
    pub fn board_tick(&self, k: u64) -> u32 {
        self.fixed.first_tick.wrapping_add(k as u32)
    }

    /// Ts and Td the board runs, ns.
    pub fn timing_ns(&self) -> (u32, u32) {
        (self.fixed.ts_ns, self.fixed.td_ns)
    }

    /// Datagrams dropped since the last Arm, as `Sample.error_count` counts them.
    fn errors_total(&self) -> u64 {
        let c = self.plant_counts();
        self.filter.counts().refused()
            + c.late
            + c.unexpected
            + c.rejected
            + self.counts.stale
            + self.counts.unexpected_kind
    }

    /// One received datagram, as [`bridge_link::Endpoint::recv`] gave it, at `now_ns`
    /// (board monotonic clock). Replies go to `out`.
    pub fn on_datagram(
        &mut self,
        buf: &[u8; MAX_FRAME_LEN],
        len: usize,
        from: SocketAddr,
        now_ns: u64,
        out: &mut Outbox,
    ) {
        match self.filter.classify_received(buf, len, from) {
            Verdict::Accepted(frame) => {
                if self.armed() {
                    self.link_watchdog.heard();
                }
                self.on_frame(frame, from, now_ns, out);
            }
            // Armed: dropped and counted; a Hello gets a Busy, so a second host knows.
            Verdict::ForeignPeer { .. } | Verdict::ForeignSession { .. } => {
                if let Ok(Frame {
                    message: Message::Hello(h),
                    sender_minor,
                }) = decode_received(buf, len)
                {
                    let ours = self.session().map_or(0, |s| s.session_id);
                    self.reject(
                        from,
                        h.session_id,
                        RejectReason::Busy,
                        received_id(sender_minor),
                        (h.session_id, ours),
                        out,
                    );
                }
            }
            Verdict::Undecodable(e) => match e {
                DecodeError::MajorMismatch { found, .. } => self.reject(
                    from,
                    0,
                    RejectReason::MajorMismatch,
                    found,
                    (found.major.into(), ProtocolId::OURS.major.into()),
                    out,
                ),
                DecodeError::SchemaMismatch { found, .. } => self.reject(
                    from,
                    0,
                    RejectReason::SchemaMismatch,
                    found,
                    (
                        found.schema_hash.into(),
                        ProtocolId::OURS.schema_hash.into(),
                    ),
                    out,
                ),
                _ => {}
            },
        }
    }

    fn session(&self) -> Option<Session> {
        match self.link {
            Link::Idle => None,
            Link::Acked(s) | Link::Armed(s) => Some(s),
        }
    }

    fn on_frame(&mut self, frame: Frame, from: SocketAddr, now_ns: u64, out: &mut Outbox) {
        let minor = frame.sender_minor;
        match frame.message {
            Message::Hello(h) => self.on_hello(h, from, minor, out),
            Message::Arm(a) => match self.link {
                Link::Armed(_) => {} // the pinned session again: already armed
                Link::Acked(s) if s.peer == from && s.session_id == a.session_id => self.arm(s),
                _ => self.unknown_session(from, a.session_id, minor, out),
            },
            Message::Disarm(d) => match self.link {
                Link::Armed(_) => self.stop(Stopped::Disarm),
                Link::Acked(s) if s.peer == from && s.session_id == d.session_id => {}
                _ => self.unknown_session(from, d.session_id, minor, out),
            },
            Message::Reset(r) => match self.link {
                Link::Armed(_) => self.stop(Stopped::Reset),
                Link::Acked(s) if s.peer == from && s.session_id == r.session_id => {
                    self.clear_latches();
                }
                _ => self.unknown_session(from, r.session_id, minor, out),
            },
            Message::Command(c) => {
                if self.armed() {
                    self.on_command(&c, now_ns, out);
                } else {
                    self.counts.unarmed_commands += 1;
                }
            }
            Message::Stats(_) | Message::Reject(_) => {}
            Message::HelloAck(_) | Message::Sample(_) | Message::Fault(_) => {
                if self.armed() {
                    self.counts.unexpected_kind += 1;
                }
            }
        }
    }

    /// The safe output now and a latched fault `code` at the tick in progress.
    fn force_safe(&mut self, code: u16, out: &mut Outbox) {
        if let Some(t) = self.task.as_mut() {
            t.take_safe_state_now();
            // Nothing sent before the fault may bring the drive out of it: the commands
            // already in the link-delay pipeline are dropped (their ticks miss).
            t.discard_pending();
        }
        if code == FAULT_WATCHDOG {
            self.counts.link_watchdog_trips += 1;
        }
        self.latches.force();
        let k = self.task.as_ref().map_or(0, PlantTask::tick);
        self.latch_fault(code, k, out);
    }

    /// Latches fault `code` at task tick `k` (its `Fault` sent once per latch).
    fn latch_fault(&mut self, code: u16, k: u64, out: &mut Outbox) {
        if !self.latches.latch(code) {
            return;
        }
        let tick = self.board_tick(k);
        if self.records.faults.len() < FAULT_LOG_CAPACITY {
            self.records.faults.push(FaultRecord {
                code,
                name: fault_name(code),
                tick,
                k,
            });
        } else {
            self.counts.faults_dropped += 1;
        }
        if let Some(s) = self.session() {
            self.counts.faults_sent += 1;
            out.push(Message::Fault(Fault { code, tick }), s.peer);
        }
    }

    /// The status bits a `Sample` carries now.
    pub fn status(&self) -> u32 {
        let safe = self.task.as_ref().map_or(SAFE_NONE, PlantTask::safe_state);
        let mut s = (safe << STATUS_SAFE_STATE_CODE_SHIFT) & STATUS_SAFE_STATE_CODE_MASK;
        let bits = [
            (self.armed(), STATUS_ARMED),
            (self.latches.fault_latched(), STATUS_FAULT_LATCHED),
            (safe != SAFE_NONE, STATUS_SAFE_STATE),
            (
                self.latches.link_watchdog_tripped(),
                STATUS_WATCHDOG_TRIPPED,
            ),
            (self.answers.last_miss, STATUS_HELD),
            (self.answers.last_applied.is_some(), STATUS_APPLIED_VALID),
        ];
        for (on, bit) in bits {
            if on {
                s |= bit;
            }
        }
        s
    }

    /// Tick k begins (armed only; otherwise nothing): the ADC latches at `latch_ns`
    /// (board monotonic clock) and `Sample` k goes to `out`.
    pub fn begin_tick(&mut self, latch_ns: u64, out: &mut Outbox) {
        let Link::Armed(s) = self.link else {
            return;
        };
        let Some(task) = self.task.as_mut() else {
            return;
        };
        self.phase = Phase::InTick { stop: None };
        let sample = task.begin_tick(false);
        let k = sample.seq;
        self.round_trip.latched(k, latch_ns);
        let c = task.counts();
        let sample = Sample {
            tick: self.board_tick(k),
            latch_time_ns: latch_ns,
            y_meas_um: sample.y_meas_um,
            status: self.status(),
            last_tick_applied: self.answers.last_applied.map_or(0, |a| self.board_tick(a)),
            miss_count: (c.missed - self.base.missed) as u32,
            error_count: (self.errors_total() - self.base.errors) as u32,
        };
        out.push(Message::Sample(sample), s.peer);
    }

    /// Virtual clock: whether tick k may end: once the host answered sample k (a
    /// command for tick k, or a later one: on a FIFO link, proof that k's was lost). This
    /// is lockstep: the host sees one sample at a time and answers each, as the
    /// in-process runner's servo does, whatever D is; the command for k still acts D
    /// ticks later, and the command due now (k − D) came before its own tick ended.
    pub fn due_settled(&self) -> bool {
        let Some(task) = self.task.as_ref().filter(|_| self.in_tick()) else {
            return true;
        };
        self.answers.newest_seen.is_some_and(|n| n >= task.tick())
    }

    /// Real-time clock: whether tick k may end before t_k + Td: the command due now (for
    /// tick k − D) came, or a later one did (on a FIFO link, proof that it was lost), or
    /// nothing can be due yet (the first D ticks). Nothing that arrives later can change
    /// what tick k applies, so a board that waits on does nothing but fall behind when
    /// it is itself late.
    pub fn due_arrived(&self) -> bool {
        let Some(task) = self.task.as_ref().filter(|_| self.in_tick()) else {
            return true;
        };
        match task.tick().checked_sub(u64::from(task.delay_periods())) {
            None => true,
            Some(due) => self.answers.newest_seen.is_some_and(|n| n >= due),
        }
    }

    /// Whether a tick is in progress.
    pub fn in_tick(&self) -> bool {
        matches!(self.phase, Phase::InTick { .. })
    }

    /// Tick k ends at t_k + Td: the link watchdog is judged (W silent ticks: safe now,
    /// `Fault` WATCHDOG), the task applies the command due (or holds, or its safe
    /// output), M misses latch `Fault` COMMAND_MISSES, `Stats` once a second, and a
    /// `Disarm` or `Reset` of this tick takes effect. Returns the truth of tick k (`None`
    /// when no tick was in progress).
    pub fn end_tick(&mut self, stamps: TickStamps, out: &mut Outbox) -> Option<PlantTruth> {
        if !self.in_tick() {
            return None;
        }
        if self.link_watchdog.end_tick() && !self.latches.link_watchdog_tripped() {
            self.force_safe(FAULT_WATCHDOG, out);
        }
        let task = self.task.as_mut()?;
        let before = task.counts();
        let truth = task.end_tick(stamps);
        let after = task.counts();
        let delay = u64::from(task.delay_periods());
        if truth.events & EVENT_WATCHDOG_TRIPPED != 0 {
            self.latch_fault(FAULT_COMMAND_MISSES, truth.seq, out);
        }
        if after.answered > before.answered && after.latched == before.latched {
            self.answers.last_applied = Some(truth.seq - delay);
            if truth.safe_state == SAFE_NONE {
                self.latches.applied_outside_safe_state();
            }
        }
        self.answers.last_miss = truth.miss != 0;
        if (truth.seq + 1) % self.fixed.ticks_per_second == 0 {
            self.send_stats(truth.seq, out);
        }
        let phase = std::mem::replace(&mut self.phase, Phase::Between);
        if let Phase::InTick { stop: Some(why) } = phase {
            self.apply_stop(why);
        }
        Some(truth)
    }

    fn send_stats(&mut self, k: u64, out: &mut Outbox) {
        let Some(s) = self.session() else {
            return;
        };
        let c = self.plant_counts();
        let p = self.filter.counts();
        let b = self.base;
        let w = |v: u64| v as u32;
        let clock = self.round_trip.take_stats();
        let stats = Stats {
            tick: self.board_tick(k),
            received: w(p.accepted - b.accepted),
            dropped: w(dropped(&c) - b.dropped),
            late: w(c.late + self.counts.stale - b.late),
            duplicate: w(c.unexpected - b.unexpected),
            out_of_order: w(self.counts.out_of_order - b.out_of_order),
            bad: w(p.refused() + self.counts.unexpected_kind - b.refused),
            rtt_mean_ns: w(clock.rtt_mean_ns),
            rtt_max_ns: w(clock.rtt_max_ns),
            clock_offset_ns: clock.clock_offset_ns,
        };
        self.counts.stats_sent += 1;
        out.push(Message::Stats(stats), s.peer);
    }
}

/// Missed ticks whose command never came (missed, less those that came late or were
/// refused as not finite), as `Stats.dropped` counts them.
fn dropped(c: &PlantCounts) -> u64 {
    c.missed.saturating_sub(c.late + c.rejected)
}

/// The identity found in a decodable frame's header: our major and hash, its minor.
fn received_id(minor: u8) -> ProtocolId {
    ProtocolId {
        minor,
        ..ProtocolId::OURS
    }
}

#[cfg(test)]
mod tests;
