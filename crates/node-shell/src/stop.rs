//! The SIGINT/SIGTERM stop flag of every node binary.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use node_runtime::ExitCode;

use crate::shell::Failure;

/// The handler could not be installed (exit 1).
#[derive(Debug, thiserror::Error)]
#[error("cannot install the SIGINT/SIGTERM handler: {0}")]
pub struct StopFlagError(#[from] ctrlc::Error);

impl Failure for StopFlagError {
    fn exit_code(&self) -> ExitCode {
        ExitCode::Failure
    }
}

/// Installs a SIGINT/SIGTERM handler that sets the returned flag; the node checks it at
/// sample boundaries and ends cleanly (its ports and services are released on drop),
/// with exit 0 ([`crate::shell`]: a requested stop is no failure). A process installs
/// it once, when it is ready to be stopped (the monitor after its scheduling policy, so
/// that the handler's thread inherits it).
pub fn stop_flag() -> Result<Arc<AtomicBool>, StopFlagError> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    ctrlc::set_handler(move || f.store(true, Ordering::Relaxed))?;
    Ok(flag)
}
