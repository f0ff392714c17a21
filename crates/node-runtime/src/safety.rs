//! The amplifier watchdog and the safe outputs of a drive: one state machine that the
//! emulated drive (plant-node) runs at every tick, and that the board emulator of the
//! DSP bridge (board-emu) runs in the same drive task, so that both fail the same way.
//! The board's own latches (its link watchdog, a host's safe-state request, `Reset`)
//! compose this machine rather than extend it: board-emu's `board::latches` says why.
//!
//! A drive's power amplifiers have a watchdog: when the servo's commands stop coming,
//! the amplifier does not hold the last current for ever (the head would drift across
//! the disk, or be driven into a crash stop at full current). After M consecutive
//! ticks without a valid command ([`Watchdog`], default [`DEFAULT_TRIP_AFTER_MISSES`] = 4,
//! 100 µs at 40 kHz) it applies its configured [`SafeOutput`]:
//!
//! - `hold`: keep the last command (the behaviour without a watchdog, kept for comparison);
//! - `coast`: 0 V on both amplifiers, the default; a command that comes back is applied
//!   again;
//! - `retract`: the VCM is driven at the retract voltage toward the parking crash stop, as
//!   a drive's retract circuit does at a power loss. Latched: commands are not applied
//!   until one carries the reset flag; at the stop the state becomes parked (0 V).
//!
//! The codes and event bits are the contract's (`wire::SAFE_*`, `wire::EVENT_*`).
//!
//! ```
//! use node_runtime::safety::{Action, Offered, SafeOutput, SafetyMachine};
//!
//! let mut m = SafetyMachine::new(SafeOutput::Coast, 4).unwrap();
//! assert_eq!(m.tick(Offered::Valid { reset: false }, false).action, Action::Apply);
//! for _ in 0..3 {
//!     assert_eq!(m.tick(Offered::Nothing, false).action, Action::HoldLast);
//! }
//! let t = m.tick(Offered::Nothing, false); // the 4th miss in a row trips
//! assert_eq!((t.action, t.state), (Action::Coast, wire::SAFE_COAST));
//! assert_eq!(t.events, wire::EVENT_WATCHDOG_TRIPPED);
//! let t = m.tick(Offered::Valid { reset: false }, false);
//! assert_eq!((t.action, t.events), (Action::Apply, wire::EVENT_RECOVERED));
//! ```

use std::ops::RangeInclusive;

use serde::{Deserialize, Serialize};
use wire::{
    EVENT_PARKED, EVENT_RECOVERED, EVENT_RESET, EVENT_WATCHDOG_TRIPPED, SAFE_COAST, SAFE_HOLD,
    SAFE_NONE, SAFE_PARKED, SAFE_RETRACT,
};

use crate::error::ArgError;

/// Missed commands in a row after which the amplifier watchdog trips, by default: 4
/// ticks, 100 µs at 40 kHz (a servo outage shorter than that is held, as before).
pub const DEFAULT_TRIP_AFTER_MISSES: u32 = 4;
/// Accepted values of the trip count: at least one miss, at most 40 000 (1 s at 40 kHz).
pub const TRIP_AFTER_MISSES_RANGE: RangeInclusive<u32> = 1..=40_000;

/// Checks a trip count against [`TRIP_AFTER_MISSES_RANGE`]; the error names `field` as
/// the caller spells it (`protection.trip_after_misses`, `--trip-after-misses`).
pub fn check_trip_after_misses(field: &str, trip_after_misses: u32) -> Result<(), ArgError> {
    if TRIP_AFTER_MISSES_RANGE.contains(&trip_after_misses) {
        Ok(())
    } else {
        Err(ArgError::range(
            field,
            trip_after_misses,
            format!(
                "{}..={} ticks",
                TRIP_AFTER_MISSES_RANGE.start(),
                TRIP_AFTER_MISSES_RANGE.end()
            ),
        ))
    }
}

/// What the amplifiers do once the watchdog has tripped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum SafeOutput {
    /// Keep the last command (no protection: the old behaviour, for comparison).
    Hold,
    /// 0 V on both amplifiers; commands are applied again when they come back.
    #[default]
    Coast,
    /// Drive the VCM at the retract voltage toward the parking stop; latched until a
    /// command with the reset flag.
    Retract,
}

impl SafeOutput {
    /// `hold`, `coast` or `retract`, as files and command lines spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            SafeOutput::Hold => "hold",
            SafeOutput::Coast => "coast",
            SafeOutput::Retract => "retract",
        }
    }

    /// The contract's safe-state code this output is taken as (`wire::SAFE_HOLD` …).
    pub fn state_code(self) -> u32 {
        match self {
            SafeOutput::Hold => SAFE_HOLD,
            SafeOutput::Coast => SAFE_COAST,
            SafeOutput::Retract => SAFE_RETRACT,
        }
    }
}

/// Counts consecutive ticks without a valid command and trips at M.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Watchdog {
    trip_after: u32,
    missed_in_row: u32,
}

impl Watchdog {
    /// A watchdog that trips at the `trip_after_misses`-th missed command in a row
    /// (refused outside [`TRIP_AFTER_MISSES_RANGE`], naming the field).
    pub fn new(trip_after_misses: u32) -> Result<Self, ArgError> {
        check_trip_after_misses("trip_after_misses", trip_after_misses)?;
        Ok(Self {
            trip_after: trip_after_misses,
            missed_in_row: 0,
        })
    }

    /// A watchdog that trips at the `trip_after`-th miss in a row (at least the first),
    /// outside the amplifier's [`TRIP_AFTER_MISSES_RANGE`]: for a count its owner checked
    /// against its own range (a board's link watchdog counts silent ticks, W up to
    /// 400 000, with this counter).
    pub fn at_least_one(trip_after: u32) -> Self {
        Self {
            trip_after: trip_after.max(1),
            missed_in_row: 0,
        }
    }

    /// M: the missed commands in a row at which it trips.
    pub fn trip_after(&self) -> u32 {
        self.trip_after
    }

    /// Missed commands in a row so far.
    pub fn missed_in_row(&self) -> u32 {
        self.missed_in_row
    }

    /// A valid command came: the count starts again.
    #[inline]
    pub fn fed(&mut self) {
        self.missed_in_row = 0;
    }

    /// A tick without a valid command; `true` exactly at the M-th in a row.
    #[inline]
    pub fn missed(&mut self) -> bool {
        self.missed_in_row = self.missed_in_row.saturating_add(1);
        self.missed_in_row == self.trip_after
    }
}

/// What the drive received for the tick in progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Offered {
    /// No valid command in time (none came, or it was refused: not finite).
    Nothing,
    /// A valid command in time; `reset`: it carries the reset flag (`wire::CMD_RESET`).
    Valid {
        /// The command asks to release a latched retract.
        reset: bool,
    },
}

/// What the amplifiers apply from t_k + Td on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// The command that came.
    Apply,
    /// The last command again (a miss before the watchdog trips, or `hold`).
    HoldLast,
    /// 0 V on both amplifiers (`coast`, or parked).
    Coast,
    /// The retract voltage on the VCM toward the parking stop, 0 V on the PZT.
    Retract,
}

/// The outcome of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickSafety {
    /// What to apply.
    pub action: Action,
    /// The safe state from this tick on (`wire::SAFE_NONE` … `wire::SAFE_PARKED`).
    pub state: u32,
    /// The transitions of this tick (`wire::EVENT_*` bits; crash stops are the drive's).
    pub events: u32,
}

/// The watchdog, the configured safe output and the latch: one per drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SafetyMachine {
    output: SafeOutput,
    watchdog: Watchdog,
    state: u32,
    trips_total: u64,
}

impl SafetyMachine {
    /// A drive with no safe state yet, that takes `output` at the `trip_after_misses`-th
    /// missed command in a row.
    pub fn new(output: SafeOutput, trip_after_misses: u32) -> Result<Self, ArgError> {
        Ok(Self {
            output,
            watchdog: Watchdog::new(trip_after_misses)?,
            state: SAFE_NONE,
            trips_total: 0,
        })
    }

    /// The configured safe output.
    pub fn output(&self) -> SafeOutput {
        self.output
    }

    /// The watchdog.
    pub fn watchdog(&self) -> &Watchdog {
        &self.watchdog
    }

    /// The safe state now (`wire::SAFE_*`).
    pub fn state(&self) -> u32 {
        self.state
    }

    /// Watchdog trips so far.
    pub fn trips_total(&self) -> u64 {
        self.trips_total
    }

    /// Tick k: what was `offered`, and whether the arm rests at the parking stop now.
    ///
    /// - Latched (retract, parked): a valid command with `reset` releases the latch and is
    ///   applied (event reset); any other command is not applied. A retract that has
    ///   reached the parking stop becomes parked (event parked, 0 V).
    /// - Otherwise a valid command is applied (after a trip: event recovered); a miss holds
    ///   the last command until the M-th miss in a row, which trips the watchdog (event
    ///   watchdog-tripped) into the configured output.
    #[inline]
    pub fn tick(&mut self, offered: Offered, at_park_stop: bool) -> TickSafety {
        let mut events = 0;
        let latched = self.state == SAFE_RETRACT || self.state == SAFE_PARKED;
        let action = match offered {
            Offered::Valid { reset } => {
                self.watchdog.fed();
                if latched && !reset {
                    if self.state == SAFE_RETRACT && at_park_stop {
                        self.state = SAFE_PARKED;
                        events |= EVENT_PARKED;
                    }
                    self.latched_action()
                } else {
                    if latched {
                        events |= EVENT_RESET;
                    } else if self.state != SAFE_NONE {
                        events |= EVENT_RECOVERED;
                    }
                    self.state = SAFE_NONE;
                    Action::Apply
                }
            }
            Offered::Nothing => {
                if self.watchdog.missed() && self.state == SAFE_NONE {
                    self.state = self.output.state_code();
                    self.trips_total += 1;
                    events |= EVENT_WATCHDOG_TRIPPED;
                }
                if self.state == SAFE_RETRACT && at_park_stop {
                    self.state = SAFE_PARKED;
                    events |= EVENT_PARKED;
                }
                match self.state {
                    SAFE_NONE | SAFE_HOLD => Action::HoldLast,
                    SAFE_COAST => Action::Coast,
                    _ => self.latched_action(),
                }
            }
        };
        TickSafety {
            action,
            state: self.state,
            events,
        }
    }

    /// Takes the configured safe output now, without waiting for the M-th miss (a
    /// board's link watchdog, a host's request), counted as a trip; nothing changes when
    /// a safe state is already taken. Returns the events (`wire::EVENT_WATCHDOG_TRIPPED`
    /// or 0). The state then behaves as after a trip by misses: misses keep it, and a
    /// valid command recovers from hold or coast (retract stays latched until a reset).
    pub fn trip_now(&mut self) -> u32 {
        if self.state != SAFE_NONE {
            return 0;
        }
        self.state = self.output.state_code();
        self.trips_total += 1;
        EVENT_WATCHDOG_TRIPPED
    }

    fn latched_action(&self) -> Action {
        if self.state == SAFE_PARKED {
            Action::Coast
        } else {
            Action::Retract
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const VALID: Offered = Offered::Valid { reset: false };
    const RESET: Offered = Offered::Valid { reset: true };

    #[test]
    fn the_trip_count_is_validated_naming_the_field() {
        for bad in [0, 40_001] {
            let e = Watchdog::new(bad).unwrap_err().to_string();
            assert!(
                e.contains("trip_after_misses") && e.contains("1..=40000"),
                "{e}"
            );
        }
        assert_eq!(Watchdog::new(1).unwrap().trip_after(), 1);
    }

    #[test]
    fn an_unranged_watchdog_trips_at_least_at_the_first_miss_and_once() {
        assert_eq!(Watchdog::at_least_one(0).trip_after(), 1);
        let mut w = Watchdog::at_least_one(400_000);
        assert!((1..400_000).all(|_| !w.missed()));
        assert!(w.missed());
        assert!(!w.missed(), "only exactly at the W-th");
        w.fed();
        assert_eq!(w.missed_in_row(), 0);
    }

    #[test]
    fn it_trips_exactly_at_the_mth_miss_in_a_row() {
        for m in [1, 2, 4, 9] {
            let mut s = SafetyMachine::new(SafeOutput::Coast, m).unwrap();
            // A command between misses starts the count again.
            for _ in 1..m {
                assert_eq!(s.tick(Offered::Nothing, false).state, SAFE_NONE);
            }
            s.tick(VALID, false);
            for i in 1..=m {
                let t = s.tick(Offered::Nothing, false);
                let tripped = i == m;
                assert_eq!(t.state == SAFE_COAST, tripped, "m {m} miss {i}");
                assert_eq!(t.events == EVENT_WATCHDOG_TRIPPED, tripped);
            }
            // Further misses stay in the state and do not trip again.
            let t = s.tick(Offered::Nothing, false);
            assert_eq!((t.state, t.events, s.trips_total()), (SAFE_COAST, 0, 1));
        }
    }

    #[test]
    fn hold_and_coast_recover_when_commands_return() {
        for (out, code, action) in [
            (SafeOutput::Hold, SAFE_HOLD, Action::HoldLast),
            (SafeOutput::Coast, SAFE_COAST, Action::Coast),
        ] {
            let mut s = SafetyMachine::new(out, 2).unwrap();
            s.tick(Offered::Nothing, false);
            let t = s.tick(Offered::Nothing, false);
            assert_eq!((t.state, t.action), (code, action));
            let t = s.tick(VALID, false);
            assert_eq!(
                (t.state, t.action, t.events),
                (SAFE_NONE, Action::Apply, EVENT_RECOVERED)
            );
        }
    }

    #[test]
    fn retract_is_latched_parks_at_the_stop_and_only_a_reset_releases_it() {
        let mut s = SafetyMachine::new(SafeOutput::Retract, 1).unwrap();
        let t = s.tick(Offered::Nothing, false);
        assert_eq!((t.state, t.action), (SAFE_RETRACT, Action::Retract));
        // A command without reset is not applied.
        let t = s.tick(VALID, false);
        assert_eq!(
            (t.state, t.action, t.events),
            (SAFE_RETRACT, Action::Retract, 0)
        );
        // At the stop: parked, 0 V.
        let t = s.tick(VALID, true);
        assert_eq!(
            (t.state, t.action, t.events),
            (SAFE_PARKED, Action::Coast, EVENT_PARKED)
        );
        let t = s.tick(Offered::Nothing, true);
        assert_eq!(
            (t.state, t.action, t.events),
            (SAFE_PARKED, Action::Coast, 0)
        );
        let t = s.tick(RESET, true);
        assert_eq!(
            (t.state, t.action, t.events),
            (SAFE_NONE, Action::Apply, EVENT_RESET)
        );
        // A reset flag on an ordinary command changes nothing.
        let t = s.tick(RESET, false);
        assert_eq!((t.state, t.action, t.events), (SAFE_NONE, Action::Apply, 0));
    }

    #[test]
    fn trip_now_takes_the_safe_output_at_once_and_only_once() {
        let mut s = SafetyMachine::new(SafeOutput::Coast, 4).unwrap();
        s.tick(VALID, false);
        assert_eq!(s.trip_now(), EVENT_WATCHDOG_TRIPPED);
        assert_eq!((s.state(), s.trips_total()), (SAFE_COAST, 1));
        // Already safe: nothing more, and misses up to M and beyond do not trip again.
        assert_eq!(s.trip_now(), 0);
        for _ in 0..5 {
            let t = s.tick(Offered::Nothing, false);
            assert_eq!(
                (t.state, t.action, t.events),
                (SAFE_COAST, Action::Coast, 0)
            );
        }
        assert_eq!(s.trips_total(), 1);
        let t = s.tick(VALID, false);
        assert_eq!((t.state, t.events), (SAFE_NONE, EVENT_RECOVERED));
        let mut r = SafetyMachine::new(SafeOutput::Retract, 4).unwrap();
        r.trip_now();
        assert_eq!(r.tick(VALID, false).action, Action::Retract);
    }

    #[test]
    fn names_are_the_same_in_files_and_in_the_contract() {
        // The command lines' spelling: node-shell's tests.
        for o in [SafeOutput::Hold, SafeOutput::Coast, SafeOutput::Retract] {
            let json = serde_json::to_string(&o).unwrap();
            assert_eq!(json, format!("\"{}\"", o.as_str()));
            assert_eq!(wire::safe_state_name(o.state_code()), Some(o.as_str()));
        }
    }
}
