//! Latency histograms and their percentiles, as every node, the bench and the reports
//! use them.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// The largest latency a histogram holds, ns (60 s); larger values saturate to it and
/// are still counted.
pub const LATENCY_MAX_NS: u64 = 60_000_000_000;
/// Significant digits of every latency histogram.
pub const LATENCY_SIGFIG: u8 = 3;

/// A latency histogram: 1 ns to [`LATENCY_MAX_NS`], [`LATENCY_SIGFIG`] significant
/// digits, its counters touched (so that a loop recording into it takes no page fault:
/// the counts come from a zeroed allocation the kernel maps lazily).
pub fn latency_histogram() -> Histogram<u64> {
    let mut h = Histogram::<u64>::new_with_bounds(1, LATENCY_MAX_NS, LATENCY_SIGFIG)
        .expect("constant histogram bounds are valid");
    h.saturating_record(LATENCY_MAX_NS);
    h.reset();
    h
}

/// Percentiles of one latency over a run, ns (HdrHistogram, 3 significant digits).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatencyStats {
    /// Number of values recorded.
    pub count: u64,
    /// Median, ns.
    pub p50_ns: u64,
    /// 99th percentile, ns.
    pub p99_ns: u64,
    /// 99.9th percentile, ns.
    pub p999_ns: u64,
    /// Largest value, ns.
    pub max_ns: u64,
    /// Mean, ns.
    pub mean_ns: f64,
}

impl LatencyStats {
    /// The figures of `h` (all zero when it is empty).
    pub fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        Self {
            count: h.len(),
            p50_ns: h.value_at_quantile(0.5),
            p99_ns: h.value_at_quantile(0.99),
            p999_ns: h.value_at_quantile(0.999),
            max_ns: h.max(),
            mean_ns: h.mean(),
        }
    }

    /// The figures of `values` (a 0 is recorded as 1 ns, the histogram's floor); `None`
    /// when there are none.
    pub fn of_values(values: impl IntoIterator<Item = u64>) -> Option<Self> {
        let mut h = latency_histogram();
        for v in values {
            h.saturating_record(v.max(1));
        }
        (!h.is_empty()).then(|| Self::of(&h))
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_of_a_histogram_and_of_an_empty_one() {
        let mut h = latency_histogram();
        assert!(h.is_empty());
        assert_eq!(LatencyStats::of(&h), LatencyStats::default());
        for v in 1..=1000u64 {
            h.saturating_record(v * 1000);
        }
        h.saturating_record(u64::MAX); // saturates at the top bound, is still counted
        let s = LatencyStats::of(&h);
        assert_eq!(s.count, 1001);
        assert!((499_000..=502_000).contains(&s.p50_ns), "{s:?}");
        assert!((989_000..=992_000).contains(&s.p99_ns), "{s:?}");
        assert!(s.max_ns >= 59_000_000_000, "{s:?}");
        assert_eq!(LatencyStats::of_values([]), None);
        let v = LatencyStats::of_values((1..=1000).map(|v| v * 1000)).unwrap();
        assert_eq!(v.count, 1000);
        assert!((v.mean_ns - 500_500.0).abs() < 1_000.0, "{v:?}");
    }

    #[test]
    fn stats_read_back_from_json() {
        let s = LatencyStats::of_values([5, 7, 1_000]).unwrap();
        let back: LatencyStats = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
        assert_eq!(back, s);
    }
}
