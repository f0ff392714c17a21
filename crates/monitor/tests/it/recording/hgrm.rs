//! `.hgrm` text against HdrHistogram's own Java implementation.
//!
//! The reference files in `tests/data` were made once with `tests/data/GenHgrm.java`
//! (its header says how) by HdrHistogram 2.1.11, the Java original whose
//! `outputPercentileDistribution` defines the format, from the values in
//! `tests/data/hgrm_values.txt` (and 1..=10000 ns, and nothing). The Python port
//! (`pip install hdrhistogram`, module `hdrh`) is not used as the reference: it prints
//! other percentile ticks (its `PercentileIterator` drops Java's integer truncations:
//! 0.1, 0.19, 0.271 … instead of 0.1, 0.2, 0.3 …), an unscaled standard deviation and
//! `TotalCount = 3440.000` instead of Java's `Total count = 3440`, so its text is not
//! what HdrHistogram's plotter was written for.

use hdrhistogram::Histogram;
use monitor::hgrm::{percentile_distribution_string, percentile_rows};
use monitor::recorder::new_timing_histogram;

use super::common::data;

fn mixed() -> Histogram<u64> {
    let mut h = new_timing_histogram();
    let text = std::fs::read_to_string(data("hgrm_values.txt")).unwrap();
    for line in text.lines().map(str::trim) {
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        h.record(line.parse().unwrap()).unwrap();
    }
    h
}

/// Byte-for-byte equality, reporting the first line that differs.
fn assert_same_text(ours: &str, reference_file: &str) {
    let want = std::fs::read_to_string(data(reference_file)).unwrap();
    if ours == want {
        return;
    }
    for (i, (a, b)) in ours.lines().zip(want.lines()).enumerate() {
        assert_eq!(a, b, "{reference_file}: line {} differs", i + 1);
    }
    assert_eq!(
        ours.lines().count(),
        want.lines().count(),
        "{reference_file}: line count differs"
    );
    panic!("{reference_file}: same lines but different bytes (line endings?)");
}

#[test]
fn a_mixed_distribution_prints_as_java_prints_it_in_microseconds() {
    let h = mixed();
    assert_eq!(h.len(), 3440);
    assert_same_text(
        &percentile_distribution_string(&h, 5, 1000.0),
        "mixed_t5_us.hgrm",
    );
}

#[test]
fn one_tick_per_half_distance_in_nanoseconds_prints_as_java() {
    assert_same_text(
        &percentile_distribution_string(&mixed(), 1, 1.0),
        "mixed_t1_ns.hgrm",
    );
}

#[test]
fn a_uniform_distribution_prints_as_java() {
    let mut h = new_timing_histogram();
    for v in 1..=10_000 {
        h.record(v).unwrap();
    }
    assert_same_text(
        &percentile_distribution_string(&h, 5, 1000.0),
        "uniform_t5_us.hgrm",
    );
}

#[test]
fn an_empty_histogram_prints_its_header_and_footer_only() {
    let h = new_timing_histogram();
    assert_same_text(
        &percentile_distribution_string(&h, 5, 1000.0),
        "empty_t5_us.hgrm",
    );
}

#[test]
fn the_rows_end_with_the_maximum_at_percentile_100() {
    let h = mixed();
    let rows = percentile_rows(&h, 5);
    let last = rows.last().unwrap();
    assert_eq!(last.percentile_level, 100.0);
    assert_eq!(last.value, h.max());
    assert_eq!(last.total_count, h.len());
    // Ticks never go back, counts never shrink.
    assert!(rows
        .windows(2)
        .all(|w| w[0].percentile_level < w[1].percentile_level));
    assert!(rows
        .windows(2)
        .all(|w| w[0].total_count <= w[1].total_count));
}
