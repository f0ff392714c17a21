//! Helpers shared by the test modules: scratch folders, reference data, synthetic
//! messages, external tools.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

use wire::{PlantTruth, ServoTelemetry};

static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// A fresh, empty folder under the system's temporary directory, removed on drop.
pub struct Scratch(pub PathBuf);

impl Scratch {
    pub fn new(tag: &str) -> Self {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let p = std::env::temp_dir().join(format!("monitor-test-{tag}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Self(p)
    }

    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        // MONITOR_TEST_KEEP=1 keeps the folders, to look at what a test wrote.
        if std::env::var_os("MONITOR_TEST_KEEP").is_none() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A unique instance name: the tag, this process and a counter.
pub fn unique_instance(tag: &str) -> wire::Instance {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    wire::Instance::new(&format!("montest-{tag}-{}-{n}", std::process::id())).unwrap()
}

/// A file of `tests/data`.
pub fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// Whether `program args…` runs and exits 0.
pub fn runs(program: &str, args: &[&str]) -> bool {
    Command::new(program)
        .args(args)
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

pub use test_support::python::tool_missing;

/// The jar of HdrHistogram's Java implementation (`$MONITOR_TEST_HDRHISTOGRAM_JAR`, else
/// Debian's `/usr/share/java/hdrhistogram.jar`), when it and Java are installed.
pub fn hdrhistogram_jar() -> Option<PathBuf> {
    let jar = std::env::var_os("MONITOR_TEST_HDRHISTOGRAM_JAR").map_or_else(
        || PathBuf::from("/usr/share/java/hdrhistogram.jar"),
        PathBuf::from,
    );
    (jar.exists() && runs("java", &["-version"])).then_some(jar)
}

/// A Python with HdrHistogram's Python port (`hdrh`).
pub fn python_hdrh() -> Option<String> {
    test_support::python::python_with("hdrh.log, hdrh.histogram")
}

/// A Python with PyPI's MCAP reader (`mcap`).
pub fn python_mcap() -> Option<String> {
    test_support::python::python_with("mcap.reader")
}

/// Plant truth of tick `seq` at period `ts_s`: position `y_um`, answered after
/// `round_trip_ns` (or missed).
pub fn truth(seq: u64, ts_s: f64, y_um: f64, miss: bool, misses_total: u64) -> PlantTruth {
    let deadline_ns = 1_000_000_000 + seq * (ts_s * 1e9).round() as u64;
    PlantTruth {
        seq,
        t_s: seq as f64 * ts_s,
        y_um,
        yv_um: y_um * 0.9,
        yp_um: y_um * 0.1,
        d_um: 0.001 * (seq % 7) as f64,
        y_meas_um: y_um + 0.0005,
        u_vcm_applied_v: 0.25,
        u_pzt_applied_v: -0.5,
        deadline_ns,
        wake_ns: deadline_ns + 700,
        lateness_ns: 700,
        published_ns: deadline_ns + 900,
        command_arrival_ns: if miss { 0 } else { deadline_ns + 2900 },
        round_trip_ns: if miss { 0 } else { 2000 },
        misses_total,
        late_commands_total: 0,
        miss: u32::from(miss),
        clock: wire::CLOCK_LOCKSTEP,
        ..Default::default()
    }
}

/// Servo telemetry of sample `seq` with reference `yr_um`.
pub fn telemetry(seq: u64, yr_um: f64, mode: u32) -> ServoTelemetry {
    ServoTelemetry {
        seq,
        yr_um,
        y_meas_um: 0.5,
        gamma: 0.25 + seq as f64 * 1e-6,
        u_vcm_v: 0.125,
        u_pzt_v: -0.0625,
        sample_published_ns: 1_000_000_000 + seq * 25_000,
        received_ns: 1_000_000_000 + seq * 25_000 + 1_200,
        sent_ns: 1_000_000_000 + seq * 25_000 + 1_500,
        compute_ns: 300,
        mode,
        ..Default::default()
    }
}
