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

use wire::{
    Command, PlantTruth, PositionSample, CLOCK_LOCKSTEP, CLOCK_REALTIME, FLAG_LAST, FLAG_LOCKSTEP,
    SAFE_NONE,
};

use crate::{Applied, Drive, Sample};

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
            drive,
            ts_ns,
            td_ns,
            lockstep,
            k: 0,
            sample,
            applied: Applied::default(),
            last_answered: None,
            counts: PlantCounts::default(),
            run_id: random_run_id(),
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
            safe_state: SAFE_NONE,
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
    /// at t_k + Td, or, when there is none or its voltages are not finite (refused,
    /// counted), the previous command is held and the tick is a miss. The drive then
    /// integrates to t_{k+1}. Returns the truth of tick k with `stamps`.
    #[inline]
    pub fn end_tick(&mut self, command: Option<&Command>, stamps: TickStamps) -> PlantTruth {
        let c = &mut self.counts;
        let (applied, miss, arrival_ns) = match command {
            Some(cmd) if cmd.u_vcm_v.is_finite() && cmd.u_pzt_v.is_finite() => {
                c.answered += 1;
                self.last_answered = Some(self.k);
                (
                    self.drive.step(cmd.u_vcm_v, cmd.u_pzt_v),
                    false,
                    stamps.command_arrival_ns,
                )
            }
            other => {
                if other.is_some() {
                    c.rejected += 1;
                }
                c.missed += 1;
                let (v, p) = self.drive.held_command_v();
                let arrival = if other.is_some() {
                    stamps.command_arrival_ns
                } else {
                    0
                };
                (self.drive.step(v, p), true, arrival)
            }
        };
        c.ticks += 1;
        self.applied = applied;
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
            crash_stops_total: 0,
            watchdog_trips_total: 0,
            safe_state: SAFE_NONE,
            events: 0,
        };
        self.k += 1;
        truth
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DriveConfig;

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
