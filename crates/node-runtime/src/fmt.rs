//! Durations as text, for summary lines and tables.

/// A duration in ns as text: `850 ns`, `1.31 µs`, `12.4 µs`, `3.52 ms`, `1.20 s`.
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

/// Seconds as µs, up to 4 decimals, trailing zeros trimmed (`25`, `12.5`).
pub fn fmt_us_of_s(s: f64) -> String {
    let t = format!("{:.4}", s * 1e6);
    t.trim_end_matches('0').trim_end_matches('.').to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_naturally() {
        assert_eq!(fmt_ns(0), "0 ns");
        assert_eq!(fmt_ns(850), "850 ns");
        assert_eq!(fmt_ns(1_310), "1.31 µs");
        assert_eq!(fmt_ns(12_400), "12.4 µs");
        assert_eq!(fmt_ns(3_520_000), "3.52 ms");
        assert_eq!(fmt_ns(1_200_000_000), "1.20 s");
        assert_eq!(fmt_us_of_s(25e-6), "25");
        assert_eq!(fmt_us_of_s(12.5e-6), "12.5");
    }
}
