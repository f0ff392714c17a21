//! The one tick pacer: how every 40 kHz loop of the project waits for its next tick.
//!
//! plant-node's real-time clock, the timer floor ([`floor`]: `launch bench`'s and
//! `launch doctor`'s) and the bench's raw ping-pong all wait through a [`TickPacer`], so
//! the floor measures exactly the waiting of the loop it is compared with (the bench once carried its own copy, which lacked the
//! "sleep only if the target is still ahead" check, and its baselines became invalid on
//! a host where a past-target `clock_nanosleep` costs a period).
//!
//! Deadlines are absolute: deadline_k = t0 + k·Ts. A tick that wakes late does not move
//! the later ones; after a long preemption every tick is still waited for, in order,
//! and each of them returns at once (a run of late ticks, which the caller counts).
//! The pacer sleeps until deadline − spin margin, and only when that instant is still
//! ahead ([`crate::clock::sleep_until_ns`] checks), then spins to the deadline.
//!
//! ```
//! use node_runtime::pacer::TickPacer;
//!
//! // 40 kHz, sleep until 50 µs before each tick, first tick 1 ms from now.
//! let mut pacer = TickPacer::starting_in(25_000, 50_000, 1_000_000);
//! let t0 = pacer.wait(0);
//! let t1 = pacer.wait(1);
//! assert_eq!(t1.deadline_ns - t0.deadline_ns, 25_000);
//! assert!(t1.wake_ns >= t1.deadline_ns);
//! ```

use hdrhistogram::Histogram;

use crate::clock::{monotonic_ns, sleep_until_ns, spin_until_ns};
use crate::stats::latency_histogram;

/// The plant's default spin margin, µs (`plant-node run --spin-margin-us`): it sleeps
/// until 50 µs before each tick, then spins. Here so that the timer floor (the bench's,
/// the doctor's) waits exactly as the plant does without depending on the plant.
pub const DEFAULT_SPIN_MARGIN_US: u64 = 50;
/// Realtime: the plant's first deadline is this long after its start, ns (the floor's
/// too).
pub const START_DELAY_NS: u64 = 1_000_000;

/// One tick as the pacer delivered it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// The tick number k.
    pub k: u64,
    /// Its deadline t0 + k·Ts, monotonic ns.
    pub deadline_ns: u64,
    /// When the wait returned, monotonic ns (≥ the deadline).
    pub wake_ns: u64,
}

impl Tick {
    /// Wake-up minus deadline, ns, as cyclictest reports it (never negative here: the
    /// pacer spins to the deadline).
    pub fn lateness_ns(&self) -> i64 {
        self.wake_ns as i64 - self.deadline_ns as i64
    }
}

/// Paces ticks on `CLOCK_MONOTONIC` at 1/Ts (see the [module documentation](self)).
#[derive(Debug, Clone)]
pub struct TickPacer {
    t0_ns: u64,
    ts_ns: u64,
    spin_margin_ns: u64,
    yield_margin_ns: Option<u64>,
    sleeps: u64,
    waits: u64,
    yielded: u64,
}

impl TickPacer {
    /// A pacer whose tick 0 is due at `t0_ns` (monotonic ns), one tick every `ts_ns`;
    /// each wait sleeps until `spin_margin_ns` before the deadline, then spins (a margin
    /// of a period or more: it never sleeps between ticks).
    pub fn starting_at(t0_ns: u64, ts_ns: u64, spin_margin_ns: u64) -> Self {
        Self {
            t0_ns,
            ts_ns,
            spin_margin_ns,
            yield_margin_ns: None,
            sleeps: 0,
            waits: 0,
            yielded: 0,
        }
    }

    /// Gives the CPU up (`sched_yield`) between the sleep and the spin of each wait,
    /// until `yield_margin_ns` before the deadline (None: never; the default). A
    /// neighbour on the same CPU (the monitor, which yields back every few messages)
    /// then runs in the gaps between ticks instead of taking the CPU for a scheduler
    /// slice when it wakes; alone on its CPU a yield returns at once. The margin is
    /// what a neighbour's turn may take: one `sched_yield` round and its work.
    pub fn yielding(mut self, yield_margin_ns: Option<u64>) -> Self {
        self.yield_margin_ns = yield_margin_ns;
        self
    }

    /// [`TickPacer::starting_at`] with tick 0 due `delay_ns` from now.
    pub fn starting_in(ts_ns: u64, spin_margin_ns: u64, delay_ns: u64) -> Self {
        Self::starting_at(
            monotonic_ns().saturating_add(delay_ns),
            ts_ns,
            spin_margin_ns,
        )
    }

    /// The deadline of tick `k`, monotonic ns (saturating: a tick beyond the clock's
    /// range is due at `u64::MAX`).
    #[inline]
    pub fn deadline_ns(&self, k: u64) -> u64 {
        self.t0_ns.saturating_add(k.saturating_mul(self.ts_ns))
    }

    /// The period, ns.
    pub fn ts_ns(&self) -> u64 {
        self.ts_ns
    }

    /// Waits for tick `k`: sleeps until its deadline − the spin margin if that is still
    /// ahead, yields (when [`TickPacer::yielding`]) until the deadline − the yield
    /// margin, then spins to the deadline. No system call but the clock's, when it
    /// sleeps one `clock_nanosleep`, and the yields; no allocation.
    #[inline]
    pub fn wait(&mut self, k: u64) -> Tick {
        let deadline_ns = self.deadline_ns(k);
        self.waits += 1;
        if sleep_until_ns(deadline_ns.saturating_sub(self.spin_margin_ns)) {
            self.sleeps += 1;
        }
        if let Some(margin) = self.yield_margin_ns {
            let until = deadline_ns.saturating_sub(margin);
            let mut gave = false;
            while monotonic_ns() < until {
                std::thread::yield_now();
                gave = true;
            }
            self.yielded += u64::from(gave);
        }
        Tick {
            k,
            deadline_ns,
            wake_ns: spin_until_ns(deadline_ns),
        }
    }

    /// Waits so far that slept before spinning (the others found the sleep target
    /// already past and only spun, or returned at once).
    pub fn sleeps(&self) -> u64 {
        self.sleeps
    }

    /// Waits so far.
    pub fn waits(&self) -> u64 {
        self.waits
    }

    /// Waits so far that gave the CPU up at least once before spinning (a yielding
    /// pacer's waits that found time before the deadline − the yield margin).
    pub fn yielded(&self) -> u64 {
        self.yielded
    }
}

/// What the timer floor measured ([`floor`]).
#[derive(Debug, Clone)]
pub struct Floor {
    /// Wake-up minus deadline of every tick, ns (a 0 recorded as 1 ns).
    pub lateness: Histogram<u64>,
    /// Ticks waited for.
    pub ticks: u64,
    /// Ticks that woke more than Td after their deadline.
    pub late_td: u64,
    /// Ticks that woke more than a period after their deadline.
    pub late_period: u64,
}

impl Floor {
    /// `late_td` as a percentage of the ticks (0 when none ran).
    pub fn late_td_pct(&self) -> f64 {
        100.0 * self.late_td as f64 / self.ticks.max(1) as f64
    }

    /// `late_period` as a percentage of the ticks (0 when none ran).
    pub fn late_period_pct(&self) -> f64 {
        100.0 * self.late_period as f64 / self.ticks.max(1) as f64
    }
}

/// The timer floor, what cyclictest would see for this loop: a [`TickPacer`] at one
/// tick every `ts_ns`, sleeping until `spin_margin_ns` before each deadline and yielding
/// until `yield_margin_ns` before it as the plant does, first tick [`START_DELAY_NS`]
/// from now, for `seconds` of ticks, on the calling thread (pin it first), with no IPC
/// and no work. A tick is late when it wakes more than `td_ns` after its deadline: even
/// an infinitely fast servo could not have its command applied in time. The histogram is allocated and touched before the first
/// tick; the loop allocates nothing.
pub fn floor(
    seconds: f64,
    ts_ns: u64,
    spin_margin_ns: u64,
    yield_margin_ns: Option<u64>,
    td_ns: u64,
) -> Floor {
    let mut lateness = latency_histogram();
    let ticks = (seconds * 1e9 / ts_ns.max(1) as f64) as u64;
    let (mut late_td, mut late_period) = (0, 0);
    let mut pacer =
        TickPacer::starting_in(ts_ns, spin_margin_ns, START_DELAY_NS).yielding(yield_margin_ns);
    for k in 0..ticks {
        let t = pacer.wait(k);
        let late_ns = t.wake_ns - t.deadline_ns;
        lateness.saturating_record(late_ns.max(1));
        late_td += u64::from(late_ns > td_ns);
        late_period += u64::from(late_ns > ts_ns);
    }
    Floor {
        lateness,
        ticks,
        late_td,
        late_period,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadlines_are_absolute_and_a_late_tick_does_not_move_the_next() {
        let mut p = TickPacer::starting_in(25_000, 50_000, 200_000);
        let a = p.wait(0);
        assert!(a.wake_ns >= a.deadline_ns);
        // Tick 400 (10 ms later): deadline exactly 400 periods after tick 0's.
        let b = p.wait(400);
        assert_eq!(b.deadline_ns, a.deadline_ns + 400 * 25_000);
        assert!(b.lateness_ns() >= 0);
    }

    #[test]
    fn ticks_already_due_are_not_slept_on() {
        // Tick 0 was due 1 s ago: every wait returns at once, none sleeps.
        let t0 = monotonic_ns() - 1_000_000_000;
        let mut p = TickPacer::starting_at(t0, 25_000, 50_000);
        for k in 0..1000 {
            let t = p.wait(k);
            assert!(t.lateness_ns() > 900_000_000 - 25_000 * 1000);
        }
        assert_eq!(p.sleeps(), 0);
        assert_eq!(p.waits(), 1000);
    }

    #[test]
    fn a_tick_in_the_future_sleeps_then_spins() {
        let mut p = TickPacer::starting_in(25_000, 50_000, 5_000_000);
        let t = p.wait(0);
        assert_eq!(p.sleeps(), 1);
        assert!(t.wake_ns >= t.deadline_ns);
    }

    #[test]
    fn the_floor_counts_every_tick_and_its_late_ones_are_a_subset() {
        // 20 ms of 25 µs ticks: 800 of them, each recorded; a tick later than a period
        // is also later than Td (10 µs), whatever this machine did to the loop.
        let f = floor(0.02, 25_000, 50_000, None, 10_000);
        assert_eq!(f.ticks, 800);
        assert_eq!(f.lateness.len(), 800);
        assert!(f.late_period <= f.late_td && f.late_td <= f.ticks, "{f:?}");
        assert!((0.0..=100.0).contains(&f.late_td_pct()));
        assert_eq!(floor(0.0, 25_000, 50_000, None, 10_000).late_td_pct(), 0.0);
    }

    #[test]
    fn the_deadline_saturates_instead_of_wrapping() {
        let p = TickPacer::starting_at(u64::MAX - 10, 25_000, 0);
        assert_eq!(p.deadline_ns(u64::MAX), u64::MAX);
    }
}
