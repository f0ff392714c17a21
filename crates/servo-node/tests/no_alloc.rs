//! A step allocates nothing: a counting global allocator around seeks and steps.
//! (Its own test binary, so no other test allocates concurrently.)

use test_support::alloc;

use servo_node::{Controller, ControllerConfig, Mode};

test_support::count_allocations!();

#[test]
fn steps_seeks_and_resets_allocate_nothing() {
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
fn the_servo_task_answers_samples_and_seeks_without_allocating() {
    use servo_node::task::ServoTask;
    use wire::{PositionSample, SeekRequest};
    alloc::count_this_thread(true);
    alloc::set_counting(true);
    let mut task = ServoTask::new(&ControllerConfig::default(), 16).unwrap();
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
        let s = PositionSample {
            seq: k,
            y_meas_um: 0.001 * (k % 97) as f64,
            ts_ns: 25_000,
            td_ns: 10_000,
            ..Default::default()
        };
        let step = task.on_sample(&s, k, || k + 1).unwrap();
        acc += step.command.u_vcm_v + step.telemetry.gamma;
    }
    let after = alloc::thread_allocations();
    assert!(acc.is_finite());
    assert_eq!(task.counts().seeks_applied, 5);
    assert_eq!(after - before, 0, "{} allocations", after - before);
}
