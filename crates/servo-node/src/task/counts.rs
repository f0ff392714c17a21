//! The servo's counters.

/// The servo's counters (all of them also travel in the messages or the summary).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ServoCounts {
    /// Samples answered (by the law, or with the held command).
    pub answered: u64,
    /// Samples left unanswered: the seq gaps between answered samples of a plant, from
    /// the first of its samples the servo saw (passed over for a newer one, dropped from
    /// the transport's buffer while the node was descheduled, or refused and not
    /// answered). Seqs before the first sample seen of a plant are not counted: the
    /// servo was not there (a servo taking over a running plant starts at its seq).
    pub skipped: u64,
    /// Seek requests applied.
    pub seeks_applied: u64,
    /// Seek requests refused (non-finite target, or the pending queue was full).
    pub seeks_rejected: u64,
    /// The first sample answered.
    pub first_seq: Option<u64>,
    /// The last sample answered.
    pub last_seq: Option<u64>,
    /// Samples given to the task (answered or not).
    pub seen: u64,
    /// Samples refused at the edge (non-finite, out of range, another timing).
    pub refused: u64,
    /// Refused samples answered with the held previous command.
    pub refused_held: u64,
    /// Refused samples not answered at all.
    pub refused_silent: u64,
    /// Plant restarts detected (another run id, or seq going back).
    pub plant_restarts: u64,
    /// Estimator resynchronisations to a measurement (restarts, safe outputs, taking
    /// over a running plant, outages longer than [`MAX_COAST_SAMPLES`](super::MAX_COAST_SAMPLES)).
    pub resyncs: u64,
    /// Accepted samples at which the drive applied a safe output (`safe_state` ≠ none).
    pub safe_state_samples: u64,
    /// Commands sent with `CMD_RESET`.
    pub reset_commands: u64,
    /// Samples with `on_track` = 1 (writes allowed); every other sample seen had writes
    /// inhibited.
    pub on_track: u64,
}

impl ServoCounts {
    /// Samples seen with writes inhibited (`on_track` = 0).
    pub fn write_inhibited(&self) -> u64 {
        self.seen - self.on_track
    }
}
