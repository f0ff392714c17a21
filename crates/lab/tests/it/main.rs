//! The offline lab's integration tests: one test binary, a module per concern (one link
//! instead of one per file).

mod decoupled;
mod adaptive;
mod delay;
mod faults_sim;
mod paper;
mod sweep;
