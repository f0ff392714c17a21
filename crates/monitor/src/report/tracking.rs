//! The tracking analysis of a trace: seeks found and matched to their requests, their
//! settling figures, the report types, and the stretches chosen (each stretch's PES, PSD
//! and runout: [`super::stretch`]; see the [report module](super) for the rules).

use std::collections::BTreeMap;
use std::ops::Range;

use serde::{Deserialize, Serialize};
use wire::{MODE_CONVENTIONAL, MODE_PROPOSED, MODE_USER, MODE_VCM_ONLY};

use super::stretch::stretch_report;
use super::{ReportOptions, MIN_STRETCH_SAMPLES};
use crate::metrics::{seek_metrics, settling_time_abs_s, Psd, SeekMetrics};
use crate::position::PositionSource;
use crate::seeks::PAPER_BAND_FRACTION;
use crate::seeks::{find_seeks, row_at_or_after, seek_record_end, seek_start_um, FoundSeek};
use crate::trace::{SeekRecord, TraceRow, MODE_UNKNOWN};

/// The name of the servo mode code a [`TraceRow::mode`] holds: the contract's name
/// ([`wire::mode_name`]: `proposed`, `conventional`, `vcm-only`), `unknown` for a row
/// without telemetry ([`MODE_UNKNOWN`]), `other` for a code the contract does not have.
pub fn mode_name(mode: i64) -> &'static str {
    if mode == MODE_UNKNOWN {
        return "unknown";
    }
    u32::try_from(mode)
        .ok()
        .and_then(wire::mode_name)
        .unwrap_or("other")
}

/// The label of a mode (named as [`mode_name`] names it) in plot titles and legends.
pub(super) fn mode_label(mode: &str) -> &'static str {
    match wire::mode_code(mode) {
        Some(MODE_VCM_ONLY) => "VCM only",
        Some(MODE_PROPOSED) => "dual stage (proposed)",
        Some(MODE_CONVENTIONAL) => "dual stage (conventional)",
        Some(MODE_USER) => "a law of the user's own",
        _ => "mode unknown",
    }
}

/// What a seek of the report was found from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SeekSource {
    /// A seek request seen, matched to the reference change it caused.
    Request,
    /// A reference change that no seek request seen by the monitor explains.
    Trace,
}

/// Where a track-following stretch of the report comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StretchSource {
    /// Given (`--track-following`, or a scenario's stretches).
    Option,
    /// A seek's record after it settled (the default when there are seeks).
    AfterSeek,
    /// The whole record (the default without seeks).
    WholeRecord,
}

/// One seek as reported.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeekReport {
    /// 0-based, in time order.
    pub index: usize,
    /// A matched request, or a reference change no request explains.
    pub source: SeekSource,
    /// The request's id, for a matched request.
    pub request_id: Option<u64>,
    /// The request's `at_seq`, for a matched request.
    pub at_seq: Option<u64>,
    /// The sample at which the servo's reference became the target.
    pub effective_seq: u64,
    /// Its simulated time, s (NaN, `null` in JSON, when the monitor lost that sample).
    #[serde(deserialize_with = "crate::json::f64_or_nan")]
    pub t_start_s: f64,
    /// The servo's reference before the seek, µm (0 for a change at the first telemetry
    /// recorded: the servo starts at yr = 0); the seek's length as commanded is
    /// `y_target_um − yr_before_um`.
    pub yr_before_um: f64,
    /// The servo's mode over the seek ([`mode_name`]).
    pub mode: String,
    /// Position before the seek, µm: the true one, or the measured one when the run has
    /// no truth ([`Tracking::position`]); NaN, `null` in JSON, when the trace lacks it.
    #[serde(deserialize_with = "crate::json::f64_or_nan")]
    pub y_start_um: f64,
    /// Target, µm.
    pub y_target_um: f64,
    /// Samples in the seek's record (to the next seek or the end).
    pub samples: u64,
    /// Samples of the record the monitor did not get (then no metrics).
    pub missing_samples: u64,
    /// The in-process runner's metrics, ±5 % band: `seek_metrics(y, Some(yp), ts,
    /// y_start, target, 0.05)`; measured (no truth): of `y_meas`, without a PZT stroke.
    pub paper_band: Option<SeekMetrics>,
    /// Half-width of the ±5 % band, µm (NaN, `null`, with the start position).
    #[serde(deserialize_with = "crate::json::f64_or_nan")]
    pub paper_band_half_width_um: f64,
    /// Settling time into the track-pitch window, s; None if it did not settle.
    pub settling_time_track_window_s: Option<f64>,
    /// Half-width of the track-pitch window, µm.
    pub track_window_half_width_um: f64,
    /// Why the metrics are missing, when they are.
    pub note: Option<String>,
}

/// PES statistics of a stretch, nm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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

impl PesReport {
    /// The statistics of [`pes_stats`] (µm) in nm.
    pub fn of(s: &crate::metrics::PesStats) -> Self {
        PesReport {
            count: s.count,
            mean_nm: s.mean * 1e3,
            sigma_nm: s.std_dev * 1e3,
            three_sigma_nm: s.three_sigma * 1e3,
            peak_abs_nm: s.peak_abs * 1e3,
        }
    }
}

/// The PES of a stretch without what its outages touched.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UntouchedPes {
    /// Outages that touched the stretch.
    pub outages: usize,
    /// Samples left out (in an outage or the recovery after it).
    pub excluded_samples: u64,
    /// PES statistics of the rest.
    pub pes: PesReport,
}

/// The PSD of a stretch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StretchReport {
    /// 0-based.
    pub index: usize,
    /// Given, or a default stretch.
    pub source: StretchSource,
    /// First tick.
    pub from_seq: u64,
    /// One past the last tick.
    pub to_seq: u64,
    /// The servo's mode ([`mode_name`]).
    pub mode: String,
    /// Ticks of the stretch with a position recorded (the truth, or measured).
    pub recorded_samples: u64,
    /// Ticks of the stretch the monitor did not get (PSD and split need none missing).
    pub missing_samples: u64,
    /// PES statistics.
    pub pes: Option<PesReport>,
    /// The PES over the samples of the stretch that no outage touched (an outage of
    /// [`super::OUTAGE_MIN_TICKS`] missed ticks or more, and the
    /// [`super::OUTAGE_RECOVERY_TICKS`] after it): the controller apart from the host.
    /// `None` when no sample is left, or the record has no outage information.
    #[serde(default)]
    pub untouched: Option<UntouchedPes>,
    /// PES spectrum.
    pub psd: Option<PsdReport>,
    /// RPE/NRPE split, with `samples_per_rev`.
    pub runout: Option<RunoutReport>,
    /// Why a part is missing, when one is.
    pub note: Option<String>,
}

/// The tracking part of a report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tracking {
    /// The options used.
    pub options: ReportOptions,
    /// Where the positions of every figure come from: `truth` (the plant's), or
    /// `measured (no truth)` for a plant side that writes no truth (a board behind the
    /// bridge): then the seeks' and stretches' positions and PES are the measured ones
    /// and no seek has a PZT stroke ([`PositionSource`]). Absent in a summary written
    /// before it existed: the truth.
    #[serde(default)]
    pub position: PositionSource,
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
    pub(super) seek_rows: Vec<Range<usize>>,
    pub(super) stretch_pes: Vec<Vec<f64>>,
    pub(super) stretch_psd: Vec<Option<Psd>>,
}

/// Ticks in `[from, to)` and how many of them have no position in `rows[range]`.
pub(super) fn coverage(
    rows: &[TraceRow],
    range: Range<usize>,
    from: u64,
    to: u64,
    source: PositionSource,
) -> (u64, u64) {
    let expected = to.saturating_sub(from);
    let recorded = rows[range]
        .iter()
        .filter(|r| source.has_position(r))
        .count() as u64;
    (expected, expected.saturating_sub(recorded))
}

pub(super) fn majority_mode(rows: &[TraceRow]) -> String {
    let mut counts: BTreeMap<i64, usize> = BTreeMap::new();
    for r in rows.iter().filter(|r| r.has_telemetry == 1) {
        *counts.entry(r.mode).or_default() += 1;
    }
    counts
        .into_iter()
        .max_by_key(|&(m, n)| (n, -m))
        .map_or("unknown", |(m, _)| mode_name(m))
        .to_string()
}

/// The track-following stretches an analysis covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Stretches {
    /// `opts.track_following`, or when it is empty the default stretches (a recording).
    GivenOrDefault,
    /// `opts.track_following` and nothing else (a run's complete traces and its
    /// scenario's stretches).
    Given,
}

/// The tracking analysis of a trace (see the [module documentation](super)): the
/// stretches of `opts.track_following`, or when there are none the default ones; the
/// positions from the truth, or measured when the trace has no truth
/// ([`PositionSource::of_rows`]).
pub fn analyze_tracking(
    rows: &[TraceRow],
    seeks: &[SeekRecord],
    opts: &ReportOptions,
) -> TrackingAnalysis {
    analyze(rows, seeks, opts, Stretches::GivenOrDefault)
}

/// What the seeks of a trace gave: their reports, their rows, and the stretch after each
/// settled one (the default track-following stretches).
struct SeekPass {
    reports: Vec<SeekReport>,
    rows: Vec<Range<usize>>,
    after_settling: Vec<(u64, u64)>,
}

/// [`analyze_tracking`] with the choice of stretches.
pub(super) fn analyze(
    rows: &[TraceRow],
    seeks: &[SeekRecord],
    opts: &ReportOptions,
    stretches: Stretches,
) -> TrackingAnalysis {
    let source = PositionSource::of_rows(rows);
    let (found, unapplied) = find_seeks(rows, seeks);
    let end_seq = rows.last().map_or(0, |r| r.seq + 1);
    let pass = seek_pass(rows, &found, opts, source);

    let given = !opts.track_following.is_empty() || stretches == Stretches::Given;
    let stretches: Vec<(u64, u64, StretchSource)> = if given {
        opts.track_following
            .iter()
            .map(|r| (r.from_seq, r.to_seq, StretchSource::Option))
            .collect()
    } else if found.is_empty() {
        match rows.first() {
            Some(first) => vec![(first.seq, end_seq, StretchSource::WholeRecord)],
            None => Vec::new(),
        }
    } else {
        pass.after_settling
            .iter()
            .map(|&(a, b)| (a, b, StretchSource::AfterSeek))
            .collect()
    };

    let mut stretch_reports = Vec::new();
    let mut stretch_pes = Vec::new();
    let mut stretch_psd = Vec::new();
    for (index, (from, to, kind)) in stretches.into_iter().enumerate() {
        let (report, pes, psd) = stretch_report(rows, opts, source, index, (from, to, kind));
        stretch_reports.push(report);
        stretch_pes.push(pes);
        stretch_psd.push(psd);
    }

    TrackingAnalysis {
        report: Tracking {
            options: opts.clone(),
            position: source,
            seeks: pass.reports,
            unapplied_seek_requests: unapplied,
            track_following: stretch_reports,
        },
        seek_rows: pass.rows,
        stretch_pes,
        stretch_psd,
    }
}

/// Every seek found: its record (to the next seek, the end, or the quiet drive's end),
/// its metrics, and the stretch after it settled.
fn seek_pass(
    rows: &[TraceRow],
    found: &[FoundSeek],
    opts: &ReportOptions,
    source: PositionSource,
) -> SeekPass {
    let end_seq = rows.last().map_or(0, |r| r.seq + 1);
    let mut pass = SeekPass {
        reports: Vec::new(),
        rows: Vec::new(),
        after_settling: Vec::new(),
    };
    for (index, f) in found.iter().enumerate() {
        let start_seq = rows[f.row].seq;
        let next_seq = found.get(index + 1).map_or(end_seq, |n| rows[n.row].seq);
        let next_seq = seek_record_end(start_seq, next_seq, opts.quiet_until_seq);
        let range = f.row..row_at_or_after(rows, next_seq);
        let (report, settle_s) = seek_report(rows, f, index, range.clone(), next_seq, opts, source);
        if let Some(settle_s) = settle_s {
            let from = start_seq + (settle_s / opts.ts_s()).round() as u64;
            if next_seq.saturating_sub(from) >= MIN_STRETCH_SAMPLES as u64 {
                pass.after_settling.push((from, next_seq));
            }
        }
        pass.reports.push(report);
        pass.rows.push(range);
    }
    pass
}

/// The report of seek `f` (the `index`-th) over `rows[range]`, which ends before tick
/// `next_seq`; with its settling instant (into the track window, else the ±5 % band)
/// when it settled.
fn seek_report(
    rows: &[TraceRow],
    f: &FoundSeek,
    index: usize,
    range: Range<usize>,
    next_seq: u64,
    opts: &ReportOptions,
    source: PositionSource,
) -> (SeekReport, Option<f64>) {
    let ts_s = opts.ts_s();
    let track_w_um = opts.track_window_half_width_um();
    let start_seq = rows[f.row].seq;
    let window = &rows[range.clone()];
    let (samples, missing) = coverage(rows, range, start_seq, next_seq, source);
    let target = rows[f.row].yr_um;
    let y_start = seek_start_um(rows, f.row, source);
    let mut note = None;
    let mut paper_band = None;
    let mut track_settle = None;
    let mut settle = None;
    if missing > 0 {
        note = Some(format!(
            "{missing} of the {samples} samples of the seek's record were not recorded (the monitor's loss): no metrics"
        ));
    } else {
        let y: Vec<f64> = window.iter().map(|r| source.y_um(r)).collect();
        // The PZT's own position is the plant's truth: a board without truth has none.
        let yp: Option<Vec<f64>> =
            (!source.is_measured()).then(|| window.iter().map(|r| r.yp_um).collect());
        match seek_metrics(
            &y,
            yp.as_deref(),
            ts_s,
            y_start,
            target,
            PAPER_BAND_FRACTION,
        ) {
            Ok(m) => {
                paper_band = Some(m);
                track_settle = settling_time_abs_s(&y, ts_s, target, track_w_um);
                settle = track_settle.or(m.settling_time_s);
            }
            Err(e) => note = Some(format!("no metrics: {e}")),
        }
    }
    let report = SeekReport {
        index,
        source: if f.request.is_some() {
            SeekSource::Request
        } else {
            SeekSource::Trace
        },
        request_id: f.request.map(|r| r.request_id),
        at_seq: f.request.map(|r| r.at_seq),
        effective_seq: start_seq,
        t_start_s: rows[f.row].t_s,
        yr_before_um: f.yr_before_um,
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
    };
    (report, settle)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seek_whose_samples_were_all_lost_reads_back_with_its_nans() {
        // The monitor lost the seek's samples: its start time and position are NaN,
        // written as null, and the summary must still read (it once did not: exit 13).
        let lost = SeekReport {
            index: 0,
            source: SeekSource::Trace,
            request_id: None,
            at_seq: None,
            effective_seq: 11035,
            t_start_s: f64::NAN,
            yr_before_um: 0.0,
            mode: "proposed".into(),
            y_start_um: f64::NAN,
            y_target_um: 2.5,
            samples: 983,
            missing_samples: 983,
            paper_band: None,
            paper_band_half_width_um: f64::NAN,
            settling_time_track_window_s: None,
            track_window_half_width_um: 0.025,
            note: Some("no metrics".into()),
        };
        let text = serde_json::to_string(&lost).unwrap();
        assert!(text.contains("\"t_start_s\":null"), "{text}");
        let back: SeekReport = serde_json::from_str(&text).unwrap();
        assert!(back.t_start_s.is_nan() && back.y_start_um.is_nan());
        assert_eq!((back.effective_seq, back.missing_samples), (11035, 983));
    }

    #[test]
    fn mode_names_are_the_contracts_and_every_mode_has_a_label() {
        for (code, name) in wire::MODES {
            assert_eq!(mode_name(i64::from(code)), name);
            assert_ne!(mode_label(name), "mode unknown", "{name}");
        }
        assert_eq!(mode_label("vcm-only"), "VCM only");
        assert_eq!(mode_name(MODE_UNKNOWN), "unknown");
        assert_eq!(mode_name(99), "other");
        assert_eq!(mode_label("vcm_only"), "mode unknown");
    }
}
