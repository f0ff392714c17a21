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
mod tests {
    use super::*;
    use crate::DriveConfig;
    use wire::{SAFE_COAST, SAFE_HOLD, SAFE_NONE, SAFE_PARKED, SAFE_RETRACT};

    fn plant() -> PlantTask {
        let d = Drive::new(&DriveConfig::default().without_disturbances(), 1).unwrap();
        PlantTask::new(d, true)
    }

    fn cmd(seq: u64, u: f64) -> Command {
        Command {
            seq,
            u_vcm_v: u,
            ..Default::default()
        }
    }

    #[test]
    fn every_tick_is_answered_or_missed_and_holds_on_a_miss() {
        let mut p = plant();
        p.begin_tick(false);
        p.end_tick(Some(&cmd(0, 0.2)), TickStamps::default());
        p.begin_tick(false);
        let t = p.end_tick(None, TickStamps::default());
        assert_eq!((t.miss, t.u_vcm_applied_v, t.misses_total), (1, 0.2, 1));
        p.begin_tick(true);
        let t = p.end_tick(Some(&cmd(2, f64::NAN)), TickStamps::default());
        assert_eq!((t.miss, t.u_vcm_applied_v), (1, 0.2));
        let c = p.counts();
        assert_eq!((c.ticks, c.answered, c.missed, c.rejected), (3, 1, 2, 1));
        assert_eq!(c.ticks, c.answered + c.missed);
    }

    #[test]
    fn commands_for_other_ticks_are_late_or_unexpected() {
        let mut p = plant();
        p.begin_tick(false);
        p.end_tick(None, TickStamps::default()); // tick 0 missed
        p.begin_tick(false);
        assert!(!p.offer(&cmd(0, 0.0))); // late: tick 0 was never answered
        assert!(!p.offer(&cmd(5, 0.0))); // unexpected: not sampled yet
        assert!(p.offer(&cmd(1, 0.0)));
        p.end_tick(Some(&cmd(1, 0.0)), TickStamps::default());
        p.begin_tick(false);
        assert!(!p.offer(&cmd(1, 0.0))); // unexpected: a repeat of an answered tick
        let c = p.counts();
        assert_eq!((c.late, c.unexpected), (1, 2));
    }

    fn plant_with(f: impl FnOnce(&mut crate::ProtectionConfig)) -> PlantTask {
        let mut cfg = DriveConfig::default().without_disturbances();
        f(&mut cfg.protection);
        PlantTask::new(Drive::new(&cfg, 1).unwrap(), true)
    }

    fn tick(p: &mut PlantTask, c: Option<Command>) -> PlantTruth {
        p.begin_tick(false);
        p.end_tick(c.as_ref(), TickStamps::default())
    }

    #[test]
    fn coast_after_the_fourth_miss_in_a_row_and_commands_apply_again() {
        let mut p = plant();
        tick(&mut p, Some(cmd(0, 0.3)));
        for k in 1..=3 {
            let t = tick(&mut p, None);
            assert_eq!(
                (t.u_vcm_applied_v, t.safe_state, t.events),
                (0.3, SAFE_NONE, 0),
                "{k}"
            );
        }
        let t = tick(&mut p, None);
        assert_eq!((t.u_vcm_applied_v, t.safe_state), (0.0, SAFE_COAST));
        assert_eq!(
            (t.events, t.watchdog_trips_total),
            (EVENT_WATCHDOG_TRIPPED, 1)
        );
        // The next sample tells the servo.
        assert_eq!(p.begin_tick(false).safe_state, SAFE_COAST);
        let t = p.end_tick(Some(&cmd(5, -0.2)), TickStamps::default());
        assert_eq!(
            (t.u_vcm_applied_v, t.safe_state, t.events),
            (-0.2, SAFE_NONE, EVENT_RECOVERED)
        );
        let e = p.events();
        assert_eq!(e.len(), 2);
        assert_eq!(
            (e[0].tick, e[0].event, e[0].safe_state),
            (
                4,
                EventBit(EVENT_WATCHDOG_TRIPPED),
                SafeStateCode(SAFE_COAST)
            )
        );
        assert_eq!(
            e[0].cause,
            EventCause::MissedCommands {
                in_a_row: 4,
                last_command_tick: Some(0)
            }
        );
        assert_eq!((e[1].tick, e[1].cause), (5, EventCause::Command));
        let c = p.counts();
        assert_eq!(
            (c.ticks, c.answered, c.missed, c.watchdog_trips),
            (6, 2, 4, 1)
        );
    }

    #[test]
    fn hold_keeps_the_last_command_after_the_trip() {
        let mut p = plant_with(|c| {
            c.safe_output = node_runtime::safety::SafeOutput::Hold;
            c.trip_after_misses = 2;
        });
        tick(&mut p, Some(cmd(0, 0.3)));
        tick(&mut p, None);
        let t = tick(&mut p, None);
        assert_eq!((t.u_vcm_applied_v, t.safe_state), (0.3, SAFE_HOLD));
    }

    #[test]
    fn the_arm_never_passes_a_crash_stop_and_each_impact_is_counted_once() {
        let mut p = plant_with(|c| {
            c.stroke_inner_um = -3.0;
            c.stroke_outer_um = 2.0;
        });
        let mut impacts = vec![];
        // Full VCM voltage outward for 2 ms (it would travel far beyond 2 µm), then inward.
        for k in 0..160u64 {
            let u = if k < 80 { 3.5 } else { -3.5 };
            let t = tick(&mut p, Some(cmd(k, u)));
            let y = p.sample().yv_um;
            let tol = crate::STOP_TOLERANCE_UM;
            assert!(
                (-3.0 - tol..=2.0 + tol).contains(&y),
                "tick {k}: yV {y} µm past a stop"
            );
            if t.events & EVENT_CRASH_STOP != 0 {
                impacts.push(k);
            }
        }
        assert_eq!(impacts.len(), 2, "{impacts:?}");
        assert!(
            impacts[0] < 20 && (80..100).contains(&impacts[1]),
            "{impacts:?}"
        );
        assert_eq!(p.counts().crash_stops, 2);
        let causes: Vec<_> = p.events().iter().map(|e| e.cause).collect();
        assert_eq!(causes, [EventCause::OuterStop, EventCause::InnerStop]);
        // Resting against the stop: the arm is at it, dead.
        assert_eq!(p.drive().at_stop(), Some(crate::Stop::Inner));
        assert!(
            (p.sample().yv_um + 3.0).abs() < 1e-6,
            "{}",
            p.sample().yv_um
        );
    }

    #[test]
    fn retract_drives_to_the_parking_stop_stays_latched_and_a_reset_releases_it() {
        let mut p = plant_with(|c| {
            c.safe_output = node_runtime::safety::SafeOutput::Retract;
            c.trip_after_misses = 1;
            c.stroke_inner_um = -20.0;
        });
        let t = tick(&mut p, None);
        assert_eq!((t.safe_state, t.u_vcm_applied_v), (SAFE_RETRACT, -0.05));
        let mut parked_at = None;
        for k in 1..2_000u64 {
            // The servo is back, but without the reset flag nothing it sends is applied.
            let t = tick(&mut p, Some(cmd(k, 1.0)));
            assert_eq!(t.miss, 0);
            if t.events & EVENT_PARKED != 0 {
                parked_at = Some(k);
                assert_eq!((t.safe_state, t.u_vcm_applied_v), (SAFE_PARKED, 0.0));
                break;
            }
            assert_eq!(t.u_vcm_applied_v, -0.05, "tick {k}");
        }
        let k = parked_at.expect("never parked");
        let t = tick(&mut p, Some(cmd(k + 1, 1.0)));
        assert_eq!((t.safe_state, t.u_vcm_applied_v), (SAFE_PARKED, 0.0));
        let reset = Command {
            flags: CMD_RESET,
            ..cmd(k + 2, 1.0)
        };
        let t = tick(&mut p, Some(reset));
        assert_eq!(
            (t.safe_state, t.u_vcm_applied_v, t.events),
            (SAFE_NONE, 1.0, EVENT_RESET)
        );
        let c = p.counts();
        assert_eq!(
            c.latched,
            k + 1 - 1 + 1,
            "every answered tick from 1 to k + 1 was latched"
        );
        assert_eq!(c.ticks, c.answered + c.missed);
    }

    #[test]
    fn the_stamps_give_lateness_and_round_trip() {
        let mut p = plant();
        let s = p.begin_tick(true);
        assert_eq!(s.flags, FLAG_LOCKSTEP | FLAG_LAST);
        let t = p.end_tick(
            Some(&cmd(0, 0.0)),
            TickStamps {
                deadline_ns: 1_000,
                wake_ns: 1_200,
                published_ns: 1_300,
                command_arrival_ns: 2_800,
            },
        );
        assert_eq!((t.lateness_ns, t.round_trip_ns), (200, 1_500));
        assert_eq!(t.clock, CLOCK_LOCKSTEP);
    }
}
