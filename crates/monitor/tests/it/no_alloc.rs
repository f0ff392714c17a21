//! Recording a message allocates nothing: a counting global allocator around the
//! recorder's `on_*` calls, with `end_batch` (joins, interval encoding, trace
//! reservation) between the batches, outside the count, as the receive loop calls it.
//! (Counted on this test's thread only, so the other tests may allocate meanwhile.)

use test_support::alloc;

use monitor::recorder::{Recorder, RecorderConfig};
use wire::{Command, PlantTruth, PositionSample, SeekRequest, ServoTelemetry, FLAG_LAST};

test_support::count_allocations!();

#[test]
fn recording_messages_allocates_nothing() {
    alloc::count_this_thread(true);
    alloc::set_counting(true);
    // 8 s at 40 kHz without a known length: the trace outgrows its first chunk (more
    // is reserved in end_batch), intervals close every second, and messages are lost and skipped now
    // and then, so that every path of the receive loop runs.
    let mut rec = Recorder::new(&RecorderConfig {
        ts_s: 25e-6,
        expected_samples: None,
        quiet_until_seq: None,
    })
    .unwrap();
    let mut counted = 0;
    let mut misses = 0;
    for batch in 0..400_u64 {
        let before = alloc::thread_allocations();
        if batch == 3 {
            rec.on_seek(&SeekRequest {
                request_id: 1,
                yr_um: 2.0,
                at_seq: 5000,
            });
        }
        for seq in batch * 800..(batch + 1) * 800 {
            let skipped = seq % 997 == 0;
            misses += u64::from(skipped);
            rec.on_sample(&PositionSample {
                seq,
                ts_ns: 25_000,
                flags: if seq == 319_999 { FLAG_LAST } else { 0 },
                ..Default::default()
            });
            if !skipped {
                rec.on_command(&Command {
                    seq,
                    skipped_total: misses,
                    ..Default::default()
                });
                if seq % 1009 != 0 {
                    rec.on_telemetry(&ServoTelemetry {
                        seq,
                        yr_um: if seq >= 5000 { 2.0 } else { 0.0 },
                        sample_published_ns: seq * 25_000,
                        received_ns: seq * 25_000 + 1_200,
                        compute_ns: 150,
                        skipped_total: misses,
                        ..Default::default()
                    });
                }
            }
            if seq % 1013 != 0 {
                rec.on_truth(&PlantTruth {
                    seq,
                    t_s: seq as f64 * 25e-6,
                    y_um: 0.001 * (seq % 13) as f64,
                    deadline_ns: seq * 25_000,
                    wake_ns: seq * 25_000 + 500,
                    lateness_ns: 500,
                    round_trip_ns: if skipped { 0 } else { 2_000 },
                    misses_total: misses,
                    miss: u32::from(skipped),
                    ..Default::default()
                });
            }
        }
        counted += alloc::thread_allocations() - before;
        rec.end_batch();
    }
    let rec = rec.finish();
    assert_eq!(rec.counts.ticks, 320_000);
    assert!(rec.rows.len() > monitor::recorder::TRACE_CHUNK_ROWS);
    assert!(rec.counts.monitor_lost_total() > 0, "losses were exercised");
    // The counter works: a heap allocation is seen.
    let before = alloc::thread_allocations();
    let v = std::hint::black_box(vec![1_u8; 4]);
    assert!(alloc::thread_allocations() > before && v.len() == 4);
    assert_eq!(counted, 0, "{counted} allocations while recording messages");
}
