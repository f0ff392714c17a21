//! Why a controller configuration was rejected ([`ControllerConfigError`]), and the one
//! range check every section's validation uses ([`check`]). Apart from the checks
//! themselves, so that the sections (`validate`, `safety`) import it and not each other.

use std::path::PathBuf;

use node_runtime::config_file::TomlError;

/// Why a controller configuration was rejected. Each variant that concerns one value
/// names it by its dotted path (`notches.pzt[1].zeta2`), gives the value and the allowed
/// range.
#[derive(Debug, thiserror::Error)]
pub enum ControllerConfigError {
    /// The file could not be read.
    #[error("cannot read controller config {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The text is not valid TOML for [`ControllerConfig`](super::ControllerConfig) (syntax, wrong type, unknown
    /// field: the message names it).
    /// The error keeps the file, the line and the column.
    #[error("invalid controller config: {0}")]
    Parse(#[from] TomlError),
    /// A name that is no built-in controller.
    #[error(transparent)]
    UnknownBuiltin(#[from] node_runtime::config_file::UnknownBuiltin),
    /// A value is NaN or infinite.
    #[error("{field} = {value} is not finite (allowed: {allowed})")]
    NotFinite {
        /// Dotted path of the field.
        field: String,
        /// The value.
        value: f64,
        /// The allowed range.
        allowed: String,
    },
    /// A finite value lies outside its allowed range.
    #[error("{field} = {value} is out of range (allowed: {allowed})")]
    OutOfRange {
        /// Dotted path of the field.
        field: String,
        /// The value.
        value: f64,
        /// The allowed range.
        allowed: String,
    },
    /// A list is longer than the fixed-size storage allows.
    #[error("{field} has {count} entries (allowed: at most {max})")]
    TooMany {
        /// Dotted path of the list.
        field: String,
        /// Its length.
        count: usize,
        /// The largest length allowed.
        max: usize,
    },
    /// The estimator gain does not give a stable estimator.
    #[error(
        "{field} = {value:?} gives an unstable estimator: A_D − L C_D has the pole \
         {pole_re:.6e} {pole_im:+.6e}j (allowed: every pole with negative real part)"
    )]
    UnstableEstimator {
        /// Dotted path of the gain (`estimator.l_continuous`).
        field: String,
        /// The gain.
        value: [f64; 4],
        /// Real part of the offending pole [1/s].
        pole_re: f64,
        /// Imaginary part of the offending pole [rad/s].
        pole_im: f64,
    },
    /// A name that the law reading the file does not know (a `[user_law]` parameter of
    /// another law, or misspelt).
    #[error("{field} is not a parameter of {law} (allowed: {allowed})")]
    UnknownField {
        /// Dotted path of the field (`user_law.kp`).
        field: String,
        /// The law that refused it.
        law: String,
        /// The names it knows.
        allowed: String,
    },
    /// The file's `mode` is not one the law reading it runs (`decoupled` given to the
    /// paper's controller, or one of the paper's modes to the decoupled law).
    #[error("mode = \"{mode}\" is not a mode of {law} (allowed: {allowed})")]
    WrongMode {
        /// The mode the file gives.
        mode: String,
        /// The law that refused it.
        law: String,
        /// The modes it runs.
        allowed: String,
    },
    /// The discrete estimator poles could not be placed (the sampled model is not
    /// observable from the head position). Validation of the plant makes this
    /// unreachable in practice; it is reported rather than producing NaN gains.
    #[error("{field}: the discrete estimator poles cannot be placed (sampled plant not observable from y)")]
    NotObservable {
        /// Dotted path of the group at fault (`plant`).
        field: String,
    },
}

impl ControllerConfigError {
    /// Dotted path of the offending field, where the error concerns one.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Io { .. } | Self::Parse(_) | Self::UnknownBuiltin(_) => None,
            Self::NotFinite { field, .. }
            | Self::OutOfRange { field, .. }
            | Self::TooMany { field, .. }
            | Self::UnstableEstimator { field, .. }
            | Self::UnknownField { field, .. }
            | Self::NotObservable { field } => Some(field),
            Self::WrongMode { .. } => Some("mode"),
        }
    }
}

/// Rejects a non-finite value or one for which `ok` is false.
pub(crate) fn check(
    field: &str,
    value: f64,
    ok: impl Fn(f64) -> bool,
    allowed: impl Into<String>,
) -> Result<(), ControllerConfigError> {
    if !value.is_finite() {
        return Err(ControllerConfigError::NotFinite {
            field: field.to_owned(),
            value,
            allowed: allowed.into(),
        });
    }
    if !ok(value) {
        return Err(ControllerConfigError::OutOfRange {
            field: field.to_owned(),
            value,
            allowed: allowed.into(),
        });
    }
    Ok(())
}
