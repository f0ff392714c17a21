//! The drive's protections in the real `plant-node` process, against a fake servo (a
//! thread of the test): the amplifier watchdog takes the safe output at the M-th missed
//! command in a row and gives the drive back when commands return, and a plant told to
//! keep running hands the drive to the next servo when its servo goes.
//!
//! Realtime runs on a shared 2-core machine miss commands now and then on their own; the
//! checks hold for every run of misses in the trace, the forced ones and any others.

use std::process::{Command as Proc, Stdio};
use std::time::{Duration, Instant};

use loop_ipc::services::instance_services_exist;
use node_runtime::safety::SafeOutput;
use plant_node::node::RECONNECT_EVERY_TICKS;
use plant_node::protection::{verify_trace, Protection};
use wire::trace::read_csv;
use wire::{PlantTruth, EVENT_RECOVERED, SAFE_COAST, SAFE_NONE};

use crate::common::{serial, unique, Answer, FakeServo, TempDir};

const BIN: &str = env!("CARGO_BIN_EXE_plant-node");

fn run_plant(args: &[&str]) -> std::process::Output {
    let mut child = Proc::new(BIN)
        .arg("run")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if t.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("plant-node did not exit within 60 s");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The protections' promises on `trace` (`plant_node::protection::verify_trace`), and
/// what each tick applied: a miss before the trip holds the last command, a coasting
/// tick applies 0 V, a holding one the last command; the first answered tick after a
/// trip recovers. Returns the trips.
fn check_trace(trace: &[PlantTruth], m: u32, output: SafeOutput) -> u64 {
    let cfg = plant_node::ProtectionConfig {
        trip_after_misses: m,
        safe_output: output,
        ..Default::default()
    };
    let p = Protection::from_config(&cfg, 3.5).unwrap();
    let found = verify_trace(trace, &p).unwrap_or_else(|e| panic!("{e}"));
    for (k, t) in trace.iter().enumerate().skip(1) {
        let prev = &trace[k - 1];
        let held = (prev.u_vcm_applied_v, prev.u_pzt_applied_v);
        let u = (t.u_vcm_applied_v, t.u_pzt_applied_v);
        match (t.miss, t.safe_state) {
            (1, SAFE_COAST) => assert_eq!(u, (0.0, 0.0), "tick {k} coasts"),
            (1, _) => assert_eq!(u, held, "tick {k} holds"),
            (_, state) => {
                assert_eq!(state, SAFE_NONE, "tick {k}: answered, no safe state");
                let back = prev.safe_state != SAFE_NONE;
                assert_eq!(t.events & EVENT_RECOVERED != 0, back, "tick {k}");
            }
        }
    }
    found.trips
}

#[test]
fn the_watchdog_takes_the_safe_output_at_the_mth_miss_and_gives_the_drive_back() {
    let _serial = serial();
    for (output, m, safe) in [
        ("coast", 4u32, SafeOutput::Coast),
        ("hold", 6, SafeOutput::Hold),
    ] {
        let inst = unique("wd");
        let dir = TempDir::new("wd");
        // Silent over 1000..1100 (2.5 ms), otherwise a small command.
        let servo = FakeServo::start(&inst, |s| {
            if (1000..1100).contains(&s.seq) {
                Answer::Skip
            } else {
                Answer::Send(0.01, 0.001)
            }
        });
        let m_arg = m.to_string();
        let out = run_plant(&[
            "--instance",
            inst.as_str(),
            "--samples",
            "4000",
            "--safe-output",
            output,
            "--trip-after-misses",
            &m_arg,
            "--trace",
            &dir.arg("truth.csv"),
            "--summary",
            &dir.arg("plant.json"),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{stderr}");
        servo.join();
        let trace: Vec<PlantTruth> = read_csv(&dir.path("truth.csv")).unwrap();
        assert_eq!(trace.len(), 4000);
        let trips = check_trace(&trace, m, safe);
        assert!(trips >= 1, "the forced 100-tick gap must trip");
        // The forced gap: its M-th tick is the trip.
        let first_missed = (1000..1100).find(|&k| trace[k].miss == 1).unwrap();
        assert!(first_missed < 1100 - m as usize);
        assert_eq!(
            trace[first_missed + m as usize - 1].safe_state,
            safe.state_code()
        );
        let s = json(&dir.path("plant.json"));
        assert_eq!(s["watchdog_trips"].as_u64(), Some(trips));
        assert_eq!(s["safe_output"], output);
        assert_eq!(s["trip_after_misses"].as_u64(), Some(m as u64));
        let events = s["events"].as_array().unwrap();
        let tripped: Vec<_> = events
            .iter()
            .filter(|e| e["event"] == "watchdog-tripped")
            .collect();
        assert_eq!(tripped.len() as u64, trips);
        assert!(
            tripped.iter().all(|e| e["safe_state"] == output),
            "{events:?}"
        );
        let last = trace.last().unwrap().safe_state;
        assert_eq!(s["final_safe_state"], wire::safe_state_name(last).unwrap());
        assert!(String::from_utf8_lossy(&out.stdout).contains("watchdog trips"));
        assert!(!instance_services_exist(&inst));
    }
}

#[test]
fn keep_running_hands_the_drive_to_the_next_servo() {
    let _serial = serial();
    let inst = unique("keep");
    let dir = TempDir::new("keep");
    // The first servo answers until sample 4000, then goes (its ports and node dropped).
    let first = FakeServo::start(&inst, |s| {
        if s.seq >= 4000 {
            Answer::Vanish
        } else {
            Answer::Send(0.01, 0.0)
        }
    });
    let args = [
        "--instance".to_string(),
        inst.as_str().to_string(),
        "--duration-s".into(),
        "1.0".into(),
        "--servo-loss".into(),
        "keep-running".into(),
        "--trace".into(),
        dir.arg("truth.csv"),
        "--summary".into(),
        dir.arg("plant.json"),
    ];
    let plant =
        std::thread::spawn(move || run_plant(&args.iter().map(String::as_str).collect::<Vec<_>>()));
    let log = first.join();
    assert!(
        log.samples.iter().any(|s| s.seq >= 4000),
        "the first servo left at 4000"
    );
    // A second servo, 20 ms later: the plant is in its safe state and must hear it.
    std::thread::sleep(Duration::from_millis(20));
    let second = FakeServo::start(&inst, |_| Answer::Send(-0.01, 0.0));
    let out = plant.join().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(0),
        "keep-running ends normally: {stderr}"
    );
    let log2 = second.join();
    let trace: Vec<PlantTruth> = read_csv(&dir.path("truth.csv")).unwrap();
    assert_eq!(trace.len(), 40_000);
    check_trace(&trace, 4, SafeOutput::Coast);
    // The outage between the two servos coasts, and the second servo's commands are
    // applied within a reconnect interval (plus scheduling slack) of its first sample.
    let seen = log2
        .samples
        .first()
        .expect("the second servo saw samples")
        .seq as usize;
    assert!(
        seen > 4000 + 40,
        "the second servo came after the outage: {seen}"
    );
    assert_eq!(
        trace[seen - 1].safe_state,
        SAFE_COAST,
        "in the safe state when it came"
    );
    let applied = (seen..trace.len())
        .find(|&k| trace[k].miss == 0 && trace[k].u_vcm_applied_v == -0.01)
        .expect("the second servo's commands were applied");
    let slack = 10 * RECONNECT_EVERY_TICKS as usize;
    assert!(
        applied - seen <= slack,
        "took over {} ticks after its first sample",
        applied - seen
    );
    let s = json(&dir.path("plant.json"));
    assert_eq!(s["servo_loss"], "keep-running");
    assert!(s["servo_losses"].as_u64().unwrap() >= 1, "{s}");
    assert!(s["servo_takeovers"].as_u64().unwrap() >= 1, "{s}");
    assert_eq!(s["outcome"], "completed");
    assert!(!instance_services_exist(&inst));
}
