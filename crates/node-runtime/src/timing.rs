//! The sample period Ts and computation delay Td, in the nanoseconds the messages
//! carry, and the one check that two parties of a loop agree on them.

use crate::error::ArgError;
use crate::fmt::fmt_us_of_s;

/// Ts and Td as whole nanoseconds that fit the messages' `u32` fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timing {
    /// Sample period Ts, ns (≥ 1).
    pub ts_ns: u32,
    /// Computation delay Td, ns (< Ts): command k acts from t_k + Td.
    pub td_ns: u32,
}

impl Timing {
    /// Ts and Td given in seconds (a drive or controller file's `timing.ts_s`,
    /// `timing.td_s`): each must be a whole number of nanoseconds that fits a `u32`,
    /// and Td below Ts. Errors name the field.
    pub fn from_seconds(ts_s: f64, td_s: f64) -> Result<Self, ArgError> {
        let ts_ns = whole_ns("timing.ts_s", ts_s, 1)?;
        let td_ns = if td_s == 0.0 {
            0
        } else {
            whole_ns("timing.td_s", td_s, 0)?
        };
        if td_ns >= ts_ns {
            return Err(ArgError::invalid(
                "timing.td_s",
                format!("{td_s} must be below timing.ts_s = {ts_s}"),
            ));
        }
        Ok(Self { ts_ns, td_ns })
    }

    /// Ts, s.
    pub fn ts_s(&self) -> f64 {
        self.ts_ns as f64 * 1e-9
    }

    /// Td, s.
    pub fn td_s(&self) -> f64 {
        self.td_ns as f64 * 1e-9
    }
}

/// `value_s` as a whole number of nanoseconds that fits the messages' `u32`.
fn whole_ns(field: &str, value_s: f64, min_ns: u32) -> Result<u32, ArgError> {
    let ns = value_s * 1e9;
    let rounded = ns.round();
    let fits = rounded.is_finite() && rounded >= min_ns as f64 && rounded <= u32::MAX as f64;
    if !fits || (ns - rounded).abs() > 1e-3 {
        return Err(ArgError::invalid(
            field,
            format!(
                "{value_s} s must be a whole number of nanoseconds in {min_ns}..={} ns \
                 (the messages carry it as u32 ns)",
                u32::MAX
            ),
        ));
    }
    Ok(rounded as u32)
}

/// The plant (or board) and the controller disagree on Ts or Td.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "the plant runs Ts = {} µs, Td = {} µs; the controller is configured for Ts = {} µs, Td = {} µs",
    fmt_us_of_s(*.plant_ts_s), fmt_us_of_s(*.plant_td_s),
    fmt_us_of_s(*.controller_ts_s), fmt_us_of_s(*.controller_td_s)
)]
pub struct TimingMismatch {
    /// The plant's Ts, s.
    pub plant_ts_s: f64,
    /// The plant's Td, s.
    pub plant_td_s: f64,
    /// The controller's Ts, s.
    pub controller_ts_s: f64,
    /// The controller's Td, s.
    pub controller_td_s: f64,
}

/// The tolerance of [`check_timing`], s: decimal files need not be bit-equal; 1 ns is
/// far below anything that matters and far above rounding.
pub const TIMING_TOLERANCE_S: f64 = 1e-9;

/// Checks that plant and controller run the same Ts and Td, within
/// [`TIMING_TOLERANCE_S`] (the controller predicts over the plant's delay). Every party
/// that couples the two calls this: the servo on the first sample, the in-process
/// runner, the launcher before it starts anything.
pub fn check_timing(
    plant_ts_s: f64,
    plant_td_s: f64,
    controller_ts_s: f64,
    controller_td_s: f64,
) -> Result<(), TimingMismatch> {
    let off = |a: f64, b: f64| (a - b).abs() > TIMING_TOLERANCE_S || a.is_nan() || b.is_nan();
    if off(plant_ts_s, controller_ts_s) || off(plant_td_s, controller_td_s) {
        return Err(TimingMismatch {
            plant_ts_s,
            plant_td_s,
            controller_ts_s,
            controller_td_s,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timing_must_be_whole_nanoseconds_with_td_below_ts() {
        let t = Timing::from_seconds(25e-6, 10e-6).unwrap();
        assert_eq!((t.ts_ns, t.td_ns), (25_000, 10_000));
        assert_eq!(Timing::from_seconds(25e-6, 0.0).unwrap().td_ns, 0);
        let e = Timing::from_seconds(25e-6, 10.5e-9)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("timing.td_s: ") && e.contains("whole number of nanoseconds"),
            "{e}"
        );
        let e = Timing::from_seconds(5.0, 0.0).unwrap_err().to_string();
        assert!(e.starts_with("timing.ts_s"), "{e}");
        let e = Timing::from_seconds(25e-6, 25e-6).unwrap_err().to_string();
        assert_eq!(
            e,
            "timing.td_s: 0.000025 must be below timing.ts_s = 0.000025"
        );
    }

    #[test]
    fn plant_and_controller_must_agree_within_a_nanosecond() {
        let ns = |n: u32| n as f64 * 1e-9;
        assert!(check_timing(ns(25_000), ns(10_000), 25e-6, 10e-6).is_ok());
        let e = check_timing(ns(20_000), ns(10_000), 25e-6, 10e-6).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the plant runs Ts = 20 µs, Td = 10 µs; the controller is configured for \
             Ts = 25 µs, Td = 10 µs"
        );
        let e = check_timing(ns(25_000), ns(10_000), 25e-6, 12.5e-6).unwrap_err();
        assert!(e.to_string().ends_with("Ts = 25 µs, Td = 12.5 µs"), "{e}");
        assert!(check_timing(ns(25_001), ns(10_000), 25e-6, 10e-6).is_ok());
        assert!(check_timing(ns(25_002), ns(10_000), 25e-6, 10e-6).is_err());
        assert!(check_timing(f64::NAN, 10e-6, 25e-6, 10e-6).is_err());
    }
}
