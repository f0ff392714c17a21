//! The monitor of the dual-stage servo: the metrics a control engineer judges a run by,
//! and the process that records them from a running loop.
//!
//! This crate reads signals and messages (head position, PZT displacement, PES, the
//! `wire` messages), never the control law or the drive model, so the in-process runner
//! and the monitor process compute every figure with the same code.
//!
//! - [`metrics`]: the figures themselves, re-exported at the crate root (below).
//! - [`recorder`]: fed with every message of a run (timing histograms, counts, the
//!   monitor's own loss, per-second intervals, the joined trace), allocating nothing
//!   per message.
//! - [`report`]: per-seek and per-stretch tracking figures, `summary.json` (written and
//!   read back as a type), the run directory, `monitor report`, and the analysis of a
//!   run's complete traces that the launcher's report is made of
//!   ([`report::analyze_traces`]).
//! - [`hgrm`], [`hlog`]: HdrHistogram's `.hgrm` text (byte for byte as Java's
//!   `outputPercentileDistribution`) and interval logs.
//! - [`plot`]: the SVG plots; [`trace`]: `trace.csv` and `seeks.csv`.
//! - [`position`]: which head position a run's figures come from: the plant's truth, or
//!   the measured position for a board that writes no truth ("measured (no truth)").
//! - [`view`]: the decimated view of a run (one joined sample every N ticks) and its
//!   JSON, which the recorder sends to MCAP, PlotJuggler and another desk.
//! - `cli` (feature `node`, the default): the `monitor` binary (`monitor record` over
//!   iceoryx2, with its MCAP file, PlotJuggler stream and view service; `monitor
//!   report`; `monitor view`). Without the feature the crate is everything above,
//!   with no iceoryx2, clap or libc.
//!
//! The metrics:
//!
//! | function | what it gives |
//! |---|---|
//! | [`seek_metrics`] | settling time into ±band·\|seek\| (the paper's ±5 %), overshoot, rise time 10–90 %, PZT stroke |
//! | [`settling_time_abs_s`] | settling time into an absolute window, e.g. ±10 % of a track pitch |
//! | [`pes_stats`] | PES mean, population σ, 3σ, peak, count |
//! | [`welch_psd`] | one-sided PSD by Welch's method, matching `scipy.signal.welch` defaults |
//! | [`rro_nrro_split`] | repeatable profile and non-repeatable 3σ of a PES |
//!
//! Units: positions µm, times s, frequencies Hz; a PSD is in (signal unit)²/Hz.
//!
//! # Example
//! ```
//! use monitor::{pes_stats, seek_metrics, welch_psd};
//!
//! // A 2 µm seek at 40 kHz: first-order approach with τ = 50 µs.
//! let ts_s = 25e-6;
//! let tau_s = 50e-6;
//! let y_um: Vec<f64> = (0..200)
//!     .map(|k| 2.0 * (1.0 - (-(k as f64) * ts_s / tau_s).exp()))
//!     .collect();
//! let seek = seek_metrics(&y_um, None, ts_s, 0.0, 2.0, 0.05)?;
//! // Enters ±5 % at τ·ln 20 ≈ 149.8 µs: sample 5 (125 µs) is the last outside.
//! assert_eq!(seek.settling_time_s, Some(6.0 * ts_s));
//! assert_eq!(seek.overshoot_um, 0.0);
//!
//! // Track following: statistics and spectrum of the error after the seek.
//! let pes_um: Vec<f64> = y_um[100..].iter().map(|y| y - 2.0).collect();
//! let stats = pes_stats(&pes_um)?;
//! assert!(stats.three_sigma < 1e-6);
//! let psd = welch_psd(&pes_um, 1.0 / ts_s, 32)?;
//! assert_eq!(psd.freq_hz.len(), 17);
//! # Ok::<(), monitor::MetricsError>(())
//! ```
#![deny(missing_docs)]

#[cfg(feature = "node")]
pub mod cli;
pub mod hgrm;
pub mod hlog;
mod json;
pub mod metrics;
pub mod plot;
pub mod position;
pub mod recorder;
pub mod report;
mod seeks;
pub mod trace;
pub mod view;

pub use metrics::{
    pes_stats, rro_nrro_split, seek_metrics, settling_time_abs_s, try_settling_time_abs_s,
    welch_psd, MetricsError, PesStats, Psd, RunoutSplit, SeekMetrics,
};
