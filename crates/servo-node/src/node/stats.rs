//! Latency figures of a run, from hdrhistogram.

use hdrhistogram::Histogram;

/// The histogram every latency of the servo goes in: 1 ns to 60 s, 3 significant digits.
/// Allocated and its counts touched before the first sample.
pub fn new_histogram() -> Histogram<u64> {
    let mut h = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)
        .expect("constant histogram bounds are valid");
    // The counts come from a zeroed allocation that the kernel maps lazily: writing
    // them now takes the page faults before the loop instead of in it.
    h.reset();
    h
}

pub use wire::stats::LatencyStats;

/// A duration in ns as text for a summary line: `850 ns`, `1.31 µs`, `12.4 µs`,
/// `3.52 ms`, `1.20 s`.
pub fn fmt_ns(ns: u64) -> String {
    let v = ns as f64;
    if ns < 1_000 {
        format!("{ns} ns")
    } else if ns < 10_000 {
        format!("{:.2} µs", v / 1e3)
    } else if ns < 1_000_000 {
        format!("{:.1} µs", v / 1e3)
    } else if ns < 1_000_000_000 {
        format!("{:.2} ms", v / 1e6)
    } else {
        format!("{:.2} s", v / 1e9)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_come_from_the_recorded_values() {
        let mut h = new_histogram();
        assert_eq!(LatencyStats::of(&h), LatencyStats::default());
        for v in 1..=1000u64 {
            h.saturating_record(v * 1000);
        }
        h.saturating_record(u64::MAX); // saturates at the top bound, is still counted
        let s = LatencyStats::of(&h);
        assert_eq!(s.count, 1001);
        assert!((499_000..=502_000).contains(&s.p50), "{s:?}");
        assert!((989_000..=992_000).contains(&s.p99), "{s:?}");
        assert!(s.max >= 59_000_000_000, "{s:?}");
    }

    #[test]
    fn durations_read_naturally() {
        assert_eq!(fmt_ns(850), "850 ns");
        assert_eq!(fmt_ns(1_310), "1.31 µs");
        assert_eq!(fmt_ns(12_400), "12.4 µs");
        assert_eq!(fmt_ns(3_520_000), "3.52 ms");
        assert_eq!(fmt_ns(1_200_000_000), "1.20 s");
    }
}
