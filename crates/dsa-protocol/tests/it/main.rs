//! The board protocol's integration tests: one test binary, a module per concern.

mod golden;
mod properties;
mod refusals;
