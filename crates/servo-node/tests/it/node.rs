//! `servo-node` as a process: the real binary against loop-ipc's fake plant (its
//! own iceoryx2 node through `loop_ipc::services`, no plant model: servo-node never sees one).
//!
//! The fake plant waits for the servo's `Command` publisher (readiness), publishes
//! samples of a synthetic measured position and reads the commands; in the lockstep tests
//! it waits for each command before the next sample. The tests run one at a time (a
//! busy-polling servo and a fake plant already take both cores of the CI machine), each
//! on its own instance, and each checks that the instance left no iceoryx2 service
//! behind.
//!
//! The process harness (`harness.rs`) is shared with `faults.rs`, the tests of what
//! the servo does when the plant or its samples go wrong.

use std::process::Command as Process;
use std::time::Duration;

use crate::harness::*;
use loop_ipc::fakes::FakePlant;
use loop_ipc::services::{create_node, open_pubsub};
use servo_node::{Controller, ControllerConfig};
use test_support::next::PositionSampleNext;
use test_support::serial;
use wire::{
    Command, PositionSample, Topic, FLAG_LAST, FLAG_LOCKSTEP, MODE_CONVENTIONAL, MODE_PROPOSED,
};

/// A measured position with some of everything: a slow wave, a little quantization-like
/// jitter, and from sample 100 on the head moving towards 2 µm.
fn synthetic_y(n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| {
            let kf = k as f64;
            let wave = 0.03 * (0.021 * kf).sin();
            let jitter = 1e-3 * ((k * 7919) % 13) as f64;
            let seek = if k >= 100 {
                2.0 * (1.0 - (-(kf - 100.0) / 150.0).exp())
            } else {
                0.0
            };
            wave + jitter + seek
        })
        .collect()
}

/// Lockstep: sample k, then wait for command k; a seek of 2 µm at seq 100 sent before the
/// first sample. Commands and telemetry must be bit-identical to the library controller
/// fed the same positions with `seek(2.0)` just before step 100.
fn lockstep_is_bit_identical_to_the_library(wait: &str, n: usize) {
    let _g = serial();
    let inst = unique(&format!("lock-{wait}"));
    let mut plant = FakePlant::new(&inst);
    let mut servo = Servo::spawn(&inst, &["--wait", wait]);
    plant.wait_ready(Duration::from_secs(10));
    plant.seek(2.0, 100);

    let ys = synthetic_y(n);
    let mut commands = Vec::with_capacity(n);
    for (k, &y) in ys.iter().enumerate() {
        let last = if k == n - 1 { FLAG_LAST } else { 0 };
        plant.publish(sample(k as u64, y, FLAG_LOCKSTEP | last));
        commands.push(plant.command_for(k as u64));
    }
    let exit = servo.wait_exit(Duration::from_secs(10));
    assert_exit(&exit, 0);
    println!("{}", exit.stdout.trim_end()); // the servo's line, for `--nocapture`
    assert!(
        exit.stdout.starts_with(&format!(
            "servo-node[{inst}] proposed: {n} answered, 0 skipped, 1 seeks applied, 0 rejected; wake-up p50 "
        )),
        "{}",
        exit.stdout
    );

    let trace = servo.trace();
    assert_eq!(trace.len(), n);
    let mut ctl = Controller::new(&ControllerConfig::default()).unwrap();
    for (k, &y) in ys.iter().enumerate() {
        if k == 100 {
            ctl.seek(2.0).unwrap();
        }
        let o = ctl.step(y);
        let (c, t) = (&commands[k], &trace[k]);
        let tel = &o.telemetry;
        let pairs = [
            ("command u_vcm_v", c.u_vcm_v, o.u_vcm_v),
            ("command u_pzt_v", c.u_pzt_v, o.u_pzt_v),
            ("u_vcm_v", t.u_vcm_v, o.u_vcm_v),
            ("u_pzt_v", t.u_pzt_v, o.u_pzt_v),
            ("y_meas_um", t.y_meas_um, y),
            ("yr_um", t.yr_um, tel.yr_um),
            ("yv_hat_um", t.yv_hat_um, tel.yv_hat_um),
            ("vv_hat_um_per_s", t.vv_hat_um_per_s, tel.vv_hat_um_per_s),
            ("yp_hat_um", t.yp_hat_um, tel.yp_hat_um),
            ("vp_hat_um_per_s", t.vp_hat_um_per_s, tel.vp_hat_um_per_s),
            ("gamma", t.gamma, tel.gamma),
            ("zeta1", t.zeta1, tel.zeta1),
            ("u1_law_v", t.u1_law_v, tel.u1_law_v),
            ("u2_law_v", t.u2_law_v, tel.u2_law_v),
        ];
        for (name, got, want) in pairs {
            assert_eq!(
                got.to_bits(),
                want.to_bits(),
                "{name} at sample {k}: {got} != {want}"
            );
        }
        assert_eq!(t.seq, k as u64);
        assert_eq!(t.mode, MODE_PROPOSED);
        assert_eq!(t.seeks_applied, u64::from(k >= 100), "at sample {k}");
        assert_eq!((t.seeks_rejected, t.skipped_total), (0, 0));
        assert_eq!((c.received_ns, c.sent_ns), (t.received_ns, t.sent_ns));
        assert_eq!(c.skipped_total, 0);
        assert!(t.received_ns >= t.sample_published_ns, "at sample {k}");
        assert!(t.sent_ns >= t.received_ns + t.compute_ns, "at sample {k}");
    }
    assert_eq!(trace[100].yr_um, 2.0);
    assert_eq!(trace[99].yr_um, 0.0);

    let s = servo.summary();
    assert_eq!(s["instance"], inst.as_str());
    assert_eq!(s["mode"], "proposed");
    assert_eq!(s["wait"], wait);
    assert_eq!(s["answered"], n as u64);
    assert_eq!(s["skipped"], 0);
    assert_eq!(s["seeks_applied"], 1);
    assert_eq!(s["seeks_rejected"], 0);
    assert_eq!(s["first_seq"], 0);
    assert_eq!(s["last_seq"], n as u64 - 1);
    assert_eq!(s["ended_by"], "last_sample");
    assert_eq!(s["trace_dropped"], 0);
    assert_eq!(s["wake_latency_ns"]["count"], n as u64);
    assert_eq!(s["compute_ns"]["count"], n as u64);
    assert!(s["rt"]["timer_slack"].is_object(), "{s}");

    drop(plant);
    assert_nothing_left(&inst);
}

#[test]
fn spinning_lockstep_is_bit_identical_to_the_in_process_controller() {
    lockstep_is_bit_identical_to_the_library("spin", 4000);
}

#[test]
fn event_waiting_lockstep_is_bit_identical_to_the_in_process_controller() {
    lockstep_is_bit_identical_to_the_library("event", 1000);
}

#[test]
fn the_servo_answers_only_the_newest_of_waiting_samples_and_counts_the_skipped() {
    let _g = serial();
    let inst = unique("skip");
    let mut plant = FakePlant::new(&inst);
    // Blocking on the sample event: three samples published, one notification, so the
    // servo finds all three waiting when it wakes.
    let mut servo = Servo::spawn(&inst, &["--wait", "event"]);
    plant.wait_ready(Duration::from_secs(10));

    let bursts = 20u64;
    let mut seq = 0u64;
    let mut answered: Vec<Command> = Vec::new();
    for _ in 0..bursts {
        for _ in 0..3 {
            plant.publish_silent(sample(seq, 0.01 * seq as f64, 0));
            seq += 1;
        }
        plant.notify();
        let newest = seq - 1;
        loop {
            let c = plant
                .next_command(Duration::from_secs(5))
                .expect("no command for a burst");
            if let Some(prev) = answered.last() {
                assert!(
                    c.seq > prev.seq,
                    "seq {} answered after {}",
                    c.seq,
                    prev.seq
                );
            }
            answered.push(c);
            // Everything older than the answered sample was answered or skipped.
            assert_eq!(c.skipped_total, c.seq + 1 - answered.len() as u64);
            if c.seq == newest {
                break;
            }
        }
    }
    plant.publish(sample(seq, 0.0, FLAG_LAST));
    let last = plant.command_for(seq);
    answered.push(last);
    let exit = servo.wait_exit(Duration::from_secs(10));
    assert_exit(&exit, 0);

    let published = seq + 1;
    let s = servo.summary();
    let (n_answered, n_skipped) = (
        s["answered"].as_u64().unwrap(),
        s["skipped"].as_u64().unwrap(),
    );
    assert_eq!(n_answered, answered.len() as u64);
    assert_eq!(n_answered + n_skipped, published);
    assert_eq!(last.skipped_total, n_skipped);
    // One wake-up per burst finds all three: two skipped each time (a wake-up on the
    // 50 ms timeout in the middle of a burst would make it fewer).
    assert!(
        n_skipped >= bursts,
        "only {n_skipped} skipped in {bursts} bursts"
    );
    let trace = servo.trace();
    assert_eq!(trace.len() as u64, n_answered);
    for (t, c) in trace.iter().zip(&answered) {
        assert_eq!((t.seq, t.skipped_total), (c.seq, c.skipped_total));
    }

    drop(plant);
    assert_nothing_left(&inst);
}

#[test]
fn non_finite_and_flooding_seeks_are_refused_and_counted_and_the_loop_goes_on() {
    let _g = serial();
    let inst = unique("flood");
    let mut plant = FakePlant::new(&inst);
    let mut servo = Servo::spawn(&inst, &[]);
    plant.wait_ready(Duration::from_secs(10));

    let n = 400u64;
    for k in 0..n {
        match k {
            10 => {
                plant.seek(f64::NAN, 0);
                plant.seek(f64::INFINITY, 0);
            }
            // 300 seeks due at sample 300, in two floods: the queue (256) takes the first
            // 256 and refuses the last 44.
            20 => (0..200).for_each(|i| plant.seek(1.0 + i as f64 * 1e-3, 300)),
            21 => (0..100).for_each(|i| plant.seek(1.2 + i as f64 * 1e-3, 300)),
            350 => plant.seek(-3.0, 0),
            _ => {}
        }
        let last = if k == n - 1 { FLAG_LAST } else { 0 };
        plant.publish(sample(k, 0.0, FLAG_LOCKSTEP | last));
        plant.command_for(k);
    }
    let exit = servo.wait_exit(Duration::from_secs(10));
    assert_exit(&exit, 0);

    let t = servo.trace();
    assert_eq!(t.len() as u64, n);
    let at = |k: usize| (t[k].yr_um, t[k].seeks_applied, t[k].seeks_rejected);
    assert_eq!(at(9), (0.0, 0, 0));
    assert_eq!(
        at(10),
        (0.0, 0, 2),
        "non-finite seeks refused, reference kept"
    );
    assert_eq!(at(20), (0.0, 0, 2));
    assert_eq!(at(21), (0.0, 0, 46), "a full queue refuses");
    assert_eq!(at(299), (0.0, 0, 46));
    // All 256 queued seeks apply at sample 300, in arrival order: the last one wins.
    assert_eq!(at(300), (1.2 + 55.0 * 1e-3, 256, 46));
    assert_eq!(at(349), (1.2 + 55.0 * 1e-3, 256, 46));
    assert_eq!(
        at(350),
        (-3.0, 257, 46),
        "a valid seek after the flood works"
    );
    assert!(t
        .iter()
        .all(|r| r.u_vcm_v.is_finite() && r.u_pzt_v.is_finite()));

    let s = servo.summary();
    assert_eq!(s["answered"], n);
    assert_eq!(s["seeks_applied"], 257);
    assert_eq!(s["seeks_rejected"], 46);
    assert_eq!(s["seeks_pending"], 0);
    assert!(
        exit.stdout.contains("257 seeks applied, 46 rejected"),
        "{}",
        exit.stdout
    );

    drop(plant);
    assert_nothing_left(&inst);
}

#[test]
fn a_plant_with_another_timing_is_refused_naming_both() {
    let _g = serial();
    let inst = unique("timing");
    let mut plant = FakePlant::new(&inst);
    let mut servo = Servo::spawn(&inst, &[]);
    plant.wait_ready(Duration::from_secs(10));
    plant.publish(PositionSample {
        ts_ns: 20_000,
        ..sample(0, 0.0, 0)
    });
    let exit = servo.wait_exit(Duration::from_secs(10));
    assert_exit(&exit, 2);
    assert!(
        exit.stderr.contains(
            "plant runs Ts = 20 µs, Td = 10 µs, D = 0 periods; the controller is configured for Ts = 25 µs, Td = 10 µs, D = 0 periods"
        ),
        "{}",
        exit.stderr
    );
    assert!(plant.no_command_waiting(), "a command was sent");
    drop(plant);
    assert_nothing_left(&inst);
}

#[test]
fn no_plant_within_the_peer_timeout_exits_3_naming_the_instance() {
    let _g = serial();
    let inst = unique("noplant");
    let mut servo = Servo::spawn(&inst, &["--peer-timeout-s", "0.5"]);
    let exit = servo.wait_exit(Duration::from_secs(10));
    assert_exit(&exit, 3);
    assert!(
        exit.stderr.contains(&format!(
            "no plant-node published on instance `{inst}` in 0.5 s"
        )),
        "{}",
        exit.stderr
    );
    assert!(exit.elapsed >= Duration::from_millis(500));
    assert_nothing_left(&inst);
}

#[test]
fn the_servo_ends_when_the_plant_disappears_mid_run() {
    let _g = serial();
    let inst = unique("gone");
    let mut plant = FakePlant::new(&inst);
    let mut servo = Servo::spawn(&inst, &[]);
    plant.wait_ready(Duration::from_secs(10));
    for k in 0..50 {
        plant.publish(sample(k, 0.0, FLAG_LOCKSTEP));
        plant.command_for(k);
    }
    drop(plant);
    let exit = servo.wait_exit(Duration::from_secs(10));
    assert_exit(&exit, 0);
    assert!(
        exit.elapsed < Duration::from_secs(3),
        "took {:?} to notice",
        exit.elapsed
    );
    assert!(
        exit.stderr.contains(&format!(
            "plant-node on instance `{inst}` is gone; stopping"
        )),
        "{}",
        exit.stderr
    );
    let s = servo.summary();
    assert_eq!(s["ended_by"], "plant_gone");
    assert_eq!(s["answered"], 50);
    assert_eq!(s["last_seq"], 49);
    assert_nothing_left(&inst);
}

#[test]
fn sigint_mid_run_ends_the_servo_cleanly() {
    let _g = serial();
    let inst = unique("sigint");
    let mut plant = FakePlant::new(&inst);
    let mut servo = Servo::spawn(&inst, &[]);
    plant.wait_ready(Duration::from_secs(10));
    for k in 0..100 {
        plant.publish(sample(k, 0.0, FLAG_LOCKSTEP));
        plant.command_for(k);
    }
    let kill = Process::new("kill")
        .args(["-INT", &servo.pid().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let exit = servo.wait_exit(Duration::from_secs(10));
    assert_exit(&exit, 0);
    // The contract says within 1 s; the bound leaves room for a loaded machine (the
    // servo writes and syncs its trace and summary before it exits).
    assert!(
        exit.elapsed < Duration::from_secs(2),
        "took {:?}",
        exit.elapsed
    );
    let s = servo.summary();
    assert_eq!(s["ended_by"], "signal");
    assert_eq!(s["answered"], 100);
    assert_eq!(servo.trace().len(), 100);
    drop(plant);
    assert_nothing_left(&inst);
}

#[test]
fn the_seek_command_reaches_a_running_servo() {
    let _g = serial();
    let inst = unique("seekcli");
    let mut plant = FakePlant::new(&inst);
    let mut servo = Servo::spawn(&inst, &["--mode", "conventional"]);
    plant.wait_ready(Duration::from_secs(10));
    let n = 200u64;
    for k in 0..n {
        if k == 50 {
            let e = servo_cli(&["seek", "--instance", inst.as_str(), "-2.5"]);
            assert_exit(&e, 0);
        }
        if k == 60 {
            let e = servo_cli(&[
                "seek",
                "--instance",
                inst.as_str(),
                "--at-seq",
                "120",
                "--",
                "1.5",
            ]);
            assert_exit(&e, 0);
        }
        let last = if k == n - 1 { FLAG_LAST } else { 0 };
        plant.publish(sample(k, 0.0, FLAG_LOCKSTEP | last));
        plant.command_for(k);
    }
    let exit = servo.wait_exit(Duration::from_secs(10));
    assert_exit(&exit, 0);
    let t = servo.trace();
    assert_eq!((t[49].yr_um, t[49].seeks_applied), (0.0, 0));
    assert_eq!((t[50].yr_um, t[50].seeks_applied), (-2.5, 1));
    assert_eq!((t[119].yr_um, t[119].seeks_applied), (-2.5, 1));
    assert_eq!((t[120].yr_um, t[120].seeks_applied), (1.5, 2));
    assert!(t.iter().all(|r| r.mode == MODE_CONVENTIONAL));
    assert_eq!(servo.summary()["mode"], "conventional");
    drop(plant);
    assert_nothing_left(&inst);
}

#[test]
fn the_seek_command_without_a_servo_exits_3() {
    let _g = serial();
    let inst = unique("seeknone");
    let e = servo_cli(&[
        "seek",
        "--instance",
        inst.as_str(),
        "--timeout-s",
        "0.3",
        "1.0",
    ]);
    assert_exit(&e, 3);
    assert!(
        e.stderr
            .contains(&format!("no servo-node listens on instance `{inst}`")),
        "{}",
        e.stderr
    );
    assert_nothing_left(&inst);
}

#[test]
fn bad_arguments_exit_2_naming_the_argument() {
    let _g = serial();
    let dir = std::env::temp_dir().join(format!("servo-node-badargs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad_toml = dir.join("bad.toml");
    std::fs::write(&bad_toml, "[timing]\nts_s = -1.0\n").unwrap();
    let missing = dir.join("missing.toml");
    let garbage = dir.join("garbage.json");
    std::fs::write(&garbage, "not json at all").unwrap();
    let (bad_toml, missing, garbage) = (
        bad_toml.display().to_string(),
        missing.display().to_string(),
        garbage.display().to_string(),
    );
    let garbage_err = format!("--doctor {garbage}: not a doctor report");
    let cases: &[(&[&str], &str)] = &[
        (&["run", "--mode", "fast"], "--mode"),
        (&["run", "--controller", &missing], "--controller"),
        (&["run", "--controller", &bad_toml], "timing.ts_s"),
        (
            &["run", "--peer-timeout-s", "0"],
            "--peer-timeout-s 0 is outside (0, 3600]",
        ),
        (
            &["run", "--trace-capacity", "0"],
            "--trace-capacity 0 is outside",
        ),
        (
            &["run", "--priority", "120"],
            "--priority 120 is outside 1..=99",
        ),
        (&["run", "--instance", "a/b"], "--instance"),
        (&["run", "--doctor", &garbage], &garbage_err),
        (&["seek", "nan"], "YR_UM"),
        (
            &["seek", "--timeout-s", "-1", "1.0"],
            "--timeout-s -1 is outside",
        ),
        (&["seek"], "YR_UM"),
    ];
    for (args, needle) in cases {
        let e = servo_cli(args);
        assert_exit(&e, 2);
        assert!(e.stderr.contains(needle), "{args:?}: {}", e.stderr);
        // Our own refusals are one line; clap's usage errors add a usage hint.
        if e.stderr.starts_with("servo-node: ") {
            assert_eq!(e.stderr.lines().count(), 1, "{args:?}: {}", e.stderr);
        } else {
            assert!(e.stderr.starts_with("error: "), "{args:?}: {}", e.stderr);
        }
    }
    assert!(servo_cli(&["seek", "nan"]).stderr.contains("not finite"));
    assert!(servo_cli(&["run", "--controller", &missing])
        .stderr
        .contains(&missing));
    assert_exit(&servo_cli(&["--help"]), 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_plant_of_another_contract_version_exits_4_naming_both() {
    let _g = serial();
    let inst = unique("contract");
    let node = create_node("testplant", &inst).unwrap();
    let v2 = open_pubsub::<PositionSampleNext>(&node, &inst).unwrap();
    let mut servo = Servo::spawn(&inst, &[]);
    let exit = servo.wait_exit(Duration::from_secs(10));
    assert_exit(&exit, 4);
    assert!(
        exit.stderr.contains("v3") && exit.stderr.contains("v4"),
        "{}",
        exit.stderr
    );
    assert!(
        exit.stderr.contains(&inst.service_name(Topic::Sample)),
        "{}",
        exit.stderr
    );
    drop((v2, node));
    assert_nothing_left(&inst);
}
