//! Cost of one 25 µs sample of the emulated drive: `Drive::step` + `Drive::sample` on the
//! default drive (paper's plant with its 3 resonances, RRO harmonics, NRRO, sensor noise
//! and ADC on), the work the plant process does per tick.
//!
//! Goal: under 300 ns. Measured on the 2-core development machine with
//! `cargo bench -p plant-node --bench plant_step -- --warm-up-time 1 --measurement-time 3`:
//! median 56.5 ns (mean 61.5 ns). The RRO costs no `sin` per sample: its phasors are
//! rotated and re-evaluated exactly from k every 1024 samples.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use plant_node::{Drive, DriveConfig};

fn plant_step(c: &mut Criterion) {
    let mut drive = Drive::new(&DriveConfig::default(), 1).expect("default drive is valid");
    let mut k = 0u32;
    c.bench_function("plant_step_default_drive", |b| {
        b.iter(|| {
            // A small varying command so nothing is constant-folded.
            k = k.wrapping_add(1);
            let u = f64::from(k & 0xff) * 1e-3;
            drive.step(black_box(u), black_box(-u));
            black_box(drive.sample())
        })
    });
}

criterion_group!(benches, plant_step);
criterion_main!(benches);
