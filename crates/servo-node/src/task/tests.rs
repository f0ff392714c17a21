//! The pure task's bookkeeping and its failing-safe behaviour, sample by sample.

use super::*;
use wire::{SAFE_COAST, SAFE_HOLD};

const TS_S: f64 = 25e-6;

fn sample(seq: u64) -> PositionSample {
    PositionSample {
        seq,
        ts_ns: 25_000,
        td_ns: 10_000,
        ..Default::default()
    }
}

fn at(seq: u64, y_meas_um: f64) -> PositionSample {
    PositionSample {
        y_meas_um,
        ..sample(seq)
    }
}

fn task() -> ServoTask {
    ServoTask::new(&ControllerConfig::default(), 4).unwrap()
}

fn step(t: &mut ServoTask, s: &PositionSample) -> ServoStep {
    assert!(t.is_new_sample(s), "seq {} is not new", s.seq);
    t.on_sample(s, 0, || 0).unwrap()
}

/// The estimate of the head position ŷV + ŷP the telemetry reports.
fn y_hat(s: &ServoStep) -> f64 {
    s.telemetry.yv_hat_um + s.telemetry.yp_hat_um
}

fn finite(s: &ServoStep) -> bool {
    let t = &s.telemetry;
    [
        s.command.u_vcm_v,
        s.command.u_pzt_v,
        t.yv_hat_um,
        t.vv_hat_um_per_s,
        t.yp_hat_um,
    ]
    .iter()
    .all(|v| v.is_finite())
}

#[test]
fn gaps_are_skipped_and_counted_in_every_message() {
    let mut t = task();
    assert!(t.is_new(0));
    t.on_sample(&sample(2), 0, || 0).unwrap();
    assert!(!t.is_new(2) && !t.is_new(1) && t.is_new(3));
    let s = t.on_sample(&sample(7), 0, || 0).unwrap();
    // Seqs 0 and 1 came before the servo's first sample: not its skips.
    assert_eq!(s.command.skipped_total, 4);
    assert_eq!(s.telemetry.skipped_total, 4);
    assert_eq!(t.counts().answered, 2);
    assert_eq!(t.counts().first_seq, Some(2));
    // Seqs 0 and 1 received and passed over for 2 are the servo's skips; one of another
    // plant passed over is not.
    let mut t = task();
    t.passed_over(&sample(0));
    assert_eq!(
        t.on_sample(&sample(2), 0, || 0)
            .unwrap()
            .command
            .skipped_total,
        2
    );
    let mut t = task();
    t.passed_over(&PositionSample {
        plant_run_id: 5,
        ..sample(0)
    });
    assert_eq!(
        t.on_sample(&sample(2), 0, || 0)
            .unwrap()
            .command
            .skipped_total,
        0
    );
}

#[test]
fn seeks_wait_for_their_sample_and_bad_ones_are_counted() {
    let mut t = ServoTask::new(&ControllerConfig::default(), 2).unwrap();
    t.request_seek(&SeekRequest {
        request_id: 0,
        yr_um: 1.0,
        at_seq: 3,
    });
    t.request_seek(&SeekRequest {
        request_id: 1,
        yr_um: f64::NAN,
        at_seq: 0,
    });
    assert_eq!(t.counts().seeks_rejected, 1);
    for k in 0..3 {
        assert_eq!(
            t.on_sample(&sample(k), 0, || 0).unwrap().telemetry.yr_um,
            0.0
        );
    }
    let s = t.on_sample(&sample(3), 0, || 0).unwrap();
    assert_eq!((s.telemetry.yr_um, s.telemetry.seeks_applied), (1.0, 1));
    assert_eq!(t.seeks_pending(), 0);
}

#[test]
fn a_plant_of_another_timing_is_refused_on_its_first_sample() {
    let mut t = task();
    let bad = PositionSample {
        ts_ns: 20_000,
        ..sample(0)
    };
    let e = t.on_sample(&bad, 0, || 0).unwrap_err();
    assert!(
        e.to_string().starts_with("the plant runs Ts = 20 µs"),
        "{e}"
    );
    assert_eq!(t.counts(), ServoCounts::default());
}

#[test]
fn the_injected_clock_stamps_the_command() {
    let mut t = task();
    let s = t.on_sample(&sample(0), 1_000, || 1_250).unwrap();
    assert_eq!((s.command.received_ns, s.command.sent_ns), (1_000, 1_250));
    assert_eq!(s.telemetry.compute_ns, 250);
    assert_eq!(s.telemetry.mode, wire::MODE_PROPOSED);
    assert_eq!(s.answer, Answer::Law);
}

#[test]
fn bad_samples_are_refused_counted_held_four_times_then_left_unanswered() {
    let mut t = task();
    let mut reference = Controller::new(&ControllerConfig::default()).unwrap();
    t.seek_now(3.0).unwrap();
    reference.seek(3.0).unwrap();
    let mut last = None;
    for k in 0..50 {
        let y = 0.02 * k as f64;
        let s = step(&mut t, &at(k, y));
        let o = reference.step(y);
        assert_eq!(s.output, o);
        last = Some(s.command);
    }
    let last = last.unwrap();
    // Non-finite, just beyond the ±50 000 µm edge, and far beyond it, either sign.
    let bad = [
        f64::NAN,
        f64::INFINITY,
        50_000.001,
        -60_000.0,
        f64::NEG_INFINITY,
        f64::NAN,
    ];
    for (i, &y) in bad.iter().enumerate() {
        let s = step(&mut t, &at(50 + i as u64, y));
        reference.coast();
        assert!(finite(&s), "refused sample {i}: {s:?}");
        if i < 4 {
            assert_eq!(s.answer, Answer::Held, "refused sample {i}");
            assert_eq!(
                (s.command.u_vcm_v.to_bits(), s.command.u_pzt_v.to_bits()),
                (last.u_vcm_v.to_bits(), last.u_pzt_v.to_bits()),
                "the held command is the last one sent"
            );
            assert_eq!(s.command.seq, 50 + i as u64);
        } else {
            assert_eq!(s.answer, Answer::Silent, "refused sample {i}");
            assert!(!s.sends());
        }
        assert_eq!(s.telemetry.samples_refused_total, i as u64 + 1);
        assert_eq!(s.telemetry.on_track, 0);
    }
    let c = t.counts();
    assert_eq!((c.refused, c.refused_held, c.refused_silent), (6, 4, 2));
    assert_eq!(c.answered, 54);
    // Back to good samples: the law again, on the estimate coasted over the six refused
    // samples exactly as the library coasts (eq. 8 without its correction term).
    let s = step(&mut t, &at(56, 1.0));
    let o = reference.step(1.0);
    assert_eq!(s.answer, Answer::Law);
    assert_eq!(
        s.output, o,
        "the estimator coasted over the refused samples"
    );
    assert!(finite(&s));
    assert_eq!(s.telemetry.samples_refused_total, 6);
    // The two unanswered samples are skipped ones too.
    assert_eq!(s.command.skipped_total, 2);
    assert_eq!(t.counts().resyncs, 0);
    // The limit is `edge.hold_refused_samples`, and a good sample starts the count again.
    let mut cfg = ControllerConfig::default();
    cfg.edge.hold_refused_samples = 1;
    let mut t = ServoTask::new(&cfg, 1).unwrap();
    step(&mut t, &at(0, 0.0));
    let answers: Vec<Answer> = [f64::NAN, f64::NAN, 0.0, f64::NAN, 1e9]
        .iter()
        .enumerate()
        .map(|(k, &y)| step(&mut t, &at(k as u64 + 1, y)).answer)
        .collect();
    use Answer::*;
    assert_eq!(answers, [Held, Silent, Law, Held, Silent]);
}

#[test]
fn a_refused_first_sample_is_not_answered() {
    let mut t = task();
    let s = step(&mut t, &at(0, f64::NAN));
    assert_eq!(s.answer, Answer::Silent);
    assert!(finite(&s));
    assert_eq!((s.command.u_vcm_v, s.command.u_pzt_v), (0.0, 0.0));
    let s = step(&mut t, &at(1, 0.5));
    assert_eq!(s.answer, Answer::Law);
    assert!(finite(&s));
}

#[test]
fn a_new_run_id_counts_one_restart_and_starts_the_estimate_at_the_measurement() {
    let mut t = task();
    for k in 0..200 {
        let s = PositionSample {
            plant_run_id: 7,
            ..at(k, 0.0)
        };
        step(&mut t, &s);
    }
    // The new plant starts at seq 0 with the head at 5 µm.
    let fresh = |k: u64, y: f64| PositionSample {
        plant_run_id: 9,
        ..at(k, y)
    };
    assert!(!t.is_new(0) && t.is_new_sample(&fresh(0, 5.0)));
    let s = step(&mut t, &fresh(0, 5.0));
    assert_eq!(s.telemetry.plant_restarts_total, 1);
    // Exactly the measurement (the ADC step, 1 nm, is the tolerance a test against a
    // quantized plant would need); without the resync the estimate would be M·5 µm.
    assert!((y_hat(&s) - 5.0).abs() <= 1e-3, "estimate {}", y_hat(&s));
    assert!((s.telemetry.yv_hat_um - 5.0).abs() <= 1e-3);
    assert_eq!(s.telemetry.vv_hat_um_per_s, 0.0);
    assert!(finite(&s));
    // The new plant is answered from its first sample on, and its seqs count afresh.
    for k in 1..400 {
        let s = step(&mut t, &fresh(k, 5.0));
        assert_eq!(s.answer, Answer::Law);
        assert!(finite(&s));
        // The head sits at 5 µm and yr = 0: the VCM law pushes back, within ū1.
        assert!(s.telemetry.u1_law_v.abs() <= 3.0);
        assert_eq!(s.command.skipped_total, 0);
    }
    let c = t.counts();
    assert_eq!((c.plant_restarts, c.resyncs, c.answered), (1, 1, 600));
}

#[test]
fn a_seq_going_back_counts_one_restart() {
    let mut t = task();
    for k in 0..500 {
        step(&mut t, &at(k, 0.0));
    }
    let s = step(&mut t, &at(10, -3.0));
    assert_eq!(s.telemetry.plant_restarts_total, 1);
    assert!((y_hat(&s) - (-3.0)).abs() <= 1e-3, "estimate {}", y_hat(&s));
    for k in 11..100 {
        let s = step(&mut t, &at(k, -3.0));
        assert!(finite(&s));
        assert_eq!(s.telemetry.plant_restarts_total, 1);
    }
    // A repeat of the last seq is stale, not a restart.
    assert!(!t.is_new_sample(&at(99, -3.0)));
}

#[test]
fn a_servo_joining_a_running_plant_starts_from_its_measurement() {
    let mut t = task();
    let s = step(&mut t, &at(100_000, 12.0));
    assert_eq!(s.answer, Answer::Law);
    assert!((y_hat(&s) - 12.0).abs() <= 1e-3, "estimate {}", y_hat(&s));
    assert_eq!((s.command.seq, s.command.skipped_total), (100_000, 0));
    assert_eq!(t.counts().plant_restarts, 0);
    assert_eq!(t.counts().resyncs, 1);
}

#[test]
fn a_safe_output_resynchronises_the_estimate_to_the_moving_head() {
    let mut t = task();
    for k in 0..100 {
        step(&mut t, &at(k, 0.0));
    }
    // The watchdog tripped: the drive coasts at 2000 µm/s, the servo's commands unused.
    let v = 2000.0;
    for k in 100..110 {
        let y = v * TS_S * (k - 99) as f64;
        let s = step(
            &mut t,
            &PositionSample {
                safe_state: SAFE_COAST,
                ..at(k, y)
            },
        );
        assert!((y_hat(&s) - y).abs() <= 1e-9, "at {k}");
        if k > 100 {
            // Two consecutive coasting samples: their difference is the velocity.
            let rel = (s.telemetry.vv_hat_um_per_s - v).abs() / v;
            assert!(rel < 1e-9, "at {k}: {}", s.telemetry.vv_hat_um_per_s);
        }
        assert_eq!(s.telemetry.on_track, 0);
        assert_eq!(s.command.flags, 0, "no reset unless asked");
    }
    assert_eq!(t.counts().resyncs, 10);
    assert_eq!(t.counts().safe_state_samples, 10);
}

#[test]
fn a_reset_is_asked_only_when_enabled_and_only_while_retracting_or_parked() {
    for release in [false, true] {
        let mut t = task();
        t.set_release_retract(release);
        let flags: Vec<u32> = [
            SAFE_NONE,
            SAFE_HOLD,
            SAFE_COAST,
            SAFE_RETRACT,
            SAFE_PARKED,
            SAFE_NONE,
        ]
        .iter()
        .enumerate()
        .map(|(k, &safe_state)| {
            step(
                &mut t,
                &PositionSample {
                    safe_state,
                    ..at(k as u64, 0.0)
                },
            )
            .command
            .flags
        })
        .collect();
        let r = if release { CMD_RESET } else { 0 };
        assert_eq!(flags, [0, 0, 0, r, r, 0], "release_retract = {release}");
        assert_eq!(t.counts().reset_commands, if release { 2 } else { 0 });
    }
}

#[test]
fn on_track_needs_n_samples_in_a_row_inside_the_window() {
    let cfg = ControllerConfig::default();
    let (window, n) = (cfg.write_gate.window_um(), cfg.write_gate.on_track_samples);
    assert_eq!((window, n), (0.025, 5));
    let mut t = ServoTask::new(&cfg, 1).unwrap();
    t.seek_now(2.0).unwrap();
    let mut flags = Vec::new();
    let mut k = 0;
    let mut feed = |t: &mut ServoTask, y: f64, safe_state: u32| {
        let s = step(
            t,
            &PositionSample {
                safe_state,
                ..at(k, y)
            },
        );
        k += 1;
        s.telemetry.on_track
    };
    // A seek of 2 µm: far from the target.
    for i in 0..20 {
        flags.push(feed(&mut t, 0.09 * i as f64, SAFE_NONE));
    }
    assert!(flags.iter().all(|&f| f == 0), "during the seek: {flags:?}");
    // Inside the window (PES +0.02 and −0.024 µm): writes allowed from the 5th sample.
    let mut settle = Vec::new();
    for i in 0..8 {
        let y = if i % 2 == 0 { 2.02 } else { 1.976 };
        settle.push(feed(&mut t, y, SAFE_NONE));
    }
    assert_eq!(settle, [0, 0, 0, 0, 1, 1, 1, 1]);
    // One sample outside (PES 0.026 µm), a refused one, a safe output: each starts again.
    let mut again = Vec::new();
    for (y, safe) in [
        (2.026, SAFE_NONE),
        (2.0, SAFE_NONE),
        (2.0, SAFE_NONE),
        (2.0, SAFE_NONE),
    ] {
        again.push(feed(&mut t, y, safe));
    }
    for y in [f64::NAN, 2.0, 2.0, 2.0, 2.0, 2.0] {
        again.push(feed(&mut t, y, SAFE_NONE));
    }
    for (y, safe) in [(2.0, SAFE_COAST), (2.0, SAFE_NONE)] {
        again.push(feed(&mut t, y, safe));
    }
    assert_eq!(again, [0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0]);
    let c = t.counts();
    assert_eq!((c.on_track, c.seen), (5, 40));
    assert_eq!(c.write_inhibited(), 35);
}

#[test]
fn a_long_outage_resynchronises_instead_of_coasting() {
    let mut t = task();
    for k in 0..10 {
        step(&mut t, &at(k, 0.0));
    }
    // 40 unseen samples are coasted over; 41 are too many.
    step(&mut t, &at(10 + MAX_COAST_SAMPLES, 0.0));
    assert_eq!(t.counts().resyncs, 0);
    let s = step(&mut t, &at(11 + 2 * MAX_COAST_SAMPLES + 1, 4.0));
    assert_eq!(t.counts().resyncs, 1);
    assert!((y_hat(&s) - 4.0).abs() <= 1e-3);
}
