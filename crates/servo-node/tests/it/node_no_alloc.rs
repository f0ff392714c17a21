//! The servo's loop allocates nothing of its own per sample: `node::run` in a thread of
//! this test (the binary's counting allocator counts only that thread; the serial lock
//! keeps the other counting tests, and the busy-polling ones, away meanwhile),
//! against a lockstep fake plant (`loop_ipc::fakes::FakePlant`) and a telemetry tap.
//!
//! iceoryx2 0.10 itself allocates one small block per loan (`Publisher::loan_uninit`
//! wraps the chunk's shared state in an `Rc`: `ChunkMutSharedState::new`), and the servo
//! loans twice per sample (command, telemetry). So the servo thread must allocate exactly
//! twice per sample: anything more is ours.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use loop_ipc::fakes::FakePlant;
use loop_ipc::services::{create_node, instance_services_exist, LOOP_BUFFER};
use loop_ipc::Tap;
use node_runtime::clock::monotonic_ns;
use servo_node::node::{run, RunArgs};
use test_support::alloc;
use wire::{PositionSample, ServoTelemetry, FLAG_LAST, FLAG_LOCKSTEP};

struct StopOnDrop<'a>(&'a AtomicBool);

impl Drop for StopOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

#[test]
fn a_sample_costs_the_servo_no_allocation() {
    let _serial = test_support::serial();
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

    let mut plant = FakePlant::new(&inst);
    let probe = create_node("probe", &inst).unwrap();
    let telemetry = Tap::<ServoTelemetry>::open(&probe, &inst, LOOP_BUFFER).unwrap();

    std::thread::scope(|s| {
        let servo = s.spawn(|| {
            alloc::count_this_thread(true);
            run(&opts, &stop)
        });
        // A failed assertion below must end the servo, or the scope would wait for it.
        let _stop_on_panic = StopOnDrop(&stop);
        plant.wait_ready(Duration::from_secs(10));
        let n = 1200u64;
        let mut before = 0;
        for k in 0..n {
            if k == 100 {
                before = alloc::allocations();
            }
            if k == 500 {
                // A seek in the counted stretch: queueing and applying it allocate nothing.
                plant.seek(1.5, 600);
            }
            let flags = FLAG_LOCKSTEP | if k == n - 1 { FLAG_LAST } else { 0 };
            plant.publish_silent(PositionSample {
                seq: k,
                t_s: k as f64 * 25e-6,
                y_meas_um: 0.01 * (k % 17) as f64,
                published_ns: monotonic_ns(),
                ts_ns: 25_000,
                td_ns: 10_000,
                flags,
                ..Default::default()
            });
            plant.command_for(k);
            // The servo is done with sample k once its telemetry is out.
            let t0 = Instant::now();
            loop {
                if let Some(t) = telemetry.receive().unwrap() {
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
    drop((plant, telemetry, probe));
    assert!(!instance_services_exist(&inst));
}
