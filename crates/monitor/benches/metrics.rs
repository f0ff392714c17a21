//! Cost of each metric on records of the sizes a run produces at 40 kHz.
//!
//! `cargo bench -p monitor --bench metrics`. These run on whole records after (or
//! beside) the loop, never inside the 25 µs period.

use std::f64::consts::PI;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use monitor::{pes_stats, rro_nrro_split, seek_metrics, welch_psd};

const FS_HZ: f64 = 40_000.0;

/// A deterministic, noise-like PES: a sum of incommensurate sines, µm.
fn pes_um(n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| {
            let t = k as f64 / FS_HZ;
            0.03 * (2.0 * PI * 120.0 * t).sin()
                + 0.01 * (2.0 * PI * 1_730.3 * t).sin()
                + 0.005 * (2.0 * PI * 6_211.7 * t + 1.0).sin()
        })
        .collect()
}

fn benches(c: &mut Criterion) {
    // A 2 µm seek recorded for 10 ms (400 samples): underdamped approach.
    let ts_s = 1.0 / FS_HZ;
    let y_um: Vec<f64> = (0..400)
        .map(|k| {
            let t = k as f64 * ts_s;
            2.0 * (1.0 - (-3000.0 * t).exp() * (2.0 * PI * 1500.0 * t).cos())
        })
        .collect();
    let yp_um: Vec<f64> = y_um.iter().map(|y| 0.3 * (2.0 - y).tanh()).collect();
    c.bench_function("seek_metrics 400 samples", |b| {
        b.iter(|| {
            seek_metrics(
                black_box(&y_um),
                Some(black_box(&yp_um)),
                ts_s,
                0.0,
                2.0,
                0.05,
            )
        })
    });

    // One second of track following.
    let pes = pes_um(40_000);
    c.bench_function("pes_stats 40k samples", |b| {
        b.iter(|| pes_stats(black_box(&pes)))
    });
    c.bench_function("welch_psd 40k samples nperseg 1024", |b| {
        b.iter(|| welch_psd(black_box(&pes), FS_HZ, 1024))
    });
    // 7200 rpm at 40 kHz is 333.3 samples per revolution; 400 sectors per revolution
    // (6000 rpm) is an integer stand-in: 100 revolutions.
    c.bench_function("rro_nrro_split 40k samples 400 per rev", |b| {
        b.iter(|| rro_nrro_split(black_box(&pes), 400))
    });
}

criterion_group!(metrics, benches);
criterion_main!(metrics);
