//! The sample period Ts, the computation delay Td and the link delay D (whole periods), in
//! the units the messages carry, and the one check that two parties of a loop agree on
//! them.
//!
//! The contract: sample k is taken at t_k = k·Ts, and the command that answers it is
//! applied at t_k + Td + D·Ts (the previous one acts until then). D = 0 is the emulated
//! drive's own contract; a board behind a network link needs D ≥ 1 (an Ethernet board
//! about 3), so that the command has D more periods to travel.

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

/// The largest link delay D, whole periods (200 µs at 40 kHz: far beyond what the
/// paper's 5 kHz PZT loop survives, and what the fixed command pipelines of the plant
/// and the controller hold without allocating).
pub const MAX_DELAY_PERIODS: u32 = 8;

/// Checks a link delay D (`field` as the caller spells it): 0..=[`MAX_DELAY_PERIODS`].
pub fn check_delay_periods(field: &str, delay_periods: u32) -> Result<u32, ArgError> {
    if delay_periods > MAX_DELAY_PERIODS {
        return Err(ArgError::invalid(
            field,
            format!(
                "{delay_periods} periods is out of range: allowed 0..={MAX_DELAY_PERIODS} \
                 (whole sample periods a command waits beyond Td)"
            ),
        ));
    }
    Ok(delay_periods)
}

/// The plant (or board) and the controller disagree on Ts, Td or D.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "the plant runs Ts = {} µs, Td = {} µs, D = {} periods; the controller is configured \
     for Ts = {} µs, Td = {} µs, D = {} periods",
    fmt_us_of_s(*.plant_ts_s), fmt_us_of_s(*.plant_td_s), .plant_delay_periods,
    fmt_us_of_s(*.controller_ts_s), fmt_us_of_s(*.controller_td_s), .controller_delay_periods
)]
pub struct TimingMismatch {
    /// The plant's Ts, s.
    pub plant_ts_s: f64,
    /// The plant's Td, s.
    pub plant_td_s: f64,
    /// The plant's link delay D, whole periods.
    pub plant_delay_periods: u32,
    /// The controller's Ts, s.
    pub controller_ts_s: f64,
    /// The controller's Td, s.
    pub controller_td_s: f64,
    /// The controller's link delay D, whole periods.
    pub controller_delay_periods: u32,
}

/// One side's view of the loop's timing, as [`check_timing`] compares it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopDelay {
    /// Sample period Ts, s.
    pub ts_s: f64,
    /// Computation delay Td, s.
    pub td_s: f64,
    /// Link delay D, whole periods.
    pub delay_periods: u32,
}

impl LoopDelay {
    /// Ts and Td in seconds, D = 0 (the emulated drive's own contract).
    pub fn new(ts_s: f64, td_s: f64) -> Self {
        Self {
            ts_s,
            td_s,
            delay_periods: 0,
        }
    }

    /// The same with link delay `delay_periods`.
    pub fn with_delay_periods(mut self, delay_periods: u32) -> Self {
        self.delay_periods = delay_periods;
        self
    }

    /// Ts, Td and D as a sample carries them (ns, ns, periods).
    pub fn from_ns(ts_ns: u32, td_ns: u32, delay_periods: u32) -> Self {
        Self {
            ts_s: ts_ns as f64 * 1e-9,
            td_s: td_ns as f64 * 1e-9,
            delay_periods,
        }
    }

    /// The effective delay from a sample to its command's effect, Td + D·Ts, s.
    pub fn effective_delay_s(&self) -> f64 {
        self.td_s + self.delay_periods as f64 * self.ts_s
    }
}

/// The tolerance of [`check_timing`], s: decimal files need not be bit-equal; 1 ns is
/// far below anything that matters and far above rounding.
pub const TIMING_TOLERANCE_S: f64 = 1e-9;

/// Checks that plant and controller run the same Ts and Td, within
/// [`TIMING_TOLERANCE_S`], and the same D exactly (the controller predicts over the
/// plant's whole delay Td + D·Ts). Every party that couples the two calls this: the
/// servo on the first sample, the in-process runner, the launcher before it starts
/// anything.
pub fn check_timing(plant: LoopDelay, controller: LoopDelay) -> Result<(), TimingMismatch> {
    let off = |a: f64, b: f64| (a - b).abs() > TIMING_TOLERANCE_S || a.is_nan() || b.is_nan();
    if off(plant.ts_s, controller.ts_s)
        || off(plant.td_s, controller.td_s)
        || plant.delay_periods != controller.delay_periods
    {
        return Err(TimingMismatch {
            plant_ts_s: plant.ts_s,
            plant_td_s: plant.td_s,
            plant_delay_periods: plant.delay_periods,
            controller_ts_s: controller.ts_s,
            controller_td_s: controller.td_s,
            controller_delay_periods: controller.delay_periods,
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
        let plant = |ts, td| LoopDelay::from_ns(ts, td, 0);
        let ctrl = |ts, td| LoopDelay::new(ts, td);
        assert!(check_timing(plant(25_000, 10_000), ctrl(25e-6, 10e-6)).is_ok());
        let e = check_timing(plant(20_000, 10_000), ctrl(25e-6, 10e-6)).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the plant runs Ts = 20 µs, Td = 10 µs, D = 0 periods; the controller is \
             configured for Ts = 25 µs, Td = 10 µs, D = 0 periods"
        );
        let e = check_timing(plant(25_000, 10_000), ctrl(25e-6, 12.5e-6)).unwrap_err();
        assert!(
            e.to_string()
                .ends_with("Ts = 25 µs, Td = 12.5 µs, D = 0 periods"),
            "{e}"
        );
        assert!(check_timing(plant(25_001, 10_000), ctrl(25e-6, 10e-6)).is_ok());
        assert!(check_timing(plant(25_002, 10_000), ctrl(25e-6, 10e-6)).is_err());
        let nan = LoopDelay::new(f64::NAN, 10e-6);
        assert!(check_timing(nan, ctrl(25e-6, 10e-6)).is_err());
    }

    #[test]
    fn the_link_delay_must_agree_exactly_and_stay_in_range() {
        let board = LoopDelay::from_ns(25_000, 10_000, 3);
        let e = check_timing(board, LoopDelay::new(25e-6, 10e-6)).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the plant runs Ts = 25 µs, Td = 10 µs, D = 3 periods; the controller is \
             configured for Ts = 25 µs, Td = 10 µs, D = 0 periods"
        );
        let ctrl = LoopDelay::new(25e-6, 10e-6).with_delay_periods(3);
        assert!(check_timing(board, ctrl).is_ok());
        assert!((ctrl.effective_delay_s() - 85e-6).abs() < 1e-15);
        assert_eq!(check_delay_periods("bridge.delay_periods", 8), Ok(8));
        let e = check_delay_periods("bridge.delay_periods", 9)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("bridge.delay_periods: 9 periods is out of range: allowed 0..=8"),
            "{e}"
        );
    }
}
