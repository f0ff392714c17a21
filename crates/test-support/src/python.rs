//! Cross-checks against tools outside Rust (Python's `hdrh` and `mcap`, Java's
//! HdrHistogram): where to find them, and what a test does when one is missing — under
//! CI (`CI=true`, as `.ci/run` sets it) it fails, elsewhere it says `SKIPPED` and why.

use std::path::Path;
use std::process::Command;

/// Whether this is CI (`CI=true` or `CI=1`): there a cross-check whose tool is missing
/// fails instead of saying it did not run.
pub fn under_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true" || v == "1")
}

/// Says that a cross-check could not run because `what` is missing: a failure under CI
/// (`.ci/run` installs it), a line starting `SKIPPED` elsewhere.
pub fn tool_missing(what: &str, install: &str) {
    assert!(
        !under_ci(),
        "{what} is not installed and CI is set: this cross-check must run ({install}; .ci/run does it)"
    );
    eprintln!("SKIPPED: {what} is not installed here ({install}; under CI=true this fails)");
}

/// The Python of the cross-checks, `$MONITOR_TEST_PYTHON` (`.ci/run` points it at its
/// venv, `target/ci-venv`) or else `python3`, if `import {modules}` works in it.
pub fn python_with(modules: &str) -> Option<String> {
    let python = std::env::var("MONITOR_TEST_PYTHON").unwrap_or_else(|_| "python3".to_string());
    Command::new(&python)
        .args(["-c", &format!("import {modules}")])
        .output()
        .is_ok_and(|o| o.status.success())
        .then_some(python)
}

/// The script of [`read_mcap`].
pub const READ_MCAP_PY: &str = include_str!("read_mcap.py");

/// Reads the MCAP file `path` (written by `monitor record --mcap`) with PyPI's `mcap`
/// reader in `python`, decoding every frame through the layout in its schema. Per topic
/// (`channels["/loop/truth"]`, …): `encoding`, `schema`, `schema_encoding`,
/// `messages`, `max_per_message` (records in the largest frame), `seqs` (the seq of
/// every record or JSON message, in file order) and `probe` (the record or message of
/// tick `probe_seq`, by field name); `metadata["run"]`; and `log_time_is_tick_time`
/// (every message stamped k·Ts of its first tick). Panics, with Python's stderr, when
/// the reader fails.
pub fn read_mcap(python: &str, path: &Path, probe_seq: u64) -> serde_json::Value {
    let o = Command::new(python)
        .args([
            "-c",
            READ_MCAP_PY,
            &path.to_string_lossy(),
            &probe_seq.to_string(),
        ])
        .output()
        .expect("python runs");
    assert!(
        o.status.success(),
        "Python's mcap could not read {}: {}",
        path.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("the script prints JSON")
}
