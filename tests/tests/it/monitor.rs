//! The monitor process beside real nodes: it records a lockstep run whole, its figures
//! are the in-process runner's, and whatever happens to it (started late, stopped
//! early, killed) the loop's trace does not change.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use crate::common::*;
use iceoryx2::prelude::*;
use launch::procs::scan::of_instance;
use launch::run::run_inproc;
use launch::scenario::Scenario;
use loop_ipc::services::{create_node, open_pubsub};
use wire::{Instance, PositionSample};

/// A lockstep scenario: two seeks on the quiet drive, then runout and track following.
fn lockstep_text(instance: &str, samples: u64, monitor: bool) -> String {
    format!(
        r#"
name = "monitor-test"
instance = "{instance}"
clock = "lockstep"
transport = "ipc"
seed = 7
samples = {samples}
disturbances_from_sample = 4000

[[seek]]
at_sample = 400
yr_um = 2.0

[[seek]]
at_sample = 2000
yr_um = 7.0

[[track_following]]
from_sample = 6000
to_sample = {samples}

[monitor]
enabled = {monitor}
"#
    )
}

fn inproc(path: &Path) -> (Vec<wire::PlantTruth>, Vec<wire::ServoTelemetry>) {
    run_inproc(&Scenario::load(path).unwrap()).unwrap()
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// `hil monitor record` of `inst` into `out`, started by the test itself.
fn spawn_monitor(inst: &str, out: &Path) -> Child {
    Command::new(exe())
        .args([
            "monitor",
            "record",
            "--instance",
            inst,
            "--out",
            out.to_str().unwrap(),
            "--peer-timeout-s",
            "20",
            "--quiet",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Whether the plant of `inst` publishes samples (asked through a node of our own).
fn plant_publishing(inst: &str) -> bool {
    let i = Instance::new(inst).unwrap();
    let Ok(node) = create_node("test-probe", &i) else {
        return false;
    };
    open_pubsub::<PositionSample>(&node, &i)
        .map(|s| s.dynamic_config().number_of_publishers() > 0)
        .unwrap_or(false)
}

/// Subscribers of the sample service of `inst` (the servo and each monitor).
fn sample_subscribers(inst: &str) -> usize {
    let i = Instance::new(inst).unwrap();
    let Ok(node) = create_node("test-probe", &i) else {
        return 0;
    };
    open_pubsub::<PositionSample>(&node, &i)
        .map(|s| s.dynamic_config().number_of_subscribers())
        .unwrap_or(0)
}

/// `hil run FILE --out OUT`, returned once the plant of `inst` publishes.
fn start_run(file: &Path, out: &Path, inst: &str) -> Child {
    let run = Command::new(exe())
        .args([
            "run",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(
        wait_until(Duration::from_secs(20), || plant_publishing(inst)),
        "the plant did not start"
    );
    run
}

#[test]
fn the_monitor_records_a_lockstep_run_whole_and_its_figures_are_the_in_process_runners() {
    let _serial = serial();
    let dir = Scratch::new("mon-whole");
    let inst = unique("mw");
    let file = scenario(&dir, "s", &lockstep_text(&inst, 20_000, true));
    let out = dir.path("run");
    let o = launch(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", explain(&o));

    // With a monitor beside it the loop is still exactly the in-process one.
    assert_same_run(&traces(&out), &inproc(&file));

    let summary = json(&out.join("monitor/summary.json"));
    let counts = &summary["counts"];
    assert_eq!(counts["ticks"], 20_000);
    for topic in ["sample", "command", "telemetry", "truth"] {
        assert_eq!(
            counts[topic]["received"], 20_000,
            "{topic}: {}",
            counts[topic]
        );
        assert_eq!(counts[topic]["lost"], 0, "{topic}: {}", counts[topic]);
    }
    assert_eq!(summary["monitor_lost_total"], 0);

    // Its seek and track-following figures are the in-process runner's, from the same
    // metrics code: settling to the ns, the rest to the last bit.
    let inp = dir.path("inproc");
    let plain = scenario(&dir, "plain", &lockstep_text(&inst, 20_000, false));
    let o = launch(&[
        "run",
        plain.to_str().unwrap(),
        "--transport",
        "inproc",
        "--out",
        inp.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", explain(&o));
    let reference = report(&inp);
    let seeks = summary["tracking"]["seeks"].as_array().unwrap();
    let expected = reference["seeks"].as_array().unwrap();
    assert_eq!(seeks.len(), expected.len(), "{seeks:?}");
    for (i, (m, r)) in seeks.iter().zip(expected).enumerate() {
        let band = &m["paper_band"];
        let m_ms = band["settling_time_s"]
            .as_f64()
            .expect("the monitor's seek settles")
            * 1e3;
        let r_ms = r["settling_time_ms"].as_f64().expect("the seek settles");
        assert!(
            (m_ms - r_ms).abs() < 1e-6,
            "seek {i}: monitor {m_ms} ms, in process {r_ms} ms"
        );
        for (mk, rk) in [
            ("overshoot_pct", "overshoot_pct"),
            ("pzt_stroke_um", "pzt_stroke_um"),
        ] {
            assert_eq!(band[mk], r[rk], "seek {i}: {mk}");
        }
    }
    let m_tf = &summary["tracking"]["track_following"][0]["pes"];
    let r_tf = &reference["track_following"][0];
    assert_eq!(m_tf["three_sigma_nm"], r_tf["three_sigma_nm"]);
    assert_eq!(m_tf["mean_nm"], r_tf["mean_nm"]);
    assert!(!services_exist(&inst));
}

#[test]
fn a_lockstep_runs_mcap_file_holds_every_tick_for_pythons_reader() {
    let Some(python) = test_support::python::python_with("mcap.reader") else {
        test_support::python::tool_missing(
            "Python's mcap (set MONITOR_TEST_PYTHON to a python that has it)",
            "pip install mcap",
        );
        return;
    };
    let _serial = serial();
    let dir = Scratch::new("mon-mcap");
    let inst = unique("mm");
    const SAMPLES: u64 = 8_000;
    // No monitor in the file: `--mcap` starts one.
    let file = scenario(&dir, "s", &lockstep_text(&inst, SAMPLES, false));
    let out = dir.path("run");
    let o = launch(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--mcap",
    ]);
    assert!(o.status.success(), "{}", explain(&o));
    let summary = json(&out.join("monitor/summary.json"));
    assert_eq!(summary["monitor_lost_total"], 0);

    let mcap = out.join("monitor/run.mcap");
    const PROBE: u64 = 4321;
    let j = test_support::python::read_mcap(&python, &mcap, PROBE);
    let ch = &j["channels"];
    let every_tick: Vec<u64> = (0..SAMPLES).collect();
    for topic in [
        "/loop/sample",
        "/loop/command",
        "/loop/telemetry",
        "/loop/truth",
    ] {
        let seqs: Vec<u64> = ch[topic]["seqs"]
            .as_array()
            .unwrap_or_else(|| panic!("no {topic} in {ch}"))
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        assert_eq!(seqs, every_tick, "{topic}: every tick, in order");
    }
    // What Python decodes through the schema's layout is the nodes' own trace, to the
    // bit: tick PROBE of truth.csv and telemetry.csv.
    let (truth, telemetry) = traces(&out);
    for (topic, row) in [
        (
            "/loop/truth",
            serde_json::to_value(truth[PROBE as usize]).unwrap(),
        ),
        (
            "/loop/telemetry",
            serde_json::to_value(telemetry[PROBE as usize]).unwrap(),
        ),
    ] {
        assert_eq!(ch[topic]["probe"], row, "{topic} at tick {PROBE}");
    }
    let view: Vec<u64> = ch["/view"]["seqs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(view, (0..SAMPLES).step_by(10).collect::<Vec<_>>());
    assert_eq!(
        ch["/view"]["probe"],
        serde_json::Value::Null,
        "4321 is not a 10th tick"
    );
    assert_eq!(j["log_time_is_tick_time"], true);
    let m = &summary["run"]["outputs"]["mcap"];
    assert_eq!(m["bytes"], std::fs::metadata(&mcap).unwrap().len());
    eprintln!(
        "run.mcap: {} bytes, {:.0} bytes per second of loop",
        m["bytes"],
        m["bytes_per_loop_s"].as_f64().unwrap()
    );
    assert!(!services_exist(&inst));
}

#[test]
fn a_monitor_started_late_or_stopped_early_changes_nothing_in_the_loop() {
    let _serial = serial();
    let dir = Scratch::new("mon-late");
    let inst = unique("ml");
    // Long enough (about a second of lockstep) for monitors to join and leave mid-run.
    let samples = 250_000;
    let file = scenario(&dir, "s", &lockstep_text(&inst, samples, false));
    let out = dir.path("run");
    let run = start_run(&file, &out, &inst);
    // Two monitors join the running loop: one is stopped (SIGINT) early, the other
    // stays to the end.
    let (early, late) = (dir.path("early"), dir.path("late"));
    let stopped = spawn_monitor(&inst, &early);
    let stays = spawn_monitor(&inst, &late);
    // Both monitors subscribed (beside the servo), then some samples in their buffers:
    // a monitor stopped before it subscribed would have seen nothing (under load that
    // once took longer than a fixed 150 ms).
    assert!(
        wait_until(Duration::from_secs(20), || sample_subscribers(&inst) >= 3),
        "the monitors did not subscribe"
    );
    std::thread::sleep(Duration::from_millis(50));
    // SAFETY: signalling our own child.
    unsafe { libc::kill(stopped.id() as i32, libc::SIGINT) };
    let (o_run, o_stopped, o_stays) = (
        run.wait_with_output().unwrap(),
        stopped.wait_with_output().unwrap(),
        stays.wait_with_output().unwrap(),
    );
    assert!(o_run.status.success(), "{}", explain(&o_run));
    assert!(o_stopped.status.success(), "{}", explain(&o_stopped));
    assert!(o_stays.status.success(), "{}", explain(&o_stays));

    assert_same_run(&traces(&out), &inproc(&file));

    let s = json(&early.join("summary.json"));
    assert_eq!(s["run"]["end_reason"], "SIGINT/SIGTERM");
    let last = s["counts"]["sample"]["last_seq"].as_u64().unwrap();
    assert!(last < samples - 1, "stopped early, yet saw sample {last}");
    let s = json(&late.join("summary.json"));
    assert_eq!(s["run"]["end_reason"], "the plant sent its last sample");
    assert_eq!(s["counts"]["sample"]["last_seq"], samples - 1);
    // A monitor that joined late did not listen from tick 0: the ticks before its first
    // are not its loss. Every tick from its first on is accounted for: received, lost
    // (its own loss, counted: with two monitors and two spinning nodes on two cores a
    // monitor can fall behind a lockstep loop), or never sent by the servo.
    let c = &s["counts"];
    for topic in ["sample", "command", "telemetry", "truth"] {
        let t = &c[topic];
        let n = |k: &str| t[k].as_u64().unwrap();
        assert_eq!(
            n("received") + n("lost") + n("not_sent"),
            n("last_seq") - n("first_seq") + 1,
            "{topic}: {t}"
        );
    }
    assert!(!services_exist(&inst));
}

#[test]
fn a_monitor_killed_mid_run_stops_nothing_and_the_launcher_says_so() {
    let _serial = serial();
    let dir = Scratch::new("mon-kill");
    let inst = unique("mk");
    let samples = 250_000;
    let file = scenario(&dir, "s", &lockstep_text(&inst, samples, true));
    let out = dir.path("run");
    let run = start_run(&file, &out, &inst);
    let monitor = of_instance(&inst)
        .into_iter()
        .find(|p| p.has_arg("record"))
        .expect("the launcher's monitor process");
    std::thread::sleep(Duration::from_millis(50));
    launch::procs::signal_pid(monitor.pid, libc::SIGKILL);
    let o = run.wait_with_output().unwrap();
    // The loop ran to its end and its report is complete; the exit code says that the
    // monitor's record is not.
    assert_eq!(o.status.code(), Some(13), "{}", explain(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("monitor failed"), "{}", explain(&o));
    let rep = report(&out);
    assert!(rep["monitor_failed"].is_string(), "{rep}");
    assert_eq!(rep["samples"], samples);
    assert_same_run(&traces(&out), &inproc(&file));
    assert!(
        !services_exist(&inst),
        "the killed monitor's resources were left behind"
    );
}
