//! Sweep throughput, in cases per second on one core: the 40 lengths × 3 modes
//! over 20 ms seeks (40 samples at rest, 800 recorded), each case building its own loop.
//! `launch sweep` runs the cases of a sweep on every core (rayon); this measures one.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use indicatif::ProgressBar;
use lab::sweep::grid::{Directions, LengthsFile, Plan, SweepFile};
use lab::sweep::run::run_cases;

fn sweep(c: &mut Criterion) {
    let file = SweepFile {
        lengths: LengthsFile {
            table1: Some(false),
            directions: Some(Directions::Forward),
            ..LengthsFile::default()
        },
        record_ms: Some(20.0),
        ..SweepFile::default()
    };
    let plan = Plan::resolve(&file).expect("the grid resolves");
    let cases: Vec<usize> = (0..plan.grid.cases).collect();
    assert_eq!(cases.len(), 40 * 3);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("one worker thread");
    let mut g = c.benchmark_group("sweep");
    g.throughput(Throughput::Elements(cases.len() as u64));
    g.sample_size(10);
    g.bench_function("40_lengths_3_modes_20ms_one_core", |b| {
        b.iter(|| {
            one.install(|| run_cases(&plan, &cases, &ProgressBar::hidden()))
                .expect("every case runs")
        })
    });
    g.finish();
}

criterion_group!(benches, sweep);
criterion_main!(benches);
