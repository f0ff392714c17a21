//! The bridge's algorithm without its transports: a board [`Sample`] in, the loop's
//! [`PositionSample`] out (and the [`PlantTruth`] of the tick before it); a servo
//! [`wire::Command`] in, a board [`Command`] out. The adapter (`run`) moves them between
//! iceoryx2 and UDP; everything the bridge decides and counts is here, testable without
//! either, and allocation-free.
//!
//! Ticks: the board counts in wrapping u32 from the tick of its first sample; the loop
//! counts seq in u64 from 0. `seq = tick_delta(tick, first_tick)` accumulated, so a run
//! may cross the board's wrap. A sample whose tick is not after the last one (a
//! duplicate, or reordered) is stale: dropped and counted. A gap is counted as lost
//! samples, each an error of the leaky counter.
//!
//! The truth of tick k is known when sample k + 1 comes: its status says whether the
//! board held at tick k (`STATUS_HELD`) and which safe state it is in; its counters are
//! the board's misses and drops. The bridge knows no physics: the true positions, the
//! runout and what reached the amplifiers are NaN in its truth; what it fills in is the
//! link: the sample's arrival, the servo's answer time, the board's misses and drops.

use dsa_protocol::messages::{FLAG_SAFE_STATE_REQUEST, STATUS_HELD, STATUS_SAFE_STATE};
use dsa_protocol::{tick_delta, Command, Sample};
use wire::{
    PlantTruth, PositionSample, CLOCK_LOCKSTEP, CLOCK_REALTIME, FLAG_HELD, FLAG_LAST,
    FLAG_LOCKSTEP, SAFE_COAST, SAFE_NONE, SAFE_PARKED,
};

use bridge_link::LeakyCounter;

/// How many ticks of stamps the bridge keeps (a servo answers within a few ticks or not
/// at all; older answers are late anyway).
const STAMPS: usize = 64;

/// The contract the bridge and its board agreed on (`HelloAck`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Contract {
    /// Sample period Ts, ns.
    pub ts_ns: u32,
    /// Computation delay Td, ns.
    pub td_ns: u32,
    /// Link delay D, periods.
    pub delay_periods: u32,
    /// The session (also the loop's `plant_run_id`: a new session is a new plant to the
    /// servo).
    pub session_id: u64,
}

/// What the bridge counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct LinkCounts {
    /// Board samples taken into the loop.
    pub samples: u64,
    /// Board samples not after the last one (duplicate or reordered): dropped.
    pub stale_samples: u64,
    /// Ticks the board sent that never came (gaps in the ticks).
    pub lost_samples: u64,
    /// Servo commands forwarded to the board.
    pub commands_forwarded: u64,
    /// Of them, sent after the host-side deadline (sample arrival + Td + D·Ts − the link
    /// test's median round trip): the board most likely dropped them as late.
    pub commands_late: u64,
    /// Servo commands for a sample the bridge never published (or too old to map):
    /// dropped.
    pub commands_unmapped: u64,
    /// Datagrams refused before they reached the forwarder (foreign peer or session,
    /// undecodable), as the adapter reports them.
    pub refused_datagrams: u64,
    /// Ticks the board held (no command to apply), from its status.
    pub board_held: u64,
    /// The board's cumulative miss count, as last reported.
    pub board_misses: u32,
    /// The board's cumulative drop count (datagrams it refused), as last reported.
    pub board_errors: u32,
    /// Errors the leaky counter was charged with.
    pub leaky_errors: u64,
}

/// A sample the bridge takes into the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fresh {
    /// The loop's sample, to publish (its `published_ns` stamped by the adapter).
    pub sample: PositionSample,
    /// The truth of the tick before, now that this sample's status tells it.
    pub truth_before: Option<PlantTruth>,
    /// The leaky counter tripped on this sample's errors (the bridge must fault).
    pub tripped: bool,
}

/// Samples in one window of [`LinkClock`]: 0.1 s at 40 kHz, over which a board crystal
/// 50 ppm off the host's moves 5 µs.
const CLOCK_WINDOW: u64 = 4000;

/// The board's latch times on the host's clock: the least of (arrival − latch time)
/// seen is the clock offset plus the link's fastest one-way trip, so a sample's latch
/// time plus it is when the sample came, or would have come had it not waited in a
/// queue. Kept as the least over the current and the last window of [`CLOCK_WINDOW`]
/// samples, so that a board clock that drifts against the host's is followed. A sample
/// read from a backlog then gets the deadline of its latch, not one counted from when
/// the bridge read it; a board that latched late gives its late tick the time it gives.
#[derive(Debug, Clone, Copy)]
struct LinkClock {
    current: i64,
    last: i64,
    in_window: u64,
}

impl LinkClock {
    fn new() -> Self {
        Self {
            current: i64::MAX,
            last: i64::MAX,
            in_window: 0,
        }
    }

    #[inline]
    fn observe(&mut self, latch_ns: u64, rx_ns: u64) {
        let offset = (rx_ns as i64).wrapping_sub(latch_ns as i64);
        self.current = self.current.min(offset);
        self.in_window += 1;
        if self.in_window == CLOCK_WINDOW {
            self.last = self.current;
            self.current = i64::MAX;
            self.in_window = 0;
        }
    }

    /// When a sample latched at `latch_ns` (board clock) came without queueing, host ns.
    #[inline]
    fn arrival_ns(&self, latch_ns: u64) -> u64 {
        let offset = self.current.min(self.last);
        (latch_ns as i64).saturating_add(offset).max(0) as u64
    }
}

/// The bridge's state.
#[derive(Debug, Clone)]
pub struct Forwarder {
    contract: Contract,
    lockstep: bool,
    last_seq: Option<u64>,
    first_tick: u32,
    last_tick: u32,
    seq: u64,
    /// The host-side deadline margin: Td + D·Ts − the link's median round trip, ns.
    deadline_after_rx_ns: u64,
    clock: LinkClock,
    latch_ns: [u64; STAMPS],
    rx_ns: [u64; STAMPS],
    published_ns: [u64; STAMPS],
    answered_ns: [u64; STAMPS],
    last_sample: Option<(Sample, PositionSample)>,
    leaky: LeakyCounter,
    counts: LinkCounts,
    safe_requested: bool,
}

impl Forwarder {
    /// A forwarder for `contract`; `link_rtt_p50_ns` is the link test's median round
    /// trip (the host-side deadline leaves it for the way back); `last_seq` marks the
    /// run's last sample (`FLAG_LAST`), as a bounded plant run does.
    pub fn new(
        contract: Contract,
        lockstep: bool,
        link_rtt_p50_ns: u64,
        last_seq: Option<u64>,
        leaky: LeakyCounter,
    ) -> Self {
        let budget = u64::from(contract.td_ns)
            + u64::from(contract.delay_periods) * u64::from(contract.ts_ns);
        Self {
            contract,
            lockstep,
            last_seq,
            first_tick: 0,
            last_tick: 0,
            seq: 0,
            deadline_after_rx_ns: budget.saturating_sub(link_rtt_p50_ns),
            clock: LinkClock::new(),
            latch_ns: [0; STAMPS],
            rx_ns: [0; STAMPS],
            published_ns: [0; STAMPS],
            answered_ns: [0; STAMPS],
            last_sample: None,
            leaky,
            counts: LinkCounts::default(),
            safe_requested: false,
        }
    }

    /// The host-side deadline after a sample's arrival, ns: Td + D·Ts less the link
    /// test's median round trip (what the command's way back needs).
    pub fn deadline_after_rx_ns(&self) -> u64 {
        self.deadline_after_rx_ns
    }

    /// The host-side deadline of sample `seq`'s command, host ns: when the sample came
    /// without queueing (its latch time on the host's clock, from the earliest
    /// arrivals) plus [`Forwarder::deadline_after_rx_ns`]. A sample read late from a
    /// backlog has less time left, or none: a bridge that waited for its command would
    /// make the samples behind it late too. 0 for a seq not stamped (none, or too old).
    pub fn command_deadline_ns(&self, seq: u64) -> u64 {
        match self.newest_seq() {
            Some(newest) if seq <= newest && newest - seq < STAMPS as u64 => {
                let latch = self.latch_ns[(seq % STAMPS as u64) as usize];
                self.clock
                    .arrival_ns(latch)
                    .saturating_add(self.deadline_after_rx_ns)
            }
            _ => 0,
        }
    }

    /// The counters so far.
    pub fn counts(&self) -> LinkCounts {
        self.counts
    }

    /// The leaky counter.
    pub fn leaky(&self) -> &LeakyCounter {
        &self.leaky
    }

    /// The seq of the newest sample taken (None before the first).
    pub fn newest_seq(&self) -> Option<u64> {
        self.last_sample.map(|(_, s)| s.seq)
    }

    /// The board tick of the loop's sample `seq`.
    pub fn tick_of(&self, seq: u64) -> u32 {
        self.first_tick.wrapping_add(seq as u32)
    }

    /// One board sample, received at `rx_ns`: taken (a [`Fresh`]) or stale (`None`).
    pub fn on_sample(&mut self, s: &Sample, rx_ns: u64) -> Option<Fresh> {
        let mut errors = 0u64;
        match self.last_sample {
            None => {
                self.first_tick = s.tick;
                self.seq = 0;
            }
            Some(_) => {
                let delta = tick_delta(s.tick, self.last_tick);
                if delta <= 0 {
                    self.counts.stale_samples += 1;
                    self.charge(1);
                    return None;
                }
                let gap = (delta - 1) as u64;
                self.counts.lost_samples += gap;
                errors += gap;
                self.seq += delta as u64;
            }
        }
        self.last_tick = s.tick;
        let seq = self.seq;
        let at = (seq % STAMPS as u64) as usize;
        self.rx_ns[at] = rx_ns;
        self.latch_ns[at] = s.latch_time_ns;
        self.clock.observe(s.latch_time_ns, rx_ns);
        self.answered_ns[at] = 0;
        self.published_ns[at] = 0;
        let held = s.status & STATUS_HELD != 0;
        if held {
            self.counts.board_held += 1;
        }
        self.counts.board_misses = s.miss_count;
        self.counts.board_errors = s.error_count;
        self.counts.samples += 1;
        // The truth of the tick before: its HELD bit and counters are this sample's.
        let truth_before = self
            .last_sample
            .map(|(prev, prev_loop)| self.truth_of(&prev, &prev_loop, s));
        let mut flags = if self.lockstep { FLAG_LOCKSTEP } else { 0 };
        if held {
            // The board's HELD: the same fact as the emulated drive's.
            flags |= FLAG_HELD;
        }
        if self.last_seq == Some(seq) {
            flags |= FLAG_LAST;
        }
        let sample = PositionSample {
            seq,
            t_s: seq as f64 * (self.contract.ts_ns as f64 * 1e-9),
            y_meas_um: s.y_meas_um,
            published_ns: 0,
            ts_ns: self.contract.ts_ns,
            td_ns: self.contract.td_ns,
            flags,
            safe_state: safe_state_of(s.status),
            plant_run_id: self.contract.session_id,
            delay_periods: self.contract.delay_periods,
            reserved: 0,
        };
        self.last_sample = Some((*s, sample));
        // One clean cycle, or the errors this sample revealed (held ticks are the
        // board's misses: errors of the link as hm2_eth counts them).
        let tripped = self.charge(errors + u64::from(held));
        Some(Fresh {
            sample,
            truth_before,
            tripped,
        })
    }

    /// The adapter published sample `seq` at `published_ns`.
    pub fn published(&mut self, seq: u64, published_ns: u64) {
        if self.newest_seq() == Some(seq) {
            self.published_ns[(seq % STAMPS as u64) as usize] = published_ns;
        }
    }

    /// The servo's answer time for sample `seq` seen now: its publication to `now_ns`
    /// (None: unknown or too old).
    pub fn servo_round_trip_ns(&self, seq: u64, now_ns: u64) -> Option<u64> {
        let newest = self.newest_seq()?;
        if seq > newest || newest - seq >= STAMPS as u64 {
            return None;
        }
        let published = self.published_ns[(seq % STAMPS as u64) as usize];
        (published != 0).then(|| now_ns.saturating_sub(published))
    }

    /// A datagram was refused before it reached the forwarder (pinning, decoding):
    /// counted and charged to the leaky counter. Returns whether it tripped now.
    pub fn refused(&mut self) -> bool {
        self.counts.refused_datagrams += 1;
        self.charge(1)
    }

    /// The servo's command `c`, seen at `now_ns`: the board frame to send (None: it
    /// answers no sample the bridge published, or one too old to stamp; dropped and
    /// counted). After [`Forwarder::request_safe_state`], every frame asks for the safe
    /// state.
    pub fn on_command(&mut self, c: &wire::Command, now_ns: u64) -> Option<Command> {
        let newest = self.newest_seq()?;
        if c.seq > newest || newest - c.seq >= STAMPS as u64 {
            self.counts.commands_unmapped += 1;
            return None;
        }
        let at = (c.seq % STAMPS as u64) as usize;
        let rx = self.rx_ns[at];
        if self.answered_ns[at] == 0 {
            self.answered_ns[at] = now_ns;
        }
        self.counts.commands_forwarded += 1;
        if !self.lockstep && now_ns > self.command_deadline_ns(c.seq) {
            self.counts.commands_late += 1;
        }
        let tick = self.tick_of(c.seq);
        Some(Command {
            answers_tick: tick,
            for_tick: tick,
            u_vcm_v: c.u_vcm_v,
            u_pzt_v: c.u_pzt_v,
            host_rx_ns: rx,
            host_tx_ns: now_ns,
            flags: if self.safe_requested {
                FLAG_SAFE_STATE_REQUEST
            } else {
                0
            },
        })
    }

    /// From now on every command asks the board for its safe state (the bridge is in
    /// its fault state).
    pub fn request_safe_state(&mut self) {
        self.safe_requested = true;
    }

    /// A command frame for the newest sample that asks the board for its safe state at
    /// once (0 V: the board applies its own safe output, not these values).
    pub fn safe_state_command(&self, now_ns: u64) -> Option<Command> {
        let (s, l) = self.last_sample?;
        Some(Command {
            answers_tick: s.tick,
            for_tick: s.tick,
            u_vcm_v: 0.0,
            u_pzt_v: 0.0,
            host_rx_ns: self.rx_ns[(l.seq % STAMPS as u64) as usize],
            host_tx_ns: now_ns,
            flags: FLAG_SAFE_STATE_REQUEST,
        })
    }

    /// The truth of the newest sample's tick, with what is known of it so far (for the
    /// run's end, when no later sample will tell more): its miss is unknown, taken as
    /// answered when the servo answered.
    pub fn last_truth(&self) -> Option<PlantTruth> {
        let (s, l) = self.last_sample?;
        let mut next = s;
        next.status &= !STATUS_HELD;
        Some(self.truth_of(&s, &l, &next))
    }

    fn charge(&mut self, errors: u64) -> bool {
        if errors == 0 {
            self.leaky.clean();
            return false;
        }
        let mut tripped = false;
        for _ in 0..errors {
            self.counts.leaky_errors += 1;
            tripped |= self.leaky.error();
        }
        tripped
    }

    fn truth_of(&self, s: &Sample, l: &PositionSample, next: &Sample) -> PlantTruth {
        let at = (l.seq % STAMPS as u64) as usize;
        let (rx, published, answered) =
            (self.rx_ns[at], self.published_ns[at], self.answered_ns[at]);
        let miss = next.status & STATUS_HELD != 0;
        PlantTruth {
            seq: l.seq,
            t_s: l.t_s,
            y_um: f64::NAN,
            yv_um: f64::NAN,
            yp_um: f64::NAN,
            d_um: f64::NAN,
            y_meas_um: s.y_meas_um,
            u_vcm_applied_v: f64::NAN,
            u_pzt_applied_v: f64::NAN,
            deadline_ns: rx + self.deadline_after_rx_ns,
            wake_ns: rx,
            lateness_ns: 0,
            published_ns: published,
            command_arrival_ns: answered,
            round_trip_ns: if answered == 0 {
                0
            } else {
                answered.saturating_sub(published)
            },
            misses_total: u64::from(next.miss_count),
            late_commands_total: u64::from(next.error_count),
            miss: miss as u32,
            clock: if self.lockstep {
                CLOCK_LOCKSTEP
            } else {
                CLOCK_REALTIME
            },
            crash_stops_total: 0,
            watchdog_trips_total: 0,
            safe_state: safe_state_of(next.status),
            events: 0,
        }
    }
}

/// The loop's safe-state code of a board status: bits 8–11 when the board sets them; a
/// board in its safe state that does not say which is taken as coasting (0 V), the
/// protocol's default safe output.
pub fn safe_state_of(status: u32) -> u32 {
    let code = dsa_protocol::messages::status_safe_state_code(status);
    if code != SAFE_NONE && code <= SAFE_PARKED {
        code
    } else if status & STATUS_SAFE_STATE != 0 {
        SAFE_COAST
    } else {
        SAFE_NONE
    }
}

#[cfg(test)]
mod tests;
