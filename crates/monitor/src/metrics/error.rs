//! The one error type of the metrics functions.

/// Why a metric could not be computed from the given signals and parameters.
///
/// Every variant names the argument (as spelled in the function signature, with an
/// index for a sample), the offending value and what would have been accepted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MetricsError {
    /// A signal has no samples.
    #[error("`{argument}` is empty; it needs at least {min} sample(s)")]
    Empty {
        /// The signal argument, e.g. `y_um`.
        argument: &'static str,
        /// The fewest samples the function accepts.
        min: usize,
    },
    /// A signal is shorter than the function needs.
    #[error("`{argument}` has {len} sample(s); it needs at least {min} ({why})")]
    TooShort {
        /// The signal argument, e.g. `pes`.
        argument: &'static str,
        /// Its length.
        len: usize,
        /// The fewest samples the function accepts.
        min: usize,
        /// Why that many are needed.
        why: &'static str,
    },
    /// Two signals that must be sampled together have different lengths.
    #[error(
        "`{argument}` has {actual} sample(s) but `{reference}` has {expected}; \
         they must have the same length"
    )]
    LengthMismatch {
        /// The signal whose length is wrong, e.g. `yp_um`.
        argument: &'static str,
        /// The signal it must match, e.g. `y_um`.
        reference: &'static str,
        /// The length of `reference`.
        expected: usize,
        /// The length of `argument`.
        actual: usize,
    },
    /// A sample is NaN or infinite.
    #[error("`{argument}[{index}]` is {value}; every sample must be finite")]
    NonFiniteSample {
        /// The signal argument, e.g. `y_um`.
        argument: &'static str,
        /// The index of the first non-finite sample.
        index: usize,
        /// The sample.
        value: f64,
    },
    /// A real-valued parameter is outside its allowed range (or not finite).
    #[error("`{argument}` is {value}; allowed: {allowed}")]
    OutOfRange {
        /// The parameter, e.g. `ts_s`.
        argument: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range, e.g. `finite and > 0`.
        allowed: &'static str,
    },
    /// A count parameter is outside its allowed range.
    #[error("`{argument}` is {value}; allowed: {min} <= {argument} <= {max} ({why})")]
    CountOutOfRange {
        /// The parameter, e.g. `nperseg`.
        argument: &'static str,
        /// The value given.
        value: usize,
        /// The smallest value allowed.
        min: usize,
        /// The largest value allowed for this input.
        max: usize,
        /// Where the bounds come from.
        why: &'static str,
    },
    /// The seek has zero length, so no band or percentage relative to it exists.
    #[error(
        "zero-length seek: `y_target_um` ({y_target_um}) equals `y_start_um` \
         ({y_start_um}); allowed: y_target_um != y_start_um"
    )]
    ZeroLengthSeek {
        /// Position at the seek instant, µm.
        y_start_um: f64,
        /// Target position, µm.
        y_target_um: f64,
    },
}
