//! Whether the servo's plant is alive, as a pure policy: [`PlantLiveness`] is told when
//! samples arrive and, while none comes, what time it is; it answers with a decision
//! ([`Idle`], [`Arrival`]). It reads no clock and touches no transport: the caller passes
//! the times, and asks the transport whether a sample publisher still exists only when
//! the policy calls for it (the closure of [`PlantLiveness::on_idle`]).
//!
//! The policy (the node's `--peer-timeout-s`, `--plant-timeout-ms`, `--plant-loss`):
//!
//! - **No plant.** No first sample within the peer timeout of the start:
//!   [`Idle::NoPlant`] (the run fails, exit 3).
//! - **A plant whose publisher vanished.** Silent for longer than the gone-check delay
//!   (`PLANT_GONE_AFTER` in the node), the servo asks whether the sample service still has
//!   a publisher, at most once per that delay; none, and the plant is lost
//!   ([`LossReason::PublisherGone`]).
//! - **A silent plant.** Silent for longer than `--plant-timeout-ms`, publisher or not:
//!   lost ([`LossReason::Silent`]): a plant killed with SIGKILL and not yet reaped, hung
//!   or stopped still holds its publisher.
//! - **Lost.** With [`PlantLoss::Stop`], [`Idle::Gone`]: the run ends. With
//!   [`PlantLoss::Wait`], [`Idle::Lost`] once, then [`Idle::Wait`] until a sample comes;
//!   that sample's [`Arrival::resumed`] says so once (the task resynchronises to the new
//!   plant by itself: another run id, or a seq going back).
//! - **The last sample.** A sample carrying `FLAG_LAST` ends the run once answered
//!   ([`Arrival::last`]).
//!
//! Every sample resets the silence. The limits are strict: silent for exactly the
//! timeout is not lost yet.

use wire::FLAG_LAST;

/// What the servo does when its plant is lost (`--plant-loss`).
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
// A clap value for the node's command line only: the bare library has no clap.
#[cfg_attr(feature = "node", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum PlantLoss {
    /// Stop: end the run (`ended_by` = `plant_gone`, exit 0, as for a plant that ended),
    /// saying why on stderr.
    Stop,
    /// Say so once on stderr and wait for a plant (forever, or until SIGINT/SIGTERM);
    /// the next one is resynchronised to at its first sample.
    Wait,
}

impl PlantLoss {
    /// The name on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            PlantLoss::Stop => "stop",
            PlantLoss::Wait => "wait",
        }
    }
}

/// Why the plant was declared lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LossReason {
    /// No sample for the gone-check delay, and no plant publishes samples any more.
    PublisherGone,
    /// No sample for `--plant-timeout-ms`, its publisher still there.
    Silent {
        /// The timeout, ms.
        timeout_ms: u64,
    },
}

impl core::fmt::Display for LossReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LossReason::PublisherGone => f.write_str("no plant publishes samples any more"),
            LossReason::Silent { timeout_ms } => write!(
                f,
                "no sample for {timeout_ms} ms (--plant-timeout-ms) though its publisher is still \
                 there: hung, stopped, or killed and not yet reaped"
            ),
        }
    }
}

/// The limits of a [`PlantLiveness`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LivenessLimits {
    /// The first sample must come within this of the start, ns (`--peer-timeout-s`).
    pub first_sample_within_ns: u64,
    /// Silent for longer than this, ns, the publisher's presence is checked, at most once
    /// per this long.
    pub gone_check_after_ns: u64,
    /// Silent for longer than this, ms, the plant is lost (`--plant-timeout-ms`).
    pub plant_timeout_ms: u64,
    /// What a loss does (`--plant-loss`).
    pub on_loss: PlantLoss,
}

/// What to do while no sample comes ([`PlantLiveness::on_idle`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Idle {
    /// Keep waiting.
    Wait,
    /// No first sample within [`LivenessLimits::first_sample_within_ns`]: the run fails.
    NoPlant,
    /// The plant is lost just now, and [`PlantLoss::Wait`]: say so once, keep waiting for
    /// the next plant.
    Lost(LossReason),
    /// The plant is lost, and [`PlantLoss::Stop`]: end the run.
    Gone(LossReason),
}

/// What a sample says of the plant ([`PlantLiveness::on_sample`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Arrival {
    /// The first sample after a loss (with [`PlantLoss::Wait`]): say once that a plant
    /// publishes again.
    pub resumed: bool,
    /// The sample carries `FLAG_LAST`: the run ends once it is answered.
    pub last: bool,
}

/// The plant-liveness policy of a servo run (see the module documentation).
#[derive(Debug, Clone)]
pub struct PlantLiveness {
    limits: LivenessLimits,
    plant_timeout_ns: u64,
    start_ns: u64,
    first_received_ns: Option<u64>,
    last_received_ns: u64,
    last_gone_check_ns: u64,
    /// Set while a lost plant is waited for ([`PlantLoss::Wait`]).
    lost: bool,
    losses: u64,
    last_loss: Option<LossReason>,
}

impl PlantLiveness {
    /// A run that started (became ready) at `start_ns`.
    pub fn new(limits: LivenessLimits, start_ns: u64) -> Self {
        Self {
            limits,
            plant_timeout_ns: limits.plant_timeout_ms.saturating_mul(1_000_000),
            start_ns,
            first_received_ns: None,
            last_received_ns: 0,
            last_gone_check_ns: 0,
            lost: false,
            losses: 0,
            last_loss: None,
        }
    }

    /// A sample with these `flags` arrived at `received_ns`: the silence starts again.
    #[inline]
    pub fn on_sample(&mut self, received_ns: u64, flags: u32) -> Arrival {
        self.first_received_ns.get_or_insert(received_ns);
        self.last_received_ns = received_ns;
        let resumed = self.lost;
        self.lost = false;
        Arrival {
            resumed,
            last: flags & FLAG_LAST != 0,
        }
    }

    /// No sample at `now_ns`. `publisher_present` asks the transport whether the sample
    /// service still has a publisher; it is called only when silent for longer than
    /// [`LivenessLimits::gone_check_after_ns`], at most once per that long.
    pub fn on_idle(&mut self, now_ns: u64, publisher_present: impl FnOnce() -> bool) -> Idle {
        if self.first_received_ns.is_none() {
            return if now_ns.saturating_sub(self.start_ns) > self.limits.first_sample_within_ns {
                Idle::NoPlant
            } else {
                Idle::Wait
            };
        }
        if self.lost {
            return Idle::Wait;
        }
        let silent_ns = now_ns.saturating_sub(self.last_received_ns);
        let gone_after_ns = self.limits.gone_check_after_ns;
        let mut reason = None;
        if silent_ns > gone_after_ns
            && now_ns.saturating_sub(self.last_gone_check_ns) > gone_after_ns
        {
            self.last_gone_check_ns = now_ns;
            if !publisher_present() {
                reason = Some(LossReason::PublisherGone);
            }
        }
        if reason.is_none() && silent_ns > self.plant_timeout_ns {
            reason = Some(LossReason::Silent {
                timeout_ms: self.limits.plant_timeout_ms,
            });
        }
        let Some(r) = reason else {
            return Idle::Wait;
        };
        self.losses += 1;
        self.last_loss = Some(r);
        match self.limits.on_loss {
            PlantLoss::Stop => Idle::Gone(r),
            PlantLoss::Wait => {
                self.lost = true;
                Idle::Lost(r)
            }
        }
    }

    /// Since when no sample came, ns: the last sample's arrival, or the start before the
    /// first.
    pub fn idle_since_ns(&self) -> u64 {
        self.first_received_ns
            .map_or(self.start_ns, |_| self.last_received_ns)
    }

    /// When the first sample arrived, ns (`None` before it).
    pub fn first_received_ns(&self) -> Option<u64> {
        self.first_received_ns
    }

    /// Times the plant was lost.
    pub fn losses(&self) -> u64 {
        self.losses
    }

    /// Why the plant was lost last (`None` if it never was).
    pub fn last_loss(&self) -> Option<LossReason> {
        self.last_loss
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;
    const START: u64 = 1_000 * MS;

    fn limits(on_loss: PlantLoss) -> LivenessLimits {
        LivenessLimits {
            first_sample_within_ns: 30_000 * MS,
            gone_check_after_ns: 100 * MS,
            plant_timeout_ms: 500,
            on_loss,
        }
    }

    /// A policy whose first sample (no flags) arrived at `START`.
    fn running(on_loss: PlantLoss) -> PlantLiveness {
        let mut l = PlantLiveness::new(limits(on_loss), START - MS);
        assert_eq!(
            l.on_sample(START, 0),
            Arrival {
                resumed: false,
                last: false
            }
        );
        l
    }

    fn present() -> bool {
        true
    }

    fn absent() -> bool {
        false
    }

    #[test]
    fn no_first_sample_within_the_peer_timeout_is_no_plant() {
        let mut l = PlantLiveness::new(limits(PlantLoss::Stop), START);
        let within = START + 30_000 * MS;
        assert_eq!(
            l.on_idle(within, absent),
            Idle::Wait,
            "the boundary is allowed"
        );
        assert_eq!(l.on_idle(within + 1, absent), Idle::NoPlant);
        assert_eq!(l.losses(), 0);
        assert_eq!(l.idle_since_ns(), START);
        assert_eq!(l.first_received_ns(), None);
    }

    #[test]
    fn before_the_first_sample_the_publisher_is_not_asked() {
        let mut l = PlantLiveness::new(limits(PlantLoss::Stop), START);
        let asked = core::cell::Cell::new(0);
        let now = START + 10_000 * MS;
        assert_eq!(
            l.on_idle(now, || {
                asked.set(asked.get() + 1);
                false
            }),
            Idle::Wait
        );
        assert_eq!(asked.get(), 0);
    }

    #[test]
    fn a_silent_plant_with_stop_is_gone_after_the_timeout_saying_why() {
        let mut l = running(PlantLoss::Stop);
        let timeout = START + 500 * MS;
        assert_eq!(
            l.on_idle(timeout, present),
            Idle::Wait,
            "exactly the timeout"
        );
        let silent = LossReason::Silent { timeout_ms: 500 };
        assert_eq!(l.on_idle(timeout + 1, present), Idle::Gone(silent));
        assert_eq!(l.losses(), 1);
        assert_eq!(l.last_loss(), Some(silent));
        assert_eq!(
            silent.to_string(),
            "no sample for 500 ms (--plant-timeout-ms) though its publisher is still there: \
             hung, stopped, or killed and not yet reaped"
        );
    }

    #[test]
    fn a_silent_plant_with_wait_is_lost_once_then_waited_for() {
        let mut l = running(PlantLoss::Wait);
        let after = START + 500 * MS + 1;
        let silent = LossReason::Silent { timeout_ms: 500 };
        assert_eq!(l.on_idle(after, present), Idle::Lost(silent));
        // Said once: then it waits, however long.
        assert_eq!(l.on_idle(after + 1, present), Idle::Wait);
        assert_eq!(l.on_idle(after + 3_600_000 * MS, absent), Idle::Wait);
        assert_eq!(l.losses(), 1);
        // The next plant's first sample: resumed once.
        let next = after + 3_600_001 * MS;
        assert_eq!(
            l.on_sample(next, 0),
            Arrival {
                resumed: true,
                last: false
            }
        );
        assert!(!l.on_sample(next + 25_000, 0).resumed);
        assert_eq!(l.idle_since_ns(), next + 25_000);
        assert_eq!(l.first_received_ns(), Some(START));
        // And it can be lost again.
        assert_eq!(
            l.on_idle(next + 25_000 + 500 * MS + 1, present),
            Idle::Lost(silent)
        );
        assert_eq!(l.losses(), 2);
    }

    #[test]
    fn a_vanished_publisher_is_lost_after_the_gone_check_delay() {
        let mut l = running(PlantLoss::Stop);
        let asked = core::cell::Cell::new(0);
        let ask = |present: bool| {
            let asked = &asked;
            move || {
                asked.set(asked.get() + 1);
                present
            }
        };
        assert_eq!(l.on_idle(START + 100 * MS, ask(false)), Idle::Wait);
        assert_eq!(asked.get(), 0, "not asked at exactly the delay");
        assert_eq!(
            l.on_idle(START + 100 * MS + 1, ask(false)),
            Idle::Gone(LossReason::PublisherGone)
        );
        assert_eq!(asked.get(), 1);
        assert_eq!(
            LossReason::PublisherGone.to_string(),
            "no plant publishes samples any more"
        );
    }

    #[test]
    fn the_publisher_is_asked_at_most_once_per_gone_check_delay() {
        let mut l = running(PlantLoss::Wait);
        let asked = core::cell::Cell::new(0);
        let ask = || {
            asked.set(asked.get() + 1);
            true
        };
        let first = START + 100 * MS + 1;
        assert_eq!(l.on_idle(first, ask), Idle::Wait);
        assert_eq!(l.on_idle(first + 100 * MS, ask), Idle::Wait);
        assert_eq!(asked.get(), 1, "not again within the delay");
        assert_eq!(l.on_idle(first + 100 * MS + 1, ask), Idle::Wait);
        assert_eq!(asked.get(), 2);
        // The publisher there all along: the timeout still applies.
        assert_eq!(
            l.on_idle(START + 500 * MS + 1, ask),
            Idle::Lost(LossReason::Silent { timeout_ms: 500 })
        );
    }

    #[test]
    fn a_sample_resets_the_silence() {
        let mut l = running(PlantLoss::Stop);
        let almost = START + 500 * MS;
        assert_eq!(l.on_idle(almost, present), Idle::Wait);
        l.on_sample(almost, 0);
        assert_eq!(l.idle_since_ns(), almost);
        assert_eq!(l.on_idle(almost + 500 * MS, present), Idle::Wait);
        assert_eq!(
            l.on_idle(almost + 500 * MS + 1, present),
            Idle::Gone(LossReason::Silent { timeout_ms: 500 })
        );
    }

    #[test]
    fn the_last_sample_ends_the_run() {
        let mut l = running(PlantLoss::Wait);
        assert!(!l.on_sample(START + 1, !FLAG_LAST).last);
        assert_eq!(
            l.on_sample(START + 2, FLAG_LAST),
            Arrival {
                resumed: false,
                last: true
            }
        );
    }

    #[test]
    fn the_timeout_saturates() {
        let mut l = PlantLiveness::new(
            LivenessLimits {
                plant_timeout_ms: u64::MAX,
                ..limits(PlantLoss::Stop)
            },
            0,
        );
        l.on_sample(0, 0);
        assert_eq!(l.on_idle(u64::MAX, present), Idle::Wait);
    }

    #[test]
    fn plant_loss_names() {
        assert_eq!(PlantLoss::Stop.as_str(), "stop");
        assert_eq!(PlantLoss::Wait.as_str(), "wait");
    }
}
