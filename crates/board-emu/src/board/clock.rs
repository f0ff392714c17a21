//! The round trip of a command and the host's clock offset, NTP-style, as `Stats`
//! reports them: t1 the latch of the sample a command answers (kept by tick in a small
//! ring), t2/t3 the host's receive and send stamps, t4 its arrival.

/// Sample latch times kept for the round trip of a command (by tick).
const LATCH_RING: usize = 16;

/// The latch times of the last samples and the round trips since the last `Stats`.
#[derive(Debug, Clone, Copy)]
pub(super) struct RoundTrip {
    latch_ns: [(u64, u64); LATCH_RING],
    rtt_sum_ns: u64,
    rtt_n: u64,
    rtt_max_ns: u64,
    clock_offset_ns: i64,
}

/// What one `Stats` reports of the clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct ClockStats {
    /// The mean round trip since the last `Stats`, ns (0 if none).
    pub(super) rtt_mean_ns: u64,
    /// The longest, ns.
    pub(super) rtt_max_ns: u64,
    /// The newest offset of the host's clock, ns.
    pub(super) clock_offset_ns: i64,
}

impl Default for RoundTrip {
    fn default() -> Self {
        RoundTrip {
            latch_ns: [(u64::MAX, 0); LATCH_RING],
            rtt_sum_ns: 0,
            rtt_n: 0,
            rtt_max_ns: 0,
            clock_offset_ns: 0,
        }
    }
}

impl RoundTrip {
    /// Sample `k` latched at `latch_ns` (board clock).
    pub(super) fn latched(&mut self, k: u64, latch_ns: u64) {
        self.latch_ns[k as usize % LATCH_RING] = (k, latch_ns);
    }

    /// A command that answers sample `answers` (its seq; negative: before the first)
    /// came at `now_ns`, stamped `host_rx_ns`/`host_tx_ns` by the host. Nothing when that
    /// sample's latch time is no longer kept.
    pub(super) fn answered(&mut self, answers: i64, host_rx_ns: u64, host_tx_ns: u64, now_ns: u64) {
        if answers < 0 {
            return;
        }
        let (tick, t1) = self.latch_ns[answers as usize % LATCH_RING];
        if tick != answers as u64 {
            return;
        }
        let (t2, t3, t4) = (host_rx_ns as i64, host_tx_ns as i64, now_ns as i64);
        let rtt = (t4 - t1 as i64) - (t3 - t2);
        if rtt >= 0 {
            self.rtt_sum_ns += rtt as u64;
            self.rtt_n += 1;
            self.rtt_max_ns = self.rtt_max_ns.max(rtt as u64);
        }
        self.clock_offset_ns = ((t2 - t1 as i64) + (t3 - t4)) / 2;
    }

    /// What a `Stats` reports now; the round trips start again (the offset stays).
    pub(super) fn take_stats(&mut self) -> ClockStats {
        let stats = ClockStats {
            rtt_mean_ns: self.rtt_sum_ns.checked_div(self.rtt_n).unwrap_or(0),
            rtt_max_ns: self.rtt_max_ns,
            clock_offset_ns: self.clock_offset_ns,
        };
        self.rtt_sum_ns = 0;
        self.rtt_n = 0;
        self.rtt_max_ns = 0;
        stats
    }
}
