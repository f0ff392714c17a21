//! The track-following stretches of the tracking analysis: each stretch's PES (the true
//! or the measured one, [`PositionSource`]), its statistics with and without the outages,
//! its PSD and its runout split (see the [report module](super) for the rules).

use super::tracking::{coverage, majority_mode};
use super::{
    PesReport, PsdReport, ReportOptions, RunoutReport, StretchReport, StretchSource, UntouchedPes,
    MAX_PSD_SEGMENT,
};
use crate::metrics::{pes_stats, rro_nrro_split, welch_psd, Psd};
use crate::position::PositionSource;
use crate::seeks::row_at_or_after;
use crate::trace::TraceRow;

/// The PES of the rows `part` (which start at `rows[start]`) that have a position
/// (`source`: the plant's truth, or the measured position): y − d − yr, the head's
/// distance from the track it should follow, or y_meas − yr measured (yr from the servo's
/// telemetry, the last one known where a row has none, 0 before the first). At yr = 0
/// the truth's is the in-process runner's y − d.
pub fn pes_um(
    rows: &[TraceRow],
    start: usize,
    part: &[TraceRow],
    source: PositionSource,
) -> Vec<f64> {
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
        out.extend(source.pes_um(r, yr));
    }
    out
}

/// The PES of `part` (whose rows with a position `pes` holds, in order) without the
/// samples that an outage of `rows` touched: from its first missed tick to
/// [`super::OUTAGE_RECOVERY_TICKS`] after its last.
fn untouched_pes(
    rows: &[TraceRow],
    part: &[TraceRow],
    pes: &[f64],
    source: PositionSource,
) -> Option<UntouchedPes> {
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
        .filter(|r| source.has_position(r))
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

fn largest_pow2_at_most(n: usize) -> usize {
    if n == 0 {
        0
    } else {
        1 << (usize::BITS - 1 - n.leading_zeros())
    }
}

/// The report of one track-following stretch `[from, to)`, the `index`-th, with its PES
/// and PSD for the plots.
pub(super) fn stretch_report(
    rows: &[TraceRow],
    opts: &ReportOptions,
    source: PositionSource,
    index: usize,
    (from, to, kind): (u64, u64, StretchSource),
) -> (StretchReport, Vec<f64>, Option<Psd>) {
    let range = row_at_or_after(rows, from)..row_at_or_after(rows, to);
    let part = &rows[range.clone()];
    let (expected, missing) = coverage(rows, range.clone(), from, to, source);
    let pes = pes_um(rows, range.start, part, source);
    let mut notes: Vec<String> = Vec::new();
    let pes_report = match pes_stats(&pes) {
        Ok(s) => Some(PesReport::of(&s)),
        Err(e) => {
            notes.push(format!("no PES statistics: {e}"));
            None
        }
    };
    let untouched = untouched_pes(rows, part, &pes, source);
    let complete = missing == 0 && !pes.is_empty();
    if missing > 0 {
        notes.push(format!(
            "{missing} of the {expected} samples were not recorded: no PSD, no runout split"
        ));
    }
    let nperseg = largest_pow2_at_most(pes.len().min(MAX_PSD_SEGMENT));
    let psd = if complete && nperseg >= 16 {
        welch_psd(&pes, 1.0 / opts.ts_s(), nperseg).ok()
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
            Err(e) => {
                notes.push(format!("no runout split: {e}"));
                None
            }
        },
        _ => None,
    };
    let report = StretchReport {
        index,
        source: kind,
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
    };
    (report, pes, psd)
}
