//! hil-tests: the end-to-end and fault-injection tests that start the real processes,
//! one test binary with a module per concern (one link of the launcher's libraries
//! instead of one per file). Every test that starts busy-polling processes holds the
//! one serial lock (`common::serial`, test-support's) for its whole length, so no two
//! real-time runs of this binary overlap.

mod common;

mod bridge;
mod bridge_faults;
mod doctor;
mod e2e;
mod external_servo;
mod faults;
mod guard;
mod monitor;
mod pd_law;
mod python_servo;
