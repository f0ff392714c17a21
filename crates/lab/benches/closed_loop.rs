//! The in-process closed loop (controller + full emulated drive with runout), in
//! samples per second. Goal: above 2 million, i.e. 50× real time at 40 kHz.

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use lab::inproc::ClosedLoop;
use plant_node::DriveConfig;
use servo_node::ControllerConfig;

/// Samples per iteration: 1 ms of drive time, long enough that the per-iteration
/// overhead of criterion is negligible, short enough for many iterations.
const SAMPLES: u64 = 40;

fn closed_loop(c: &mut Criterion) {
    let mut g = c.benchmark_group("closed_loop");
    g.throughput(Throughput::Elements(SAMPLES));
    let mut cl = ClosedLoop::new(&DriveConfig::default(), &ControllerConfig::default(), 1)
        .expect("the default loop builds");
    let mut k = 0u64;
    g.bench_function("track_following_and_seeks_40_samples", |b| {
        b.iter(|| {
            for _ in 0..SAMPLES {
                // A 2 µm seek back and forth every 10 ms keeps PTOS, CNF and the
                // schedule in play, not only the linear track-following region.
                if k.is_multiple_of(400) {
                    cl.seek(if (k / 400).is_multiple_of(2) {
                        2.0
                    } else {
                        0.0
                    })
                    .unwrap();
                }
                k += 1;
                black_box(cl.step());
            }
        })
    });
    g.finish();
}

criterion_group!(benches, closed_loop);
criterion_main!(benches);
