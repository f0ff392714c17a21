//! From a recording to a run directory: the tracking figures (per seek, per
//! track-following stretch), the timing statistics, `summary.json`, the `.hgrm` and
//! `.hlog` files, the traces and the plots; and back, from a run directory to its plots
//! (`monitor report`).
//!
//! # Tracking
//!
//! **Seeks.** A seek takes effect at the sample where the servo's reference `yr_um`
//! becomes the request's target. Each request seen (in the servo's order: by `at_seq`,
//! then arrival) is matched to the first change of `yr_um` in the trace, at or after its
//! `at_seq`, to its target; a change that no request explains (the request was sent
//! before the monitor subscribed, as a launcher that sends its schedule first does) is
//! a seek too, and so is a non-zero reference in sample 0 (the servo starts at yr = 0). A request whose target never appears is listed as
//! not applied. The seek's record runs from that sample to the next seek (or the end, or
//! for a seek on the quiet drive the sample where the runout starts: `quiet_until_seq`),
//! and its metrics are the in-process runner's: [`seek_metrics`]`(y, Some(yp), ts, y_start,
//! target, 0.05)` on the true position from the plant, with `y_start` the true position
//! at the sample before the seek (0 for a seek at sample 0, where the drive starts at
//! rest; the seek's own first sample when the trace lacks the one before), plus the
//! settling time into the track-pitch window ±`track_window_fraction` ×
//! `track_pitch_nm` ([`settling_time_abs_s`]). A record missing samples (the monitor's
//! loss) gets no metrics: they would not be those of the run.
//!
//! **Track following.** Over each stretch (`--track-following FROM:TO`, seq FROM
//! included, TO excluded; by default the whole record when there is no seek, otherwise
//! each seek's record from its track-window settling instant on, when at least
//! [`MIN_STRETCH_SAMPLES`] long): PES = y − d − yr (true position minus runout minus the
//! reference: the in-process runner's y − d at yr = 0; see [`pes_um`]) mean, σ, 3σ and
//! peak ([`pes_stats`]), its Welch PSD
//! ([`welch_psd`], segments of the largest power of two ≤ 4096 samples that fits), and
//! with `samples_per_rev` the repeatable/non-repeatable split ([`rro_nrro_split`]): RPE
//! peak-to-peak and NRPE 3σ.
//!
//! The track pitch is an assumption: the paper gives none; 250 nm (≈ 100 kTPI) is the
//! default, configurable.

use std::collections::BTreeMap;
use std::fs;
use std::io::{self, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::SystemTime;

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use wire::trace::{read_csv, write_csv};
use wire::{MODE_CONVENTIONAL, MODE_PROPOSED, MODE_VCM_ONLY};

use crate::hgrm::write_percentile_distribution;
use crate::hlog::{read_log, write_header};
use crate::metrics::{
    pes_stats, rro_nrro_split, seek_metrics, settling_time_abs_s, welch_psd, MetricsError, Psd,
    SeekMetrics,
};
use crate::plot::{latency_svg, pes_svg, seek_response_svg, PesSeries, PlotError, SeekPlot};
use crate::recorder::{new_timing_histogram, Counts, Recording, Timing};
use crate::trace::{SeekRecord, TraceRow};

/// The paper's settling band: ±5 % of the seek length.
pub const PAPER_BAND_FRACTION: f64 = 0.05;
/// Default track pitch, nm (an assumption: the paper gives none).
pub const DEFAULT_TRACK_PITCH_NM: f64 = 250.0;
/// Default half-width of the track-pitch settling window, as a fraction of the pitch
/// (±10 %, the IEEJ benchmark's ±0.1 track).
pub const DEFAULT_TRACK_WINDOW_FRACTION: f64 = 0.1;
/// LinuxCNC's bar: a 40 kHz base thread is "very nice" under 20 µs max jitter.
pub const LINUXCNC_VERY_NICE_MAX_JITTER_US: f64 = 20.0;
/// Shortest default track-following stretch, samples.
pub const MIN_STRETCH_SAMPLES: usize = 64;
/// Longest Welch segment, samples (≈ 10 Hz resolution at 40 kHz).
pub const MAX_PSD_SEGMENT: usize = 4096;
/// Version of the `summary.json` layout.
pub const SUMMARY_FORMAT: u32 = 1;
/// The iceoryx2 version the workspace is built with (checked against Cargo.lock by a
/// test).
pub const ICEORYX2_VERSION: &str = "0.10.0";
/// The hdrhistogram crate version (checked against Cargo.lock by a test).
pub const HDRHISTOGRAM_VERSION: &str = "7.6.0";
/// The plotters crate version (checked against Cargo.lock by a test).
pub const PLOTTERS_VERSION: &str = "0.3.7";

/// The files of a run directory.
pub mod files {
    /// The summary.
    pub const SUMMARY: &str = "summary.json";
    /// The tracking part of the summary, as `monitor report` writes it.
    pub const TRACKING: &str = "tracking.json";
    /// One row per sample.
    pub const TRACE: &str = "trace.csv";
    /// One row per seek request seen.
    pub const SEEKS: &str = "seeks.csv";
    /// Per-second interval histograms of every timing figure.
    pub const HLOG: &str = "timing.hlog";
    /// Latency percentile plot.
    pub const LATENCY_SVG: &str = "latency.svg";
    /// PES trace and PSD plot.
    pub const PES_SVG: &str = "pes.svg";
}

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        source: io::Error,
    },
    /// A trace file could not be read or written.
    #[error(transparent)]
    Trace(#[from] wire::trace::TraceError),
    /// The interval log could not be read.
    #[error("{path}: {source}")]
    Hlog {
        /// The file.
        path: PathBuf,
        /// What failed.
        source: crate::hlog::HlogError,
    },
    /// `summary.json` does not parse.
    #[error("{path}: {reason}")]
    Summary {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// An option is out of range.
    #[error("{field} is {value}; allowed: {allowed}")]
    Option {
        /// The option, as spelled on the command line.
        field: &'static str,
        /// The value given.
        value: String,
        /// The allowed range.
        allowed: &'static str,
    },
    /// A plot could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
}

fn io_err(path: &Path) -> impl Fn(io::Error) -> ReportError + '_ {
    move |source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A range of ticks, `from_seq` included, `to_seq` excluded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SeqRange {
    /// First tick.
    pub from_seq: u64,
    /// One past the last tick.
    pub to_seq: u64,
}

impl FromStr for SeqRange {
    type Err = String;
    /// `FROM:TO`, FROM < TO.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (a, b) = s
            .split_once(':')
            .ok_or_else(|| format!("`{s}` is not FROM:TO (two sample numbers, FROM < TO)"))?;
        let from_seq: u64 = a
            .trim()
            .parse()
            .map_err(|_| format!("`{a}` in `{s}` is not a sample number (0 ..= 2^64-1)"))?;
        let to_seq: u64 = b
            .trim()
            .parse()
            .map_err(|_| format!("`{b}` in `{s}` is not a sample number (0 ..= 2^64-1)"))?;
        if from_seq >= to_seq {
            return Err(format!("`{s}`: FROM must be below TO"));
        }
        Ok(Self { from_seq, to_seq })
    }
}

/// What the tracking analysis needs besides the trace.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReportOptions {
    /// Sample period, ns (the plant's).
    pub ts_ns: u64,
    /// Track pitch, nm.
    pub track_pitch_nm: f64,
    /// Half-width of the track-pitch window, fraction of the pitch.
    pub track_window_fraction: f64,
    /// Track-following stretches; empty: the default stretches.
    pub track_following: Vec<SeqRange>,
    /// Servo sectors per revolution, for the RPE/NRPE split.
    pub samples_per_rev: Option<usize>,
    /// The sample from which the drive's runout and noise act (the plant's
    /// `--disturbances-from-sample`): the record of a seek that starts on the quiet
    /// drive before it ends there, as the launcher's report ends it, so that the
    /// seek's figures are those of the quiet drive. `None`: disturbances all along.
    #[serde(default)]
    pub quiet_until_seq: Option<u64>,
}

impl Default for ReportOptions {
    fn default() -> Self {
        Self {
            ts_ns: 25_000,
            track_pitch_nm: DEFAULT_TRACK_PITCH_NM,
            track_window_fraction: DEFAULT_TRACK_WINDOW_FRACTION,
            track_following: Vec::new(),
            samples_per_rev: None,
            quiet_until_seq: None,
        }
    }
}

impl ReportOptions {
    /// The sample period, s: the double nearest to `ts_ns`/1e9 (25 000 ns gives the
    /// same `2.5e-5` as a configuration file's `25e-6`).
    pub fn ts_s(&self) -> f64 {
        self.ts_ns as f64 / 1e9
    }

    /// Half-width of the track-pitch window, µm.
    pub fn track_window_half_width_um(&self) -> f64 {
        self.track_pitch_nm * 1e-3 * self.track_window_fraction
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`ReportError::Option`] naming the field and its range.
    pub fn validate(&self) -> Result<(), ReportError> {
        if !(100..=1_000_000_000).contains(&self.ts_ns) {
            return Err(ReportError::Option {
                field: "--ts-s",
                value: format!("{:e}", self.ts_s()),
                allowed: "1e-7 ..= 1 (s)",
            });
        }
        if !(self.track_pitch_nm.is_finite()
            && self.track_pitch_nm > 0.0
            && self.track_pitch_nm <= 1e6)
        {
            return Err(ReportError::Option {
                field: "--track-pitch-nm",
                value: self.track_pitch_nm.to_string(),
                allowed: "0 < pitch <= 1e6 (nm)",
            });
        }
        if !(self.track_window_fraction.is_finite()
            && self.track_window_fraction > 0.0
            && self.track_window_fraction <= 1.0)
        {
            return Err(ReportError::Option {
                field: "track_window_fraction",
                value: self.track_window_fraction.to_string(),
                allowed: "0 < fraction <= 1",
            });
        }
        if let Some(n) = self.samples_per_rev {
            if !(2..=100_000_000).contains(&n) {
                return Err(ReportError::Option {
                    field: "--samples-per-rev",
                    value: n.to_string(),
                    allowed: "2 ..= 100000000",
                });
            }
        }
        Ok(())
    }
}

/// The name of a servo mode (`wire::MODE_*`).
pub fn mode_name(mode: i64) -> &'static str {
    match mode {
        m if m == i64::from(MODE_PROPOSED) => "proposed",
        m if m == i64::from(MODE_CONVENTIONAL) => "conventional",
        m if m == i64::from(MODE_VCM_ONLY) => "vcm_only",
        -1 => "unknown",
        _ => "other",
    }
}

fn mode_label(mode: Option<&str>) -> &'static str {
    match mode {
        Some("vcm_only") => "VCM only",
        Some("proposed") => "dual stage (proposed)",
        Some("conventional") => "dual stage (conventional)",
        _ => "mode unknown",
    }
}

/// One seek as reported.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeekReport {
    /// 0-based, in time order.
    pub index: usize,
    /// `request` (matched to a seek request) or `trace` (a reference change no request
    /// seen by the monitor explains).
    pub source: &'static str,
    /// The request's id, for a matched request.
    pub request_id: Option<u64>,
    /// The request's `at_seq`, for a matched request.
    pub at_seq: Option<u64>,
    /// The sample at which the servo's reference became the target.
    pub effective_seq: u64,
    /// Its simulated time, s.
    pub t_start_s: f64,
    /// The servo's mode over the seek.
    pub mode: &'static str,
    /// True position before the seek, µm.
    pub y_start_um: f64,
    /// Target, µm.
    pub y_target_um: f64,
    /// Samples in the seek's record (to the next seek or the end).
    pub samples: u64,
    /// Samples of the record the monitor did not get (then no metrics).
    pub missing_samples: u64,
    /// The in-process runner's metrics, ±5 % band: `seek_metrics(y, Some(yp), ts,
    /// y_start, target, 0.05)`.
    pub paper_band: Option<SeekMetrics>,
    /// Half-width of the ±5 % band, µm.
    pub paper_band_half_width_um: f64,
    /// Settling time into the track-pitch window, s; None if it did not settle.
    pub settling_time_track_window_s: Option<f64>,
    /// Half-width of the track-pitch window, µm.
    pub track_window_half_width_um: f64,
    /// Why the metrics are missing, when they are.
    pub note: Option<String>,
}

/// PES statistics of a stretch, nm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PesReport {
    /// Samples used.
    pub count: usize,
    /// Mean, nm.
    pub mean_nm: f64,
    /// Population σ, nm.
    pub sigma_nm: f64,
    /// 3σ, nm.
    pub three_sigma_nm: f64,
    /// max |PES|, nm.
    pub peak_abs_nm: f64,
}

/// The PSD of a stretch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PsdReport {
    /// Welch segment length, samples.
    pub nperseg: usize,
    /// Bin spacing, Hz.
    pub df_hz: f64,
    /// Total power, nm² (≈ σ²).
    pub total_power_nm2: f64,
    /// Bin frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// One-sided density, µm²/Hz.
    pub density_um2_per_hz: Vec<f64>,
}

/// The repeatable / non-repeatable split of a stretch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunoutReport {
    /// Servo sectors per revolution.
    pub samples_per_rev: usize,
    /// Whole revolutions used.
    pub revolutions: usize,
    /// Repeatable position error peak-to-peak (max − min of the mean per sector), nm.
    pub rpe_peak_to_peak_nm: f64,
    /// 3σ of the repeatable profile, nm.
    pub rpe_three_sigma_nm: f64,
    /// 3σ of the non-repeatable rest, nm.
    pub nrpe_three_sigma_nm: f64,
}

/// One track-following stretch as reported.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StretchReport {
    /// 0-based.
    pub index: usize,
    /// `option` (given), `after_seek` (a seek's record after it settled) or
    /// `whole_record`.
    pub source: &'static str,
    /// First tick.
    pub from_seq: u64,
    /// One past the last tick.
    pub to_seq: u64,
    /// The servo's mode.
    pub mode: &'static str,
    /// Ticks of the stretch with the plant's truth recorded.
    pub recorded_samples: u64,
    /// Ticks of the stretch the monitor did not get (PSD and split need none missing).
    pub missing_samples: u64,
    /// PES statistics.
    pub pes: Option<PesReport>,
    /// PES spectrum.
    pub psd: Option<PsdReport>,
    /// RPE/NRPE split, with `samples_per_rev`.
    pub runout: Option<RunoutReport>,
    /// Why a part is missing, when one is.
    pub note: Option<String>,
}

/// The tracking part of a report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tracking {
    /// The options used.
    pub options: ReportOptions,
    /// Every seek, in time order.
    pub seeks: Vec<SeekReport>,
    /// Requests seen whose target never became the reference within the trace.
    pub unapplied_seek_requests: Vec<SeekRecord>,
    /// Every track-following stretch.
    pub track_following: Vec<StretchReport>,
}

/// The tracking analysis with what the plots need.
#[derive(Debug, Clone)]
pub struct TrackingAnalysis {
    /// The figures.
    pub report: Tracking,
    seek_rows: Vec<Range<usize>>,
    stretch_pes: Vec<Vec<f64>>,
    stretch_psd: Vec<Option<Psd>>,
}

/// Index of the first row with seq ≥ `seq`.
fn row_at_or_after(rows: &[TraceRow], seq: u64) -> usize {
    rows.partition_point(|r| r.seq < seq)
}

/// A seek found in the trace: (row index, request matched).
struct FoundSeek {
    row: usize,
    request: Option<SeekRecord>,
}

fn find_seeks(rows: &[TraceRow], seeks: &[SeekRecord]) -> (Vec<FoundSeek>, Vec<SeekRecord>) {
    // Change points of the reference: the first telemetry row, then every row whose
    // yr differs from the previous telemetry row's.
    let mut changes: Vec<(usize, f64, bool)> = Vec::new(); // (row, yr, is_first)
    let mut prev: Option<f64> = None;
    for (i, r) in rows.iter().enumerate() {
        if r.has_telemetry == 0 || !r.yr_um.is_finite() {
            continue;
        }
        match prev {
            None => changes.push((i, r.yr_um, true)),
            Some(p) if p.to_bits() != r.yr_um.to_bits() => changes.push((i, r.yr_um, false)),
            _ => {}
        }
        prev = Some(r.yr_um);
    }
    let mut claimed = vec![false; changes.len()];
    let mut order: Vec<&SeekRecord> = seeks.iter().collect();
    order.sort_by_key(|s| s.at_seq); // stable: arrival order within one at_seq
    let mut found = Vec::new();
    let mut unapplied = Vec::new();
    let mut floor = 0_usize; // seeks apply in order: never before the previous one
    for req in order {
        let at = row_at_or_after(rows, req.at_seq).max(floor);
        let hit = changes.iter().enumerate().find(|(c, (row, yr, _))| {
            !claimed[*c] && *row >= at && yr.to_bits() == req.yr_um.to_bits()
        });
        match hit {
            Some((c, &(row, _, _))) => {
                claimed[c] = true;
                floor = row;
                found.push(FoundSeek {
                    row,
                    request: Some(*req),
                });
            }
            None => unapplied.push(*req),
        }
    }
    for (c, &(row, yr, is_first)) in changes.iter().enumerate() {
        // The servo starts at yr = 0: a different reference in sample 0 is a seek at 0.
        let initial_seek = is_first && rows[row].seq == 0 && yr != 0.0;
        if !claimed[c] && (!is_first || initial_seek) {
            found.push(FoundSeek { row, request: None });
        }
    }
    found.sort_by_key(|f| f.row);
    (found, unapplied)
}

/// The index of the first row of a stretch starting at tick `from`.
fn range_start(rows: &[TraceRow], from: u64) -> usize {
    row_at_or_after(rows, from)
}

/// The PES of the rows `part` (which start at `rows[start]`) that have the plant's
/// truth: y − d − yr, the head's distance from the track it should follow (yr from the
/// servo's telemetry, the last one known where a row has none, 0 before the first). At
/// yr = 0 this is the in-process runner's y − d.
pub fn pes_um(rows: &[TraceRow], start: usize, part: &[TraceRow]) -> Vec<f64> {
    let mut yr = rows[..start]
        .iter()
        .rev()
        .find(|r| r.has_telemetry == 1 && r.yr_um.is_finite())
        .map_or(0.0, |r| r.yr_um);
    let mut out = Vec::with_capacity(part.len());
    for r in part {
        if r.has_telemetry == 1 && r.yr_um.is_finite() {
            yr = r.yr_um;
        }
        if r.has_truth == 1 {
            out.push(r.y_um - r.d_um - yr);
        }
    }
    out
}

/// The true position a seek starting at `rows[row]` starts from: the one at the tick
/// before it (as the in-process runner takes it); 0 for a seek at tick 0 (the drive
/// starts at rest at 0); the seek's own first sample when the tick before is not in the
/// trace.
fn seek_start_um(rows: &[TraceRow], row: usize) -> f64 {
    let start = &rows[row];
    if start.seq == 0 {
        return 0.0;
    }
    match row.checked_sub(1).map(|i| &rows[i]) {
        Some(p) if p.seq + 1 == start.seq && p.has_truth == 1 => p.y_um,
        _ => start.y_um,
    }
}

/// Ticks in `[from, to)` and how many of them have the plant's truth in `rows[range]`.
fn coverage(rows: &[TraceRow], range: Range<usize>, from: u64, to: u64) -> (u64, u64) {
    let expected = to.saturating_sub(from);
    let recorded = rows[range].iter().filter(|r| r.has_truth == 1).count() as u64;
    (expected, expected.saturating_sub(recorded))
}

fn majority_mode(rows: &[TraceRow]) -> &'static str {
    let mut counts: BTreeMap<i64, usize> = BTreeMap::new();
    for r in rows.iter().filter(|r| r.has_telemetry == 1) {
        *counts.entry(r.mode).or_default() += 1;
    }
    counts
        .into_iter()
        .max_by_key(|&(m, n)| (n, -m))
        .map_or("unknown", |(m, _)| mode_name(m))
}

fn largest_pow2_at_most(n: usize) -> usize {
    if n == 0 {
        0
    } else {
        1 << (usize::BITS - 1 - n.leading_zeros())
    }
}

/// The tracking analysis of a trace (see the [module documentation](self)).
pub fn analyze_tracking(
    rows: &[TraceRow],
    seeks: &[SeekRecord],
    opts: &ReportOptions,
) -> TrackingAnalysis {
    let ts_s = opts.ts_s();
    let track_w_um = opts.track_window_half_width_um();
    let (found, unapplied) = find_seeks(rows, seeks);
    let end_seq = rows.last().map_or(0, |r| r.seq + 1);

    let mut seek_reports = Vec::new();
    let mut seek_rows = Vec::new();
    let mut default_stretches: Vec<(u64, u64)> = Vec::new();
    for (index, f) in found.iter().enumerate() {
        let start_seq = rows[f.row].seq;
        let mut next_seq = found.get(index + 1).map_or(end_seq, |n| rows[n.row].seq);
        if let Some(q) = opts.quiet_until_seq {
            if start_seq < q {
                next_seq = next_seq.min(q);
            }
        }
        let range = f.row..row_at_or_after(rows, next_seq);
        let window = &rows[range.clone()];
        let (samples, missing) = coverage(rows, range.clone(), start_seq, next_seq);
        let target = rows[f.row].yr_um;
        let y_start = seek_start_um(rows, f.row);
        let mut note = None;
        let mut paper_band = None;
        let mut track_settle = None;
        if missing > 0 {
            note = Some(format!(
                "{missing} of the {samples} samples of the seek's record were not recorded (the monitor's loss): no metrics"
            ));
        } else {
            let y: Vec<f64> = window.iter().map(|r| r.y_um).collect();
            let yp: Vec<f64> = window.iter().map(|r| r.yp_um).collect();
            match seek_metrics(&y, Some(&yp), ts_s, y_start, target, PAPER_BAND_FRACTION) {
                Ok(m) => {
                    paper_band = Some(m);
                    track_settle = settling_time_abs_s(&y, ts_s, target, track_w_um);
                    if let Some(settle_s) = track_settle.or(m.settling_time_s) {
                        let from = start_seq + (settle_s / ts_s).round() as u64;
                        if next_seq.saturating_sub(from) >= MIN_STRETCH_SAMPLES as u64 {
                            default_stretches.push((from, next_seq));
                        }
                    }
                }
                Err(e) => note = Some(format!("no metrics: {e}")),
            }
        }
        seek_reports.push(SeekReport {
            index,
            source: if f.request.is_some() {
                "request"
            } else {
                "trace"
            },
            request_id: f.request.map(|r| r.request_id),
            at_seq: f.request.map(|r| r.at_seq),
            effective_seq: start_seq,
            t_start_s: rows[f.row].t_s,
            mode: majority_mode(window),
            y_start_um: y_start,
            y_target_um: target,
            samples,
            missing_samples: missing,
            paper_band,
            paper_band_half_width_um: PAPER_BAND_FRACTION * (target - y_start).abs(),
            settling_time_track_window_s: track_settle,
            track_window_half_width_um: track_w_um,
            note,
        });
        seek_rows.push(range);
    }

    let stretches: Vec<(u64, u64, &'static str)> = if !opts.track_following.is_empty() {
        opts.track_following
            .iter()
            .map(|r| (r.from_seq, r.to_seq, "option"))
            .collect()
    } else if found.is_empty() {
        match rows.first() {
            Some(first) => vec![(first.seq, end_seq, "whole_record")],
            None => Vec::new(),
        }
    } else {
        default_stretches
            .into_iter()
            .map(|(a, b)| (a, b, "after_seek"))
            .collect()
    };

    let fs_hz = 1.0 / ts_s;
    let mut stretch_reports = Vec::new();
    let mut stretch_pes = Vec::new();
    let mut stretch_psd = Vec::new();
    for (index, (from, to, source)) in stretches.into_iter().enumerate() {
        let range = row_at_or_after(rows, from)..row_at_or_after(rows, to);
        let part = &rows[range.clone()];
        let (expected, missing) = coverage(rows, range, from, to);
        let pes = pes_um(rows, range_start(rows, from), part);
        let mut notes: Vec<String> = Vec::new();
        let pes_report = match pes_stats(&pes) {
            Ok(s) => Some(PesReport {
                count: s.count,
                mean_nm: s.mean * 1e3,
                sigma_nm: s.std_dev * 1e3,
                three_sigma_nm: s.three_sigma * 1e3,
                peak_abs_nm: s.peak_abs * 1e3,
            }),
            Err(e) => {
                notes.push(format!("no PES statistics: {e}"));
                None
            }
        };
        let complete = missing == 0 && !pes.is_empty();
        if missing > 0 {
            notes.push(format!(
                "{missing} of the {expected} samples were not recorded: no PSD, no runout split"
            ));
        }
        let nperseg = largest_pow2_at_most(pes.len().min(MAX_PSD_SEGMENT));
        let psd = if complete && nperseg >= 16 {
            welch_psd(&pes, fs_hz, nperseg).ok()
        } else {
            if complete {
                notes.push(format!(
                    "{} samples are too few for a PSD (16 at least)",
                    pes.len()
                ));
            }
            None
        };
        let runout = match opts.samples_per_rev {
            Some(spr) if complete => match rro_nrro_split(&pes, spr) {
                Ok(s) => Some(RunoutReport {
                    samples_per_rev: s.samples_per_rev,
                    revolutions: s.revolutions,
                    rpe_peak_to_peak_nm: s.rro_peak_to_peak * 1e3,
                    rpe_three_sigma_nm: s.rro_three_sigma * 1e3,
                    nrpe_three_sigma_nm: s.nrro_three_sigma * 1e3,
                }),
                Err(e @ MetricsError::CountOutOfRange { .. })
                | Err(e @ MetricsError::TooShort { .. }) => {
                    notes.push(format!("no runout split: {e}"));
                    None
                }
                Err(e) => {
                    notes.push(format!("no runout split: {e}"));
                    None
                }
            },
            _ => None,
        };
        stretch_reports.push(StretchReport {
            index,
            source,
            from_seq: from,
            to_seq: to,
            mode: majority_mode(part),
            recorded_samples: pes.len() as u64,
            missing_samples: missing,
            pes: pes_report,
            psd: psd.as_ref().map(|p| PsdReport {
                nperseg,
                df_hz: p.df_hz(),
                total_power_nm2: p.total_power() * 1e6,
                freq_hz: p.freq_hz.clone(),
                density_um2_per_hz: p.density.clone(),
            }),
            runout,
            note: (!notes.is_empty()).then(|| notes.join("; ")),
        });
        stretch_pes.push(pes);
        stretch_psd.push(psd);
    }

    TrackingAnalysis {
        report: Tracking {
            options: opts.clone(),
            seeks: seek_reports,
            unapplied_seek_requests: unapplied,
            track_following: stretch_reports,
        },
        seek_rows,
        stretch_pes,
        stretch_psd,
    }
}

/// The ±5 % settling time of the latest seek in the trace so far, for the live status
/// line; None without a seek or before it settles.
pub fn live_last_seek_settling_s(
    rows: &[TraceRow],
    seeks: &[SeekRecord],
    ts_s: f64,
) -> Option<f64> {
    let (found, _) = find_seeks(rows, seeks);
    let last = found.last()?;
    let window = &rows[last.row..];
    if window.iter().any(|r| r.has_truth == 0) {
        return None;
    }
    let y: Vec<f64> = window.iter().map(|r| r.y_um).collect();
    let y_start = seek_start_um(rows, last.row);
    seek_metrics(
        &y,
        None,
        ts_s,
        y_start,
        rows[last.row].yr_um,
        PAPER_BAND_FRACTION,
    )
    .ok()?
    .settling_time_s
}

/// Statistics of one timing figure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimingStats {
    /// What it measures.
    pub definition: &'static str,
    /// The message it is taken from.
    pub source_topic: &'static str,
    /// Values recorded.
    pub count: u64,
    /// Smallest, ns.
    pub min_ns: Option<u64>,
    /// Mean, ns.
    pub mean_ns: Option<f64>,
    /// Standard deviation, ns.
    pub stddev_ns: Option<f64>,
    /// Median, ns.
    pub p50_ns: Option<u64>,
    /// 90th percentile, ns.
    pub p90_ns: Option<u64>,
    /// 99th percentile, ns.
    pub p99_ns: Option<u64>,
    /// 99.9th percentile, ns.
    pub p99_9_ns: Option<u64>,
    /// 99.99th percentile, ns.
    pub p99_99_ns: Option<u64>,
    /// Largest (top of its bucket), ns.
    pub max_ns: Option<u64>,
    /// The `.hgrm` file of the figure (µm… µs: values divided by 1000).
    pub hgrm_file: String,
}

impl TimingStats {
    /// The statistics of `h`, a histogram of figure `t`.
    pub fn of(t: Timing, h: &Histogram<u64>) -> Self {
        let some = !h.is_empty();
        let q = |p: f64| some.then(|| h.value_at_quantile(p));
        Self {
            definition: t.definition(),
            source_topic: t.source_topic(),
            count: h.len(),
            min_ns: some.then(|| h.min()),
            mean_ns: some.then(|| h.mean()),
            stddev_ns: some.then(|| h.stdev()),
            p50_ns: q(0.5),
            p90_ns: q(0.9),
            p99_ns: q(0.99),
            p99_9_ns: q(0.999),
            p99_99_ns: q(0.9999),
            max_ns: some.then(|| h.max()),
            hgrm_file: hgrm_file_name(t),
        }
    }
}

/// `tick_lateness.hgrm`, ….
pub fn hgrm_file_name(t: Timing) -> String {
    format!("{}.hgrm", t.name())
}

/// Our figures beside LinuxCNC's bar.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinuxCncBar {
    /// What the bar is.
    pub definition: &'static str,
    /// The bar, µs.
    pub very_nice_max_jitter_us: f64,
    /// Our max period jitter (LinuxCNC's own definition), µs.
    pub period_jitter_max_us: Option<f64>,
    /// Our max tick lateness (cyclictest's definition), µs.
    pub tick_lateness_max_us: Option<f64>,
    /// Whether our max period jitter is under the bar; None in lockstep or without data.
    pub period_jitter_under_bar: Option<bool>,
}

/// The machine a run was recorded on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Machine {
    /// `model name` of the first CPU in /proc/cpuinfo.
    pub cpu_model: String,
    /// CPUs online.
    pub cores: usize,
    /// `uname`: sysname, release, version.
    pub kernel: String,
    /// The architecture.
    pub arch: &'static str,
}

/// The machine this process runs on.
pub fn machine() -> Machine {
    let cpu_model = fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".to_string());
    Machine {
        cpu_model,
        cores: node_runtime::host::cpus_online(),
        kernel: kernel(),
        arch: std::env::consts::ARCH,
    }
}

fn kernel() -> String {
    // SAFETY: utsname is plain old data; uname fills it.
    let mut u: libc::utsname = unsafe { std::mem::zeroed() };
    // SAFETY: u is a valid utsname.
    if unsafe { libc::uname(&mut u) } != 0 {
        return "unknown".to_string();
    }
    let field = |f: &[libc::c_char]| -> String {
        let bytes: Vec<u8> = f
            .iter()
            .take_while(|&&c| c != 0)
            .map(|&c| c as u8)
            .collect();
        String::from_utf8_lossy(&bytes).into_owned()
    };
    format!(
        "{} {} {}",
        field(&u.sysname),
        field(&u.release),
        field(&u.version)
    )
}

/// Versions of what made a run directory.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Versions {
    /// This crate.
    pub monitor: &'static str,
    /// iceoryx2.
    pub iceoryx2: &'static str,
    /// The hdrhistogram crate.
    pub hdrhistogram: &'static str,
    /// The plotters crate.
    pub plotters: &'static str,
    /// The wire contract.
    pub wire_contract: u32,
    /// The layout of `summary.json`.
    pub summary_format: u32,
}

/// The versions of this build.
pub fn versions() -> Versions {
    Versions {
        monitor: env!("CARGO_PKG_VERSION"),
        iceoryx2: ICEORYX2_VERSION,
        hdrhistogram: HDRHISTOGRAM_VERSION,
        plotters: PLOTTERS_VERSION,
        wire_contract: wire::CONTRACT_VERSION,
        summary_format: SUMMARY_FORMAT,
    }
}

/// What the recording process knows about the run besides the messages.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RunMeta {
    /// The instance recorded.
    pub instance: Option<String>,
    /// A name for the scenario (e.g. the launcher's scenario file).
    pub scenario_name: Option<String>,
    /// When recording started, ISO 8601 UTC.
    pub started_at: Option<String>,
    /// Wall time recorded, s.
    pub duration_s: Option<f64>,
    /// Why recording ended.
    pub end_reason: Option<String>,
    /// How the monitor ran: drain interval, scheduling, what it cost.
    pub monitor: Option<MonitorCost>,
}

/// How the monitor process ran and what it cost.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct MonitorCost {
    /// Wake-up period, ms.
    pub drain_interval_ms: u64,
    /// Scheduling: policy and nice value as applied (e.g. `SCHED_BATCH nice 0`).
    pub scheduling: String,
    /// CPU affinity as applied.
    pub cpu: String,
    /// Wake-ups (drains).
    pub wakeups: u64,
    /// Wake-ups brought forward because a buffer was more than a quarter full.
    pub short_wakes: u64,
    /// Most messages taken in one drain.
    pub max_messages_per_drain: u64,
    /// Longest drain (receive and record), µs.
    pub max_drain_us: f64,
    /// CPU time of the monitor process (user + system), s.
    pub cpu_time_s: f64,
    /// `cpu_time_s` over the wall time, %.
    pub cpu_pct: f64,
    /// Voluntary context switches of the monitor (its sleeps).
    pub voluntary_context_switches: i64,
    /// Involuntary context switches (it was preempted).
    pub involuntary_context_switches: i64,
}

/// The scenario as the monitor saw it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scenario {
    /// The name given on the command line, if any.
    pub name: Option<String>,
    /// `realtime`, `lockstep`, or `unknown` (no sample seen).
    pub clock: &'static str,
    /// Sample period, s.
    pub ts_s: f64,
    /// The configured period, s, when the plant's differs from it.
    pub configured_ts_s: Option<f64>,
    /// The plant's computation delay Td, s.
    pub td_s: Option<f64>,
    /// Samples the run was expected to have.
    pub expected_samples: Option<u64>,
    /// Whether the plant's last sample (FLAG_LAST) was seen.
    pub saw_last_sample: bool,
    /// Whether the monitor listened before the plant started, so that the ticks before
    /// the first one it received count as its loss.
    pub monitor_listened_from_tick_0: bool,
    /// The seek requests seen, as sent.
    pub seek_requests: Vec<SeekRecord>,
}

/// The loop's accounting, from the nodes' own counters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoopAccounting {
    /// Ticks.
    pub ticks: u64,
    /// Ticks answered in time: `ticks − deadline_misses`.
    pub answered: u64,
    /// Deadline misses.
    pub deadline_misses: u64,
    /// `deadline_misses / ticks`, %.
    pub miss_pct: f64,
    /// Commands dropped as stale by the plant.
    pub late_commands: u64,
    /// Samples the servo skipped.
    pub servo_skipped_samples: u64,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Layout version.
    pub format: u32,
    /// Instance, times, end reason, the monitor's cost.
    pub run: RunMeta,
    /// The scenario.
    pub scenario: Scenario,
    /// The machine.
    pub machine: Machine,
    /// The versions.
    pub versions: Versions,
    /// Definition of every timing figure, by name.
    pub definitions: BTreeMap<&'static str, &'static str>,
    /// The loop's accounting.
    #[serde(rename = "loop")]
    pub loop_: LoopAccounting,
    /// Every count (the loop's and the monitor's own loss per topic).
    pub counts: Counts,
    /// Messages the monitor lost over every topic (not the loop's: see `loop`).
    pub monitor_lost_total: u64,
    /// Timing statistics, by figure name.
    pub timing: BTreeMap<&'static str, TimingStats>,
    /// Our jitter beside LinuxCNC's bar.
    pub linuxcnc_bar: LinuxCncBar,
    /// Seeks and track following.
    pub tracking: Tracking,
    /// The files of the run directory.
    pub files: Vec<String>,
}

fn linuxcnc_bar(totals: &[Histogram<u64>], lockstep: Option<bool>) -> LinuxCncBar {
    let max_us = |t: Timing| {
        let h = &totals[t.index()];
        (!h.is_empty()).then(|| h.max() as f64 / 1e3)
    };
    let jitter = max_us(Timing::PeriodJitter);
    LinuxCncBar {
        definition:
            "LinuxCNC's latency-test judges a 40 kHz (25 us) base thread 'very nice' when its \
                     max jitter (|interval - period|) stays under 20 us; period_jitter is that \
                     definition. Not applicable in lockstep.",
        very_nice_max_jitter_us: LINUXCNC_VERY_NICE_MAX_JITTER_US,
        period_jitter_max_us: jitter,
        tick_lateness_max_us: max_us(Timing::TickLateness),
        period_jitter_under_bar: match lockstep {
            Some(true) => None,
            _ => jitter.map(|j| j < LINUXCNC_VERY_NICE_MAX_JITTER_US),
        },
    }
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    let tmp = path.with_extension("partial");
    let e = io_err(path);
    fs::write(&tmp, bytes).map_err(&e)?;
    fs::rename(&tmp, path).map_err(&e)
}

/// Draws every plot of a run into `dir`: `seek_NN.svg` per seek with metrics, `pes.svg`
/// when a stretch has samples, `latency.svg` when a histogram is non-empty. `beside`
/// adds the stretches of another run to the PES plot (e.g. VCM-only beside
/// dual-stage). Returns the file names written.
///
/// # Errors
/// [`ReportError`] when a plot or a file fails.
pub fn write_plots(
    dir: &Path,
    rows: &[TraceRow],
    analysis: &TrackingAnalysis,
    totals: &[(Timing, &Histogram<u64>)],
    beside: Option<(&str, &[TraceRow], &TrackingAnalysis)>,
) -> Result<Vec<String>, ReportError> {
    let mut written = Vec::new();
    let opts = &analysis.report.options;
    let ts_s = opts.ts_s();
    for (seek, range) in analysis.report.seeks.iter().zip(&analysis.seek_rows) {
        let Some(m) = &seek.paper_band else { continue };
        let w = &rows[range.clone()];
        let col = |f: fn(&TraceRow) -> f64| -> Vec<f64> { w.iter().map(f).collect() };
        let (y, yv, yp, u) = (
            col(|r| r.y_um),
            col(|r| r.yv_um),
            col(|r| r.yp_um),
            col(|r| r.u_pzt_v),
        );
        let title = format!(
            "Seek {} of {:.3} µm at sample {} ({}): settling {} (±5 %), {} (±{:.0} nm)",
            seek.index,
            m.length_um,
            seek.effective_seq,
            mode_label(Some(seek.mode)),
            m.settling_time_s
                .map_or_else(|| "never".to_string(), |s| format!("{:.3} ms", s * 1e3)),
            seek.settling_time_track_window_s
                .map_or_else(|| "never".to_string(), |s| format!("{:.3} ms", s * 1e3)),
            seek.track_window_half_width_um * 1e3,
        );
        let svg = seek_response_svg(&SeekPlot {
            title: &title,
            ts_s,
            y_um: &y,
            yv_um: &yv,
            yp_um: &yp,
            u_pzt_v: &u,
            y_target_um: seek.y_target_um,
            band_half_width_um: seek.paper_band_half_width_um,
            settling_s: m.settling_time_s,
            track_settling_s: seek.settling_time_track_window_s,
        })?;
        let name = format!("seek_{:02}.svg", seek.index);
        write_file(&dir.join(&name), svg.as_bytes())?;
        written.push(name);
    }

    let mut series: Vec<PesSeries<'_>> = Vec::new();
    for (s, (pes, psd)) in analysis
        .report
        .track_following
        .iter()
        .zip(analysis.stretch_pes.iter().zip(&analysis.stretch_psd))
    {
        series.push(PesSeries {
            label: format!(
                "{}, seq {}..{}",
                mode_label(Some(s.mode)),
                s.from_seq,
                s.to_seq
            ),
            ts_s,
            pes_um: pes,
            psd: psd.as_ref(),
        });
    }
    if let Some((name, _, other)) = beside {
        let other_ts = other.report.options.ts_s();
        for (s, (pes, psd)) in other
            .report
            .track_following
            .iter()
            .zip(other.stretch_pes.iter().zip(&other.stretch_psd))
        {
            series.push(PesSeries {
                label: format!(
                    "{name}: {}, seq {}..{}",
                    mode_label(Some(s.mode)),
                    s.from_seq,
                    s.to_seq
                ),
                ts_s: other_ts,
                pes_um: pes,
                psd: psd.as_ref(),
            });
        }
    }
    if series.iter().any(|s| !s.pes_um.is_empty()) {
        let svg = pes_svg("Track following: PES = y − d − yr and its PSD", &series)?;
        write_file(&dir.join(files::PES_SVG), svg.as_bytes())?;
        written.push(files::PES_SVG.to_string());
    }

    let named: Vec<(&str, &Histogram<u64>)> = totals.iter().map(|(t, h)| (t.name(), *h)).collect();
    if named.iter().any(|(_, h)| !h.is_empty()) {
        let svg = latency_svg(
            "Latency percentiles (HdrHistogram), µs",
            &named,
            Some((
                "LinuxCNC 'very nice' max jitter, 20 µs",
                LINUXCNC_VERY_NICE_MAX_JITTER_US,
            )),
        )?;
        write_file(&dir.join(files::LATENCY_SVG), svg.as_bytes())?;
        written.push(files::LATENCY_SVG.to_string());
    }
    Ok(written)
}

/// Writes a whole run directory from a recording: `trace.csv`, `seeks.csv`,
/// `timing.hlog`, one `.hgrm` per figure, the plots and `summary.json` (written last, so
/// its presence says the directory is complete). Returns the summary.
///
/// # Errors
/// [`ReportError`] when a file cannot be written or an option is out of range.
pub fn write_run_dir(
    dir: &Path,
    rec: &Recording,
    opts: &ReportOptions,
    meta: &RunMeta,
) -> Result<Summary, ReportError> {
    opts.validate()?;
    fs::create_dir_all(dir).map_err(io_err(dir))?;
    let mut written = Vec::new();

    write_csv(&dir.join(files::TRACE), &rec.rows)?;
    written.push(files::TRACE.to_string());
    write_csv(&dir.join(files::SEEKS), &rec.seeks)?;
    written.push(files::SEEKS.to_string());

    let mut hlog = Vec::with_capacity(rec.hlog_body.len() + 1024);
    let comments = vec![
        format!(
            "hdd-servo monitor {}: per-second interval histograms of the loop's timing, ns",
            env!("CARGO_PKG_VERSION")
        ),
        format!(
            "tags: {} (definitions in summary.json); intervals are seconds of the plant's clock (seq x Ts)",
            Timing::ALL.map(|t| t.name()).join(", ")
        ),
    ];
    write_header(&mut hlog, &comments, rec.base_time, rec.base_time).map_err(io_err(dir))?;
    hlog.extend_from_slice(&rec.hlog_body);
    write_file(&dir.join(files::HLOG), &hlog)?;
    written.push(files::HLOG.to_string());

    for t in Timing::ALL {
        let mut text = Vec::new();
        write_percentile_distribution(&rec.totals[t.index()], &mut text, 5, 1000.0)
            .map_err(io_err(dir))?;
        let name = hgrm_file_name(t);
        write_file(&dir.join(&name), &text)?;
        written.push(name);
    }

    let analysis = analyze_tracking(&rec.rows, &rec.seeks, opts);
    let totals: Vec<(Timing, &Histogram<u64>)> = Timing::ALL
        .iter()
        .map(|&t| (t, &rec.totals[t.index()]))
        .collect();
    written.extend(write_plots(dir, &rec.rows, &analysis, &totals, None)?);
    written.push(files::SUMMARY.to_string());

    let c = rec.counts;
    let summary = Summary {
        format: SUMMARY_FORMAT,
        run: meta.clone(),
        scenario: Scenario {
            name: meta.scenario_name.clone(),
            clock: match rec.lockstep {
                Some(true) => "lockstep",
                Some(false) => "realtime",
                None => "unknown",
            },
            ts_s: opts.ts_s(),
            configured_ts_s: rec.configured_ts_s,
            td_s: rec.td_s,
            expected_samples: rec.expected_samples,
            saw_last_sample: rec.saw_last_sample,
            monitor_listened_from_tick_0: rec.listened_from_start,
            seek_requests: rec.seeks.clone(),
        },
        machine: machine(),
        versions: versions(),
        definitions: Timing::ALL
            .iter()
            .map(|t| (t.name(), t.definition()))
            .collect(),
        loop_: LoopAccounting {
            ticks: c.ticks,
            answered: c.ticks.saturating_sub(c.deadline_misses),
            deadline_misses: c.deadline_misses,
            miss_pct: if c.ticks > 0 {
                100.0 * c.deadline_misses as f64 / c.ticks as f64
            } else {
                0.0
            },
            late_commands: c.late_commands,
            servo_skipped_samples: c.servo_skipped_samples,
        },
        counts: c,
        monitor_lost_total: c.monitor_lost_total(),
        timing: Timing::ALL
            .iter()
            .map(|&t| (t.name(), TimingStats::of(t, &rec.totals[t.index()])))
            .collect(),
        linuxcnc_bar: linuxcnc_bar(&rec.totals, rec.lockstep),
        tracking: analysis.report,
        files: written,
    };
    let json = serde_json::to_string_pretty(&summary).expect("the summary serializes");
    write_file(&dir.join(files::SUMMARY), json.as_bytes())?;
    Ok(summary)
}

/// Options of `summary.json` in `dir`, if it has them.
fn options_of(dir: &Path) -> Result<Option<ReportOptions>, ReportError> {
    let path = dir.join(files::SUMMARY);
    let text = match fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(ReportError::Io { path, source }),
    };
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| ReportError::Summary {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    let Some(o) = v.get("tracking").and_then(|t| t.get("options")) else {
        return Ok(None);
    };
    serde_json::from_value(o.clone())
        .map(Some)
        .map_err(|e| ReportError::Summary {
            path,
            reason: format!("tracking.options: {e}"),
        })
}

/// Command-line overrides of the options a run was recorded with.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OptionOverrides {
    /// Sample period, s.
    pub ts_s: Option<f64>,
    /// Track pitch, nm.
    pub track_pitch_nm: Option<f64>,
    /// Stretches (replace the recorded ones when non-empty).
    pub track_following: Vec<SeqRange>,
    /// Sectors per revolution.
    pub samples_per_rev: Option<usize>,
    /// The sample where the runout starts.
    pub quiet_until_seq: Option<u64>,
}

/// A run directory read back: its trace, seeks, options and the totals of its interval
/// log.
#[derive(Debug)]
pub struct RunDir {
    /// The trace.
    pub rows: Vec<TraceRow>,
    /// The seek requests.
    pub seeks: Vec<SeekRecord>,
    /// The options (recorded, then overridden).
    pub options: ReportOptions,
    /// Whole-run histograms summed from `timing.hlog`, by figure (absent without the file).
    pub totals: BTreeMap<String, Histogram<u64>>,
}

/// Reads `dir/trace.csv`, `dir/seeks.csv` (optional), the options of
/// `dir/summary.json` (optional: defaults, with the period from the trace's `t_s`) and
/// `dir/timing.hlog` (optional), applying `over`.
///
/// # Errors
/// [`ReportError`] when a file is unreadable or malformed, or an option is out of range.
pub fn read_run_dir(dir: &Path, over: &OptionOverrides) -> Result<RunDir, ReportError> {
    let rows: Vec<TraceRow> = read_csv(&dir.join(files::TRACE))?;
    let seeks_path = dir.join(files::SEEKS);
    let seeks: Vec<SeekRecord> = if seeks_path.exists() {
        read_csv(&seeks_path)?
    } else {
        Vec::new()
    };
    let mut options = match options_of(dir)? {
        Some(o) => o,
        None => {
            let mut o = ReportOptions::default();
            // The period from two consecutive truths, when the trace has them.
            if let Some(w) = rows
                .windows(2)
                .find(|w| w[0].seq + 1 == w[1].seq && w[0].has_truth == 1 && w[1].has_truth == 1)
            {
                o.ts_ns = ((w[1].t_s - w[0].t_s) * 1e9).round().max(0.0) as u64;
            }
            o
        }
    };
    if let Some(ts) = over.ts_s {
        if !(ts.is_finite() && (1e-7..=1.0).contains(&ts)) {
            return Err(ReportError::Option {
                field: "--ts-s",
                value: ts.to_string(),
                allowed: "1e-7 ..= 1 (s)",
            });
        }
        options.ts_ns = (ts * 1e9).round() as u64;
    }
    if let Some(p) = over.track_pitch_nm {
        options.track_pitch_nm = p;
    }
    if !over.track_following.is_empty() {
        options.track_following = over.track_following.clone();
    }
    if over.samples_per_rev.is_some() {
        options.samples_per_rev = over.samples_per_rev;
    }
    if let Some(q) = over.quiet_until_seq {
        options.quiet_until_seq = (q > 0).then_some(q);
    }
    options.validate()?;
    let hlog_path = dir.join(files::HLOG);
    let totals = match fs::read(&hlog_path) {
        Ok(bytes) => read_log(&bytes)
            .and_then(|log| log.totals_by_tag())
            .map_err(|source| ReportError::Hlog {
                path: hlog_path.clone(),
                source,
            })?,
        Err(e) if e.kind() == io::ErrorKind::NotFound => BTreeMap::new(),
        Err(source) => {
            return Err(ReportError::Io {
                path: hlog_path,
                source,
            })
        }
    };
    Ok(RunDir {
        rows,
        seeks,
        options,
        totals,
    })
}

/// `monitor report`: re-reads the run in `dir` and writes its plots and `tracking.json`
/// into `out` (created if needed; it may be `dir`). `beside`, another run directory,
/// adds its track-following stretches to the PES plot. Returns the tracking figures and
/// the files written.
///
/// # Errors
/// [`ReportError`] when a file is unreadable or malformed, an option is out of range, or
/// an output cannot be written.
pub fn report_dir(
    dir: &Path,
    out: &Path,
    over: &OptionOverrides,
    beside: Option<&Path>,
) -> Result<(Tracking, Vec<String>), ReportError> {
    let run = read_run_dir(dir, over)?;
    let analysis = analyze_tracking(&run.rows, &run.seeks, &run.options);
    let other = match beside {
        Some(b) => {
            let r = read_run_dir(b, &OptionOverrides::default())?;
            let a = analyze_tracking(&r.rows, &r.seeks, &r.options);
            let name = b.file_name().map_or_else(
                || b.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            );
            Some((name, r, a))
        }
        None => None,
    };
    fs::create_dir_all(out).map_err(io_err(out))?;
    let empty = new_timing_histogram();
    let totals: Vec<(Timing, &Histogram<u64>)> = if run.totals.is_empty() {
        Vec::new()
    } else {
        Timing::ALL
            .iter()
            .map(|&t| (t, run.totals.get(t.name()).unwrap_or(&empty)))
            .collect()
    };
    let mut written = write_plots(
        out,
        &run.rows,
        &analysis,
        &totals,
        other
            .as_ref()
            .map(|(n, r, a)| (n.as_str(), r.rows.as_slice(), a)),
    )?;
    let json =
        serde_json::to_string_pretty(&analysis.report).expect("the tracking report serializes");
    write_file(&out.join(files::TRACKING), json.as_bytes())?;
    written.push(files::TRACKING.to_string());
    Ok((analysis.report, written))
}

/// The tracking figures as text lines, for a terminal.
pub fn tracking_text(t: &Tracking) -> String {
    let mut s = String::new();
    let ms =
        |v: Option<f64>| v.map_or_else(|| "never".to_string(), |x| format!("{:.3} ms", x * 1e3));
    for k in &t.seeks {
        match &k.paper_band {
            Some(m) => s.push_str(&format!(
                "seek {} at sample {}: {:+.3} um ({}), settling {} (+-5 %), {} (+-{:.0} nm), overshoot {:.1} %, PZT stroke {}\n",
                k.index,
                k.effective_seq,
                m.length_um,
                k.mode,
                ms(m.settling_time_s),
                ms(k.settling_time_track_window_s),
                k.track_window_half_width_um * 1e3,
                m.overshoot_pct,
                m.pzt_stroke_um.map_or_else(|| "-".to_string(), |p| format!("{p:.3} um")),
            )),
            None => s.push_str(&format!(
                "seek {} at sample {}: {}\n",
                k.index,
                k.effective_seq,
                k.note.as_deref().unwrap_or("no metrics")
            )),
        }
    }
    for r in &t.unapplied_seek_requests {
        s.push_str(&format!(
            "seek request {} to {} um (at_seq {}) never took effect in the trace\n",
            r.request_id, r.yr_um, r.at_seq
        ));
    }
    for st in &t.track_following {
        match &st.pes {
            Some(p) => {
                s.push_str(&format!(
                    "track following {}..{} ({}): PES mean {:.1} nm, 3sigma {:.1} nm",
                    st.from_seq, st.to_seq, st.mode, p.mean_nm, p.three_sigma_nm
                ));
                if let Some(r) = &st.runout {
                    s.push_str(&format!(
                        ", RPE p-p {:.1} nm, NRPE 3sigma {:.1} nm",
                        r.rpe_peak_to_peak_nm, r.nrpe_three_sigma_nm
                    ));
                }
                s.push('\n');
            }
            None => s.push_str(&format!(
                "track following {}..{}: {}\n",
                st.from_seq,
                st.to_seq,
                st.note.as_deref().unwrap_or("no samples")
            )),
        }
    }
    s
}

/// Writes `text` to `w` (a helper for the binary's stdout).
///
/// # Errors
/// What `w` returns.
pub fn print_to(w: &mut impl Write, text: &str) -> io::Result<()> {
    w.write_all(text.as_bytes())
}

/// The current wall-clock time, ISO 8601 UTC.
pub fn now_iso() -> String {
    crate::hlog::iso8601_utc(SystemTime::now())
}
