//! The servo's loop allocates nothing of its own per sample: `node::run` in a thread of
//! this test (its own binary, with a counting allocator that counts only that thread),
//! against a lockstep fake plant.
//!
//! iceoryx2 0.10 itself allocates one small block per loan (`Publisher::loan_uninit`
//! wraps the chunk's shared state in an `Rc`: `ChunkMutSharedState::new`), and the servo
//! loans twice per sample (command, telemetry). So the servo thread must allocate exactly
//! twice per sample: anything more is ours.

#![cfg(feature = "node")]

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use node_runtime::clock::monotonic_ns;
use servo_node::node::{run, RunArgs};
use test_support::alloc;
use wire::services::{create_node, instance_services_exist, open_event, open_pubsub, LOOP_BUFFER};
use wire::{Command, PositionSample, SeekRequest, ServoTelemetry, Topic, FLAG_LAST, FLAG_LOCKSTEP};

test_support::count_allocations!();

struct StopOnDrop<'a>(&'a AtomicBool);

impl Drop for StopOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

#[test]
fn a_sample_costs_the_servo_no_allocation() {
    let inst = test_support::unique_instance("servotest-noalloc");
    alloc::set_counting(true);
    let stop = AtomicBool::new(false);
    let opts = RunArgs {
        node: servo_node::node::ServoNodeArgs {
            instance: inst.clone(),
            quiet: true,
            peer_timeout_s: 10.0,
        },
        ..RunArgs::default()
    };

    let node = create_node("testplant", &inst).unwrap();
    let sample_svc = open_pubsub::<PositionSample>(&node, &inst).unwrap();
    let command_svc = open_pubsub::<Command>(&node, &inst).unwrap();
    let reference_svc = open_pubsub::<SeekRequest>(&node, &inst).unwrap();
    let telemetry_svc = open_pubsub::<ServoTelemetry>(&node, &inst).unwrap();
    let telemetry_sub = telemetry_svc
        .subscriber_builder()
        .buffer_size(LOOP_BUFFER)
        .create()
        .unwrap();
    let command_event = open_event(&node, &inst, Topic::Command).unwrap();
    let command_sub = command_svc
        .subscriber_builder()
        .buffer_size(LOOP_BUFFER)
        .create()
        .unwrap();
    let listener = command_event.listener_builder().create().unwrap();
    let sample_pub = sample_svc.publisher_builder().create().unwrap();
    let seek_pub = reference_svc.publisher_builder().create().unwrap();

    std::thread::scope(|s| {
        let servo = s.spawn(|| {
            alloc::count_this_thread(true);
            run(&opts, &stop)
        });
        // A failed assertion below must end the servo, or the scope would wait for it.
        let _stop_on_panic = StopOnDrop(&stop);
        let t0 = Instant::now();
        while command_svc.dynamic_config().number_of_publishers() == 0 {
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "the servo never became ready"
            );
            std::thread::sleep(Duration::from_millis(2));
        }
        sample_pub.update_connections().unwrap();
        let n = 1200u64;
        let mut before = 0;
        for k in 0..n {
            if k == 100 {
                before = alloc::allocations();
            }
            if k == 500 {
                // A seek in the counted stretch: queueing and applying it allocate nothing.
                seek_pub
                    .send_copy(SeekRequest {
                        request_id: 1,
                        yr_um: 1.5,
                        at_seq: 600,
                    })
                    .unwrap();
            }
            let flags = FLAG_LOCKSTEP | if k == n - 1 { FLAG_LAST } else { 0 };
            sample_pub
                .send_copy(PositionSample {
                    seq: k,
                    t_s: k as f64 * 25e-6,
                    y_meas_um: 0.01 * (k % 17) as f64,
                    published_ns: monotonic_ns(),
                    ts_ns: 25_000,
                    td_ns: 10_000,
                    flags,
                    ..Default::default()
                })
                .unwrap();
            let t0 = Instant::now();
            loop {
                if let Some(c) = command_sub.receive().unwrap() {
                    assert_eq!(c.seq, k);
                    break;
                }
                assert!(
                    t0.elapsed() < Duration::from_secs(5),
                    "no command for sample {k}"
                );
                listener
                    .timed_wait(|_| {}, Duration::from_millis(5))
                    .unwrap();
            }
            // The servo is done with sample k once its telemetry is out.
            let t0 = Instant::now();
            loop {
                if let Some(t) = telemetry_sub.receive().unwrap() {
                    assert_eq!(t.seq, k);
                    break;
                }
                assert!(
                    t0.elapsed() < Duration::from_secs(5),
                    "no telemetry for sample {k}"
                );
                std::thread::yield_now();
            }
            if k == 1099 {
                let during = alloc::allocations() - before;
                assert_eq!(
                    during, 2000,
                    "the servo thread allocated {during} times in 1000 samples (iceoryx2's \
                     two loans per sample account for 2000)"
                );
            }
        }
        let summary = servo.join().unwrap().unwrap();
        assert_eq!(summary.answered, n);
        assert_eq!(summary.seeks_applied, 1);
    });
    drop((sample_pub, seek_pub, command_sub, listener, telemetry_sub));
    drop((sample_svc, command_svc, reference_svc, telemetry_svc));
    drop((command_event, node));
    assert!(!instance_services_exist(&inst));
}
