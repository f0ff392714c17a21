//! A step allocates nothing: the binary's counting allocator around seeks and steps, on
//! this test's thread only. Each test holds the serial lock: `node_no_alloc` reads the
//! count of every marked thread, and these threads are marked.

use test_support::alloc;

use servo_node::{Controller, ControllerConfig, Mode};

#[test]
fn steps_seeks_and_resets_allocate_nothing() {
    let _serial = test_support::serial();
    alloc::count_this_thread(true);
    alloc::set_counting(true);
    for mode in [Mode::Proposed, Mode::Conventional, Mode::VcmOnly] {
        let cfg = ControllerConfig {
            mode,
            ..ControllerConfig::default()
        };
        let mut ctl = Controller::new(&cfg).unwrap();
        let before = alloc::thread_allocations();
        let mut acc = 0.0;
        for k in 0..2000 {
            if k % 400 == 10 {
                ctl.seek((k / 400) as f64 * 3.0 - 4.0).unwrap();
            }
            let y = 0.001 * (k % 97) as f64;
            let out = ctl.step(y);
            acc += out.u_vcm_v + out.u_pzt_v;
        }
        ctl.reset();
        ctl.set_gamma_override(Some(1.0));
        acc += ctl.step(0.1).u_pzt_v;
        let after = alloc::thread_allocations();
        assert!(acc.is_finite());
        // The counter works: a heap allocation right after is seen.
        let v = std::hint::black_box(vec![acc; 4]);
        assert!(alloc::thread_allocations() > after && v.len() == 4);
        assert_eq!(
            after - before,
            0,
            "{mode:?}: {} allocations",
            after - before
        );
    }
}

#[test]
fn the_decoupled_law_steps_seeks_coasts_and_resyncs_without_allocating() {
    use servo_node::decoupled::DecoupledLaw;
    use servo_node::law::{BuiltinLaw, ControlLaw, LawInput};
    let _serial = test_support::serial();
    alloc::count_this_thread(true);
    alloc::set_counting(true);
    let cfg = ControllerConfig {
        mode: Mode::Decoupled,
        ..ControllerConfig::default()
    };
    let timing = cfg.timing.loop_delay();
    // The law itself and behind the built-in enum.
    let mut direct = DecoupledLaw::new(&cfg).unwrap();
    let mut builtin = BuiltinLaw::new(&cfg).unwrap();
    let laws: [&mut dyn ControlLaw; 2] = [&mut direct, &mut builtin];
    for law in laws {
        let before = alloc::thread_allocations();
        let mut acc = 0.0;
        for k in 0..2000u64 {
            if k % 400 == 10 {
                law.seek((k / 400) as f64 * 3.0 - 4.0).unwrap();
            }
            match k % 37 {
                5 => law.coast(),
                6 => law.resync(0.5, 100.0),
                _ => {}
            }
            let input = LawInput {
                seq: k,
                y_meas_um: 0.001 * (k % 97) as f64,
                yr_um: law.reference_um(),
                timing,
                effective_delay_s: timing.effective_delay_s(),
                held_before: false,
            };
            let out = law.step(&input);
            acc += out.u_vcm_v + out.u_pzt_v;
        }
        let after = alloc::thread_allocations();
        assert!(acc.is_finite());
        assert_eq!(after - before, 0, "{} allocations", after - before);
    }
}

#[test]
fn the_servo_task_answers_samples_and_seeks_without_allocating() {
    let _serial = test_support::serial();
    alloc::count_this_thread(true);
    alloc::set_counting(true);
    for mode in [Mode::Proposed, Mode::Decoupled] {
        let cfg = ControllerConfig {
            mode,
            ..ControllerConfig::default()
        };
        task_without_allocating(&cfg);
    }
}

fn task_without_allocating(cfg: &ControllerConfig) {
    use servo_node::task::ServoTask;
    use wire::{PositionSample, SeekRequest};
    let mut task = ServoTask::new(cfg, 16).unwrap();
    task.set_release_retract(true);
    let before = alloc::thread_allocations();
    let mut acc = 0.0;
    for k in 0..2000u64 {
        if k % 400 == 10 {
            task.request_seek(&SeekRequest {
                request_id: k,
                yr_um: (k / 400) as f64,
                at_seq: k + 3,
            });
        }
        // Every 7th sample is passed over: the gap and the coasting run too.
        if k % 7 == 3 {
            continue;
        }
        // The failing-safe paths too: refused samples (held and unanswered), a restart,
        // safe outputs with a reset, and the write gate on every sample.
        let s = PositionSample {
            seq: k,
            y_meas_um: if k % 11 == 5 || (700..706).contains(&k) {
                f64::NAN
            } else {
                0.001 * (k % 97) as f64
            },
            ts_ns: 25_000,
            td_ns: 10_000,
            plant_run_id: if k < 1000 { 1 } else { 2 },
            safe_state: match k {
                1500..=1509 => wire::SAFE_COAST,
                1601..=1605 => wire::SAFE_RETRACT,
                _ => wire::SAFE_NONE,
            },
            ..Default::default()
        };
        let step = task.on_sample(&s, k, || k + 1).unwrap();
        acc += step.command.u_vcm_v + step.telemetry.gamma;
    }
    let after = alloc::thread_allocations();
    assert!(acc.is_finite());
    let c = task.counts();
    assert_eq!(c.seeks_applied, 5);
    assert_eq!(c.plant_restarts, 1);
    assert!(c.refused_held > 0 && c.refused_silent > 0, "{c:?}");
    assert_eq!(c.reset_commands, 5);
    assert_eq!(
        after - before,
        0,
        "{:?}: {} allocations",
        cfg.mode,
        after - before
    );
}

#[test]
fn the_adaptive_notches_identify_place_and_watch_without_allocating() {
    // The shipped adaptive controller with a short spin-up, so that every path runs:
    // the identification with its noise, the notches placed, the detectors, a
    // re-identification (a band oscillating far over its trigger), a seek during it.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("controllers/adaptive.toml");
    let mut cfg = ControllerConfig::load(&path).unwrap();
    cfg.adaptive.spin_up_id_ms = 5.0;
    cfg.adaptive.spin_up_quiet_ms = 2.0;
    cfg.adaptive.hold_ms = 1.0;
    let mut ctl = Controller::new(&cfg).unwrap();
    let _serial = test_support::serial();
    alloc::count_this_thread(true);
    alloc::set_counting(true);
    let before = alloc::thread_allocations();
    let mut acc = 0.0;
    for k in 0..3000 {
        // Quiet, then a 6.8 kHz oscillation of 0.5 µm from sample 1000 on.
        let y = if k < 1000 {
            0.001 * (k % 7) as f64
        } else {
            0.5 * (2.0 * std::f64::consts::PI * 6800.0 * 25e-6 * k as f64).sin()
        };
        if k == 1300 {
            ctl.seek(1.0).unwrap();
        }
        acc += ctl.step(y).u_pzt_v;
    }
    let after = alloc::thread_allocations();
    assert!(acc.is_finite());
    assert_eq!(after - before, 0, "{} allocations", after - before);
    let a = ctl.adaptive().expect("adaptive.toml enables it");
    assert!(
        a.reidentifications() >= 1,
        "the oscillation was never noticed"
    );
}
