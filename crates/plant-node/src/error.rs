//! The one error type of the drive model: configuration parsing, validation and loading.

use std::path::PathBuf;

use node_runtime::config_file::{LoadError, TomlError};

/// Why a drive configuration could not be read, validated or turned into a [`crate::Drive`].
///
/// Every variant that concerns a value names the field by its dotted path in the TOML
/// schema (for example `pzt.modes[1].damping`), the offending value and the allowed range.
#[derive(Debug, thiserror::Error)]
pub enum DriveModelError {
    /// A file (the drive TOML or the RRO table) could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file that could not be read.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The TOML text is not a drive description: syntax error, unknown field, missing
    /// field or a value of the wrong type (the parser's message names the key).
    /// The error keeps the file, the line and the column (boxed: it is the largest
    /// variant, and this error travels inside others).
    #[error("drive configuration {0}")]
    Parse(#[source] Box<TomlError>),
    /// A number is outside the range the model accepts.
    #[error("{field} = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        /// Dotted path of the field, e.g. `vcm.modes[0].freq_hz`.
        field: String,
        /// The rejected value.
        value: f64,
        /// The allowed range in words, e.g. `finite and >= 0`.
        allowed: String,
    },
    /// A section is structurally unusable (no dynamics, all gains zero, conflicting options).
    #[error("{field}: {reason}")]
    Invalid {
        /// Dotted path of the section or field, e.g. `pzt`.
        field: String,
        /// What is wrong and what would be accepted.
        reason: String,
    },
    /// A name that is no built-in drive (there is one: `paper`).
    #[error(transparent)]
    UnknownBuiltin(#[from] node_runtime::config_file::UnknownBuiltin),
    /// The per-revolution RRO table (CSV) is malformed.
    #[error("disturbance.rro.table_csv {path}, line {line}: {reason}")]
    RroTable {
        /// The table file.
        path: PathBuf,
        /// 1-based line number of the problem (the last line for a too-short table).
        line: usize,
        /// What is wrong.
        reason: String,
    },
}

impl From<LoadError> for DriveModelError {
    fn from(e: LoadError) -> Self {
        match e {
            LoadError::Io { path, source } => DriveModelError::Io { path, source },
            LoadError::Parse(e) => DriveModelError::Parse(Box::new(e)),
        }
    }
}

impl DriveModelError {
    /// Shorthand for [`DriveModelError::OutOfRange`].
    pub(crate) fn range(field: impl Into<String>, value: f64, allowed: impl Into<String>) -> Self {
        DriveModelError::OutOfRange {
            field: field.into(),
            value,
            allowed: allowed.into(),
        }
    }

    /// Shorthand for [`DriveModelError::Invalid`].
    pub(crate) fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        DriveModelError::Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }
}
