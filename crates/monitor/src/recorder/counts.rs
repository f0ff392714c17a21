//! What the monitor counts: per topic what it received, lost and was never sent, and the
//! loop's own counters.

use serde::{Deserialize, Serialize};

/// What the monitor received of one topic.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopicCounts {
    /// Messages recorded.
    pub received: u64,
    /// Messages lost by the monitor: the sum of the gaps in seq (k → k + n is n − 1),
    /// less the samples the servo says it skipped (commands, telemetry), plus the ticks
    /// before the first one received when the monitor listened before the plant
    /// started.
    pub lost: u64,
    /// Seqs the sender never sent: samples the servo skipped (commands, telemetry).
    pub not_sent: u64,
    /// Messages with a seq at or below the previous one of the topic, not recorded.
    pub out_of_order: u64,
    /// The first seq recorded.
    pub first_seq: Option<u64>,
    /// The last seq recorded.
    pub last_seq: Option<u64>,
}

/// The sender's skipped-sample counter as one topic saw it, in the first and in the
/// latest message recorded: what [`TopicCounts::not_sent`] is computed from (the
/// recorder's state, not a count of the summary).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct SenderSkips(Option<(u64, u64)>);

/// [`SenderSkips`] of every topic.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct TopicSkips {
    pub(super) sample: SenderSkips,
    pub(super) command: SenderSkips,
    pub(super) telemetry: SenderSkips,
    pub(super) truth: SenderSkips,
}

impl TopicCounts {
    /// Counts one message of sequence number `seq`; false when it is out of order.
    /// `skipped_total` is the sender's count of seqs it skipped so far (0 for senders
    /// that skip nothing): skipped seqs are not lost; `skips` is that counter as this
    /// topic saw it so far.
    #[inline]
    pub(super) fn accept(&mut self, seq: u64, skipped_total: u64, skips: &mut SenderSkips) -> bool {
        match self.last_seq {
            Some(last) if seq <= last => {
                self.out_of_order += 1;
                return false;
            }
            Some(last) => {
                let gap = seq - last - 1;
                let (first, prev) = skips.0.unwrap_or((0, 0));
                let skipped = skipped_total.saturating_sub(prev).min(gap);
                self.not_sent += skipped;
                self.lost += gap - skipped;
                skips.0 = Some((first, skipped_total.max(prev)));
            }
            None => {
                self.first_seq = Some(seq);
                skips.0 = Some((skipped_total, skipped_total));
            }
        }
        self.last_seq = Some(seq);
        self.received += 1;
        true
    }

    /// Counts the seqs before the first one received as lost (the monitor listened
    /// from tick 0 on), less what the sender skipped before it.
    pub(super) fn count_leading_gap(&mut self, skips: &SenderSkips) {
        if let (Some(first), Some((skipped_before, _))) = (self.first_seq, skips.0) {
            let skipped = skipped_before.min(first);
            self.not_sent += skipped;
            self.lost += first - skipped;
        }
    }
}

/// Every count of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Counts {
    /// Ticks of the loop: the highest sample or truth seq seen, plus 1.
    pub ticks: u64,
    /// Deadline misses of the loop, as the plant counts them (`misses_total` of the
    /// last truth seen).
    pub deadline_misses: u64,
    /// Commands that came after their deadline and were dropped by the plant
    /// (`late_commands_total` of the last truth).
    pub late_commands: u64,
    /// Samples the servo skipped because a newer one was waiting (`skipped_total` of
    /// the last command or telemetry).
    pub servo_skipped_samples: u64,
    /// Seek requests the servo applied (`seeks_applied` of the last telemetry).
    pub servo_seeks_applied: u64,
    /// Seek requests the servo refused (`seeks_rejected` of the last telemetry).
    pub servo_seeks_rejected: u64,
    /// Truths recorded of answered ticks (`miss == 0`).
    pub answered_seen: u64,
    /// Truths recorded of missed ticks (`miss == 1`).
    pub missed_seen: u64,
    /// Position samples.
    pub sample: TopicCounts,
    /// Commands.
    pub command: TopicCounts,
    /// Servo telemetry.
    pub telemetry: TopicCounts,
    /// Plant truth.
    pub truth: TopicCounts,
    /// Seek requests recorded (they carry no seq: a lost request cannot be counted).
    pub seek_requests: u64,
    /// Trace rows of which one side (truth or telemetry) arrived only after the row was
    /// written and was merged into it.
    pub late_joins: u64,
}

impl Counts {
    /// Messages the monitor lost, over every topic.
    pub fn monitor_lost_total(&self) -> u64 {
        self.sample.lost + self.command.lost + self.telemetry.lost + self.truth.lost
    }
}
