//! The per-second interval histograms: each figure's current interval, closed when its
//! second of the plant's clock ends and encoded into `.hlog` lines between drains.

use std::time::Duration;

use hdrhistogram::Histogram;

use super::{new_timing_histogram, Recorder, TimingFigure, INTERVAL_POOL};

/// A finished interval histogram, waiting for [`Recorder::end_batch`] to encode it.
#[derive(Debug)]
pub(super) struct FinishedInterval {
    timing: TimingFigure,
    index: u64,
    ticks: u64,
    histogram: Histogram<u64>,
}

#[derive(Debug)]
pub(super) struct IntervalState {
    index: u64,
    first_seq: u64,
    last_seq: u64,
    histogram: Histogram<u64>,
}

impl IntervalState {
    /// An empty interval recording into `histogram`.
    pub(super) fn new(histogram: Histogram<u64>) -> Self {
        Self {
            index: 0,
            first_seq: 0,
            last_seq: 0,
            histogram,
        }
    }
}

impl Recorder {
    /// Records `value_ns` of figure `t` for tick `seq`, in the run's total and in the
    /// interval of `seq`.
    #[inline]
    pub(super) fn record(&mut self, t: TimingFigure, seq: u64, value_ns: u64) {
        let i = t.index();
        self.totals[i].saturating_record(value_ns);
        let index = seq / self.ticks_per_interval;
        let cur = &mut self.current[i];
        if index != cur.index && !cur.histogram.is_empty() {
            self.close_interval(i);
        }
        let cur = &mut self.current[i];
        if cur.histogram.is_empty() {
            cur.index = index;
            cur.first_seq = seq;
        }
        cur.last_seq = seq;
        cur.histogram.saturating_record(value_ns);
    }

    /// Moves the current interval of figure `i` to the finished list (if it holds
    /// anything), swapping in a spare histogram.
    pub(super) fn close_interval(&mut self, i: usize) {
        if self.current[i].histogram.is_empty() {
            return;
        }
        // The pool is empty only if end_batch was not called for several intervals.
        let spare = self.pool.pop().unwrap_or_else(new_timing_histogram);
        let cur = &mut self.current[i];
        let histogram = std::mem::replace(&mut cur.histogram, spare);
        let start = cur.index * self.ticks_per_interval;
        let end = (start + self.ticks_per_interval).min(cur.last_seq + 1);
        self.finished.push(FinishedInterval {
            timing: TimingFigure::ALL[i],
            index: cur.index,
            ticks: end.saturating_sub(start).max(1),
            histogram,
        });
    }

    /// Encodes the finished intervals into `.hlog` lines and returns their histograms
    /// to the pool.
    pub(super) fn encode_finished(&mut self) {
        // Intervals in time order, then figure order, as a log is read.
        self.finished.sort_by_key(|f| (f.index, f.timing));
        let ts_ns = self.period_ns;
        for mut f in self.finished.drain(..) {
            let start = Duration::from_nanos(f.index * self.ticks_per_interval * ts_ns);
            let length = Duration::from_nanos(f.ticks * ts_ns);
            self.encoder
                .write_interval(
                    &mut self.hlog_body,
                    f.timing.name(),
                    start,
                    length,
                    &f.histogram,
                )
                .expect("encoding into memory with a valid tag cannot fail");
            f.histogram.reset();
            if self.pool.len() < TimingFigure::ALL.len() * INTERVAL_POOL {
                self.pool.push(f.histogram);
            }
        }
    }
}
