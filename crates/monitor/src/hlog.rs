//! `.hlog`: interval histograms as an HdrHistogram interval log (format 1.3, V2 +
//! DEFLATE, base64), readable by HdrHistogram's Java `HistogramLogReader` and
//! `HistogramLogProcessor`, by the Python `hdrh.log.HistogramLogReader` and by the Rust
//! crate's `IntervalLogIterator`.
//!
//! A file is a header, then one line per interval:
//!
//! ```text
//! #[Histogram log format version 1.3]
//! #[StartTime: 1700000000.000 (seconds since epoch), 2023-11-14T22:13:20.000Z]
//! #[BaseTime: 1700000000.000 (seconds since epoch)]
//! "StartTimestamp","Interval_Length","Interval_Max","Interval_Compressed_Histogram"
//! Tag=round_trip,0.000,1.000,25343.000,HISTFAAAAC…
//! ```
//!
//! Interval start stamps are seconds after `BaseTime`; `Interval_Max` is the interval's
//! largest value in the recorded unit (ns for the monitor), as the Rust crate writes it
//! (Java readers ignore the column). Each interval carries a tag naming the figure
//! (`Tag=round_trip`), so one file holds every timing figure; a Java user picks one
//! with `HistogramLogProcessor -i timing.hlog -tag round_trip`.
//!
//! Lines are written with the crate's `IntervalLogWriterBuilder` and
//! `V2DeflateSerializer`; the header is written here because the crate writes neither
//! the format version nor the legend line that Java's writer puts there.

use std::collections::BTreeMap;
use std::io::{self, Write};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use hdrhistogram::serialization::interval_log::{
    IntervalLogIterator, IntervalLogWriterBuilder, IntervalLogWriterError, LogEntry, Tag,
};
use hdrhistogram::serialization::{Deserializer, V2DeflateSerializeError, V2DeflateSerializer};
use hdrhistogram::Histogram;

/// The interval log format version written in the header (Java's current one).
pub const LOG_FORMAT_VERSION: &str = "1.3";

/// The legend line Java's `HistogramLogWriter.outputLegend()` writes.
pub const LEGEND: &str =
    "\"StartTimestamp\",\"Interval_Length\",\"Interval_Max\",\"Interval_Compressed_Histogram\"";

/// Why a log could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum HlogError {
    /// Writing failed.
    #[error("writing the interval log: {0}")]
    Io(#[from] io::Error),
    /// A histogram could not be serialized.
    #[error("serializing an interval histogram: {0}")]
    Serialize(String),
    /// A tag holds a character the format forbids.
    #[error("interval tag `{0}` is not allowed: it must not contain ',', ' ', '\\r' or '\\n'")]
    BadTag(String),
    /// The log text does not parse.
    #[error("interval log does not parse at byte {offset}")]
    Parse {
        /// Where parsing stopped.
        offset: usize,
    },
    /// An interval's histogram is not valid base64.
    #[error("interval {index}: the histogram is not valid base64")]
    Base64 {
        /// 0-based index of the interval in the log.
        index: usize,
    },
    /// An interval's histogram does not decode.
    #[error("interval {index}: the histogram does not decode: {reason}")]
    Decode {
        /// 0-based index of the interval in the log.
        index: usize,
        /// The decoder's reason.
        reason: String,
    },
}

impl From<IntervalLogWriterError<V2DeflateSerializeError>> for HlogError {
    fn from(e: IntervalLogWriterError<V2DeflateSerializeError>) -> Self {
        match e {
            IntervalLogWriterError::IoError(e) => HlogError::Io(e),
            IntervalLogWriterError::SerializeError(e) => HlogError::Serialize(e.to_string()),
        }
    }
}

/// Seconds since the epoch, as the header writes them.
fn epoch_s(t: SystemTime) -> f64 {
    match t.duration_since(UNIX_EPOCH) {
        Ok(d) => d.as_secs_f64(),
        Err(e) => -e.duration().as_secs_f64(),
    }
}

/// `t` as ISO 8601 UTC with milliseconds, `2023-11-14T22:13:20.000Z` (the instant
/// truncated to the ms toward the epoch, as Java's `Date` stamps print). Years outside
/// 0000–9999, which `time` does not format, read `unknown-time`.
pub fn iso8601_utc(t: SystemTime) -> String {
    let ms = match t.duration_since(UNIX_EPOCH) {
        Ok(d) => d.as_millis() as i128,
        Err(e) => -(e.duration().as_millis() as i128),
    };
    let format = time::macros::format_description!(
        "[year]-[month]-[day]T[hour]:[minute]:[second].[subsecond digits:3]Z"
    );
    time::OffsetDateTime::from_unix_timestamp_nanos(ms * 1_000_000)
        .ok()
        .and_then(|d| d.format(&format).ok())
        .unwrap_or_else(|| "unknown-time".into())
}

/// Writes the header: each of `comments` as a `#` line, the format version, StartTime,
/// BaseTime and the legend.
///
/// # Errors
/// What `w` returns.
pub fn write_header(
    w: &mut impl Write,
    comments: &[String],
    start_time: SystemTime,
    base_time: SystemTime,
) -> io::Result<()> {
    for c in comments {
        for line in c.split('\n') {
            writeln!(w, "#{line}")?;
        }
    }
    writeln!(w, "#[Histogram log format version {LOG_FORMAT_VERSION}]")?;
    writeln!(
        w,
        "#[StartTime: {:.3} (seconds since epoch), {}]",
        epoch_s(start_time),
        iso8601_utc(start_time)
    )?;
    writeln!(
        w,
        "#[BaseTime: {:.3} (seconds since epoch)]",
        epoch_s(base_time)
    )?;
    writeln!(w, "{LEGEND}")
}

/// Writes interval lines (`Tag=…,start,length,max,base64`), reusing one serializer.
pub struct IntervalEncoder {
    serializer: V2DeflateSerializer,
}

impl std::fmt::Debug for IntervalEncoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("IntervalEncoder")
    }
}

impl Default for IntervalEncoder {
    fn default() -> Self {
        Self::new()
    }
}

impl IntervalEncoder {
    /// A fresh encoder.
    pub fn new() -> Self {
        Self {
            serializer: V2DeflateSerializer::new(),
        }
    }

    /// Appends one interval line to `w`: `tag`, the interval's start in seconds after the
    /// log's BaseTime, its length, and `h` as V2 + DEFLATE in base64.
    ///
    /// # Errors
    /// [`HlogError::BadTag`] for a tag with `,`, space, CR or LF; otherwise what
    /// serializing or writing returns.
    pub fn write_interval(
        &mut self,
        w: &mut impl Write,
        tag: &str,
        start: Duration,
        length: Duration,
        h: &Histogram<u64>,
    ) -> Result<(), HlogError> {
        let tag = Tag::new(tag).ok_or_else(|| HlogError::BadTag(tag.to_string()))?;
        // A builder without headers writes nothing before the interval line.
        let mut log = IntervalLogWriterBuilder::new().begin_log_with(w, &mut self.serializer)?;
        log.write_histogram(h, start, length, Some(tag))?;
        Ok(())
    }
}

/// One interval read back from a log.
#[derive(Debug, Clone)]
pub struct LoggedInterval {
    /// The interval's tag, if it has one.
    pub tag: Option<String>,
    /// Start, s after the log's BaseTime (or the epoch when the log has none).
    pub start_s: f64,
    /// Length, s.
    pub length_s: f64,
    /// The `Interval_Max` column as written.
    pub max: f64,
    /// The decoded histogram.
    pub histogram: Histogram<u64>,
}

/// A log read back.
#[derive(Debug, Clone, Default)]
pub struct ParsedLog {
    /// The `StartTime` header, seconds since the epoch.
    pub start_time_s: Option<f64>,
    /// The `BaseTime` header, seconds since the epoch.
    pub base_time_s: Option<f64>,
    /// The intervals, in file order.
    pub intervals: Vec<LoggedInterval>,
}

impl ParsedLog {
    /// Sums the intervals of each tag into one histogram (bounds 1 ns … 60 s, 3 digits,
    /// as the monitor records): the whole run of each figure. Untagged intervals are
    /// summed under the empty tag.
    ///
    /// # Errors
    /// [`HlogError::Decode`] when an interval holds values beyond those bounds.
    pub fn totals_by_tag(&self) -> Result<BTreeMap<String, Histogram<u64>>, HlogError> {
        let mut out: BTreeMap<String, Histogram<u64>> = BTreeMap::new();
        for (index, iv) in self.intervals.iter().enumerate() {
            let total = out
                .entry(iv.tag.clone().unwrap_or_default())
                .or_insert_with(node_runtime::stats::latency_histogram);
            total.add(&iv.histogram).map_err(|e| HlogError::Decode {
                index,
                reason: format!("{e:?}"),
            })?;
        }
        Ok(out)
    }
}

/// Reads an interval log (comments and the legend are skipped).
///
/// # Errors
/// [`HlogError`] naming the byte or the interval that failed.
pub fn read_log(bytes: &[u8]) -> Result<ParsedLog, HlogError> {
    let mut log = ParsedLog::default();
    let mut deserializer = Deserializer::new();
    for entry in IntervalLogIterator::new(bytes) {
        match entry.map_err(|e| match e {
            hdrhistogram::serialization::interval_log::LogIteratorError::ParseError { offset } => {
                HlogError::Parse { offset }
            }
        })? {
            LogEntry::StartTime(d) => log.start_time_s = Some(d.as_secs_f64()),
            LogEntry::BaseTime(d) => log.base_time_s = Some(d.as_secs_f64()),
            LogEntry::Interval(iv) => {
                let index = log.intervals.len();
                let raw =
                    base64_decode(iv.encoded_histogram()).ok_or(HlogError::Base64 { index })?;
                let histogram: Histogram<u64> = deserializer
                    .deserialize(&mut raw.as_slice())
                    .map_err(|e| HlogError::Decode {
                        index,
                        reason: e.to_string(),
                    })?;
                log.intervals.push(LoggedInterval {
                    tag: iv.tag().map(|t| t.as_str().to_string()),
                    start_s: iv.start_timestamp().as_secs_f64(),
                    length_s: iv.duration().as_secs_f64(),
                    max: iv.max(),
                    histogram,
                });
            }
        }
    }
    Ok(log)
}

/// Decodes standard base64 (RFC 4648 alphabet, `=` padding optional); `None` on any
/// other character.
fn base64_decode(text: &str) -> Option<Vec<u8>> {
    fn sextet(c: u8) -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    }
    let body = text.trim_end().trim_end_matches('=');
    let mut out = Vec::with_capacity(body.len() * 3 / 4);
    let mut acc = 0_u32;
    let mut bits = 0;
    for &c in body.as_bytes() {
        acc = (acc << 6) | sextet(c)?;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_decodes_the_rfc_4648_examples() {
        assert_eq!(base64_decode("").unwrap(), b"");
        assert_eq!(base64_decode("Zg==").unwrap(), b"f");
        assert_eq!(base64_decode("Zm8=").unwrap(), b"fo");
        assert_eq!(base64_decode("Zm9v").unwrap(), b"foo");
        assert_eq!(base64_decode("Zm9vYmFy").unwrap(), b"foobar");
        assert!(base64_decode("Zm9v!").is_none());
    }

    #[test]
    fn iso_dates_are_utc_civil_dates() {
        // What the hand-written civil calendar this replaced printed for each instant.
        let after = |ms: u64| UNIX_EPOCH + Duration::from_millis(ms);
        let before = |us: u64| UNIX_EPOCH - Duration::from_micros(us);
        for (t, old) in [
            (UNIX_EPOCH, "1970-01-01T00:00:00.000Z"),
            (after(1_700_000_000_123), "2023-11-14T22:13:20.123Z"),
            (after(951_782_400_000), "2000-02-29T00:00:00.000Z"),
            (after(1_709_251_199_999), "2024-02-29T23:59:59.999Z"),
            (after(4_107_542_400_000), "2100-03-01T00:00:00.000Z"),
            (before(1_500), "1969-12-31T23:59:59.999Z"),
            (before(2_203_891_200_000_000), "1900-03-01T00:00:00.000Z"),
            (
                UNIX_EPOCH + Duration::from_nanos(1_234_567_890_999_999),
                "1970-01-15T06:56:07.890Z",
            ),
        ] {
            assert_eq!(iso8601_utc(t), old, "{t:?}");
        }
    }
}
