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
//! assert!(plant.offer(&c));
//! let truth = plant.end_tick(Some(&c), TickStamps::default());
//! assert_eq!((truth.miss, truth.u_vcm_applied_v), (0, 0.1));
//! assert_eq!(plant.counts().answered, 1);
//! # Ok::<(), plant_node::DriveModelError>(())
//! ```

use node_runtime::safety::{Action, Offered, SafetyMachine};
use serde::{Deserialize, Serialize};
use wire::{
    Command, EventBit, PlantTruth, PositionSample, SafeStateCode, CLOCK_LOCKSTEP, CLOCK_REALTIME,
    CMD_RESET, EVENT_CRASH_STOP, EVENT_PARKED, EVENT_RECOVERED, EVENT_RESET,
    EVENT_WATCHDOG_TRIPPED, FLAG_LAST, FLAG_LOCKSTEP,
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
}

/// A random non-zero run id: std's per-process random hasher keys (drawn from the OS
/// once), mixed with the monotonic clock so two plants of one process differ too.
fn random_run_id() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(node_runtime::clock::monotonic_ns());
    h.finish().max(1)
}

/// The tick counters. Invariant: `ticks == answered + missed`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PlantCounts {
    /// Ticks completed (sample published, model stepped, truth built).
    pub ticks: u64,
    /// Ticks whose command was applied.
    pub answered: u64,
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
/// in-process runner leaves them 0). All monotonic ns.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TickStamps {
    /// The tick's deadline (lockstep: the wake-up itself).
    pub deadline_ns: u64,
    /// When the plant woke for it.
    pub wake_ns: u64,
    /// When its sample was published.
    pub published_ns: u64,
    /// When its command reached the plant (0 on a miss).
    pub command_arrival_ns: u64,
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
            counts: PlantCounts::default(),
            run_id: random_run_id(),
            safety: drive.protection().machine,
            events: Vec::with_capacity(EVENT_LOG_CAPACITY),
            drive,
        }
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
        let flags =
            if self.lockstep { FLAG_LOCKSTEP } else { 0 } | if last { FLAG_LAST } else { 0 };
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
        }
    }

    /// Sorts one received command: `true` when it answers the tick in progress (the
    /// adapter then ends the tick with it); otherwise it is dropped and counted, as
    /// late (for an earlier tick that was not answered) or unexpected (for a tick not
    /// yet sampled, or a repeat of an answered one).
    #[inline]
    pub fn offer(&mut self, c: &Command) -> bool {
        if c.seq == self.k {
            true
        } else {
            if c.seq < self.k && Some(c.seq) != self.last_answered {
                self.counts.late += 1;
            } else {
                self.counts.unexpected += 1;
            }
            false
        }
    }

    /// Tick k ends: `command` (the one [`PlantTask::offer`] accepted, in time) is applied
    /// at t_k + Td, unless it is refused (not finite: counted, and the tick is a miss) or
    /// a retract is latched (see `node_runtime::safety`). A miss holds the previous command
    /// until the M-th miss in a row trips the amplifier watchdog, which applies the drive's
    /// safe output. The drive then integrates to t_{k+1} (its crash stops included).
    /// Returns the truth of tick k with `stamps`.
    #[inline]
    pub fn end_tick(&mut self, command: Option<&Command>, stamps: TickStamps) -> PlantTruth {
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
            self.last_answered = Some(self.k);
        }
        let arrival_ns = if command.is_some() {
            stamps.command_arrival_ns
        } else {
            0
        };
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
        let c = &self.counts;
        let s = &self.sample;
        let truth = PlantTruth {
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
            command_arrival_ns: arrival_ns,
            round_trip_ns: if miss {
                0
            } else {
                arrival_ns.saturating_sub(stamps.published_ns)
            },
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
            safe_state: safety.state,
            events,
        };
        self.k += 1;
        truth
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
