//! Which head position a run's tracking figures come from: the plant's truth, or, for a
//! board that writes no truth, the measured position the host saw.
//!
//! plant-node and board-emu know the physics: their truth has the true head position
//! `y_um` (and `yv_um`, `yp_um`, the runout `d_um`). A board behind the bridge does not:
//! nobody knows the true position of a head on hardware, and the bridge publishes its
//! truth with those fields NaN. Its run is then reported from what the host sees, the
//! measured position `y_meas_um` (the sample the servo got: y − d + sensor noise,
//! quantized), labelled [`PositionSource::Measured`]:
//!
//! | figure | truth | measured (no truth) |
//! |---|---|---|
//! | settling, overshoot, rise time | of `y_um` | of `y_meas_um` |
//! | PES | `y_um − d_um − yr_um` | `y_meas_um − yr_um` (the PES a sector servo reads) |
//! | PZT stroke | max \|`yp_um`\| | none: only the board knows its PZT |
//!
//! The choice is made once per run from its data ([`PositionSource::of_rows`],
//! [`PositionSource::of_truth`]): measured when the run has truths and none of them has a
//! finite `y_um`, else the truth. A plant's truth always has one (its first sample is
//! finite even when the loop later diverges), a bridge's never.

use serde::{Deserialize, Serialize};
use wire::PlantTruth;

use crate::trace::TraceRow;

/// Where a run's positions come from (see the [module documentation](self)).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum PositionSource {
    /// The plant's true head position (`y_um`, `yp_um`, `d_um` of its truth).
    #[default]
    #[serde(rename = "truth")]
    Truth,
    /// The measured position `y_meas_um`: the plant side wrote no truth (a board behind
    /// the bridge). Settling, overshoot and PES are those of the measured position; the
    /// PZT stroke and the drive's protections are the board's alone.
    #[serde(rename = "measured (no truth)")]
    Measured,
}

impl PositionSource {
    /// The source of a trace: [`Self::Measured`] when it has rows with the plant side's
    /// truth and none of them has a finite `y_um`, else [`Self::Truth`].
    pub fn of_rows(rows: &[TraceRow]) -> Self {
        Self::of_y(rows.iter().filter(|r| r.has_truth == 1).map(|r| r.y_um))
    }

    /// The source of a truth trace (plant-node's, board-emu's, or the bridge's link
    /// trace): as [`Self::of_rows`].
    pub fn of_truth(truth: &[PlantTruth]) -> Self {
        Self::of_y(truth.iter().map(|t| t.y_um))
    }

    fn of_y(y_um: impl Iterator<Item = f64>) -> Self {
        let mut any = false;
        for y in y_um {
            if y.is_finite() {
                return Self::Truth;
            }
            any = true;
        }
        if any {
            Self::Measured
        } else {
            Self::Truth
        }
    }

    /// `truth` or `measured (no truth)`: the label of the figures, as reports print it
    /// and `report.json` / `summary.json` write it.
    pub fn label(self) -> &'static str {
        match self {
            Self::Truth => "truth",
            Self::Measured => "measured (no truth)",
        }
    }

    /// Whether this is [`Self::Measured`].
    pub fn is_measured(self) -> bool {
        self == Self::Measured
    }

    /// The head position of a row, µm: `y_um` of its truth, or `y_meas_um` (of its truth,
    /// else of its telemetry); NaN when the row has none.
    #[inline]
    pub fn y_um(self, r: &TraceRow) -> f64 {
        match self {
            Self::Truth if r.has_truth == 1 => r.y_um,
            Self::Truth => f64::NAN,
            Self::Measured => r.y_meas_um,
        }
    }

    /// Whether a row has the position this source reads.
    #[inline]
    pub fn has_position(self, r: &TraceRow) -> bool {
        match self {
            Self::Truth => r.has_truth == 1,
            Self::Measured => r.y_meas_um.is_finite(),
        }
    }

    /// The PES of a row against the reference `yr_um`, µm: `y − d − yr` from the truth,
    /// `y_meas − yr` measured; `None` when the row has no position.
    #[inline]
    pub fn pes_um(self, r: &TraceRow, yr_um: f64) -> Option<f64> {
        let pes_um = match self {
            Self::Truth => r.y_um - r.d_um - yr_um,
            Self::Measured => r.y_meas_um - yr_um,
        };
        self.has_position(r).then_some(pes_um)
    }

    /// The PES of one truth against the reference `yr_um`, µm (as [`Self::pes_um`]).
    #[inline]
    pub fn truth_pes_um(self, t: &PlantTruth, yr_um: f64) -> f64 {
        match self {
            Self::Truth => t.y_um - t.d_um - yr_um,
            Self::Measured => t.y_meas_um - yr_um,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(seq: u64, y_um: f64, y_meas_um: f64) -> TraceRow {
        let mut r = TraceRow::empty(seq);
        r.set_truth(&PlantTruth {
            seq,
            y_um,
            d_um: if y_um.is_finite() { 0.25 } else { f64::NAN },
            y_meas_um,
            ..PlantTruth::default()
        });
        r
    }

    #[test]
    fn a_trace_without_a_finite_true_position_is_measured() {
        let truth = [row(0, 1.0, 0.75), row(1, f64::NAN, 0.5)];
        assert_eq!(PositionSource::of_rows(&truth), PositionSource::Truth);
        let bridge = [row(0, f64::NAN, 0.75), row(1, f64::NAN, 0.5)];
        let m = PositionSource::of_rows(&bridge);
        assert_eq!(m, PositionSource::Measured);
        assert_eq!(m.label(), "measured (no truth)");
        assert_eq!(
            serde_json::to_string(&m).unwrap(),
            "\"measured (no truth)\""
        );
        assert_eq!(
            serde_json::from_str::<PositionSource>("\"truth\"").unwrap(),
            PositionSource::Truth
        );
        // PES: y − d − yr from the truth, y_meas − yr measured.
        assert_eq!(PositionSource::Truth.pes_um(&truth[0], 0.5), Some(0.25));
        assert_eq!(m.pes_um(&bridge[0], 0.5), Some(0.25));
        assert_eq!(m.y_um(&bridge[1]), 0.5);
        // A row of telemetry only has the measured position, not the truth.
        let mut tele = TraceRow::empty(2);
        tele.set_telemetry(&wire::ServoTelemetry {
            seq: 2,
            y_meas_um: 0.125,
            ..Default::default()
        });
        assert_eq!(PositionSource::Truth.pes_um(&tele, 0.0), None);
        assert_eq!(m.pes_um(&tele, 0.0), Some(0.125));
        // No truth at all: nothing says the plant side has none.
        assert_eq!(PositionSource::of_truth(&[]), PositionSource::Truth);
        assert_eq!(PositionSource::of_rows(&[tele]), PositionSource::Truth);
    }
}
