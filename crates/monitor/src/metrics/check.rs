//! Argument checks shared by the metric functions (private).

use super::MetricsError;

/// Rejects an empty signal or one with a non-finite sample.
pub(crate) fn finite_signal(argument: &'static str, x: &[f64]) -> Result<(), MetricsError> {
    if x.is_empty() {
        return Err(MetricsError::Empty { argument, min: 1 });
    }
    finite_samples(argument, x)
}

/// Rejects a non-finite sample (an empty signal passes).
pub(crate) fn finite_samples(argument: &'static str, x: &[f64]) -> Result<(), MetricsError> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(MetricsError::NonFiniteSample {
            argument,
            index,
            value: x[index],
        }),
        None => Ok(()),
    }
}

/// Requires a finite, strictly positive parameter (a sample period, a rate).
pub(crate) fn positive(argument: &'static str, value: f64) -> Result<(), MetricsError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(MetricsError::OutOfRange {
            argument,
            value,
            allowed: "finite and > 0",
        })
    }
}

/// Requires a finite parameter (a position).
pub(crate) fn finite(argument: &'static str, value: f64) -> Result<(), MetricsError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(MetricsError::OutOfRange {
            argument,
            value,
            allowed: "finite",
        })
    }
}
