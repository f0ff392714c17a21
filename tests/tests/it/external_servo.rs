//! A servo of the user's own as an external program (`[servo] command`): the launcher
//! supervises it as its own nodes (the report, the monitor, the exit codes, SIGINT,
//! nothing left behind), and a servo that misbehaves is the drive's business: each case,
//! with what the drive did (crates/wire/CONTRACT.md, "What the drive does with a bad
//! servo"). The servo is `bad-servo` (tests/src/bin/bad_servo.rs), which answers 0 V on a
//! quiet drive until its fault starts.
//!
//! NaN and out-of-range voltages run in lockstep, so that every figure is the same on any
//! host; a wrong tick and silence run in real time (in lockstep the plant waits for each
//! command: a servo that never sends a valid one stops the run at the plant's peer
//! timeout, which one test shows), where no command of the servo is ever valid, so the
//! verdict is the same on a loaded host too.

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::common::{explain, launch, report, services_exist, unique, Scratch};
use serde_json::Value;
use wire::trace::read_csv;
use wire::{PlantTruth, ServoTelemetry, EVENT_WATCHDOG_TRIPPED};

fn bad_servo() -> &'static str {
    env!("CARGO_BIN_EXE_bad-servo")
}

/// A scenario of `samples` on a quiet drive with `bad-servo ARGS` as the servo.
fn scenario(dir: &Scratch, instance: &str, clock: &str, samples: u64, servo: &[&str]) -> PathBuf {
    let mut command = vec![
        format!("{:?}", bad_servo()),
        "\"--instance\"".into(),
        "\"{instance}\"".into(),
    ];
    command.extend(servo.iter().map(|a| format!("{a:?}")));
    let text = format!(
        "name = \"ext\"\ninstance = \"{instance}\"\nclock = \"{clock}\"\nsamples = {samples}\n\
         disturbances_from_sample = {samples}\noutput_dir = {:?}\n\n[servo]\ncommand = [{}]\n",
        dir.0.join("runs").display().to_string(),
        command.join(", ")
    );
    crate::common::scenario(dir, "ext", &text)
}

/// Runs the scenario into `dir/run`; the output and the run directory.
fn run(dir: &Scratch, path: &Path) -> (std::process::Output, PathBuf) {
    let out = dir.path("run");
    let o = launch(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    (o, out)
}

fn plant_summary(run: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(run.join("plant.json")).unwrap()).unwrap()
}

fn truth(run: &Path) -> Vec<PlantTruth> {
    read_csv(&run.join("truth.csv")).unwrap()
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn an_external_servo_runs_with_the_monitor_and_the_report_unchanged() {
    let _g = crate::common::serial();
    let dir = Scratch::new("ext-ok");
    let inst = unique("ext-ok");
    let p = scenario(&dir, &inst, "lockstep", 4000, &["--fault", "none"]);
    let text = std::fs::read_to_string(&p).unwrap() + "\n[monitor]\nenabled = true\n";
    std::fs::write(&p, text).unwrap();
    let (o, run_dir) = run(&dir, &p);
    assert!(o.status.success(), "{}", explain(&o));
    let r = report(&run_dir);
    assert_eq!(r["mode"], "external");
    assert_eq!(r["samples"], 4000);
    // The launcher recorded the servo's telemetry for the report: every sample.
    let tele: Vec<ServoTelemetry> = read_csv(&run_dir.join("telemetry.csv")).unwrap();
    assert_eq!(tele.len(), 4000);
    assert!(tele.iter().enumerate().all(|(i, t)| t.seq == i as u64));
    assert_eq!(plant_summary(&run_dir)["answered"], 4000);
    // The monitor recorded the run as it records servo-node's.
    let m: Value = serde_json::from_str(
        &std::fs::read_to_string(run_dir.join("monitor/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(m["loop"]["ticks"], 4000, "{}", m["loop"]);
    assert_eq!(
        m["counts"]["telemetry"]["received"], 4000,
        "{}",
        m["counts"]
    );
    assert!(run_dir.join("external-servo.out").exists());
    assert!(!services_exist(&inst), "the instance's services are gone");
}

#[test]
fn an_external_servos_exit_code_is_reported_and_everything_stopped() {
    let _g = crate::common::serial();
    let dir = Scratch::new("ext-exit");
    let inst = unique("ext-exit");
    let p = scenario(&dir, &inst, "lockstep", 2000, &["--exit-code", "7"]);
    let (o, _) = run(&dir, &p);
    assert_eq!(o.status.code(), Some(12), "{}", explain(&o));
    assert!(
        stderr(&o).contains("external-servo failed (exit code 7)"),
        "{}",
        explain(&o)
    );
    assert!(!services_exist(&inst));
}

#[test]
fn a_servo_that_is_never_ready_is_stopped_and_the_launcher_says_why() {
    let _g = crate::common::serial();
    let dir = Scratch::new("ext-late");
    let inst = unique("ext-late");
    let text = format!(
        "name = \"late\"\ninstance = \"{inst}\"\nclock = \"lockstep\"\nsamples = 100\n\
         output_dir = {:?}\n[servo]\ncommand = [\"sleep\", \"30\"]\nready_timeout_s = 1\n",
        dir.0.join("runs").display().to_string()
    );
    let p = crate::common::scenario(&dir, "late", &text);
    let t0 = std::time::Instant::now();
    let (o, _) = run(&dir, &p);
    assert_eq!(o.status.code(), Some(1), "{}", explain(&o));
    let e = stderr(&o);
    assert!(e.contains("was not ready after 1s"), "{e}");
    assert!(
        e.contains(&format!("no service `hdd-servo/{inst}/command` exists")),
        "{e}"
    );
    assert!(
        t0.elapsed() < Duration::from_secs(10),
        "stopped, not waited for"
    );
    assert!(!services_exist(&inst));
}

#[test]
fn a_bad_servo_command_is_refused_at_load_naming_the_key() {
    let dir = Scratch::new("ext-bad");
    for (command, key) in [
        ("[]", "servo.command"),
        ("[\"no-such-servo-program\"]", "servo.command[0]"),
        ("[\"./no/such/servo.py\"]", "servo.command[0]"),
        ("[\"sh\", \"{instanse}\"]", "servo.command[1]"),
    ] {
        let text = format!(
            "name = \"bad\"\nclock = \"lockstep\"\nsamples = 100\n[servo]\ncommand = {command}\n"
        );
        let p = crate::common::scenario(&dir, "bad", &text);
        let o = launch(&["run", p.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{command}: {}", explain(&o));
        assert!(stderr(&o).contains(key), "{command}: {}", explain(&o));
    }
}

#[test]
fn sigint_stops_an_external_servo_run_and_leaves_nothing() {
    let _g = crate::common::serial();
    let dir = Scratch::new("ext-int");
    let inst = unique("ext-int");
    let p = scenario(&dir, &inst, "lockstep", 400_000, &[]);
    let mut l = crate::common::spawn(&dir, "launch", &["run", p.to_str().unwrap()]);
    let servo_running = || {
        launch::procs::scan::processes()
            .iter()
            .any(|q| q.of_instance(&inst) && q.line().contains("bad-servo"))
    };
    assert!(crate::common::wait_until(Duration::from_secs(20), || {
        servo_running() && services_exist(&inst) && dir.0.join("runs").exists()
    }));
    std::thread::sleep(Duration::from_millis(500));
    l.signal(libc::SIGINT);
    let st = l.wait(Duration::from_secs(20)).unwrap();
    assert_eq!(st.code(), Some(130), "{}", l.stderr());
    assert!(!servo_running(), "the servo was stopped");
    assert!(!services_exist(&inst));
}

/// The watchdog's trip in `t`: exactly one, at tick `at`, with the safe state after it.
fn assert_one_trip_at(t: &[PlantTruth], at: u64) {
    let trips: Vec<u64> = t
        .iter()
        .filter(|r| r.events & EVENT_WATCHDOG_TRIPPED != 0)
        .map(|r| r.seq)
        .collect();
    assert_eq!(trips, vec![at], "the watchdog trips once, at the M-th miss");
    let last = t.last().unwrap();
    assert_eq!(last.safe_state, wire::SAFE_COAST, "the drive coasts");
    assert_eq!(last.watchdog_trips_total, 1);
}

#[test]
fn nan_commands_are_refused_and_the_watchdog_takes_the_safe_state() {
    let _g = crate::common::serial();
    let dir = Scratch::new("ext-nan");
    let inst = unique("ext-nan");
    let p = scenario(
        &dir,
        &inst,
        "lockstep",
        3000,
        &["--fault", "nan", "--from-sample", "1000"],
    );
    let (o, run_dir) = run(&dir, &p);
    assert!(
        o.status.success(),
        "reported, not crashed on: {}",
        explain(&o)
    );
    let s = plant_summary(&run_dir);
    assert_eq!(s["rejected_commands"], 2000, "every NaN command refused");
    assert_eq!(
        (s["answered"].as_u64(), s["missed"].as_u64()),
        (Some(1000), Some(2000))
    );
    let t = truth(&run_dir);
    assert!(t[..1000].iter().all(|r| r.miss == 0));
    assert!(t[1000..]
        .iter()
        .all(|r| r.miss == 1 && r.u_vcm_applied_v == 0.0));
    // M = 4: the trip at the 4th refused command in a row.
    assert_one_trip_at(&t, 1003);
    let r = report(&run_dir);
    assert_eq!(r["safety"]["commands"]["rejected"], 2000, "{r}");
    assert_eq!(r["safety"]["watchdog_trips"], 1);
    assert!(
        stdout(&o).contains("the drive refused 2000 non-finite commands"),
        "{}",
        explain(&o)
    );
}

#[test]
fn out_of_range_voltages_are_clipped_at_the_amplifier_rails() {
    let _g = crate::common::serial();
    let dir = Scratch::new("ext-over");
    let inst = unique("ext-over");
    let p = scenario(
        &dir,
        &inst,
        "lockstep",
        3000,
        &[
            "--fault",
            "over-range",
            "--from-sample",
            "1000",
            "--burst",
            "4",
        ],
    );
    let (o, run_dir) = run(&dir, &p);
    assert!(o.status.success(), "{}", explain(&o));
    let d = plant_node::DriveConfig::default();
    let (vcm, pzt) = (d.vcm.amplifier_limit_v, d.pzt.amplifier_limit_v);
    let t = truth(&run_dir);
    // At the rail, within the DAC's step below it (the top code is one step short).
    let at_rail =
        |u: f64, rail: f64| u.abs() <= rail.abs() && (u - rail).abs() <= 1e-3 * rail.abs();
    for r in &t[1000..1004] {
        assert!(
            at_rail(r.u_vcm_applied_v, vcm),
            "tick {}: {}",
            r.seq,
            r.u_vcm_applied_v
        );
        assert!(
            at_rail(r.u_pzt_applied_v, -pzt),
            "tick {}: {}",
            r.seq,
            r.u_pzt_applied_v
        );
    }
    for r in &t[1004..1008] {
        assert!(
            at_rail(r.u_vcm_applied_v, -vcm),
            "tick {}: {}",
            r.seq,
            r.u_vcm_applied_v
        );
        assert!(
            at_rail(r.u_pzt_applied_v, pzt),
            "tick {}: {}",
            r.seq,
            r.u_pzt_applied_v
        );
    }
    assert!(t[1008..].iter().all(|r| r.u_vcm_applied_v == 0.0));
    let s = plant_summary(&run_dir);
    assert_eq!(
        (s["answered"].as_u64(), s["rejected_commands"].as_u64()),
        (Some(3000), Some(0))
    );
    assert_eq!(
        (s["watchdog_trips"].as_u64(), s["crash_stops"].as_u64()),
        (Some(0), Some(0))
    );
}

#[test]
fn commands_for_the_wrong_tick_are_dropped_and_the_watchdog_trips() {
    let _g = crate::common::serial();
    let dir = Scratch::new("ext-tick");
    let inst = unique("ext-tick");
    let p = scenario(&dir, &inst, "realtime", 2000, &["--fault", "wrong-tick"]);
    let (o, run_dir) = run(&dir, &p);
    assert!(o.status.success(), "{}", explain(&o));
    let s = plant_summary(&run_dir);
    assert_eq!(s["answered"], 0, "no command was for its tick: {s}");
    assert_eq!(s["missed"], 2000);
    assert!(s["late_commands"].as_u64().unwrap() > 0, "{s}");
    assert_one_trip_at(&truth(&run_dir), 3);
    assert!(stdout(&o).contains("late"), "{}", explain(&o));
}

#[test]
fn a_silent_servo_meets_the_watchdog_in_real_time() {
    let _g = crate::common::serial();
    let dir = Scratch::new("ext-quiet");
    let inst = unique("ext-quiet");
    let p = scenario(&dir, &inst, "realtime", 2000, &["--fault", "silent"]);
    let (o, run_dir) = run(&dir, &p);
    assert!(o.status.success(), "{}", explain(&o));
    let s = plant_summary(&run_dir);
    assert_eq!(
        (s["answered"].as_u64(), s["missed"].as_u64()),
        (Some(0), Some(2000))
    );
    assert_eq!(
        (
            s["late_commands"].as_u64(),
            s["unexpected_commands"].as_u64()
        ),
        (Some(0), Some(0))
    );
    assert_one_trip_at(&truth(&run_dir), 3);
    assert_eq!(report(&run_dir)["safety"]["final_safe_state"], "coast");
}

#[test]
fn a_silent_servo_in_lockstep_ends_the_run_at_the_plants_peer_timeout() {
    let _g = crate::common::serial();
    let dir = Scratch::new("ext-stall");
    let inst = unique("ext-stall");
    let p = scenario(
        &dir,
        &inst,
        "lockstep",
        2000,
        &["--fault", "silent", "--from-sample", "100"],
    );
    let (o, run_dir) = run(&dir, &p);
    assert_eq!(
        o.status.code(),
        Some(11),
        "the plant reports it: {}",
        explain(&o)
    );
    assert!(
        stderr(&o).contains("plant-node failed (exit code 3)"),
        "{}",
        explain(&o)
    );
    // The ticks that ran are in the plant's trace: 100 answered, none missed.
    let t = truth(&run_dir);
    assert_eq!(t.len(), 100);
    assert!(t.iter().all(|r| r.miss == 0));
    assert!(!services_exist(&inst));
}

#[test]
fn a_servo_of_another_contract_version_is_refused_naming_both() {
    let _g = crate::common::serial();
    let dir = Scratch::new("ext-v4");
    let inst = unique("ext-v4");
    let p = scenario(&dir, &inst, "lockstep", 1000, &["--fault", "next-version"]);
    let (o, run_dir) = run(&dir, &p);
    assert_eq!(o.status.code(), Some(4), "{}", explain(&o));
    let e = stderr(&o);
    let next = test_support::next::NEXT_VERSION;
    assert!(
        e.contains(&format!("hdd-dual-stage/wire/v{next}/Command"))
            && e.contains(&format!("contract v{}", wire::CONTRACT_VERSION))
            && e.contains(<wire::Command as wire::Message>::TYPE_NAME),
        "{e}"
    );
    assert!(
        !run_dir.join("truth.csv").exists(),
        "the plant never started"
    );
    assert!(!services_exist(&inst));
}
