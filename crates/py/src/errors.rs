//! The package's exceptions, and the Rust errors turned into them with their message
//! (which names the field, the value and the allowed range) and, where the Rust error
//! names one, the field as the exception's `field` attribute.

use lab::inproc::ClosedLoopError;
use launch::scenario::ScenarioError;
use plant_node::DriveModelError;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use servo_node::ControllerConfigError;

pyo3::create_exception!(
    hddservo,
    ConfigError,
    PyValueError,
    "A drive, controller, scenario or sweep file, or an argument, was refused. The \
     message is the Rust loader's, naming the field (its dotted path), the value and the \
     allowed range; `field` holds the dotted path when the loader names one (else None)."
);

pyo3::create_exception!(
    hddservo,
    RunError,
    PyRuntimeError,
    "A run could not be built or did not complete: controller and drive disagree on \
     their timing, a seek was refused, or the closed loop diverged (the message says \
     what diverged first)."
);

/// A [`ConfigError`] with `message` and its `field` attribute (`None` when not known).
pub fn config_error(message: String, field: Option<&str>) -> PyErr {
    Python::attach(|py| {
        let err = ConfigError::new_err(message);
        // Setting an attribute on a fresh exception instance cannot fail but for memory.
        let _ = err.value(py).setattr("field", field);
        err
    })
}

/// The drive loader's error, with its field.
pub fn drive_error(e: DriveModelError) -> PyErr {
    let field = match &e {
        DriveModelError::OutOfRange { field, .. } | DriveModelError::Invalid { field, .. } => {
            Some(field.clone())
        }
        DriveModelError::RroTable { .. } => Some("disturbance.rro.table_csv".to_owned()),
        _ => None,
    };
    config_error(e.to_string(), field.as_deref())
}

/// The controller loader's error, with its field ([`ControllerConfigError::field`]).
pub fn controller_error(e: ControllerConfigError) -> PyErr {
    let field = e.field().map(str::to_owned);
    config_error(e.to_string(), field.as_deref())
}

/// The scenario loader's error, with its field (`drive` or `controller` for a file it
/// names that was refused).
pub fn scenario_error(e: ScenarioError) -> PyErr {
    let field = match &e {
        ScenarioError::Field { field, .. } => Some(field.clone()),
        ScenarioError::Referenced { field, .. } => Some((*field).to_owned()),
        _ => None,
    };
    config_error(e.to_string(), field.as_deref())
}

/// A loop that could not be built: a refused configuration is a [`ConfigError`], the
/// rest (timing, seeks) a [`RunError`].
pub fn loop_error(e: ClosedLoopError) -> PyErr {
    match e {
        ClosedLoopError::Drive(e) => drive_error(e),
        ClosedLoopError::Controller(e) => controller_error(e),
        e => RunError::new_err(e.to_string()),
    }
}

/// Any other error of a run, as a [`RunError`] with its message.
pub fn run_error(e: impl std::fmt::Display) -> PyErr {
    RunError::new_err(e.to_string())
}
