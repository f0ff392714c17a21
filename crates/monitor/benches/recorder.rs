//! Cost of recording one tick (a sample, a command, telemetry and truth) in the
//! monitor's recorder: what the receive loop adds per tick on top of iceoryx2's
//! `receive()`.
//!
//! `cargo bench -p monitor --bench recorder`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use monitor::recorder::{Recorder, RecorderConfig};
use wire::{Command, PlantTruth, PositionSample, ServoTelemetry};

fn benches(c: &mut Criterion) {
    // Reserved for the whole benchmark so that trace growth is not measured; batches of
    // 800 ticks (20 ms at 40 kHz) as the monitor drains them.
    let mut rec = Recorder::new(&RecorderConfig {
        ts_s: 25e-6,
        expected_samples: Some(100_000_000),
        quiet_until_seq: None,
    })
    .unwrap();
    let mut seq = 0_u64;
    c.bench_function("recorder: one tick (4 messages), batches of 800", |b| {
        b.iter(|| {
            rec.on_sample(black_box(&PositionSample {
                seq,
                ts_ns: 25_000,
                ..Default::default()
            }));
            rec.on_command(black_box(&Command {
                seq,
                ..Default::default()
            }));
            rec.on_telemetry(black_box(&ServoTelemetry {
                seq,
                sample_published_ns: seq * 25_000,
                received_ns: seq * 25_000 + 1_300 + seq % 97,
                compute_ns: 150 + seq % 31,
                ..Default::default()
            }));
            rec.on_truth(black_box(&PlantTruth {
                seq,
                deadline_ns: seq * 25_000,
                wake_ns: seq * 25_000 + 400 + seq % 53,
                lateness_ns: 400,
                round_trip_ns: 2_000 + seq % 211,
                ..Default::default()
            }));
            if seq % 800 == 799 {
                rec.end_batch();
            }
            seq += 1;
        })
    });
}

criterion_group!(recorder, benches);
criterion_main!(recorder);
