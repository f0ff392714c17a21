//! The tracking analysis of a trace: seeks found and matched to their requests, their
//! settling figures, and the PES, PSD and runout of each track-following stretch (see
//! the [report module](super) for the rules).

use std::collections::BTreeMap;
use std::ops::Range;

use serde::{Deserialize, Serialize};
use wire::{MODE_CONVENTIONAL, MODE_DECOUPLED, MODE_PROPOSED, MODE_USER, MODE_VCM_ONLY};

use super::{ReportOptions, MAX_PSD_SEGMENT, MIN_STRETCH_SAMPLES};
use crate::metrics::{
    pes_stats, rro_nrro_split, seek_metrics, settling_time_abs_s, welch_psd, MetricsError, Psd,
    SeekMetrics,
};
use crate::seeks::PAPER_BAND_FRACTION;
use crate::seeks::{find_seeks, row_at_or_after, seek_start_um};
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
        Some(MODE_DECOUPLED) => "dual stage (decoupled, linear)",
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
    /// True position before the seek, µm (NaN, `null` in JSON, when the trace lacks it).
    #[serde(deserialize_with = "crate::json::f64_or_nan")]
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
    /// Ticks of the stretch with the plant's truth recorded.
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

/// The PES of `part` (whose truth rows `pes` holds, in order) without the samples that
/// an outage of `rows` touched: from its first missed tick to
/// [`super::OUTAGE_RECOVERY_TICKS`] after its last.
fn untouched_pes(rows: &[TraceRow], part: &[TraceRow], pes: &[f64]) -> Option<UntouchedPes> {
    let truth: Vec<&TraceRow> = rows.iter().filter(|r| r.has_truth == 1).collect();
    let spans: Vec<(u64, u64)> = super::outages::outage_spans(truth.iter().map(|r| r.miss != 0))
        .into_iter()
        .map(|(i, n)| {
            let from = truth[i].seq;
            (from, from + n as u64 + super::OUTAGE_RECOVERY_TICKS)
        })
        .collect();
    let touches = |seq: u64| spans.iter().any(|&(a, b)| (a..b).contains(&seq));
    let kept: Vec<f64> = part
        .iter()
        .filter(|r| r.has_truth == 1)
        .zip(pes)
        .filter(|(r, _)| !touches(r.seq))
        .map(|(_, p)| *p)
        .collect();
    let (first, last) = (part.first()?.seq, part.last()?.seq);
    let outages = spans
        .iter()
        .filter(|&&(a, b)| a <= last && b > first)
        .count();
    let s = pes_stats(&kept).ok()?;
    Some(UntouchedPes {
        outages,
        excluded_samples: (pes.len() - kept.len()) as u64,
        pes: PesReport::of(&s),
    })
}

/// Ticks in `[from, to)` and how many of them have the plant's truth in `rows[range]`.
fn coverage(rows: &[TraceRow], range: Range<usize>, from: u64, to: u64) -> (u64, u64) {
    let expected = to.saturating_sub(from);
    let recorded = rows[range].iter().filter(|r| r.has_truth == 1).count() as u64;
    (expected, expected.saturating_sub(recorded))
}

fn majority_mode(rows: &[TraceRow]) -> String {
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

fn largest_pow2_at_most(n: usize) -> usize {
    if n == 0 {
        0
    } else {
        1 << (usize::BITS - 1 - n.leading_zeros())
    }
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
/// stretches of `opts.track_following`, or when there are none the default ones.
pub fn analyze_tracking(
    rows: &[TraceRow],
    seeks: &[SeekRecord],
    opts: &ReportOptions,
) -> TrackingAnalysis {
    analyze(rows, seeks, opts, Stretches::GivenOrDefault)
}

/// [`analyze_tracking`] with the choice of stretches.
pub(super) fn analyze(
    rows: &[TraceRow],
    seeks: &[SeekRecord],
    opts: &ReportOptions,
    stretches: Stretches,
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
        });
        seek_rows.push(range);
    }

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
        default_stretches
            .into_iter()
            .map(|(a, b)| (a, b, StretchSource::AfterSeek))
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
            Ok(s) => Some(PesReport::of(&s)),
            Err(e) => {
                notes.push(format!("no PES statistics: {e}"));
                None
            }
        };
        let untouched = untouched_pes(rows, part, &pes);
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
            untouched,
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
        assert_eq!(mode_label("decoupled"), "dual stage (decoupled, linear)");
        assert_eq!(mode_name(MODE_UNKNOWN), "unknown");
        assert_eq!(mode_name(99), "other");
        assert_eq!(mode_label("vcm_only"), "mode unknown");
    }
}
