//! The monitor's trace files: `trace.csv` (one row per sample) and `seeks.csv` (one row
//! per seek request seen), written with the conventions of [`wire::trace`]: a header of
//! column names with their units, one line per record, floats as the shortest text that
//! reads back to the same bits (`0.1`, `1e-7`, `NaN`). `pandas.read_csv("trace.csv")` and
//! `numpy.genfromtxt("trace.csv", delimiter=",", names=True)` load them as they are.
//!
//! # `trace.csv`
//!
//! | column | from | meaning |
//! |---|---|---|
//! | `seq` | both | tick number k |
//! | `t_s` | truth | simulated time t_k = k·Ts, s |
//! | `yr_um` | telemetry | reference the servo used for sample k, µm |
//! | `y_meas_um` | truth (else telemetry) | measured position published in sample k, µm |
//! | `y_um` | truth | true head position y = yV + yP at t_k, µm |
//! | `yv_um` | truth | true VCM position, µm |
//! | `yp_um` | truth | true PZT position, µm |
//! | `d_um` | truth | track runout d, µm (PES = y − d − yr) |
//! | `u_vcm_v` | telemetry | VCM command the servo sent for sample k, V |
//! | `u_pzt_v` | telemetry | PZT command the servo sent for sample k, V |
//! | `u_vcm_applied_v` | truth | VCM input the plant applied from t_k + Td (after clip and DAC; the held command on a miss), V |
//! | `u_pzt_applied_v` | truth | PZT input the plant applied from t_k + Td, V |
//! | `gamma` | telemetry | CNF weight γ |
//! | `miss` | truth | 1 when command k missed its deadline and the previous one was held |
//! | `mode` | telemetry | servo mode (`wire::MODE_*`: 0 proposed, 1 conventional, 2 VCM only) |
//! | `has_truth` | | 1 when the plant's truth for tick k was recorded |
//! | `has_telemetry` | | 1 when the servo's telemetry for sample k was recorded |
//!
//! A row exists for every tick of which the monitor received the plant's truth, the
//! servo's telemetry or both. When one side was lost (the monitor's own loss, counted in
//! the summary) or never sent (the servo skipped sample k), that side's columns are
//! `NaN`, `miss` is 0 without truth and `mode` is −1 without telemetry; `has_truth` and
//! `has_telemetry` say which side is there. A tick of which neither arrived has no row:
//! `seq` jumps.
//!
//! # `seeks.csv`
//!
//! `request_id,yr_um,at_seq,after_seq`: each seek request as sent (see
//! [`wire::SeekRequest`]), and `after_seq`, the last sample the monitor had seen when the
//! request reached it (−1 for none), which bounds when an `at_seq = 0` request ("the next
//! sample") took effect.

use serde::{Deserialize, Serialize};
use wire::csv_record;
use wire::{PlantTruth, SeekRequest, ServoTelemetry};

/// [`TraceRow::mode`] when the telemetry of the sample is missing.
pub const MODE_UNKNOWN: i64 = -1;

/// One sample of a run as the monitor recorded it: the plant's truth and the servo's
/// telemetry of tick `seq`, joined. See the [module documentation](self) for the
/// columns and for what a row holds when one side is missing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TraceRow {
    /// Tick number k.
    pub seq: u64,
    /// Simulated time t_k, s (truth).
    pub t_s: f64,
    /// Reference yr the servo used, µm (telemetry).
    pub yr_um: f64,
    /// Measured position of sample k, µm (truth, else telemetry).
    pub y_meas_um: f64,
    /// True head position y = yV + yP, µm (truth).
    pub y_um: f64,
    /// True VCM position, µm (truth).
    pub yv_um: f64,
    /// True PZT position, µm (truth).
    pub yp_um: f64,
    /// Track runout d, µm (truth).
    pub d_um: f64,
    /// VCM command sent, V (telemetry).
    pub u_vcm_v: f64,
    /// PZT command sent, V (telemetry).
    pub u_pzt_v: f64,
    /// VCM input applied from t_k + Td, V (truth).
    pub u_vcm_applied_v: f64,
    /// PZT input applied from t_k + Td, V (truth).
    pub u_pzt_applied_v: f64,
    /// CNF weight γ (telemetry).
    pub gamma: f64,
    /// 1 on a deadline miss (truth; 0 without truth).
    pub miss: u32,
    /// Servo mode, `wire::MODE_*` (telemetry; [`MODE_UNKNOWN`] without).
    pub mode: i64,
    /// 1 when the truth of this tick was recorded.
    pub has_truth: u32,
    /// 1 when the telemetry of this tick was recorded.
    pub has_telemetry: u32,
}

csv_record!(TraceRow {
    seq,
    t_s,
    yr_um,
    y_meas_um,
    y_um,
    yv_um,
    yp_um,
    d_um,
    u_vcm_v,
    u_pzt_v,
    u_vcm_applied_v,
    u_pzt_applied_v,
    gamma,
    miss,
    mode,
    has_truth,
    has_telemetry,
});

impl TraceRow {
    /// A row of tick `seq` with neither side: every value `NaN`, `mode` unknown.
    pub fn empty(seq: u64) -> Self {
        Self {
            seq,
            t_s: f64::NAN,
            yr_um: f64::NAN,
            y_meas_um: f64::NAN,
            y_um: f64::NAN,
            yv_um: f64::NAN,
            yp_um: f64::NAN,
            d_um: f64::NAN,
            u_vcm_v: f64::NAN,
            u_pzt_v: f64::NAN,
            u_vcm_applied_v: f64::NAN,
            u_pzt_applied_v: f64::NAN,
            gamma: f64::NAN,
            miss: 0,
            mode: MODE_UNKNOWN,
            has_truth: 0,
            has_telemetry: 0,
        }
    }

    /// Fills the plant's side from `t`.
    pub fn set_truth(&mut self, t: &PlantTruth) {
        self.t_s = t.t_s;
        self.y_meas_um = t.y_meas_um;
        self.y_um = t.y_um;
        self.yv_um = t.yv_um;
        self.yp_um = t.yp_um;
        self.d_um = t.d_um;
        self.u_vcm_applied_v = t.u_vcm_applied_v;
        self.u_pzt_applied_v = t.u_pzt_applied_v;
        self.miss = t.miss;
        self.has_truth = 1;
    }

    /// Fills the servo's side from `m`.
    pub fn set_telemetry(&mut self, m: &ServoTelemetry) {
        self.yr_um = m.yr_um;
        if self.has_truth == 0 {
            self.y_meas_um = m.y_meas_um;
        }
        self.u_vcm_v = m.u_vcm_v;
        self.u_pzt_v = m.u_pzt_v;
        self.gamma = m.gamma;
        self.mode = i64::from(m.mode);
        self.has_telemetry = 1;
    }

    /// Whether every field of `self` and `other` has the same bits (`NaN` equals `NaN`),
    /// the equality of a trace read back.
    pub fn bit_eq(&self, other: &Self) -> bool {
        let f = |a: f64, b: f64| a.to_bits() == b.to_bits();
        self.seq == other.seq
            && f(self.t_s, other.t_s)
            && f(self.yr_um, other.yr_um)
            && f(self.y_meas_um, other.y_meas_um)
            && f(self.y_um, other.y_um)
            && f(self.yv_um, other.yv_um)
            && f(self.yp_um, other.yp_um)
            && f(self.d_um, other.d_um)
            && f(self.u_vcm_v, other.u_vcm_v)
            && f(self.u_pzt_v, other.u_pzt_v)
            && f(self.u_vcm_applied_v, other.u_vcm_applied_v)
            && f(self.u_pzt_applied_v, other.u_pzt_applied_v)
            && f(self.gamma, other.gamma)
            && self.miss == other.miss
            && self.mode == other.mode
            && self.has_truth == other.has_truth
            && self.has_telemetry == other.has_telemetry
    }
}

/// A seek request as the monitor saw it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeekRecord {
    /// The sender's id of the request.
    pub request_id: u64,
    /// Target position, µm (a non-finite one, which the servo refuses, is `null` in
    /// JSON and reads back as NaN).
    #[serde(deserialize_with = "crate::json::f64_or_nan")]
    pub yr_um: f64,
    /// The first sample it may take effect at (0: the next sample).
    pub at_seq: u64,
    /// The last sample seq the monitor had seen when the request arrived, −1 for none.
    pub after_seq: i64,
}

csv_record!(SeekRecord {
    request_id,
    yr_um,
    at_seq,
    after_seq,
});

impl SeekRecord {
    /// The record of `r`, seen when `last_sample_seq` was the newest sample.
    pub fn new(r: &SeekRequest, last_sample_seq: Option<u64>) -> Self {
        Self {
            request_id: r.request_id,
            yr_um: r.yr_um,
            at_seq: r.at_seq,
            after_seq: last_sample_seq.map_or(-1, |s| s.min(i64::MAX as u64) as i64),
        }
    }
}
