//! Integration tests of the servo-node controller library and the `servo-node` binary:
//! one test binary, a module per concern (one link instead of one per file). The node's
//! modules (feature `node`) run the real process or its loop against loop-ipc's fake
//! plant and hold the one serial lock (test-support's) for their whole length. The
//! binary's allocator counts allocations (`no_alloc`, `node_no_alloc`); those tests hold
//! the serial lock too, since `node_no_alloc` reads the count of every marked thread.

mod common;

mod config;
mod delay;
mod estimator;
#[cfg(feature = "node")]
mod faults;
mod gains;
#[cfg(feature = "node")]
mod harness;
mod loops;
mod modes;
mod no_alloc;
#[cfg(feature = "node")]
mod node;
#[cfg(feature = "node")]
mod node_no_alloc;

test_support::count_allocations!();
