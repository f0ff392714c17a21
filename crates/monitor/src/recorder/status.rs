//! The live figures of a run so far, for the status line.

use serde::Serialize;

/// The live figures of a run so far, for the status line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LiveStatus {
    /// Ticks of the loop so far.
    pub ticks: u64,
    /// Deadline misses so far.
    pub deadline_misses: u64,
    /// Round trip p50, ns (None before the first answered tick).
    pub round_trip_p50_ns: Option<u64>,
    /// Round trip p99, ns.
    pub round_trip_p99_ns: Option<u64>,
    /// Round trip max, ns.
    pub round_trip_max_ns: Option<u64>,
    /// Settling time (±5 %) of the latest seek, s; None when there was none or it has
    /// not settled yet.
    pub last_seek_settling_s: Option<f64>,
    /// PES (y − d − yr) 3σ over the last second of truths, µm.
    pub pes_three_sigma_um: Option<f64>,
    /// Messages the monitor lost so far.
    pub monitor_lost: u64,
    /// Samples expected in the run, if known.
    pub expected_samples: Option<u64>,
}

impl LiveStatus {
    /// The one-line status: `ticks 40000 misses 0 | rt p50 1.4 p99 3.1 max 25.3 µs | …`.
    pub fn line(&self) -> String {
        let us = |v: Option<u64>| {
            v.map_or_else(|| "-".to_string(), |ns| format!("{:.1}", ns as f64 / 1e3))
        };
        let mut s = format!(
            "ticks {} misses {} | rt p50 {} p99 {} max {} us | last seek settle {} | PES 3sigma {} | monitor lost {}",
            self.ticks,
            self.deadline_misses,
            us(self.round_trip_p50_ns),
            us(self.round_trip_p99_ns),
            us(self.round_trip_max_ns),
            self.last_seek_settling_s
                .map_or_else(|| "-".to_string(), |s| format!("{:.3} ms", s * 1e3)),
            self.pes_three_sigma_um
                .map_or_else(|| "-".to_string(), |u| format!("{:.1} nm", u * 1e3)),
            self.monitor_lost,
        );
        if let Some(n) = self.expected_samples {
            let pct = 100.0 * self.ticks as f64 / n.max(1) as f64;
            s.push_str(&format!(" | {pct:.1} % of {n} samples"));
        }
        s
    }
}
