//! The error of a node's command-line argument or configuration field.

/// An argument or configuration value that cannot be used; the text names the flag or
/// the field, the value, and what would be accepted.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ArgError {
    /// A value outside its allowed range: `--spin-margin-us 30000 is outside 0..=25000`.
    #[error("{flag} {value} is outside {allowed}")]
    OutOfRange {
        /// The flag or field, as the user spells it (`--cpu`, `timing.td_s`).
        flag: String,
        /// The value given, as text.
        value: String,
        /// The allowed range, e.g. `0..=25000`.
        allowed: String,
    },
    /// A value in range on its own but unusable, with the reason and the fix.
    #[error("{field}: {reason}")]
    Invalid {
        /// The flag or field concerned.
        field: String,
        /// What is wrong and what would be accepted.
        reason: String,
    },
}

impl ArgError {
    /// An [`ArgError::OutOfRange`].
    pub fn range(
        flag: impl Into<String>,
        value: impl ToString,
        allowed: impl Into<String>,
    ) -> Self {
        ArgError::OutOfRange {
            flag: flag.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }

    /// An [`ArgError::Invalid`].
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        ArgError::Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }
}
