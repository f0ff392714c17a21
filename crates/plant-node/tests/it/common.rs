//! What the node tests share comes from `test-support`: the fake servo, unique instance
//! names, temporary folders, and the lock that keeps spinning runs from sharing the two
//! cores.
#![allow(dead_code, unused_imports)]

pub use loop_ipc::fakes::{Answer, FakeServo, ServoLog};
pub use test_support::{serial, Scratch as TempDir};

/// An instance name no other test uses.
pub fn unique(tag: &str) -> wire::Instance {
    test_support::unique_instance(&format!("pn-{tag}"))
}
