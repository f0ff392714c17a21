//! `.hlog`: the interval log reads back with the same intervals, through the crate's
//! reader, and through HdrHistogram's Python and Java readers where they are installed.

use std::process::Command;
use std::time::{Duration, UNIX_EPOCH};

use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
use hdrhistogram::Histogram;
use monitor::hgrm::percentile_distribution_string;
use monitor::hlog::{read_log, write_header, IntervalEncoder, LEGEND};
use monitor::recorder::new_timing_histogram;

use super::common::{hdrhistogram_jar, python_hdrh, tool_missing, Scratch};

/// Three one-second intervals of two tags with known counts and ranges.
fn intervals() -> Vec<(&'static str, u64, Histogram<u64>)> {
    let mut out = Vec::new();
    for second in 0..3_u64 {
        for (tag, base, n) in [
            ("round_trip", 1_000, 500 + 100 * second),
            ("tick_lateness", 10, 40 + second),
        ] {
            let mut h = new_timing_histogram();
            for i in 0..n {
                h.record(base + (i * 37 + second * 1000) % 20_000).unwrap();
            }
            out.push((tag, second, h));
        }
    }
    out
}

fn write_log(path: &std::path::Path) -> Vec<(&'static str, u64, Histogram<u64>)> {
    let ivs = intervals();
    let start = UNIX_EPOCH + Duration::from_millis(1_700_000_000_250);
    let mut bytes = Vec::new();
    write_header(&mut bytes, &["a test log".to_string()], start, start).unwrap();
    let mut enc = IntervalEncoder::new();
    for (tag, second, h) in &ivs {
        enc.write_interval(
            &mut bytes,
            tag,
            Duration::from_secs(*second),
            Duration::from_secs(1),
            h,
        )
        .unwrap();
    }
    std::fs::write(path, &bytes).unwrap();
    ivs
}

#[test]
fn the_header_has_the_version_times_and_legend_java_writes() {
    let dir = Scratch::new("hlog-header");
    let path = dir.path().join("t.hlog");
    write_log(&path);
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "#a test log");
    assert_eq!(lines[1], "#[Histogram log format version 1.3]");
    assert_eq!(
        lines[2],
        "#[StartTime: 1700000000.250 (seconds since epoch), 2023-11-14T22:13:20.250Z]"
    );
    assert_eq!(
        lines[3],
        "#[BaseTime: 1700000000.250 (seconds since epoch)]"
    );
    assert_eq!(lines[4], LEGEND);
    assert!(
        lines[5].starts_with("Tag=round_trip,0.000,1.000,"),
        "{}",
        lines[5]
    );
    // V2 + DEFLATE: the base64 of cookie 0x1c849304.
    assert!(lines[5].contains(",HISTFAA"), "{}", lines[5]);
    assert_eq!(lines.len(), 5 + 6);
}

#[test]
fn intervals_read_back_with_the_same_counts_through_the_crate_reader() {
    let dir = Scratch::new("hlog-rt");
    let path = dir.path().join("t.hlog");
    let ivs = write_log(&path);
    let bytes = std::fs::read(&path).unwrap();

    // The crate's own iterator sees the header times and every interval.
    let entries: Vec<_> = IntervalLogIterator::new(&bytes)
        .map(|e| e.unwrap())
        .collect();
    assert!(
        matches!(entries[0], LogEntry::StartTime(d) if d == Duration::from_millis(1_700_000_000_250))
    );
    assert!(matches!(entries[1], LogEntry::BaseTime(_)));
    assert_eq!(entries.len(), 2 + ivs.len());

    let log = read_log(&bytes).unwrap();
    assert_eq!(log.intervals.len(), ivs.len());
    for (got, (tag, second, h)) in log.intervals.iter().zip(&ivs) {
        assert_eq!(got.tag.as_deref(), Some(*tag));
        assert_eq!(got.start_s, *second as f64);
        assert_eq!(got.length_s, 1.0);
        assert_eq!(got.max, h.max() as f64);
        assert_eq!(got.histogram.len(), h.len());
        assert_eq!(
            got.histogram, *h,
            "{tag} at {second} s decodes to the same histogram"
        );
    }
    let totals = log.totals_by_tag().unwrap();
    assert_eq!(totals["round_trip"].len(), 500 + 600 + 700);
    assert_eq!(totals["tick_lateness"].len(), 40 + 41 + 42);
}

#[test]
fn python_hdrh_reads_the_log() {
    let Some(python) = python_hdrh() else {
        tool_missing(
            "Python's hdrh (set MONITOR_TEST_PYTHON to a python that has it)",
            "pip install hdrhistogram",
        );
        return;
    };
    let dir = Scratch::new("hlog-py");
    let path = dir.path().join("t.hlog");
    let ivs = write_log(&path);
    let script = r#"
import sys
from hdrh.histogram import HdrHistogram
from hdrh.log import HistogramLogReader
reader = HistogramLogReader(sys.argv[1], HdrHistogram(1, 60000000000, 3))
rows = []
while True:
    h = reader.get_next_interval_histogram()
    if h is None:
        break
    rows.append((h.get_tag(), h.get_total_count(), h.get_max_value(), h.get_start_time_stamp()))
print("start", reader.get_start_time_sec())
for r in rows:
    print(*r)
"#;
    let out = Command::new(&python)
        .args(["-c", script, path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("start 1700000000.25"));
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), ivs.len(), "{text}");
    for (row, (tag, second, h)) in rows.iter().zip(&ivs) {
        let cells: Vec<&str> = row.split_whitespace().collect();
        assert_eq!(cells[0], *tag, "{row}");
        assert_eq!(cells[1].parse::<u64>().unwrap(), h.len(), "{row}");
        assert_eq!(cells[2].parse::<u64>().unwrap(), h.max(), "{row}");
        // Start stamps in ms since the epoch: BaseTime + the interval's start.
        let ms: f64 = cells[3].parse().unwrap();
        assert!(
            (ms - (1_700_000_000_250.0 + 1000.0 * *second as f64)).abs() < 1.0,
            "{row}"
        );
    }
}

#[test]
fn java_histogram_log_processor_reads_the_log() {
    let Some(jar) = hdrhistogram_jar() else {
        tool_missing(
            "Java with HdrHistogram's jar (/usr/share/java/hdrhistogram.jar, or MONITOR_TEST_HDRHISTOGRAM_JAR)",
            "apt-get install --no-install-recommends libhdrhistogram-java default-jre-headless",
        );
        return;
    };
    let dir = Scratch::new("hlog-java");
    let path = dir.path().join("t.hlog");
    let ivs = write_log(&path);
    let tags = Command::new("java")
        .args([
            "-cp",
            jar.to_str().unwrap(),
            "org.HdrHistogram.HistogramLogProcessor",
        ])
        .args(["-i", path.to_str().unwrap(), "-listtags"])
        .output()
        .unwrap();
    assert!(
        tags.status.success(),
        "{}",
        String::from_utf8_lossy(&tags.stderr)
    );
    let tags = String::from_utf8_lossy(&tags.stdout);
    assert!(
        tags.contains("round_trip") && tags.contains("tick_lateness"),
        "{tags}"
    );

    for tag in ["round_trip", "tick_lateness"] {
        let base = dir.path().join(tag);
        let out = Command::new("java")
            .args([
                "-cp",
                jar.to_str().unwrap(),
                "org.HdrHistogram.HistogramLogProcessor",
            ])
            .args([
                "-i",
                path.to_str().unwrap(),
                "-tag",
                tag,
                "-outputValueUnitRatio",
                "1000",
            ])
            .args(["-o", base.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        // Java's accumulated distribution of the tag equals ours of the same intervals.
        let java = std::fs::read_to_string(base.with_extension("hgrm")).unwrap();
        let mut sum = new_timing_histogram();
        for (_, _, h) in ivs.iter().filter(|(t, _, _)| *t == tag) {
            sum.add(h).unwrap();
        }
        let ours = percentile_distribution_string(&sum, 5, 1000.0);
        // The processor puts two lines of its own first: the range and the StartTime it
        // read from our header.
        let mut java_lines = java.lines();
        assert_eq!(
            java_lines.next(),
            Some("#[Overall percentile distribution between 0.000 and <Infinite> seconds (relative to StartTime)]")
        );
        assert!(
            java_lines
                .next()
                .unwrap()
                .starts_with("#[StartTime: 1700000000.250 (seconds since epoch), "),
            "{java}"
        );
        let java_rows: Vec<&str> = java_lines.collect();
        let our_rows: Vec<&str> = ours.lines().collect();
        assert_eq!(
            our_rows, java_rows,
            "{tag}: Java's accumulated .hgrm differs from ours"
        );
    }
}
