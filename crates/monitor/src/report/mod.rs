//! From a recording to a run directory: the tracking figures (per seek, per
//! track-following stretch), the timing statistics, `summary.json`, the `.hgrm` and
//! `.hlog` files, the traces and the plots; and back, from a run directory to its plots
//! (`monitor report`) and its summary ([`read_summary`]). A run's complete traces, as the
//! nodes write them, are analysed by the same code ([`analyze_traces`]: what the
//! launcher reports for every run, in process or over iceoryx2).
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
//! and its metrics are the in-process runner's: [`seek_metrics`](crate::seek_metrics)`(y, Some(yp), ts, y_start,
//! target, 0.05)` on the true position from the plant, with `y_start` the true position
//! at the sample before the seek (0 for a seek at sample 0, where the drive starts at
//! rest; the seek's own first sample when the trace lacks the one before), plus the
//! settling time into the track-pitch window ±`track_window_fraction` ×
//! `track_pitch_nm` ([`settling_time_abs_s`](crate::settling_time_abs_s)). A record missing samples (the monitor's
//! loss) gets no metrics: they would not be those of the run.
//!
//! **Track following.** Over each stretch (`--track-following FROM:TO`, seq FROM
//! included, TO excluded; by default the whole record when there is no seek, otherwise
//! each seek's record from its track-window settling instant on, when at least
//! [`MIN_STRETCH_SAMPLES`] long): PES = y − d − yr (true position minus runout minus the
//! reference: the in-process runner's y − d at yr = 0; see [`pes_um`]) mean, σ, 3σ and
//! peak ([`pes_stats`](crate::pes_stats)), its Welch PSD
//! ([`welch_psd`](crate::welch_psd), segments of the largest power of two ≤ 4096 samples that fits), and
//! with `samples_per_rev` the repeatable/non-repeatable split ([`rro_nrro_split`](crate::rro_nrro_split)): RPE
//! peak-to-peak and NRPE 3σ.
//!
//! The track pitch is an assumption: the paper gives none; 250 nm (≈ 100 kTPI) is the
//! default, configurable.

use std::io;
use std::path::{Path, PathBuf};

use crate::plot::PlotError;

mod options;
mod outages;
mod run_dir;
mod stretch;
mod summary;
mod text;
mod timing;
mod traces;
mod tracking;

pub use crate::position::PositionSource;
pub use crate::seeks::{live_last_seek_settling_s, LIVE_SETTLED_HOLD_SAMPLES, PAPER_BAND_FRACTION};
pub use options::{OptionOverrides, ReportOptions, SeqRange};
pub use outages::{
    explain_outages, outage_spans, outages, HostRun, LateSide, NodeTime, Outage, OutageCause,
    OutageHost, OUTAGE_MIN_TICKS, OUTAGE_RECOVERY_TICKS,
};
pub use run_dir::{read_run_dir, report_dir, write_plots, write_run_dir, RunDir};
pub use stretch::pes_um;
pub use summary::{
    machine, read_summary, versions, LoopAccounting, Machine, McapOutput, MonitorCost,
    MonitorOutputs, PlotJugglerOutput, RunMeta, ScenarioSeen, Summary, Versions, ViewServiceOutput,
};
pub use text::{now_iso, print_to, tracking_text};
pub use timing::{hgrm_file_name, LinuxCncBar, TimingStats};
pub use traces::{analyze_traces, LoopTiming, RunTraces, TraceAnalysis};
pub use tracking::{
    analyze_tracking, mode_name, PesReport, PsdReport, RunoutReport, SeekReport, SeekSource,
    StretchReport, StretchSource, Tracking, TrackingAnalysis, UntouchedPes,
};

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
/// Version of the `summary.json` layout. 2: every field typed, read back by
/// [`read_summary`]; mode names from `wire` (`vcm-only`, format 1 wrote `vcm_only`); the
/// kernel as the runtime gives it.
pub const SUMMARY_FORMAT: u32 = 2;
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
    /// A trace given to [`analyze_traces`] is not in increasing seq.
    #[error("{trace} trace: seq {seq} at row {index} follows seq {previous}; a trace must be in increasing seq")]
    Order {
        /// `truth` or `telemetry`.
        trace: &'static str,
        /// The row, from 0.
        index: usize,
        /// Its seq.
        seq: u64,
        /// The seq of the row before it.
        previous: u64,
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
