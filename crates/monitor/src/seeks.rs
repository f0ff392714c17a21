//! The seeks of a trace: each request matched to the change of the servo's reference it
//! caused, and the changes no request explains (see the [report module](crate::report)).
//! Apart from the report so that the recorder's live status line and the report share
//! it without the two modules importing each other.

use crate::metrics::seek_metrics;
use crate::position::PositionSource;
use crate::trace::{SeekRecord, TraceRow};

/// The paper's settling band: ±5 % of the seek length.
pub const PAPER_BAND_FRACTION: f64 = 0.05;

/// Index of the first row with seq ≥ `seq`.
pub(crate) fn row_at_or_after(rows: &[TraceRow], seq: u64) -> usize {
    rows.partition_point(|r| r.seq < seq)
}

/// A seek found in the trace: (row index, request matched).
pub(crate) struct FoundSeek {
    pub(crate) row: usize,
    pub(crate) request: Option<SeekRecord>,
    /// The servo's reference before the change.
    pub(crate) yr_before_um: f64,
}

pub(crate) fn find_seeks(
    rows: &[TraceRow],
    seeks: &[SeekRecord],
) -> (Vec<FoundSeek>, Vec<SeekRecord>) {
    // Change points of the reference: the first telemetry row, then every row whose
    // yr differs from the previous telemetry row's; with the reference before each (the
    // servo starts at yr = 0).
    let mut changes: Vec<(usize, f64, bool, f64)> = Vec::new(); // (row, yr, is_first, before)
    let mut prev: Option<f64> = None;
    for (i, r) in rows.iter().enumerate() {
        if r.has_telemetry == 0 || !r.yr_um.is_finite() {
            continue;
        }
        match prev {
            None => changes.push((i, r.yr_um, true, 0.0)),
            Some(p) if p.to_bits() != r.yr_um.to_bits() => changes.push((i, r.yr_um, false, p)),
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
        let hit = changes.iter().enumerate().find(|(c, (row, yr, _, _))| {
            !claimed[*c] && *row >= at && yr.to_bits() == req.yr_um.to_bits()
        });
        match hit {
            Some((c, &(row, _, _, yr_before_um))) => {
                claimed[c] = true;
                floor = row;
                found.push(FoundSeek {
                    row,
                    request: Some(*req),
                    yr_before_um,
                });
            }
            None => unapplied.push(*req),
        }
    }
    for (c, &(row, yr, is_first, yr_before_um)) in changes.iter().enumerate() {
        // The servo starts at yr = 0: a different reference in sample 0 is a seek at 0.
        let initial_seek = is_first && rows[row].seq == 0 && yr != 0.0;
        if !claimed[c] && (!is_first || initial_seek) {
            found.push(FoundSeek {
                row,
                request: None,
                yr_before_um,
            });
        }
    }
    found.sort_by_key(|f| f.row);
    (found, unapplied)
}

/// The position a seek starting at `rows[row]` starts from (the true one, or the
/// measured one without truth: `source`): the one at the tick before it (as the
/// in-process runner takes it); 0 for a seek at tick 0 (the drive starts at rest at 0);
/// the seek's own first sample when the tick before is not in the trace.
pub(crate) fn seek_start_um(rows: &[TraceRow], row: usize, source: PositionSource) -> f64 {
    let start = &rows[row];
    if start.seq == 0 {
        return 0.0;
    }
    match row.checked_sub(1).map(|i| &rows[i]) {
        Some(p) if p.seq + 1 == start.seq && source.has_position(p) => source.y_um(p),
        _ => source.y_um(start),
    }
}

/// The end of the record of a seek that starts at tick `start_seq` and is followed by
/// the next seek at `next_seq` (or the end): `next_seq`, or for a seek on the quiet
/// drive the tick where the runout starts (`quiet_until_seq`), whichever comes first.
pub(crate) fn seek_record_end(start_seq: u64, next_seq: u64, quiet_until_seq: Option<u64>) -> u64 {
    match quiet_until_seq {
        Some(q) if start_seq < q => next_seq.min(q),
        _ => next_seq,
    }
}

/// Samples the head must have stayed inside the ±5 % band after it entered it before the
/// live status line calls a seek whose record is still open settled: the report's
/// shortest track-following stretch after a settled seek
/// ([`MIN_STRETCH_SAMPLES`](crate::report::MIN_STRETCH_SAMPLES), 1.6 ms at 40 kHz).
pub const LIVE_SETTLED_HOLD_SAMPLES: u64 = crate::report::MIN_STRETCH_SAMPLES as u64;

/// The ±5 % settling time of the latest seek in the trace so far, for the live status
/// line; `None` without a seek, and for a seek that has not settled.
///
/// The seek's record is the report's (to the next seek, or for a seek on the quiet drive
/// to `quiet_until_seq`), its position the report's ([`PositionSource::of_rows`]). A seek
/// settled when its record is over and the head ended it inside the band, or, while the
/// record is still open, when the head has stayed inside the band for
/// [`LIVE_SETTLED_HOLD_SAMPLES`] since it entered: a head that has just come back into
/// the band (or is passing through it) is not called settled, and its time since the
/// seek is never printed as a settling time.
pub fn live_last_seek_settling_s(
    rows: &[TraceRow],
    seeks: &[SeekRecord],
    ts_s: f64,
    quiet_until_seq: Option<u64>,
) -> Option<f64> {
    let (found, _) = find_seeks(rows, seeks);
    let last = found.last()?;
    let source = PositionSource::of_rows(rows);
    let start_seq = rows[last.row].seq;
    let open_end = rows.last().map_or(start_seq, |r| r.seq + 1);
    let end_seq = seek_record_end(start_seq, open_end, quiet_until_seq);
    let closed = end_seq < open_end;
    let window = &rows[last.row..row_at_or_after(rows, end_seq)];
    if window.iter().any(|r| !source.has_position(r)) {
        return None;
    }
    let y: Vec<f64> = window.iter().map(|r| source.y_um(r)).collect();
    let y_start = seek_start_um(rows, last.row, source);
    let settled_s = seek_metrics(
        &y,
        None,
        ts_s,
        y_start,
        rows[last.row].yr_um,
        PAPER_BAND_FRACTION,
    )
    .ok()?
    .settling_time_s?;
    let held = y.len() as u64 - (settled_s / ts_s).round() as u64;
    (closed || held >= LIVE_SETTLED_HOLD_SAMPLES).then_some(settled_s)
}
