//! The monitor's integration tests: one test binary (one link instead of one per
//! concern), a module per side: `metrics` (the analysis, without iceoryx2), `recording`
//! (the recorder, its files and `monitor record` over iceoryx2; feature `node`) and
//! `no_alloc`, which installs the binary's counting allocator (it counts only the
//! threads it marks, so the other tests may allocate meanwhile).

mod metrics;
mod no_alloc;
#[cfg(feature = "node")]
mod recording;
