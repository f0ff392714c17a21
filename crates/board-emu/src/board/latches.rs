//! The board's safety latches as one state, [`Latches`], and its link watchdog,
//! [`LinkWatchdog`]: what `crates/dsa-protocol/PROTOCOL.md` asks of a board beside the
//! drive's own protection.
//!
//! The drive's protection is [`node_runtime::safety::SafetyMachine`], run unchanged
//! inside the board's [`PlantTask`](plant_node::task::PlantTask) as inside plant-node's:
//! the amplifier watchdog (M misses), the safe output (hold, coast, retract) and the
//! retract latch that only a command with the reset flag releases. It alone says which
//! safe state the outputs are in (the status's SAFE_STATE code). The board composes it
//! and adds what a drive has no notion of, the host and the link:
//!
//! - [`FaultSet`]: the `Fault` codes latched for the report (`FAULT_LATCHED`, and
//!   `WATCHDOG_TRIPPED` for the link watchdog's), each sent once, until `Reset`;
//! - [`Outputs`]: what reaches the drive's machine. [`Outputs::Forced`]: after the link
//!   watchdog (W silent ticks, counted by the same [`Watchdog`] as the amplifier's M) or
//!   a host's `SAFE_STATE_REQUEST`, the board took the drive's safe output at once
//!   (`SafetyMachine::trip_now`) and withholds every command until `Reset`, so the
//!   drive's machine sees only misses and stays in its safe state. [`Outputs::Releasing`]:
//!   a `Reset` cleared a fault, and the commands reach the drive with the reset flag
//!   until one is applied outside a safe state, so a latched retract is released as the
//!   drive's own rule says. After `COMMAND_MISSES` (the drive's trip) only the report is
//!   latched: the outputs stay [`Outputs::Follow`].
//!
//! Why the board's states are not added to `SafetyMachine`: the plant never enters
//! them (it has no link and no host), and a withheld command must not reach the task at
//! all (the task's answered, late and unexpected counts, which the summary lists, do not
//! see it). The link watchdog's range (W ≤ 400 000 ticks) is not M's, so it shares the
//! counter ([`Watchdog::at_least_one`]) and not the amplifier's check.

use dsa_protocol::messages::FAULT_WATCHDOG;
use node_runtime::safety::Watchdog;

/// The `Fault` codes latched since the last `Reset` (one bit per code, `code & 31`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(super) struct FaultSet(u32);

impl FaultSet {
    fn bit(code: u16) -> u32 {
        1u32 << (code & 31)
    }

    /// Latches `code`; `true` when it was not latched yet (its `Fault` is sent then).
    pub(super) fn insert(&mut self, code: u16) -> bool {
        let fresh = self.0 & Self::bit(code) == 0;
        self.0 |= Self::bit(code);
        fresh
    }

    /// Whether `code` is latched.
    pub(super) fn contains(self, code: u16) -> bool {
        self.0 & Self::bit(code) != 0
    }

    /// Whether none is latched.
    pub(super) fn is_empty(self) -> bool {
        self.0 == 0
    }
}

/// What the host's commands do to the drive (see the [module documentation](self)).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(super) enum Outputs {
    /// They reach the drive as they come; its own safety machine rules.
    #[default]
    Follow,
    /// They reach the drive with the reset flag, until one is applied outside a safe
    /// state (after a `Reset` that cleared a fault).
    Releasing,
    /// Withheld: the drive's safe output was taken at once and stays until `Reset` (the
    /// link watchdog, a host's request).
    Forced,
}

/// The board's latches: the faults reported and what the outputs do, one state.
/// [`Outputs::Forced`] is only ever taken with a fault latched.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(super) struct Latches {
    faults: FaultSet,
    outputs: Outputs,
}

impl Latches {
    /// The outputs are forced safe until `Reset` (the fault is latched beside).
    pub(super) fn force(&mut self) {
        self.outputs = Outputs::Forced;
    }

    /// Latches fault `code`; `true` when it was not latched yet.
    pub(super) fn latch(&mut self, code: u16) -> bool {
        self.faults.insert(code)
    }

    /// `Reset`: the faults clear; after one, the commands carry the reset flag until
    /// one is applied outside a safe state.
    pub(super) fn reset(&mut self) {
        if !self.faults.is_empty() {
            self.outputs = Outputs::Releasing;
        }
        self.faults = FaultSet::default();
    }

    /// A command was applied, the drive outside a safe state: released.
    pub(super) fn applied_outside_safe_state(&mut self) {
        if self.outputs == Outputs::Releasing {
            self.outputs = Outputs::Follow;
        }
    }

    /// Whether a fault is latched (status `FAULT_LATCHED`).
    pub(super) fn fault_latched(&self) -> bool {
        !self.faults.is_empty()
    }

    /// Whether the link watchdog's fault is latched (status `WATCHDOG_TRIPPED`).
    pub(super) fn link_watchdog_tripped(&self) -> bool {
        self.faults.contains(FAULT_WATCHDOG)
    }

    /// What the commands do now.
    pub(super) fn outputs(&self) -> Outputs {
        self.outputs
    }
}

/// W: armed ticks in a row without a valid datagram from the pinned host.
#[derive(Debug, Clone, Copy)]
pub(super) struct LinkWatchdog {
    silent: Watchdog,
    heard: bool,
}

impl LinkWatchdog {
    /// Trips at the `w`-th silent tick in a row (at least the first).
    pub(super) fn new(w: u32) -> Self {
        LinkWatchdog {
            silent: Watchdog::at_least_one(w),
            heard: false,
        }
    }

    /// A valid datagram came during the tick in progress.
    pub(super) fn heard(&mut self) {
        self.heard = true;
    }

    /// `Arm`: counting starts again, nothing heard yet.
    pub(super) fn arm(&mut self) {
        self.silent.fed();
        self.heard = false;
    }

    /// `Reset`: counting starts again.
    pub(super) fn restart(&mut self) {
        self.silent.fed();
    }

    /// The tick ends: `true` exactly at its W-th silent tick in a row.
    pub(super) fn end_tick(&mut self) -> bool {
        let heard = std::mem::replace(&mut self.heard, false);
        if heard {
            self.silent.fed();
            false
        } else {
            self.silent.missed()
        }
    }
}

#[cfg(test)]
mod tests {
    use dsa_protocol::messages::{FAULT_COMMAND_MISSES, FAULT_HOST_REQUEST};

    use super::*;

    #[test]
    fn a_fault_latches_once_and_reset_releases_only_after_one() {
        let mut l = Latches::default();
        l.reset();
        assert_eq!(
            l.outputs(),
            Outputs::Follow,
            "nothing latched, nothing to release"
        );
        assert!(l.latch(FAULT_COMMAND_MISSES) && !l.latch(FAULT_COMMAND_MISSES));
        assert!(l.fault_latched() && !l.link_watchdog_tripped());
        assert_eq!(l.outputs(), Outputs::Follow, "the report only");
        l.reset();
        assert_eq!(
            (l.fault_latched(), l.outputs()),
            (false, Outputs::Releasing)
        );
        // A Reset with nothing latched keeps the release pending.
        l.reset();
        assert_eq!(l.outputs(), Outputs::Releasing);
        l.applied_outside_safe_state();
        assert_eq!(l.outputs(), Outputs::Follow);
    }

    #[test]
    fn forced_outputs_stay_until_reset_and_then_release() {
        for code in [FAULT_WATCHDOG, FAULT_HOST_REQUEST] {
            let mut l = Latches::default();
            l.force();
            l.latch(code);
            assert_eq!(l.link_watchdog_tripped(), code == FAULT_WATCHDOG);
            l.applied_outside_safe_state();
            assert_eq!(l.outputs(), Outputs::Forced);
            l.reset();
            assert_eq!(l.outputs(), Outputs::Releasing);
            assert!(!l.fault_latched() && !l.link_watchdog_tripped());
        }
    }

    #[test]
    fn the_link_watchdog_trips_at_the_wth_silent_tick_in_a_row() {
        let mut w = LinkWatchdog::new(3);
        assert!(!w.end_tick() && !w.end_tick());
        w.heard();
        assert!(!w.end_tick(), "heard: counting starts again");
        assert!(!w.end_tick() && !w.end_tick() && w.end_tick());
        assert!(!w.end_tick(), "once");
        w.restart();
        assert!(!w.end_tick() && !w.end_tick() && w.end_tick());
        let mut one = LinkWatchdog::new(0);
        assert!(one.end_tick(), "W is at least 1");
    }
}
