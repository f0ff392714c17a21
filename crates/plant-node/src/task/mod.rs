//! The drive as a pure task: a tick begins with a [`PositionSample`], ends with a
//! [`PlantTruth`]; between the two, the commands that arrived are sorted. No transport,
//! no clock of its own, no allocation.
//!
//! As copper-rs does with its tasks, the model ([`Drive`]) sits behind a thin adapter,
//! and every runner calls the same adapter: the `plant-node` process over iceoryx2 (in
//! real time or lockstep), the in-process closed loop of `launch`, and the tests. What
//! the plant does with a tick (the sample message, which command answers the tick and
//! which are late or unexpected, applying or holding, refusing a non-finite command, the
//! deadline-miss accounting, the truth message and every counter in it) therefore exists
//! once, and lockstep over IPC equals the in-process run in every column but the
//! wall-clock stamps.
//!
//! ```
//! use plant_node::{Drive, DriveConfig, task::{PlantTask, TickStamps}};
//! use wire::Command;
//!
//! let drive = Drive::new(&DriveConfig::default().without_disturbances(), 1)?;
//! let mut plant = PlantTask::new(drive, false);
//! let sample = plant.begin_tick(false);
//! assert_eq!((sample.seq, sample.ts_ns, sample.td_ns), (0, 25_000, 10_000));
//! let c = Command { seq: 0, u_vcm_v: 0.1, ..Default::default() };
//! assert!(plant.offer(&c, 0));
//! let truth = plant.end_tick(TickStamps::default());
//! assert_eq!((truth.miss, truth.u_vcm_applied_v), (0, 0.1));
//! assert_eq!(plant.counts().answered, 1);
//! # Ok::<(), plant_node::DriveModelError>(())
//! ```

use node_runtime::error::ArgError;
use node_runtime::safety::{Action, Offered, SafetyMachine};
use node_runtime::timing::check_delay_periods;
use serde::{Deserialize, Serialize};
use wire::{
    Command, EventBit, PlantTruth, PositionSample, SafeStateCode, CLOCK_LOCKSTEP, CLOCK_REALTIME,
    CMD_RESET, EVENT_CRASH_STOP, EVENT_PARKED, EVENT_RECOVERED, EVENT_RESET,
    EVENT_WATCHDOG_TRIPPED, FLAG_HELD, FLAG_LAST, FLAG_LOCKSTEP,
};

use crate::{Applied, Drive, Sample, Stop};

/// The most safety events a plant keeps for its summary (they are in the truth trace
/// too, every one); the log is allocated when the task is made, never in a tick.
pub const EVENT_LOG_CAPACITY: usize = 4096;

/// A transition of the drive's safety, as the summary lists it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyEvent {
    /// The tick it happened at.
    pub tick: u64,
    /// t_k, s.
    pub t_s: f64,
    /// `watchdog-tripped`, `recovered`, `parked`, `crash-stop` or `reset` (the names of
    /// `wire::EVENTS`).
    pub event: EventBit,
    /// The safe state from this tick on (`wire::SAFE_STATES`' names).
    pub safe_state: SafeStateCode,
    /// Why: for a trip the missed commands in a row and the last tick answered; for a
    /// crash stop which stop; for the others the command's tick (this one).
    pub cause: EventCause,
}

/// The cause of a [`SafetyEvent`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum EventCause {
    /// M missed commands in a row; the last valid command was for `last_command_tick`
    /// (none: the servo never answered).
    MissedCommands {
        /// M.
        in_a_row: u32,
        /// The last tick a valid command came for.
        last_command_tick: Option<u64>,
    },
    /// A valid command came for this tick.
    Command,
    /// A valid command with the reset flag came for this tick.
    ResetCommand,
    /// The retract reached the parking stop.
    ParkingStop,
    /// The arm hit the inner crash stop.
    InnerStop,
    /// The arm hit the outer crash stop.
    OuterStop,
    /// Taken at once by the runner ([`PlantTask::take_safe_state_now`]: a board's link
    /// watchdog, a host's request), not by missed commands.
    Forced,
}

/// The tick counters. Invariant: `ticks == answered + missed + priming`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PlantCounts {
    /// Ticks completed (sample published, model stepped, truth built).
    pub ticks: u64,
    /// Ticks whose command was applied.
    pub answered: u64,
    /// The first D ticks over a link delay D: no command can be due yet (the first one,
    /// for tick 0, acts at t_D + Td), so the drive holds its initial 0 V and the tick is
    /// neither answered nor missed. Always 0 with D = 0.
    pub priming: u64,
    /// Ticks that held the previous command (no command in time, or a refused one).
    pub missed: u64,
    /// Commands for an earlier tick that came after their deadline, dropped.
    pub late: u64,
    /// Commands refused for a non-finite voltage (each one also a miss).
    pub rejected: u64,
    /// Commands for a tick not yet sampled, or a second answer to an answered tick
    /// (a protocol error of the servo), dropped.
    pub unexpected: u64,
    /// Answered ticks whose command was not applied because a retract is latched (the
    /// drive retracts or is parked until a command with the reset flag).
    pub latched: u64,
    /// Amplifier-watchdog trips.
    pub watchdog_trips: u64,
    /// Crash-stop impacts.
    pub crash_stops: u64,
    /// Safety events beyond [`EVENT_LOG_CAPACITY`], not in the summary's list (they are
    /// in the truth trace).
    pub events_dropped: u64,
}

/// The wall-clock stamps of one tick, which only a real-time or IPC adapter has (the
/// in-process runner leaves them 0). All monotonic ns. When each command arrived is
/// given to [`PlantTask::offer`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TickStamps {
    /// The tick's deadline (lockstep: the wake-up itself).
    pub deadline_ns: u64,
    /// When the plant woke for it.
    pub wake_ns: u64,
    /// When its sample was published.
    pub published_ns: u64,
}

/// The pipeline's length: a command waits at most D ≤ `MAX_DELAY_PERIODS` ticks.
const PIPELINE: usize = node_runtime::MAX_DELAY_PERIODS as usize + 1;

/// One command accepted by [`PlantTask::offer`], waiting for the tick it acts at.
#[derive(Debug, Clone, Copy, Default)]
struct Pending {
    /// `Some(seq)` once a command for tick `seq` is here.
    seq: Option<u64>,
    command: Command,
    arrival_ns: u64,
}

/// The drive and its tick accounting.
#[derive(Debug)]
pub struct PlantTask {
    drive: Drive,
    ts_ns: u32,
    td_ns: u32,
    lockstep: bool,
    k: u64,
    sample: Sample,
    applied: Applied,
    last_answered: Option<u64>,
    /// The last tick did not apply the command due at it (a miss, or a safe output):
    /// the next sample carries `FLAG_HELD`.
    held: bool,
    /// D, whole periods: the command answering sample k acts at tick k + D.
    delay_periods: u32,
    /// Accepted commands by `seq % PIPELINE`, until their tick.
    pending: [Pending; PIPELINE],
    /// Each tick's sample publication stamp by `k % PIPELINE` (the round trip of a
    /// command applied D ticks after its sample).
    published_ns: [u64; PIPELINE],
    counts: PlantCounts,
    run_id: u64,
    safety: SafetyMachine,
    events: Vec<SafetyEvent>,
}

impl PlantTask {
    /// The plant of `drive`; `lockstep` marks its samples and truths as such (a
    /// real-time plant's misses are deadline misses, a lockstep plant has none). The
    /// drive's Ts and Td must be whole nanoseconds (as `DriveConfig` validation and
    /// `node_runtime::Timing` ensure; they are rounded here).
    pub fn new(drive: Drive, lockstep: bool) -> Self {
        let ts_ns = (drive.ts_s() * 1e9).round() as u32;
        let td_ns = (drive.td_s() * 1e9).round() as u32;
        let sample = drive.sample();
        Self {
            ts_ns,
            td_ns,
            lockstep,
            k: 0,
            sample,
            applied: Applied::default(),
            last_answered: None,
            held: false,
            delay_periods: 0,
            pending: [Pending::default(); PIPELINE],
            published_ns: [0; PIPELINE],
            counts: PlantCounts::default(),
            run_id: node_runtime::clock::random_id(),
            safety: drive.protection().machine,
            events: Vec::with_capacity(EVENT_LOG_CAPACITY),
            drive,
        }
    }

    /// Applies each command D whole periods later than the drive's own contract: the
    /// command answering sample k acts at t_k + Td + D·Ts, as a board behind a network
    /// link does (D = 0 is the default). Its samples carry D. Refused outside
    /// 0..=`node_runtime::MAX_DELAY_PERIODS`. Call before the first tick.
    pub fn with_delay_periods(mut self, delay_periods: u32) -> Result<Self, ArgError> {
        self.delay_periods = check_delay_periods("delay_periods", delay_periods)?;
        Ok(self)
    }

    /// D, whole periods.
    pub fn delay_periods(&self) -> u32 {
        self.delay_periods
    }

    /// This plant's run id, drawn at random when it was made: every sample carries it, and
    /// a servo that sees it change knows the plant was restarted.
    pub fn run_id(&self) -> u64 {
        self.run_id
    }

    /// Replaces the random run id (a runner that must be reproducible to the bit, or a
    /// test). 0 is refused: it is the servo's "no plant seen yet".
    pub fn with_run_id(mut self, run_id: u64) -> Self {
        assert_ne!(run_id, 0, "plant_run_id 0 means no plant");
        self.run_id = run_id;
        self
    }

    /// The safety events so far (at most [`EVENT_LOG_CAPACITY`]; see
    /// [`PlantCounts::events_dropped`]).
    pub fn events(&self) -> &[SafetyEvent] {
        &self.events
    }

    /// Drops every command waiting in the link-delay pipeline (up to D accepted ones not
    /// yet applied): their ticks become misses. A board whose outputs are forced safe
    /// (its link watchdog, the host's request) calls this with
    /// [`PlantTask::take_safe_state_now`], so that no command sent before the fault
    /// brings the drive out of its safe state. Returns how many were dropped.
    pub fn discard_pending(&mut self) -> usize {
        let mut n = 0;
        for p in self.pending.iter_mut() {
            if let Some(seq) = p.seq {
                if seq + u64::from(self.delay_periods) >= self.k {
                    n += 1;
                }
                p.seq = None;
            }
        }
        n
    }

    /// Takes the drive's safe output now, between ticks, without waiting for M misses
    /// (a board's link watchdog, a host's request): the next [`PlantTask::end_tick`]
    /// applies it. Counted as a watchdog trip and logged with cause
    /// [`EventCause::Forced`]; nothing changes when a safe state is already taken.
    /// Returns whether it changed the state.
    pub fn take_safe_state_now(&mut self) -> bool {
        let events = self.safety.trip_now();
        if events == 0 {
            return false;
        }
        self.counts.watchdog_trips = self.safety.trips_total();
        if self.events.len() < EVENT_LOG_CAPACITY {
            self.events.push(SafetyEvent {
                tick: self.k,
                t_s: self.sample.t_s,
                event: EventBit(events),
                safe_state: SafeStateCode(self.safety.state()),
                cause: EventCause::Forced,
            });
        } else {
            self.counts.events_dropped += 1;
        }
        true
    }

    /// The safe state now (`wire::SAFE_*`).
    pub fn safe_state(&self) -> u32 {
        self.safety.state()
    }

    /// The counters so far.
    pub fn counts(&self) -> PlantCounts {
        self.counts
    }

    /// The tick in progress (or the next one, between ticks).
    pub fn tick(&self) -> u64 {
        self.k
    }

    /// The drive.
    pub fn drive(&self) -> &Drive {
        &self.drive
    }

    /// What the drive showed at the tick in progress (or the last one, after its end).
    pub fn sample(&self) -> &Sample {
        &self.sample
    }

    /// What reached the actuators at the last tick's t_k + Td (after clip and DAC).
    pub fn applied(&self) -> &Applied {
        &self.applied
    }

    /// The Ts and Td the samples carry, ns.
    pub fn timing_ns(&self) -> (u32, u32) {
        (self.ts_ns, self.td_ns)
    }

    /// Keeps the drive quiet (no runout, VCM force or sensor noise) before sample `k`,
    /// as `Drive::set_disturbances_from` does. Call before the first tick.
    pub fn set_disturbances_from(&mut self, k: u64) {
        self.drive.set_disturbances_from(k);
    }

    /// Tick k begins: the drive is sampled at t_k. Returns sample k (`published_ns` 0:
    /// the adapter stamps it just before it sends); `last` marks the run's last sample.
    #[inline]
    pub fn begin_tick(&mut self, last: bool) -> PositionSample {
        self.sample = self.drive.sample();
        let flags = if self.lockstep { FLAG_LOCKSTEP } else { 0 }
            | if last { FLAG_LAST } else { 0 }
            | if self.held { FLAG_HELD } else { 0 };
        PositionSample {
            seq: self.k,
            t_s: self.sample.t_s,
            y_meas_um: self.sample.y_meas_um,
            published_ns: 0,
            ts_ns: self.ts_ns,
            td_ns: self.td_ns,
            flags,
            safe_state: self.safety.state(),
            plant_run_id: self.run_id,
            delay_periods: self.delay_periods,
            reserved: 0,
        }
    }

    /// Counts a command its caller refused without offering it because it is for a tick
    /// not yet sampled (a board between two ticks, where [`PlantTask::tick`] is already
    /// the next one): the task's `unexpected`, as [`PlantTask::offer`] counts such a
    /// command during a tick.
    #[inline]
    pub fn count_unexpected(&mut self) {
        self.counts.unexpected += 1;
    }

    /// Sorts one received command, which reached the plant at `arrival_ns`: `true` when
    /// it answers a sample whose command is still to act (with D = 0 the tick in
    /// progress; over a link delay D, ticks k − D ..= k) and is the first for it: it is
    /// kept and acts at its tick's [`PlantTask::end_tick`]. Otherwise it is dropped and
    /// counted, as late (for an earlier tick whose instant has passed unanswered) or
    /// unexpected (for a tick not yet sampled, or a repeat of an answered one).
    #[inline]
    pub fn offer(&mut self, c: &Command, arrival_ns: u64) -> bool {
        let oldest = self.k.saturating_sub(u64::from(self.delay_periods));
        if (oldest..=self.k).contains(&c.seq) {
            let slot = &mut self.pending[(c.seq % PIPELINE as u64) as usize];
            if slot.seq == Some(c.seq) {
                self.counts.unexpected += 1;
                return false;
            }
            *slot = Pending {
                seq: Some(c.seq),
                command: *c,
                arrival_ns,
            };
            true
        } else {
            if c.seq < oldest && Some(c.seq) != self.last_answered {
                self.counts.late += 1;
            } else {
                self.counts.unexpected += 1;
            }
            false
        }
    }

    /// Tick k ends: the command due now (the one [`PlantTask::offer`] accepted for sample
    /// k − D, in time; with D = 0 for this tick) is applied at t_k + Td, unless it is
    /// refused (not finite: counted, and the tick is a miss) or a retract is latched (see
    /// `node_runtime::safety`). A miss holds the previous command until the M-th miss in
    /// a row trips the amplifier watchdog, which applies the drive's safe output. In the
    /// first D ticks nothing can be due: the drive holds its initial 0 V (counted as
    /// `priming`). The drive then integrates to t_{k+1} (its crash stops included).
    /// Returns the truth of tick k with `stamps`.
    #[inline]
    pub fn end_tick(&mut self, stamps: TickStamps) -> PlantTruth {
        let at = (self.k % PIPELINE as u64) as usize;
        self.published_ns[at] = stamps.published_ns;
        let Some(due) = self.k.checked_sub(u64::from(self.delay_periods)) else {
            return self.prime(stamps);
        };
        let slot = self.pending[(due % PIPELINE as u64) as usize];
        let (command, arrival_ns) = match slot.seq {
            Some(seq) if seq == due => (Some(&slot.command), slot.arrival_ns),
            _ => (None, 0),
        };
        let sample_published_ns = self.published_ns[(due % PIPELINE as u64) as usize];
        let valid = command.filter(|c| c.u_vcm_v.is_finite() && c.u_pzt_v.is_finite());
        let offered = match valid {
            Some(c) => Offered::Valid {
                reset: c.flags & CMD_RESET != 0,
            },
            None => Offered::Nothing,
        };
        let protection = *self.drive.protection();
        let at_park_stop = self.drive.at_stop() == Some(protection.park_stop());
        let safety = self.safety.tick(offered, at_park_stop);
        let (u_vcm_v, u_pzt_v) = match (safety.action, valid) {
            (Action::Apply, Some(c)) => (c.u_vcm_v, c.u_pzt_v),
            (Action::Coast, _) => (0.0, 0.0),
            (Action::Retract, _) => (protection.retract_vcm_v, 0.0),
            (Action::HoldLast | Action::Apply, _) => self.drive.held_command_v(),
        };
        let c = &mut self.counts;
        let miss = valid.is_none();
        self.held = miss || safety.action != Action::Apply;
        if miss {
            if command.is_some() {
                c.rejected += 1;
            }
            c.missed += 1;
        } else {
            c.answered += 1;
            if safety.action != Action::Apply {
                c.latched += 1;
            }
            self.last_answered = Some(due);
        }
        let applied = self.drive.step(u_vcm_v, u_pzt_v);
        let mut events = safety.events;
        if applied.crash_stop {
            events |= EVENT_CRASH_STOP;
        }
        c.ticks += 1;
        c.watchdog_trips = self.safety.trips_total();
        c.crash_stops = self.drive.crash_stops_total();
        if events != 0 {
            self.log_events(events, safety.state);
        }
        self.applied = applied;
        let round_trip_ns = if miss {
            0
        } else {
            arrival_ns.saturating_sub(sample_published_ns)
        };
        let truth = self.truth(
            &applied,
            stamps,
            arrival_ns,
            round_trip_ns,
            miss,
            safety.state,
            events,
        );
        self.k += 1;
        truth
    }

    /// One of the first D ticks: nothing is due, the drive holds what it holds (0 V from
    /// its start) and integrates to t_{k+1}; no safety transition, no miss.
    fn prime(&mut self, stamps: TickStamps) -> PlantTruth {
        let (u_vcm_v, u_pzt_v) = self.drive.held_command_v();
        let applied = self.drive.step(u_vcm_v, u_pzt_v);
        let c = &mut self.counts;
        c.ticks += 1;
        c.priming += 1;
        c.crash_stops = self.drive.crash_stops_total();
        let events = if applied.crash_stop {
            EVENT_CRASH_STOP
        } else {
            0
        };
        let state = self.safety.state();
        if events != 0 {
            self.log_events(events, state);
        }
        self.applied = applied;
        let truth = self.truth(&applied, stamps, 0, 0, false, state, events);
        self.k += 1;
        truth
    }

    /// The truth of tick k: the sample, what was applied, the stamps and the counters.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn truth(
        &self,
        applied: &Applied,
        stamps: TickStamps,
        command_arrival_ns: u64,
        round_trip_ns: u64,
        miss: bool,
        safe_state: u32,
        events: u32,
    ) -> PlantTruth {
        let c = &self.counts;
        let s = &self.sample;
        PlantTruth {
            seq: self.k,
            t_s: s.t_s,
            y_um: s.y_um,
            yv_um: s.yv_um,
            yp_um: s.yp_um,
            d_um: s.d_um,
            y_meas_um: s.y_meas_um,
            u_vcm_applied_v: applied.u_vcm_v,
            u_pzt_applied_v: applied.u_pzt_v,
            deadline_ns: stamps.deadline_ns,
            wake_ns: stamps.wake_ns,
            lateness_ns: stamps.wake_ns as i64 - stamps.deadline_ns as i64,
            published_ns: stamps.published_ns,
            command_arrival_ns,
            round_trip_ns,
            misses_total: c.missed,
            late_commands_total: c.late,
            miss: miss as u32,
            clock: if self.lockstep {
                CLOCK_LOCKSTEP
            } else {
                CLOCK_REALTIME
            },
            crash_stops_total: c.crash_stops,
            watchdog_trips_total: c.watchdog_trips,
            safe_state,
            events,
        }
    }

    /// Logs each event bit of tick k (no allocation: the log was reserved up front).
    fn log_events(&mut self, events: u32, state: u32) {
        for (bit, _) in wire::EVENTS {
            if events & bit == 0 {
                continue;
            }
            let cause = match bit {
                EVENT_WATCHDOG_TRIPPED => EventCause::MissedCommands {
                    in_a_row: self.safety.watchdog().trip_after(),
                    last_command_tick: self.last_answered,
                },
                EVENT_RECOVERED => EventCause::Command,
                EVENT_RESET => EventCause::ResetCommand,
                EVENT_PARKED => EventCause::ParkingStop,
                _ => match self.drive.at_stop() {
                    Some(Stop::Inner) => EventCause::InnerStop,
                    _ => EventCause::OuterStop,
                },
            };
            if self.events.len() < EVENT_LOG_CAPACITY {
                self.events.push(SafetyEvent {
                    tick: self.k,
                    t_s: self.sample.t_s,
                    event: EventBit(bit),
                    safe_state: SafeStateCode(state),
                    cause,
                });
            } else {
                self.counts.events_dropped += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests;
