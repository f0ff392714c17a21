//! `test-support`: what the tests of plant-node, servo-node, the monitor and the
//! end-to-end crate share, so that each exists once.
//!
//! - [`unique_instance`], [`unique_name`]: names no other test (or test run) uses.
//! - [`Scratch`]: a temporary folder removed on drop.
//! - [`serial`]: the lock that keeps busy-polling runs apart, within a test binary and
//!   across test processes (on a 2-core machine two at once would only measure each
//!   other).
//! - [`next`]: the loop's messages as the next contract version would name them, to check
//!   that nodes of different versions refuse each other.
//! - [`alloc`]: a counting global allocator (install it with
//!   [`count_allocations!`](crate::count_allocations)).
//! - [`python`]: the cross-checks' tools outside Rust (a Python with `hdrh` or `mcap`,
//!   PyPI's MCAP reader run on a recording), required under `CI=true`.
//!
//! The fake peers of the contract (a fake plant, a fake servo) are `loop-ipc`'s (feature
//! `fakes`), beside the port types they open.
//!
//! It is a dev-dependency only, in its own crate so that a test build does not change
//! the features (and so the build) of the crates the nodes are made of.
#![deny(missing_docs)]

pub mod alloc;
pub mod next;
pub mod python;

use std::path::PathBuf;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Mutex, MutexGuard};

use wire::Instance;

static COUNTER: AtomicU32 = AtomicU32::new(0);
static SERIAL: Mutex<()> = Mutex::new(());

/// A name `{tag}-{n}-{pid}` that no other test of this process, and no other test
/// process, uses.
pub fn unique_name(tag: &str) -> String {
    format!(
        "{tag}-{}-{}",
        COUNTER.fetch_add(1, Ordering::Relaxed),
        std::process::id()
    )
}

/// An instance name no other test uses ([`unique_name`], which must stay a valid
/// instance name: give a short tag of `A-Z a-z 0-9 . _ -`).
pub fn unique_instance(tag: &str) -> Instance {
    Instance::new(&unique_name(tag)).expect("a short tag of instance characters")
}

/// Held by each test for its whole length where tests start busy-polling processes or
/// threads: on a 2-core machine two runs at once would only measure each other. A test
/// that panicked does not poison it for the others.
///
/// Within a process it is a mutex; across processes an exclusive lock (`flock`) on
/// [`SERIAL_LOCK_FILE`] in the temporary folder, so that a runner that starts every
/// test in a process of its own (`cargo nextest`) keeps them apart as `cargo test`
/// does. The kernel drops the lock with the process, however it ends; the empty file
/// stays (removing it could let a waiting test and a new one lock two different files).
pub fn serial() -> Serial {
    let guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let path = std::env::temp_dir().join(SERIAL_LOCK_FILE);
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .unwrap_or_else(|e| panic!("the tests' lock file {}: {e}", path.display()));
    file.lock()
        .unwrap_or_else(|e| panic!("locking {}: {e}", path.display()));
    Serial {
        _file: file,
        _guard: guard,
    }
}

/// The file whose lock [`serial`] takes across processes, in the temporary folder.
pub const SERIAL_LOCK_FILE: &str = "hddservo-tests-serial.lock";

/// What [`serial`] holds: released on drop (the file's lock with the file).
#[derive(Debug)]
pub struct Serial {
    _file: std::fs::File,
    _guard: MutexGuard<'static, ()>,
}

/// A unique, empty temporary folder, removed (with what is in it) on drop.
#[derive(Debug)]
pub struct Scratch(pub PathBuf);

impl Scratch {
    /// A new folder under the system's temporary folder.
    pub fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(unique_name(tag));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("the temporary folder is writable");
        Scratch(dir)
    }

    /// A path inside the folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    /// A path inside the folder, as a command-line argument.
    pub fn arg(&self, name: &str) -> String {
        self.path(name).to_string_lossy().into_owned()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_scratch_folders_go_away() {
        assert_ne!(unique_name("a"), unique_name("a"));
        assert!(unique_instance("t").as_str().starts_with("t-"));
        let p = {
            let s = Scratch::new("scratch");
            std::fs::write(s.path("f"), "x").unwrap();
            s.0.clone()
        };
        assert!(!p.exists());
    }
}
