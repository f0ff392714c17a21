//! The launcher's integration tests: one test binary, a module per concern (one link of
//! the launcher's libraries instead of one per file).

mod diverged;
mod props;
mod report;
