//! The decimated view of a run: one [`ViewSample`] every N ticks (the plant's truth and
//! the servo's telemetry of that tick, joined, with the PES), as the monitor sends it to
//! plotters (MCAP's `/view` channel, PlotJuggler's UDP stream) and publishes it for
//! another desk in [`ViewFrame`]s on the `view` topic, the one service of an instance
//! meant to leave the machine (through iceoryx2's link tunnel). The loop never
//! subscribes to it; the monitor publishes it with safe overflow, so a slow or far
//! reader loses its oldest frames and never slows the monitor.

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

use crate::messages::Message;

/// Samples in one [`ViewFrame`].
pub const VIEW_FRAME_SAMPLES: usize = 40;

/// [`ViewSample::mode`] when the servo's telemetry of the tick is missing.
pub const VIEW_MODE_UNKNOWN: i64 = -1;

/// One tick of a run as the monitor saw it: the plant's truth and the servo's telemetry
/// of tick `seq`, joined. A side that did not arrive is `NaN` (`null` in JSON), with
/// `has_truth` or `has_telemetry` 0.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
pub struct ViewSample {
    /// Tick number k.
    pub seq: u64,
    /// Simulated time t_k = k·Ts, s (truth).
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
    /// Position error signal y − d − yr, nm (both sides).
    pub pes_nm: f64,
    /// VCM command sent, V (telemetry).
    pub u_vcm_v: f64,
    /// PZT command sent, V (telemetry).
    pub u_pzt_v: f64,
    /// VCM input applied from t_k + Td, V (truth; the held one on a miss).
    pub u_vcm_applied_v: f64,
    /// PZT input applied from t_k + Td, V (truth).
    pub u_pzt_applied_v: f64,
    /// CNF weight γ (telemetry).
    pub gamma: f64,
    /// Servo mode, `MODE_*` (telemetry; [`VIEW_MODE_UNKNOWN`] without).
    pub mode: i64,
    /// 1 on a deadline miss (truth; 0 without).
    pub miss: u32,
    /// 1 when the plant's truth of this tick is in the sample.
    pub has_truth: u32,
    /// 1 when the servo's telemetry of this tick is in the sample.
    pub has_telemetry: u32,
    /// Always 0 (keeps the layout free of implicit padding; not in JSON).
    #[serde(skip)]
    pub reserved: u32,
}

crate::csv_record!(ViewSample {
    seq,
    t_s,
    yr_um,
    y_meas_um,
    y_um,
    yv_um,
    yp_um,
    d_um,
    pes_nm,
    u_vcm_v,
    u_pzt_v,
    u_vcm_applied_v,
    u_pzt_applied_v,
    gamma,
    mode,
    miss,
    has_truth,
    has_telemetry,
    reserved,
});

crate::packed_record!(ViewSample {
    seq: u64,
    t_s: f64,
    yr_um: f64,
    y_meas_um: f64,
    y_um: f64,
    yv_um: f64,
    yp_um: f64,
    d_um: f64,
    pes_nm: f64,
    u_vcm_v: f64,
    u_pzt_v: f64,
    u_vcm_applied_v: f64,
    u_pzt_applied_v: f64,
    gamma: f64,
    mode: i64,
    miss: u32,
    has_truth: u32,
    has_telemetry: u32,
    reserved: u32,
});

impl Default for ViewSample {
    /// A sample of tick 0 with neither side: every value `NaN`, the mode unknown.
    fn default() -> Self {
        Self {
            seq: 0,
            t_s: f64::NAN,
            yr_um: f64::NAN,
            y_meas_um: f64::NAN,
            y_um: f64::NAN,
            yv_um: f64::NAN,
            yp_um: f64::NAN,
            d_um: f64::NAN,
            pes_nm: f64::NAN,
            u_vcm_v: f64::NAN,
            u_pzt_v: f64::NAN,
            u_vcm_applied_v: f64::NAN,
            u_pzt_applied_v: f64::NAN,
            gamma: f64::NAN,
            mode: VIEW_MODE_UNKNOWN,
            miss: 0,
            has_truth: 0,
            has_telemetry: 0,
            reserved: 0,
        }
    }
}

/// monitor → another desk: up to [`VIEW_FRAME_SAMPLES`] consecutive samples of the
/// decimated view (ticks `samples[0].seq`, `+ every`, …), published on the `view` topic
/// when full (the last one of a run when the run ends).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("hdd-dual-stage/wire/v3/ViewFrame"))]
pub struct ViewFrame {
    /// Frames the monitor published before this one in this run: a reader's gap in it
    /// is its loss.
    pub frame_seq: u64,
    /// When the monitor published the frame, monotonic ns (one clock per machine: a
    /// latency only on the same machine).
    pub published_ns: u64,
    /// The decimation: one sample every `every` ticks.
    pub every: u32,
    /// Valid samples, `samples[..count]`.
    pub count: u32,
    /// The samples, in seq order.
    pub samples: [ViewSample; VIEW_FRAME_SAMPLES],
}

impl Default for ViewFrame {
    fn default() -> Self {
        Self {
            frame_seq: 0,
            published_ns: 0,
            every: 1,
            count: 0,
            samples: [ViewSample::default(); VIEW_FRAME_SAMPLES],
        }
    }
}

impl ViewFrame {
    /// The valid samples.
    pub fn samples(&self) -> &[ViewSample] {
        &self.samples[..(self.count as usize).min(VIEW_FRAME_SAMPLES)]
    }
}

/// A header field of [`ViewFrame`] for [`Message::FIELDS`].
macro_rules! view_field {
    ($name:ident: $ty:ty, $scalar:ident, $doc:literal) => {
        crate::layout::Field {
            name: stringify!($name),
            scalar: crate::layout::Scalar::$scalar,
            offset: core::mem::offset_of!(ViewFrame, $name),
            size: core::mem::size_of::<$ty>(),
            doc: $doc,
        }
    };
}

impl Message for ViewFrame {
    const TOPIC: crate::names::Topic = crate::names::Topic::View;
    const TYPE_NAME: &'static str = "hdd-dual-stage/wire/v3/ViewFrame";
    const DOC: &'static str = "monitor → another desk: up to VIEW_FRAME_SAMPLES consecutive \
        samples of the decimated view. Not part of the servo's contract (crate::layout lists \
        the loop's five messages): FIELDS gives the frame's header; the samples follow at \
        the offset of `samples`, each a ViewSample (its packed layout: crate::packed).";
    const FIELDS: &'static [crate::layout::Field] = &[
        view_field!(frame_seq: u64, U64, "Frames the monitor published before this one in this run."),
        view_field!(published_ns: u64, U64, "When the monitor published the frame, monotonic ns."),
        view_field!(every: u32, U32, "The decimation: one sample every `every` ticks."),
        view_field!(count: u32, U32, "Valid samples, `samples[..count]`."),
    ];
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::packed::PackedRecord;

    #[test]
    fn the_view_has_no_implicit_padding() {
        assert_eq!(core::mem::size_of::<ViewSample>(), 15 * 8 + 4 * 4);
        assert_eq!(
            ViewSample::record_size(),
            core::mem::size_of::<ViewSample>()
        );
        assert_eq!(
            core::mem::size_of::<ViewFrame>(),
            2 * 8 + 2 * 4 + VIEW_FRAME_SAMPLES * core::mem::size_of::<ViewSample>()
        );
    }

    #[cfg(feature = "ipc")]
    #[test]
    fn iceoryx2_sees_the_frames_type_name() {
        // SAFETY: type_name only returns the string set by the derive.
        let name = unsafe { <ViewFrame as ZeroCopySend>::type_name() };
        assert_eq!(name, ViewFrame::TYPE_NAME);
    }

    #[test]
    fn a_missing_side_is_null_in_json() {
        let s = ViewSample {
            seq: 40,
            t_s: 1e-3,
            ..Default::default()
        };
        let j = serde_json::to_value(s).unwrap();
        assert_eq!(j["seq"], 40);
        assert!(j["y_um"].is_null());
        assert_eq!(j["mode"], VIEW_MODE_UNKNOWN);
    }
}
