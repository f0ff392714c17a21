//! Helpers shared by the end-to-end tests (what test-support has is used from there).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use wire::trace::{read_csv, CsvRecord};
use wire::{Instance, PlantTruth, ServoTelemetry, Topic};

/// The launcher executable (it is also every node).
pub fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_hil")
}

/// The one lock of every test of this binary that starts busy-polling processes
/// (test-support's, which `faults` takes too): on a 2-core machine two runs at once
/// would only measure each other.
pub use test_support::serial;

/// A scratch directory removed on drop (test-support's).
pub use test_support::Scratch;

/// An instance name no other test (or test run) uses.
pub fn unique(tag: &str) -> String {
    test_support::unique_name(&format!("hil-{tag}"))
}

/// Writes a scenario file.
pub fn scenario(dir: &Scratch, name: &str, text: &str) -> PathBuf {
    let p = dir.path(&format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

/// Runs the launcher to completion.
pub fn launch(args: &[&str]) -> Output {
    Command::new(exe())
        .args(args)
        .output()
        .expect("the launcher starts")
}

/// Starts the launcher (`exe() args…`) in the background, its stdout and stderr into
/// `{name}.out` / `{name}.err` of `dir`; killed and reaped on drop.
pub fn spawn(dir: &Scratch, name: &str, args: &[impl AsRef<str>]) -> launch::procs::Child {
    let args: Vec<String> = args.iter().map(|a| a.as_ref().to_string()).collect();
    launch::procs::Child::spawn(Path::new(exe()), &args, &dir.0, name)
        .unwrap_or_else(|e| panic!("{name} starts: {e}"))
}

/// Says what a failed command printed.
pub fn explain(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The traces of a run directory.
pub fn traces(dir: &Path) -> (Vec<PlantTruth>, Vec<ServoTelemetry>) {
    (
        read_csv(&dir.join("truth.csv")).unwrap(),
        read_csv(&dir.join("telemetry.csv")).unwrap(),
    )
}

/// The report of a run directory.
pub fn report(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

/// `row` without its wall-clock stamps (which only a run on the wall clock has), as its
/// CSV line: floats as the shortest text that reads back to the same bits, so equal
/// lines are bit-identical rows.
fn truth_line(t: &PlantTruth) -> String {
    let t = PlantTruth {
        deadline_ns: 0,
        wake_ns: 0,
        lateness_ns: 0,
        published_ns: 0,
        command_arrival_ns: 0,
        round_trip_ns: 0,
        ..*t
    };
    csv_line(&t)
}

fn telemetry_line(t: &ServoTelemetry) -> String {
    let t = ServoTelemetry {
        sample_published_ns: 0,
        received_ns: 0,
        sent_ns: 0,
        compute_ns: 0,
        ..*t
    };
    csv_line(&t)
}

fn csv_line<T: CsvRecord>(row: &T) -> String {
    let mut v = Vec::new();
    row.write_csv_row(&mut v).unwrap();
    String::from_utf8(v).unwrap()
}

/// The first column where two CSV lines of `T` differ, with both cells.
fn first_difference<T: CsvRecord>(a: &str, b: &str) -> String {
    T::COLUMNS
        .iter()
        .zip(a.trim_end().split(',').zip(b.trim_end().split(',')))
        .find(|(_, (x, y))| x != y)
        .map(|(c, (x, y))| format!("column {c}: {x} vs {y}"))
        .unwrap_or_else(|| "no column differs".into())
}

/// Asserts two runs are bit-identical, sample by sample, in every column of
/// `truth.csv` and `telemetry.csv` except the wall-clock stamps (deadline, wake-up,
/// lateness, publication, arrival, round trip; the servo's receive, send and compute
/// times): positions, runout, commands, estimates, γ, ζ1, the applied inputs, every
/// counter (misses, late commands, skipped samples, seeks applied and rejected), the
/// mode and the clock.
pub fn assert_same_run(
    (ta, ea): &(Vec<PlantTruth>, Vec<ServoTelemetry>),
    (tb, eb): &(Vec<PlantTruth>, Vec<ServoTelemetry>),
) {
    assert_eq!(ta.len(), tb.len(), "trace lengths");
    assert_eq!(ea.len(), eb.len(), "telemetry lengths");
    for (a, b) in ta.iter().zip(tb) {
        let (la, lb) = (truth_line(a), truth_line(b));
        assert!(
            la == lb,
            "truth differs at sample {}: {}",
            a.seq,
            first_difference::<PlantTruth>(&la, &lb)
        );
        assert_eq!(a.miss, 0, "lockstep cannot miss (sample {})", a.seq);
    }
    for (a, b) in ea.iter().zip(eb) {
        let (la, lb) = (telemetry_line(a), telemetry_line(b));
        assert!(
            la == lb,
            "telemetry differs at sample {}: {}",
            a.seq,
            first_difference::<ServoTelemetry>(&la, &lb)
        );
    }
}

/// Whether any service of the instance exists, asked by a fresh look at iceoryx2's
/// resources (no node of ours holds them).
pub fn services_exist(instance: &str) -> bool {
    let inst = Instance::new(instance).unwrap();
    if loop_ipc::services::instance_services_exist(&inst) {
        return true;
    }
    use iceoryx2::prelude::*;
    let cfg = iceoryx2::config::Config::global_config();
    [
        Topic::Sample,
        Topic::Command,
        Topic::Telemetry,
        Topic::Truth,
        Topic::Reference,
    ]
    .into_iter()
    .any(|t| {
        let name: ServiceName = inst.service_name(t).as_str().try_into().unwrap();
        matches!(
            ipc::Service::details(&name, cfg, MessagingPattern::PublishSubscribe),
            Ok(Some(_))
        )
    })
}

/// Waits until `f()` or the timeout; returns whether it happened.
pub fn wait_until(timeout: Duration, mut f: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    f()
}
