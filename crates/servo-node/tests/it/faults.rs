//! `servo-node` as a process when things go wrong: refused samples, a restarted plant, a
//! servo started against a running plant, a lost plant, the write gate and the retract
//! reset, against `test-support`'s fake plant (no drive model).
//!
//! Like `node.rs`: one test at a time (`serial`), each on its own instance, each checking
//! that nothing of the instance is left behind. Lockstep wherever the servo answers (the
//! fake plant waits for each command), so that every count is exact.

use std::time::Duration;

use crate::harness::*;
use loop_ipc::fakes::FakePlant;
use test_support::serial;
use wire::{
    Command, PositionSample, ServoTelemetry, CMD_RESET, FLAG_LAST, FLAG_LOCKSTEP, SAFE_NONE,
    SAFE_PARKED, SAFE_RETRACT,
};

/// A lockstep sample of plant `run_id`.
fn of(run_id: u64, seq: u64, y: f64, flags: u32) -> PositionSample {
    PositionSample {
        plant_run_id: run_id,
        ..sample(seq, y, FLAG_LOCKSTEP | flags)
    }
}

fn finite(c: &Command) -> bool {
    c.u_vcm_v.is_finite() && c.u_pzt_v.is_finite()
}

fn y_hat(t: &ServoTelemetry) -> f64 {
    t.yv_hat_um + t.yp_hat_um
}

/// Long enough for a busy-polling servo to have taken a sample it will not answer
/// before the next one is published (else it would pass it over, unseen, instead of
/// refusing it); the assertions say so if a stalled machine made it too short.
const LET_IT_SEE: Duration = Duration::from_millis(50);

#[test]
fn bad_samples_are_refused_held_four_times_then_unanswered_and_counted() {
    let _g = serial();
    let inst = unique("refuse");
    let mut plant = FakePlant::new(&inst);
    let mut servo = Servo::spawn(&inst, &[]);
    plant.wait_ready(Duration::from_secs(10));
    plant.seek(1.0, 0);
    let mut last = None;
    for k in 0..20 {
        plant.publish(of(7, k, 0.05 * k as f64, 0));
        last = Some(plant.command_for(k));
    }
    let last = last.unwrap();
    // Four refused samples are answered with the command sent last, unchanged.
    for (i, y) in [f64::NAN, f64::INFINITY, 50_000.5, -1e12]
        .into_iter()
        .enumerate()
    {
        let k = 20 + i as u64;
        plant.publish(of(7, k, y, 0));
        let c = plant.command_for(k);
        assert_eq!(
            (c.u_vcm_v.to_bits(), c.u_pzt_v.to_bits()),
            (last.u_vcm_v.to_bits(), last.u_pzt_v.to_bits()),
            "sample {k} is not answered with the held command"
        );
    }
    // Two more are not answered at all (a command for them would come before 26's).
    for k in 24..26 {
        plant.publish(of(7, k, f64::NAN, 0));
        std::thread::sleep(LET_IT_SEE);
    }
    plant.publish(of(7, 26, 1.0, 0));
    let c = plant.command_for(26);
    assert!(finite(&c), "{c:?}");
    assert_eq!(c.skipped_total, 2, "the two unanswered samples");
    for k in 27..40 {
        let last = if k == 39 { FLAG_LAST } else { 0 };
        plant.publish(of(7, k, 1.0, last));
        assert!(finite(&plant.command_for(k)));
    }
    let exit = servo.wait_exit(Duration::from_secs(10));
    assert_exit(&exit, 0);
    assert!(
        exit.stdout.contains("; 6 refused, 0 plant restarts"),
        "{}",
        exit.stdout
    );

    let trace = servo.trace();
    assert_eq!(trace.len(), 38, "no telemetry for the unanswered samples");
    assert!(trace
        .iter()
        .all(|t| t.y_meas_um.is_finite() && t.u_vcm_v.is_finite()));
    assert_eq!(trace[23].samples_refused_total, 4);
    assert_eq!(trace[24].seq, 26);
    assert_eq!(
        trace[24].samples_refused_total, 6,
        "a stalled machine let a sample pass unseen"
    );
    let s = servo.summary();
    let safety = &s["safety"];
    assert_eq!(safety["samples_refused"], 6);
    assert_eq!(safety["refused_held"], 4);
    assert_eq!(safety["refused_unanswered"], 2);
    assert_eq!(s["answered"], 38);
    assert_eq!(s["skipped"], 2);
    drop(plant);
    assert_nothing_left(&inst);
}

#[test]
fn a_new_run_id_and_a_seq_going_back_each_count_one_restart() {
    let _g = serial();
    let inst = unique("restart");
    let mut plant = FakePlant::new(&inst);
    let mut servo = Servo::spawn(&inst, &[]);
    plant.wait_ready(Duration::from_secs(10));
    for k in 0..100 {
        plant.publish(of(0x11, k, 0.0, 0));
        plant.command_for(k);
    }
    // The plant restarted faster than any timeout: another run id, seq from 0, the head
    // at 5 µm.
    for k in 0..100 {
        plant.publish(of(0x22, k, 5.0, 0));
        assert!(finite(&plant.command_for(k)));
    }
    // And once more without a run id to tell: the seq goes back.
    for k in 50..150 {
        let last = if k == 149 { FLAG_LAST } else { 0 };
        plant.publish(of(0x22, k, -2.0, last));
        assert!(finite(&plant.command_for(k)));
    }
    let exit = servo.wait_exit(Duration::from_secs(10));
    assert_exit(&exit, 0);
    let t = servo.trace();
    assert_eq!(t.len(), 300);
    assert_eq!(t[99].plant_restarts_total, 0);
    assert_eq!(t[100].plant_restarts_total, 1);
    assert_eq!(t[200].plant_restarts_total, 2);
    // Each restart starts the estimate at the measurement (1 nm: the drive's ADC step).
    assert!((y_hat(&t[100]) - 5.0).abs() <= 1e-3, "{}", y_hat(&t[100]));
    assert!((y_hat(&t[200]) + 2.0).abs() <= 1e-3, "{}", y_hat(&t[200]));
    // The law pushes the head back to yr = 0, within ū1 = 3 V.
    assert!(t[100..]
        .iter()
        .all(|r| r.u1_law_v.abs() <= 3.0 && r.u_vcm_v.is_finite()));
    assert!(t[101].u1_law_v < 0.0 && t[201].u1_law_v > 0.0);
    let s = servo.summary();
    assert_eq!(s["safety"]["plant_restarts"], 2);
    assert_eq!(s["safety"]["resyncs"], 2);
    assert_eq!(s["skipped"], 0, "each plant's seqs count afresh");
    drop(plant);
    assert_nothing_left(&inst);
}

#[test]
fn a_servo_started_against_a_running_plant_answers_its_first_sample() {
    let _g = serial();
    let inst = unique("takeover");
    let mut plant = FakePlant::new(&inst);
    // The plant runs already: samples up to 100 000 went out with no servo there.
    for k in 99_990..100_000 {
        plant.publish(of(0x33, k, 3.0, 0));
    }
    let mut servo = Servo::spawn(&inst, &["--release-retract"]);
    plant.wait_ready(Duration::from_secs(10));
    // On track at 3 µm after a seek there.
    plant.seek(3.0, 0);
    let states = |k: u64| match k {
        100_030..=100_032 => SAFE_RETRACT,
        100_033 => SAFE_PARKED,
        _ => SAFE_NONE,
    };
    let mut flags = Vec::new();
    for k in 100_000..100_050 {
        let last = if k == 100_049 { FLAG_LAST } else { 0 };
        plant.publish(PositionSample {
            safe_state: states(k),
            ..of(0x33, k, 3.0, last)
        });
        let c = plant.command_for(k);
        assert!(finite(&c));
        flags.push(c.flags);
    }
    let exit = servo.wait_exit(Duration::from_secs(10));
    assert_exit(&exit, 0);
    let t = servo.trace();
    assert_eq!(t.len(), 50);
    assert_eq!(t[0].seq, 100_000);
    assert!((y_hat(&t[0]) - 3.0).abs() <= 1e-3, "{}", y_hat(&t[0]));
    assert!(
        t[0].u1_law_v.abs() < 1e-6,
        "at the target, at rest: no push"
    );
    // CMD_RESET exactly while the samples say retract or parked.
    let want: Vec<u32> = (100_000..100_050)
        .map(|k| if states(k) == SAFE_NONE { 0 } else { CMD_RESET })
        .collect();
    assert_eq!(flags, want);
    // The write gate: PES 0, so writes from the 5th sample on, inhibited while the drive
    // applied its safe output and for the 4 samples after it.
    let on: Vec<u32> = t.iter().map(|r| r.on_track).collect();
    let want: Vec<u32> = (0..50u64)
        .map(|i| u32::from(!(i < 4 || (30..38).contains(&i))))
        .collect();
    assert_eq!(on, want);
    let s = servo.summary();
    assert_eq!(s["first_seq"], 100_000);
    assert_eq!(s["skipped"], 0);
    assert_eq!(s["safety"]["plant_restarts"], 0);
    assert_eq!(s["safety"]["reset_commands"], 4);
    assert_eq!(s["safety"]["safe_state_samples"], 4);
    // The takeover and the four safe-output samples.
    assert_eq!(s["safety"]["resyncs"], 5);
    assert_eq!(s["safety"]["write_inhibited_samples"], 12);
    assert_eq!(s["safety"]["write_inhibited_share"], 12.0 / 50.0);
    drop(plant);
    assert_nothing_left(&inst);
}

#[test]
fn a_silent_plant_with_plant_loss_stop_ends_the_servo_saying_why() {
    let _g = serial();
    let inst = unique("loststop");
    let mut plant = FakePlant::new(&inst);
    let mut servo = Servo::spawn(&inst, &["--plant-timeout-ms", "200"]);
    plant.wait_ready(Duration::from_secs(10));
    for k in 0..20 {
        plant.publish(of(1, k, 0.0, 0));
        plant.command_for(k);
    }
    // The plant's publisher stays (as a hung or SIGKILLed, unreaped plant's does); no
    // more samples.
    let exit = servo.wait_exit(Duration::from_secs(10));
    assert_exit(&exit, 0);
    assert!(exit.elapsed >= Duration::from_millis(200));
    assert!(
        exit.stderr.contains(&format!(
            "plant-node on instance `{inst}` is gone; stopping (no sample for 200 ms (--plant-timeout-ms)"
        )),
        "{}",
        exit.stderr
    );
    let s = servo.summary();
    assert_eq!(s["ended_by"], "plant_gone");
    assert_eq!(s["safety"]["plant_losses"], 1);
    assert_eq!(s["answered"], 20);
    drop(plant);
    assert_nothing_left(&inst);
}

#[test]
fn with_plant_loss_wait_the_servo_resyncs_to_the_next_plant() {
    let _g = serial();
    let inst = unique("lostwait");
    let mut first = FakePlant::new(&inst);
    let mut servo = Servo::spawn(
        &inst,
        &["--plant-loss", "wait", "--plant-timeout-ms", "100"],
    );
    first.wait_ready(Duration::from_secs(10));
    for k in 0..30 {
        first.publish(of(0xA, k, 0.0, 0));
        first.command_for(k);
    }
    drop(first);
    // Longer than the timeout and the publisher check: the loss is said once.
    std::thread::sleep(Duration::from_millis(400));
    let mut second = FakePlant::new(&inst);
    second.wait_ready(Duration::from_secs(10));
    for k in 0..40 {
        let last = if k == 39 { FLAG_LAST } else { 0 };
        second.publish(of(0xB, k, -4.0, last));
        assert!(finite(&second.command_for(k)));
    }
    let exit = servo.wait_exit(Duration::from_secs(10));
    assert_exit(&exit, 0);
    assert_eq!(
        exit.stderr.matches("is lost (").count(),
        1,
        "{}",
        exit.stderr
    );
    assert!(
        exit.stderr
            .contains("waiting for a plant (--plant-loss wait)"),
        "{}",
        exit.stderr
    );
    assert!(
        exit.stderr
            .contains("again (seq 0, run id 0xb); resynchronising"),
        "{}",
        exit.stderr
    );
    let t = servo.trace();
    assert_eq!(t.len(), 70);
    assert_eq!((t[30].seq, t[30].plant_restarts_total), (0, 1));
    assert!((y_hat(&t[30]) + 4.0).abs() <= 1e-3, "{}", y_hat(&t[30]));
    let s = servo.summary();
    assert_eq!(s["ended_by"], "last_sample");
    assert_eq!(s["safety"]["plant_losses"], 1);
    assert_eq!(s["safety"]["plant_restarts"], 1);
    drop(second);
    assert_nothing_left(&inst);
}
