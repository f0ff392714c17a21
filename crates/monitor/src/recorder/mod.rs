//! The recorder: fed with every message of a run, it keeps the timing histograms, the
//! counts, the per-second interval histograms and the trace, allocating nothing per
//! message.
//!
//! # What each timing figure is
//!
//! Every figure is recorded in ns into an HdrHistogram of 1 ns … 60 s at 3 significant
//! digits, the runtime's latency histogram that every node records into
//! ([`new_timing_histogram`]); [`TimingFigure::definition`] is the text the summary and
//! the README print.
//!
//! | figure | from | definition |
//! |---|---|---|
//! | `tick_lateness` | truth | plant wake-up minus the tick's deadline (`lateness_ns`): cyclictest's latency |
//! | `period_jitter` | truth | \|wake_k − wake_{k−1} − Ts\| over consecutive ticks: LinuxCNC's jitter |
//! | `round_trip` | truth | command arrival at the plant minus sample publication, answered ticks only |
//! | `servo_wakeup` | telemetry | servo has sample k minus the plant published it |
//! | `servo_compute` | telemetry | the controller's computation for sample k |
//!
//! # Losses
//!
//! The loop's figures (ticks, misses, late commands, samples the servo skipped) are the
//! counters the plant and the servo publish, so they are right even when the monitor
//! lost messages. The monitor's own loss is counted per topic from the sequence numbers:
//! a jump from k to k + n is n − 1 messages lost. A message that arrives with a seq at or
//! below the last one of its topic is counted as out of order and not recorded.
//!
//! # Use
//!
//! Feed every message with the `on_*` methods (they allocate nothing, lock nothing and
//! do no I/O), call [`Recorder::end_batch`] after each drain of the subscribers (it joins
//! the trace, encodes finished intervals and reserves trace memory, outside the receive
//! loop), and [`Recorder::finish`] at the end.

use std::collections::VecDeque;
use std::time::{Duration, SystemTime};

use hdrhistogram::Histogram;
use wire::names::RECORDER_BUFFER;
use wire::{
    Command, PlantTruth, PositionSample, SeekRequest, ServoTelemetry, FLAG_LAST, FLAG_LOCKSTEP,
};

use crate::hlog::IntervalEncoder;
use crate::trace::{SeekRecord, TraceRow};

mod counts;
mod intervals;
mod join;
mod status;
mod timing;

use counts::TopicSkips;
pub use counts::{Counts, TopicCounts};
pub use status::LiveStatus;
pub use timing::{new_timing_histogram, TimingFigure};

use intervals::{FinishedInterval, IntervalState};

/// How the recorder is set up.
#[derive(Debug, Clone, PartialEq)]
pub struct RecorderConfig {
    /// Nominal sample period, s: the interval histograms cover `round(1/ts_s)` ticks each
    /// (one second of the plant's clock), and the period jitter uses it until the plant's
    /// own period (`PositionSample::ts_ns`) is seen.
    pub ts_s: f64,
    /// Samples the run is expected to have, if known: the trace is reserved for them up
    /// front, and the live status shows the progress.
    pub expected_samples: Option<u64>,
    /// The sample from which the drive's runout and noise act (`None`: all along): the
    /// live status line ends the record of a seek on the quiet drive there, as the
    /// report does ([`crate::report::ReportOptions::quiet_until_seq`]).
    pub quiet_until_seq: Option<u64>,
}

impl Default for RecorderConfig {
    fn default() -> Self {
        Self {
            ts_s: 25e-6,
            expected_samples: None,
            quiet_until_seq: None,
        }
    }
}

/// Why a recorder could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RecorderError {
    /// The sample period is out of range.
    #[error("ts_s is {0}; allowed: 1e-7 ..= 1 (s)")]
    BadPeriod(f64),
    /// More samples expected than the trace can hold.
    #[error("expected_samples is {0}; allowed: 1 ..= {MAX_EXPECTED_SAMPLES}")]
    BadExpected(u64),
}

/// The most samples a trace may be reserved for up front (≈ 2 h at 40 kHz, 35 GB).
pub const MAX_EXPECTED_SAMPLES: u64 = 300_000_000;

/// Trace rows reserved at a time when the run's length is not known (≈ 6.5 s at 40 kHz).
pub const TRACE_CHUNK_ROWS: usize = 1 << 18;

/// One side of the join waits at most this many messages for the other side.
const JOIN_WAIT: usize = 2 * RECORDER_BUFFER;
/// Capacity of each join queue.
const JOIN_CAPACITY: usize = 4 * RECORDER_BUFFER;
/// Spare histograms per figure for finished intervals awaiting encoding.
const INTERVAL_POOL: usize = 2;

/// Everything a finished recording holds.
#[derive(Debug)]
pub struct Recording {
    /// Sample period the run used, s (the plant's, or the configured one).
    pub ts_s: f64,
    /// The plant's computation delay Td, s, if a sample said.
    pub td_s: Option<f64>,
    /// Whether the plant ran in lockstep (`None` if no sample said).
    pub lockstep: Option<bool>,
    /// The configured period, s, when the plant's differs from it.
    pub configured_ts_s: Option<f64>,
    /// Samples the run was expected to have, as configured.
    pub expected_samples: Option<u64>,
    /// Whether the plant's last sample (`FLAG_LAST`) was seen.
    pub saw_last_sample: bool,
    /// Whether the monitor listened before the plant started (see
    /// [`Recorder::set_listened_from_start`]).
    pub listened_from_start: bool,
    /// Every count.
    pub counts: Counts,
    /// Whole-run histograms, in the order of [`TimingFigure::ALL`].
    pub totals: Vec<Histogram<u64>>,
    /// The interval lines of the `.hlog` (without the header).
    pub hlog_body: Vec<u8>,
    /// Wall-clock time of tick 0 (estimated), the `.hlog` BaseTime.
    pub base_time: SystemTime,
    /// The trace.
    pub rows: Vec<TraceRow>,
    /// The seek requests seen.
    pub seeks: Vec<SeekRecord>,
}

/// The recorder. See the [module documentation](self).
#[derive(Debug)]
pub struct Recorder {
    cfg_ts_ns: u64,
    period_ns: u64,
    plant_ts_ns: Option<u32>,
    td_ns: Option<u32>,
    lockstep: Option<bool>,
    saw_last: bool,
    ticks_per_interval: u64,
    expected_samples: Option<u64>,
    quiet_until_seq: Option<u64>,
    counts: Counts,
    skips: TopicSkips,
    totals: Vec<Histogram<u64>>,
    current: Vec<IntervalState>,
    finished: Vec<FinishedInterval>,
    pool: Vec<Histogram<u64>>,
    encoder: IntervalEncoder,
    hlog_body: Vec<u8>,
    last_wake: Option<(u64, u64)>,
    pending_truth: VecDeque<PlantTruth>,
    pending_telemetry: VecDeque<ServoTelemetry>,
    rows: Vec<TraceRow>,
    seeks: Vec<SeekRecord>,
    wall_origin: (SystemTime, u64),
    base_time: Option<SystemTime>,
    listened_from_start: bool,
    status_scratch: Vec<f64>,
}

impl Recorder {
    /// A recorder with every buffer allocated: histograms (touched), join queues,
    /// interval pool, and the trace (reserved for `expected_samples` rows, or a first
    /// chunk).
    ///
    /// # Errors
    /// [`RecorderError`] for a period outside 0.1 µs … 1 s or an expected length outside
    /// 1 … [`MAX_EXPECTED_SAMPLES`].
    pub fn new(cfg: &RecorderConfig) -> Result<Self, RecorderError> {
        if !(cfg.ts_s.is_finite() && (1e-7..=1.0).contains(&cfg.ts_s)) {
            return Err(RecorderError::BadPeriod(cfg.ts_s));
        }
        if let Some(n) = cfg.expected_samples {
            if n == 0 || n > MAX_EXPECTED_SAMPLES {
                return Err(RecorderError::BadExpected(n));
            }
        }
        let cfg_ts_ns = (cfg.ts_s * 1e9).round() as u64;
        let ticks_per_interval = ((1.0 / cfg.ts_s).round() as u64).max(1);
        let totals = TimingFigure::ALL
            .iter()
            .map(|_| new_timing_histogram())
            .collect();
        let current = TimingFigure::ALL
            .iter()
            .map(|_| IntervalState::new(new_timing_histogram()))
            .collect();
        let pool = (0..TimingFigure::ALL.len() * INTERVAL_POOL)
            .map(|_| new_timing_histogram())
            .collect();
        let rows_capacity = match cfg.expected_samples {
            Some(n) => n as usize + JOIN_CAPACITY,
            None => TRACE_CHUNK_ROWS,
        };
        // Reserved, not touched: a page fault on the first row of a page costs the
        // monitor, never the loop, and a long run's trace is not resident before it is
        // written.
        let rows = Vec::with_capacity(rows_capacity);
        Ok(Self {
            cfg_ts_ns,
            period_ns: cfg_ts_ns,
            plant_ts_ns: None,
            td_ns: None,
            lockstep: None,
            saw_last: false,
            ticks_per_interval,
            expected_samples: cfg.expected_samples,
            quiet_until_seq: cfg.quiet_until_seq,
            counts: Counts::default(),
            skips: TopicSkips::default(),
            totals,
            current,
            finished: Vec::with_capacity(TimingFigure::ALL.len() * (INTERVAL_POOL + 1)),
            pool,
            encoder: IntervalEncoder::new(),
            hlog_body: Vec::with_capacity(1 << 16),
            last_wake: None,
            pending_truth: VecDeque::with_capacity(JOIN_CAPACITY),
            pending_telemetry: VecDeque::with_capacity(JOIN_CAPACITY),
            rows,
            seeks: Vec::with_capacity(wire::names::REFERENCE_BUFFER),
            wall_origin: (SystemTime::now(), node_runtime::clock::monotonic_ns()),
            base_time: None,
            listened_from_start: false,
            status_scratch: Vec::with_capacity(ticks_per_interval as usize),
        })
    }

    /// Records a position sample: its seq (gaps), the plant's period and delay, the
    /// lockstep and last-sample flags.
    #[inline]
    pub fn on_sample(&mut self, s: &PositionSample) {
        if !self.counts.sample.accept(s.seq, 0, &mut self.skips.sample) {
            return;
        }
        self.counts.ticks = self.counts.ticks.max(s.seq.saturating_add(1));
        if s.ts_ns > 0 {
            self.plant_ts_ns = Some(s.ts_ns);
            self.period_ns = u64::from(s.ts_ns);
        }
        self.td_ns = Some(s.td_ns);
        self.lockstep = Some(s.flags & FLAG_LOCKSTEP != 0);
        if s.flags & FLAG_LAST != 0 {
            self.saw_last = true;
        }
    }

    /// Records a command: its seq (gaps) and the servo's skipped-sample counter.
    #[inline]
    pub fn on_command(&mut self, c: &Command) {
        if !self
            .counts
            .command
            .accept(c.seq, c.skipped_total, &mut self.skips.command)
        {
            return;
        }
        self.counts.servo_skipped_samples = self.counts.servo_skipped_samples.max(c.skipped_total);
    }

    /// Records servo telemetry: wake-up latency, compute time, counters, and its side of
    /// the trace row.
    #[inline]
    pub fn on_telemetry(&mut self, m: &ServoTelemetry) {
        if !self
            .counts
            .telemetry
            .accept(m.seq, m.skipped_total, &mut self.skips.telemetry)
        {
            return;
        }
        self.counts.servo_skipped_samples = self.counts.servo_skipped_samples.max(m.skipped_total);
        self.counts.servo_seeks_applied = m.seeks_applied;
        self.counts.servo_seeks_rejected = m.seeks_rejected;
        for f in [TimingFigure::ServoWakeup, TimingFigure::ServoCompute] {
            if let Some(v) = f.of_telemetry(m) {
                self.record(f, m.seq, v);
            }
        }
        self.push_pending_telemetry(*m);
    }

    /// Records plant truth: lateness, period jitter, round trip, miss counters, and its
    /// side of the trace row.
    #[inline]
    pub fn on_truth(&mut self, t: &PlantTruth) {
        if !self.counts.truth.accept(t.seq, 0, &mut self.skips.truth) {
            return;
        }
        self.counts.ticks = self.counts.ticks.max(t.seq.saturating_add(1));
        self.counts.deadline_misses = self.counts.deadline_misses.max(t.misses_total);
        self.counts.late_commands = self.counts.late_commands.max(t.late_commands_total);
        if self.base_time.is_none() {
            let tick0_ns = t
                .deadline_ns
                .saturating_sub(t.seq.saturating_mul(self.period_ns));
            self.base_time = Some(self.wall_at(tick0_ns));
        }
        if let Some(v) = TimingFigure::TickLateness.of_truth(t) {
            self.record(TimingFigure::TickLateness, t.seq, v);
        }
        if let Some((prev_seq, prev_wake)) = self.last_wake {
            if prev_seq + 1 == t.seq {
                let interval = t.wake_ns as i128 - prev_wake as i128;
                let jitter = (interval - self.period_ns as i128).unsigned_abs();
                self.record(
                    TimingFigure::PeriodJitter,
                    t.seq,
                    jitter.min(u64::MAX as u128) as u64,
                );
            }
        }
        self.last_wake = Some((t.seq, t.wake_ns));
        if let Some(v) = TimingFigure::RoundTrip.of_truth(t) {
            self.counts.answered_seen += 1;
            self.record(TimingFigure::RoundTrip, t.seq, v);
        } else {
            self.counts.missed_seen += 1;
        }
        self.push_pending_truth(*t);
    }

    /// Records a seek request.
    pub fn on_seek(&mut self, r: &SeekRequest) {
        self.counts.seek_requests += 1;
        self.seeks
            .push(SeekRecord::new(r, self.counts.sample.last_seq));
    }

    /// Says that the monitor listened before the plant started (no sample publisher
    /// existed when its subscribers were created): every tick from 0 on should have
    /// reached it, so the ticks before the first one received are its loss too
    /// (counted by [`Recorder::finish`]). Without this they count as having happened
    /// before the monitor listened.
    pub fn set_listened_from_start(&mut self, yes: bool) {
        self.listened_from_start = yes;
    }

    /// Whether the plant runs in lockstep, as its samples say (`None` before the first).
    pub fn lockstep(&self) -> Option<bool> {
        self.lockstep
    }

    /// Whether the plant's last sample (`FLAG_LAST`) was seen.
    pub fn saw_last_sample(&self) -> bool {
        self.saw_last
    }

    /// The counts so far.
    pub fn counts(&self) -> &Counts {
        &self.counts
    }

    /// The whole-run histogram of `t` so far.
    pub fn total(&self, t: TimingFigure) -> &Histogram<u64> {
        &self.totals[t.index()]
    }

    /// The trace rows joined so far (rows still waiting for their other side are not
    /// in it until [`Recorder::end_batch`] or [`Recorder::finish`]).
    pub fn rows(&self) -> &[TraceRow] {
        &self.rows
    }

    /// The seek requests seen so far.
    pub fn seeks(&self) -> &[SeekRecord] {
        &self.seeks
    }

    /// The sample period in use, s.
    pub fn ts_s(&self) -> f64 {
        self.period_ns as f64 * 1e-9
    }

    /// Work done between drains, outside the receive loop: joins truth and telemetry
    /// into trace rows, encodes the interval histograms that finished, and reserves
    /// trace memory for the next drains.
    pub fn end_batch(&mut self) {
        self.join(false);
        self.encode_finished();
        let spare = self.rows.capacity() - self.rows.len();
        if spare < 4 * JOIN_CAPACITY {
            let more = match self.expected_samples {
                Some(n) if (n as usize) > self.rows.len() => {
                    (n as usize - self.rows.len() + JOIN_CAPACITY).max(4 * JOIN_CAPACITY)
                }
                _ => TRACE_CHUNK_ROWS,
            };
            self.rows.reserve(more);
        }
    }

    /// The live status: counts and round trip so far, the latest seek's settling time
    /// (only once it settled: [`crate::report::live_last_seek_settling_s`]), the PES 3σ of
    /// the last second (measured, y_meas − yr, when the plant side sends no truth).
    /// Computed outside the receive loop (it scans the end of the trace).
    pub fn live_status(&mut self) -> LiveStatus {
        let rt = &self.totals[TimingFigure::RoundTrip.index()];
        let q = |p: f64| (!rt.is_empty()).then(|| rt.value_at_quantile(p));
        let last_seek_settling_s = crate::seeks::live_last_seek_settling_s(
            &self.rows,
            &self.seeks,
            self.ts_s(),
            self.quiet_until_seq,
        );
        self.status_scratch.clear();
        let from = self
            .rows
            .len()
            .saturating_sub(self.ticks_per_interval as usize);
        let source = crate::position::PositionSource::of_rows(&self.rows[from..]);
        let mut yr = self.rows[..from]
            .iter()
            .rev()
            .find(|r| r.has_telemetry == 1 && r.yr_um.is_finite())
            .map_or(0.0, |r| r.yr_um);
        for r in &self.rows[from..] {
            if r.has_telemetry == 1 && r.yr_um.is_finite() {
                yr = r.yr_um;
            }
            self.status_scratch.extend(source.pes_um(r, yr));
        }
        let pes_three_sigma_um = crate::metrics::pes_stats(&self.status_scratch)
            .ok()
            .map(|s| s.three_sigma);
        LiveStatus {
            ticks: self.counts.ticks,
            deadline_misses: self.counts.deadline_misses,
            round_trip_p50_ns: q(0.5),
            round_trip_p99_ns: q(0.99),
            round_trip_max_ns: (!rt.is_empty()).then(|| rt.max()),
            last_seek_settling_s,
            pes_three_sigma_um,
            monitor_lost: self.counts.monitor_lost_total(),
            expected_samples: self.expected_samples,
        }
    }

    /// Ends the recording: joins what is left (a row waiting for its other side gets it
    /// as missing), closes the current intervals and hands everything over.
    pub fn finish(mut self) -> Recording {
        self.join(true);
        if self.listened_from_start {
            let (c, k) = (&mut self.counts, &self.skips);
            c.sample.count_leading_gap(&k.sample);
            c.command.count_leading_gap(&k.command);
            c.telemetry.count_leading_gap(&k.telemetry);
            c.truth.count_leading_gap(&k.truth);
        }
        for i in 0..self.current.len() {
            self.close_interval(i);
        }
        self.encode_finished();
        let configured_ts_s = match self.plant_ts_ns {
            Some(ts) if u64::from(ts) != self.cfg_ts_ns => Some(self.cfg_ts_ns as f64 * 1e-9),
            _ => None,
        };
        Recording {
            ts_s: self.period_ns as f64 * 1e-9,
            td_s: self.td_ns.map(|td| f64::from(td) * 1e-9),
            lockstep: self.lockstep,
            configured_ts_s,
            expected_samples: self.expected_samples,
            saw_last_sample: self.saw_last,
            listened_from_start: self.listened_from_start,
            counts: self.counts,
            totals: self.totals,
            hlog_body: self.hlog_body,
            base_time: self.base_time.unwrap_or(self.wall_origin.0),
            rows: self.rows,
            seeks: self.seeks,
        }
    }

    fn wall_at(&self, mono_ns: u64) -> SystemTime {
        let (wall0, mono0) = self.wall_origin;
        if mono_ns >= mono0 {
            wall0 + Duration::from_nanos(mono_ns - mono0)
        } else {
            wall0
                .checked_sub(Duration::from_nanos(mono0 - mono_ns))
                .unwrap_or(wall0)
        }
    }
}
