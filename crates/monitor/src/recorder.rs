//! The recorder: fed with every message of a run, it keeps the timing histograms, the
//! counts, the per-second interval histograms and the trace, allocating nothing per
//! message.
//!
//! # What each timing figure is
//!
//! Every figure is recorded in ns into an HdrHistogram of 1 ns … 60 s at 3 significant
//! digits ([`new_timing_histogram`]); [`Timing::definition`] is the text the summary
//! and the README print.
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
use serde::Serialize;
use wire::services::RECORDER_BUFFER;
use wire::{
    Command, PlantTruth, PositionSample, SeekRequest, ServoTelemetry, FLAG_LAST, FLAG_LOCKSTEP,
};

use crate::hlog::IntervalEncoder;
use crate::trace::{SeekRecord, TraceRow};

/// Lowest value of the timing histograms, ns.
pub const TIMING_LOW_NS: u64 = 1;
/// Highest value of the timing histograms, ns (60 s; larger values saturate there).
pub const TIMING_HIGH_NS: u64 = 60_000_000_000;
/// Significant digits of the timing histograms.
pub const TIMING_SIGFIG: u8 = 3;

/// A histogram of the monitor's timing figures: 1 ns … 60 s, 3 significant digits.
pub fn new_timing_histogram() -> Histogram<u64> {
    Histogram::<u64>::new_with_bounds(TIMING_LOW_NS, TIMING_HIGH_NS, TIMING_SIGFIG)
        .expect("constant bounds are valid")
}

/// The timing figures the monitor records.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Timing {
    /// Plant wake-up minus deadline (cyclictest).
    TickLateness,
    /// |interval between two wake-ups − Ts| (LinuxCNC).
    PeriodJitter,
    /// Sample published → command at the plant.
    RoundTrip,
    /// Sample published → servo has it.
    ServoWakeup,
    /// Controller computation per sample.
    ServoCompute,
}

impl Timing {
    /// Every figure, in the order of the summary.
    pub const ALL: [Timing; 5] = [
        Timing::TickLateness,
        Timing::PeriodJitter,
        Timing::RoundTrip,
        Timing::ServoWakeup,
        Timing::ServoCompute,
    ];

    /// Position in [`Timing::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The name used in file names, tags and JSON keys: `tick_lateness`, ….
    pub fn name(self) -> &'static str {
        match self {
            Timing::TickLateness => "tick_lateness",
            Timing::PeriodJitter => "period_jitter",
            Timing::RoundTrip => "round_trip",
            Timing::ServoWakeup => "servo_wakeup",
            Timing::ServoCompute => "servo_compute",
        }
    }

    /// The figure named `name` ([`Timing::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }

    /// What the figure measures, in words, with its source fields.
    pub fn definition(self) -> &'static str {
        match self {
            Timing::TickLateness => {
                "plant wake-up minus the tick's deadline, PlantTruth.wake_ns - deadline_ns \
                 (lateness_ns), ns: cyclictest's latency definition. An early wake-up counts \
                 as 0. Lockstep runs have no deadline: 0 by definition."
            }
            Timing::PeriodJitter => {
                "|wake_k - wake_(k-1) - Ts| over consecutive ticks k-1, k that both reached the \
                 monitor (PlantTruth.wake_ns; Ts from the plant's samples), ns: LinuxCNC's \
                 jitter definition (latency-test). Meaningless in lockstep."
            }
            Timing::RoundTrip => {
                "command k reached the plant minus sample k was published, \
                 PlantTruth.round_trip_ns, ns, over answered ticks only (a miss has no arrival)"
            }
            Timing::ServoWakeup => {
                "the servo had sample k minus the plant published it, ServoTelemetry.received_ns \
                 - sample_published_ns, ns: the transport plus the servo's wake-up"
            }
            Timing::ServoCompute => {
                "the controller's computation for sample k (seek handling and the law), \
                 ServoTelemetry.compute_ns, ns"
            }
        }
    }

    /// The message the figure is taken from (`truth` or `telemetry`).
    pub fn source_topic(self) -> &'static str {
        match self {
            Timing::TickLateness | Timing::PeriodJitter | Timing::RoundTrip => "truth",
            Timing::ServoWakeup | Timing::ServoCompute => "telemetry",
        }
    }
}

/// What the monitor received of one topic.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct TopicCounts {
    /// Messages recorded.
    pub received: u64,
    /// Messages lost by the monitor: the sum of the gaps in seq (k → k + n is n − 1),
    /// less the samples the servo says it skipped (commands, telemetry), plus the ticks
    /// before the first one received when the monitor listened before the plant
    /// started.
    pub lost: u64,
    /// Seqs the sender never sent: samples the servo skipped (commands, telemetry).
    pub not_sent: u64,
    /// Messages with a seq at or below the previous one of the topic, not recorded.
    pub out_of_order: u64,
    /// The first seq recorded.
    pub first_seq: Option<u64>,
    /// The last seq recorded.
    pub last_seq: Option<u64>,
    /// The sender's skipped counter in the first and the last message recorded.
    #[serde(skip)]
    skipped: Option<(u64, u64)>,
}

impl TopicCounts {
    /// Counts one message of sequence number `seq`; false when it is out of order.
    /// `skipped_total` is the sender's count of seqs it skipped so far (0 for senders
    /// that skip nothing): skipped seqs are not lost.
    #[inline]
    fn accept(&mut self, seq: u64, skipped_total: u64) -> bool {
        match self.last_seq {
            Some(last) if seq <= last => {
                self.out_of_order += 1;
                return false;
            }
            Some(last) => {
                let gap = seq - last - 1;
                let (first, prev) = self.skipped.unwrap_or((0, 0));
                let skipped = skipped_total.saturating_sub(prev).min(gap);
                self.not_sent += skipped;
                self.lost += gap - skipped;
                self.skipped = Some((first, skipped_total.max(prev)));
            }
            None => {
                self.first_seq = Some(seq);
                self.skipped = Some((skipped_total, skipped_total));
            }
        }
        self.last_seq = Some(seq);
        self.received += 1;
        true
    }

    /// Counts the seqs before the first one received as lost (the monitor listened
    /// from tick 0 on), less what the sender skipped before it.
    fn count_leading_gap(&mut self) {
        if let (Some(first), Some((skipped_before, _))) = (self.first_seq, self.skipped) {
            let skipped = skipped_before.min(first);
            self.not_sent += skipped;
            self.lost += first - skipped;
        }
    }
}

/// Every count of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Counts {
    /// Ticks of the loop: the highest sample or truth seq seen, plus 1.
    pub ticks: u64,
    /// Deadline misses of the loop, as the plant counts them (`misses_total` of the
    /// last truth seen).
    pub deadline_misses: u64,
    /// Commands that came after their deadline and were dropped by the plant
    /// (`late_commands_total` of the last truth).
    pub late_commands: u64,
    /// Samples the servo skipped because a newer one was waiting (`skipped_total` of
    /// the last command or telemetry).
    pub servo_skipped_samples: u64,
    /// Seek requests the servo applied (`seeks_applied` of the last telemetry).
    pub servo_seeks_applied: u64,
    /// Seek requests the servo refused (`seeks_rejected` of the last telemetry).
    pub servo_seeks_rejected: u64,
    /// Truths recorded of answered ticks (`miss == 0`).
    pub answered_seen: u64,
    /// Truths recorded of missed ticks (`miss == 1`).
    pub missed_seen: u64,
    /// Position samples.
    pub sample: TopicCounts,
    /// Commands.
    pub command: TopicCounts,
    /// Servo telemetry.
    pub telemetry: TopicCounts,
    /// Plant truth.
    pub truth: TopicCounts,
    /// Seek requests recorded (they carry no seq: a lost request cannot be counted).
    pub seek_requests: u64,
    /// Trace rows of which one side (truth or telemetry) arrived only after the row was
    /// written and was merged into it.
    pub late_joins: u64,
}

impl Counts {
    /// Messages the monitor lost, over every topic.
    pub fn monitor_lost_total(&self) -> u64 {
        self.sample.lost + self.command.lost + self.telemetry.lost + self.truth.lost
    }
}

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
}

impl Default for RecorderConfig {
    fn default() -> Self {
        Self {
            ts_s: 25e-6,
            expected_samples: None,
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

/// A finished interval histogram, waiting for [`Recorder::end_batch`] to encode it.
#[derive(Debug)]
struct FinishedInterval {
    timing: Timing,
    index: u64,
    ticks: u64,
    histogram: Histogram<u64>,
}

#[derive(Debug)]
struct IntervalState {
    index: u64,
    first_seq: u64,
    last_seq: u64,
    histogram: Histogram<u64>,
}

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
    /// Whole-run histograms, in the order of [`Timing::ALL`].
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
    counts: Counts,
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
        let totals = Timing::ALL.iter().map(|_| touched_histogram()).collect();
        let current = Timing::ALL
            .iter()
            .map(|_| IntervalState {
                index: 0,
                first_seq: 0,
                last_seq: 0,
                histogram: touched_histogram(),
            })
            .collect();
        let pool = (0..Timing::ALL.len() * INTERVAL_POOL)
            .map(|_| touched_histogram())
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
            counts: Counts::default(),
            totals,
            current,
            finished: Vec::with_capacity(Timing::ALL.len() * (INTERVAL_POOL + 1)),
            pool,
            encoder: IntervalEncoder::new(),
            hlog_body: Vec::with_capacity(1 << 16),
            last_wake: None,
            pending_truth: VecDeque::with_capacity(JOIN_CAPACITY),
            pending_telemetry: VecDeque::with_capacity(JOIN_CAPACITY),
            rows,
            seeks: Vec::with_capacity(wire::services::REFERENCE_BUFFER),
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
        if !self.counts.sample.accept(s.seq, 0) {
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
        if !self.counts.command.accept(c.seq, c.skipped_total) {
            return;
        }
        self.counts.servo_skipped_samples = self.counts.servo_skipped_samples.max(c.skipped_total);
    }

    /// Records servo telemetry: wake-up latency, compute time, counters, and its side of
    /// the trace row.
    #[inline]
    pub fn on_telemetry(&mut self, m: &ServoTelemetry) {
        if !self.counts.telemetry.accept(m.seq, m.skipped_total) {
            return;
        }
        self.counts.servo_skipped_samples = self.counts.servo_skipped_samples.max(m.skipped_total);
        self.counts.servo_seeks_applied = m.seeks_applied;
        self.counts.servo_seeks_rejected = m.seeks_rejected;
        self.record(
            Timing::ServoWakeup,
            m.seq,
            m.received_ns.saturating_sub(m.sample_published_ns),
        );
        self.record(Timing::ServoCompute, m.seq, m.compute_ns);
        self.push_pending_telemetry(*m);
    }

    /// Records plant truth: lateness, period jitter, round trip, miss counters, and its
    /// side of the trace row.
    #[inline]
    pub fn on_truth(&mut self, t: &PlantTruth) {
        if !self.counts.truth.accept(t.seq, 0) {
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
        self.record(Timing::TickLateness, t.seq, t.lateness_ns.max(0) as u64);
        if let Some((prev_seq, prev_wake)) = self.last_wake {
            if prev_seq + 1 == t.seq {
                let interval = t.wake_ns as i128 - prev_wake as i128;
                let jitter = (interval - self.period_ns as i128).unsigned_abs();
                self.record(
                    Timing::PeriodJitter,
                    t.seq,
                    jitter.min(u64::MAX as u128) as u64,
                );
            }
        }
        self.last_wake = Some((t.seq, t.wake_ns));
        if t.miss == 0 {
            self.counts.answered_seen += 1;
            self.record(Timing::RoundTrip, t.seq, t.round_trip_ns);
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
    pub fn total(&self, t: Timing) -> &Histogram<u64> {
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

    /// The live status: counts and round trip so far, the latest seek's settling time,
    /// the PES 3σ of the last second. Computed outside the receive loop (it scans the
    /// end of the trace).
    pub fn live_status(&mut self) -> LiveStatus {
        let rt = &self.totals[Timing::RoundTrip.index()];
        let q = |p: f64| (!rt.is_empty()).then(|| rt.value_at_quantile(p));
        let last_seek_settling_s =
            crate::report::live_last_seek_settling_s(&self.rows, &self.seeks, self.ts_s());
        self.status_scratch.clear();
        let from = self
            .rows
            .len()
            .saturating_sub(self.ticks_per_interval as usize);
        let mut yr = self.rows[..from]
            .iter()
            .rev()
            .find(|r| r.has_telemetry == 1 && r.yr_um.is_finite())
            .map_or(0.0, |r| r.yr_um);
        for r in &self.rows[from..] {
            if r.has_telemetry == 1 && r.yr_um.is_finite() {
                yr = r.yr_um;
            }
            if r.has_truth == 1 {
                self.status_scratch.push(r.y_um - r.d_um - yr);
            }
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
            for t in [
                &mut self.counts.sample,
                &mut self.counts.command,
                &mut self.counts.telemetry,
                &mut self.counts.truth,
            ] {
                t.count_leading_gap();
            }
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

    /// Records `value_ns` of figure `t` for tick `seq`, in the run's total and in the
    /// interval of `seq`.
    #[inline]
    fn record(&mut self, t: Timing, seq: u64, value_ns: u64) {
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
    fn close_interval(&mut self, i: usize) {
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
            timing: Timing::ALL[i],
            index: cur.index,
            ticks: end.saturating_sub(start).max(1),
            histogram,
        });
    }

    /// Encodes the finished intervals into `.hlog` lines and returns their histograms
    /// to the pool.
    fn encode_finished(&mut self) {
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
            if self.pool.len() < Timing::ALL.len() * INTERVAL_POOL {
                self.pool.push(f.histogram);
            }
        }
    }

    #[inline]
    fn push_pending_truth(&mut self, t: PlantTruth) {
        if self.pending_truth.len() == JOIN_CAPACITY {
            let old = self.pending_truth.pop_front().expect("the queue is full");
            let mut row = TraceRow::empty(old.seq);
            row.set_truth(&old);
            self.push_row(row);
        }
        self.pending_truth.push_back(t);
    }

    #[inline]
    fn push_pending_telemetry(&mut self, m: ServoTelemetry) {
        if self.pending_telemetry.len() == JOIN_CAPACITY {
            let old = self
                .pending_telemetry
                .pop_front()
                .expect("the queue is full");
            let mut row = TraceRow::empty(old.seq);
            row.set_telemetry(&old);
            self.push_row(row);
        }
        self.pending_telemetry.push_back(m);
    }

    /// Joins the two queues in seq order. A message waits for its other side while that
    /// side's queue is empty, up to [`JOIN_WAIT`] messages (or not at all with `flush`).
    fn join(&mut self, flush: bool) {
        loop {
            let t_seq = self.pending_truth.front().map(|t| t.seq);
            let m_seq = self.pending_telemetry.front().map(|m| m.seq);
            let mut row;
            match (t_seq, m_seq) {
                (Some(a), Some(b)) if a == b => {
                    let t = self.pending_truth.pop_front().expect("front exists");
                    let m = self.pending_telemetry.pop_front().expect("front exists");
                    row = TraceRow::empty(a);
                    row.set_truth(&t);
                    row.set_telemetry(&m);
                }
                // Each side arrives in seq order: the other side of the lower seq is not
                // coming any more.
                (Some(a), Some(b)) if a < b => {
                    let t = self.pending_truth.pop_front().expect("front exists");
                    row = TraceRow::empty(a);
                    row.set_truth(&t);
                }
                (Some(_), Some(b)) => {
                    let m = self.pending_telemetry.pop_front().expect("front exists");
                    row = TraceRow::empty(b);
                    row.set_telemetry(&m);
                }
                (Some(a), None) if flush || self.pending_truth.len() > JOIN_WAIT => {
                    let t = self.pending_truth.pop_front().expect("front exists");
                    row = TraceRow::empty(a);
                    row.set_truth(&t);
                }
                (None, Some(b)) if flush || self.pending_telemetry.len() > JOIN_WAIT => {
                    let m = self.pending_telemetry.pop_front().expect("front exists");
                    row = TraceRow::empty(b);
                    row.set_telemetry(&m);
                }
                _ => break,
            }
            self.push_row(row);
        }
    }

    /// Appends a row, or merges it into the row of the same seq written earlier (the
    /// other side came late), keeping the trace sorted by seq.
    fn push_row(&mut self, row: TraceRow) {
        match self.rows.last() {
            Some(last) if row.seq <= last.seq => {
                self.counts.late_joins += 1;
                match self.rows.binary_search_by_key(&row.seq, |r| r.seq) {
                    Ok(i) => {
                        let r = &mut self.rows[i];
                        if row.has_truth == 1 && r.has_truth == 0 {
                            r.t_s = row.t_s;
                            r.y_meas_um = row.y_meas_um;
                            r.y_um = row.y_um;
                            r.yv_um = row.yv_um;
                            r.yp_um = row.yp_um;
                            r.d_um = row.d_um;
                            r.u_vcm_applied_v = row.u_vcm_applied_v;
                            r.u_pzt_applied_v = row.u_pzt_applied_v;
                            r.miss = row.miss;
                            r.has_truth = 1;
                        }
                        if row.has_telemetry == 1 && r.has_telemetry == 0 {
                            r.yr_um = row.yr_um;
                            r.u_vcm_v = row.u_vcm_v;
                            r.u_pzt_v = row.u_pzt_v;
                            r.gamma = row.gamma;
                            r.mode = row.mode;
                            r.has_telemetry = 1;
                        }
                    }
                    Err(i) => self.rows.insert(i, row),
                }
            }
            _ => self.rows.push(row),
        }
    }
}

/// A timing histogram with its counts array written once, so that its pages are
/// resident before the first record.
fn touched_histogram() -> Histogram<u64> {
    let mut h = new_timing_histogram();
    h.record(TIMING_HIGH_NS)
        .expect("the highest value is in range");
    h.reset();
    h
}
