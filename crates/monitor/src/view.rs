//! The decimated view of a run ([`wire::ViewSample`]): one joined trace row every N
//! ticks (ticks 0, N, 2N, …), as the monitor sends it to plotters and to another desk,
//! and its JSON forms, one for every consumer:
//!
//! - one sample, an object with the fields of [`ViewSample`] (units in their names;
//!   a side that did not arrive is `null`): MCAP's `/view` channel, one message each,
//!   with [`view_json_schema`] as its `jsonschema`;
//! - a batch, a top-level array of such objects: one UDP datagram to PlotJuggler's UDP
//!   server (≥ 3.16 takes an array as samples, each with its own timestamp: pick `t_s`
//!   as the timestamp field).
//!
//! [`ViewCursor`] takes the new samples from the trace after each drain; it allocates
//! nothing once its output buffer has grown to a drain's worth.

use wire::packed::PackedRecord;
use wire::trace::CsvRecord;
use wire::ViewSample;

use crate::trace::TraceRow;

/// The sample of tick `row.seq` (PES = y − d − yr, in nm; `NaN` when a side is missing).
pub fn view_sample(row: &TraceRow) -> ViewSample {
    ViewSample {
        seq: row.seq,
        t_s: row.t_s,
        yr_um: row.yr_um,
        y_meas_um: row.y_meas_um,
        y_um: row.y_um,
        yv_um: row.yv_um,
        yp_um: row.yp_um,
        d_um: row.d_um,
        pes_nm: (row.y_um - row.d_um - row.yr_um) * 1e3,
        u_vcm_v: row.u_vcm_v,
        u_pzt_v: row.u_pzt_v,
        u_vcm_applied_v: row.u_vcm_applied_v,
        u_pzt_applied_v: row.u_pzt_applied_v,
        gamma: row.gamma,
        mode: row.mode,
        miss: row.miss,
        has_truth: row.has_truth,
        has_telemetry: row.has_telemetry,
        reserved: 0,
    }
}

/// The most ticks between two view samples (0.1 s at 40 kHz).
pub const MAX_VIEW_EVERY: u64 = 4000;

/// The view's decimation when none is given: every 10th tick, 4 kHz at Ts = 25 µs
/// (0.25 ms apart: a seek's settling of 0.2–0.5 ms still shows its shape).
pub const DEFAULT_VIEW_EVERY: u64 = 10;

/// Where the view stands in a growing trace: the last tick it took.
#[derive(Debug, Clone)]
pub struct ViewCursor {
    every: u64,
    last_seq: Option<u64>,
}

impl ViewCursor {
    /// A cursor taking every `every`-th tick (1 ..= [`MAX_VIEW_EVERY`]; checked by the
    /// caller's flag).
    pub fn new(every: u64) -> Self {
        Self {
            every: every.max(1),
            last_seq: None,
        }
    }

    /// The decimation.
    pub fn every(&self) -> u64 {
        self.every
    }

    /// Appends to `out` the samples of the rows of `rows` (sorted by seq, as the
    /// recorder keeps them) after the last one taken whose seq is a multiple of the
    /// decimation. A row merged in later below the cursor (its other side came late) is
    /// not sent again.
    pub fn take(&mut self, rows: &[TraceRow], out: &mut Vec<ViewSample>) {
        let from = match self.last_seq {
            Some(last) => rows.partition_point(|r| r.seq <= last),
            None => 0,
        };
        for r in &rows[from..] {
            if r.seq % self.every == 0 {
                out.push(view_sample(r));
            }
        }
        if let Some(r) = rows.last() {
            if self.last_seq.is_none_or(|l| r.seq > l) {
                self.last_seq = Some(r.seq);
            }
        }
    }
}

/// Appends the JSON object of `s` to `out`.
pub fn write_sample_json(s: &ViewSample, out: &mut Vec<u8>) {
    serde_json::to_writer(&mut *out, s).expect("a view sample serializes");
}

/// Appends the JSON array of `samples` to `out` (a PlotJuggler batch).
pub fn write_batch_json(samples: &[ViewSample], out: &mut Vec<u8>) {
    out.push(b'[');
    for (i, s) in samples.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        write_sample_json(s, out);
    }
    out.push(b']');
}

/// The JSON Schema (draft 2020-12) of one sample's object: floats are `number` or
/// `null`, the rest integers; every field required.
pub fn view_json_schema() -> String {
    let fields: Vec<(&str, &str)> = ViewSample::FIELDS
        .iter()
        .map(|f| (f.name, f.dtype))
        .filter(|(name, _)| *name != "reserved")
        .collect();
    debug_assert!(fields.iter().all(|(n, _)| ViewSample::COLUMNS.contains(n)));
    let props: Vec<String> = fields
        .iter()
        .map(|(name, dtype)| {
            let ty = if *dtype == "<f8" {
                r#"{"type":["number","null"]}"#
            } else {
                r#"{"type":"integer"}"#
            };
            format!("\"{name}\":{ty}")
        })
        .collect();
    let required: Vec<String> = fields.iter().map(|(n, _)| format!("\"{n}\"")).collect();
    format!(
        concat!(
            r#"{{"$schema":"https://json-schema.org/draft/2020-12/schema","#,
            r#""title":"hdd-dual-stage view sample","type":"object","#,
            r#""properties":{{{}}},"required":[{}]}}"#
        ),
        props.join(","),
        required.join(",")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(seq: u64) -> TraceRow {
        let mut r = TraceRow::empty(seq);
        r.t_s = seq as f64 * 25e-6;
        r.y_um = 2.0;
        r.d_um = 0.25;
        r.yr_um = 1.5;
        r.has_truth = 1;
        r.has_telemetry = 1;
        r.mode = 0;
        r
    }

    #[test]
    fn the_cursor_takes_every_nth_tick_once() {
        let rows: Vec<TraceRow> = (0..25).filter(|&s| s != 20).map(row).collect();
        let mut c = ViewCursor::new(10);
        let mut out = Vec::new();
        c.take(&rows[..12], &mut out);
        c.take(&rows[..12], &mut out);
        c.take(&rows, &mut out);
        // Tick 20 has no row (neither side arrived): it is missing from the view too.
        assert_eq!(out.iter().map(|s| s.seq).collect::<Vec<_>>(), [0, 10]);
        assert!((out[1].pes_nm - 250.0).abs() < 1e-9, "{}", out[1].pes_nm);
    }

    #[test]
    fn a_batch_is_a_json_array_of_samples_with_nulls_for_missing_sides() {
        let mut half = TraceRow::empty(40);
        half.has_telemetry = 1;
        half.yr_um = 2.0;
        let mut out = Vec::new();
        write_batch_json(&[view_sample(&row(0)), view_sample(&half)], &mut out);
        let j: serde_json::Value = serde_json::from_slice(&out).unwrap();
        let a = j.as_array().unwrap();
        assert_eq!(a.len(), 2);
        assert_eq!(a[0]["seq"], 0);
        assert_eq!(a[0]["pes_nm"], 250.0);
        assert!(a[1]["y_um"].is_null());
        assert_eq!(a[1]["yr_um"], 2.0);
        assert!(a[1].get("reserved").is_none());
    }

    #[test]
    fn the_schema_names_every_json_field() {
        let schema: serde_json::Value = serde_json::from_str(&view_json_schema()).unwrap();
        let mut out = Vec::new();
        write_sample_json(&view_sample(&row(3)), &mut out);
        let sample: serde_json::Value = serde_json::from_slice(&out).unwrap();
        let props = schema["properties"].as_object().unwrap();
        let keys = sample.as_object().unwrap();
        assert_eq!(props.len(), keys.len());
        for k in keys.keys() {
            assert!(props.contains_key(k), "{k} is not in the schema");
        }
        assert_eq!(props["seq"]["type"], "integer");
        assert_eq!(props["y_um"]["type"][1], "null");
    }
}
