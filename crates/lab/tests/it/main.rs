//! The offline lab's integration tests: one test binary, a module per concern (one link
//! instead of one per file).

mod adaptive;
mod decoupled;
mod delay;
mod faults_sim;
mod law;
mod paper;
mod sweep;
