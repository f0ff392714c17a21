//! The pacer's yielding wait, alone in its own test binary: the unit tests pin spinning
//! threads to every CPU (the doctor's probes), which would take the turns this test
//! counts.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

use node_runtime::pacer::TickPacer;
use node_runtime::rt::{apply, RtArgs};

#[test]
fn a_yielding_pacer_hands_the_cpu_over_between_ticks_and_still_wakes_on_time() {
    // A neighbour pinned to the same CPU that counts its turns and yields after each:
    // with the pacer yielding between ticks it gets a turn in the gap before nearly
    // every tick; a pacer that spun would leave it the CPU only once a scheduler slice
    // (a few times in these 10 ms: 4 of 400 ticks here), and most ticks would see no
    // turn. Every wake is still at or after its deadline.
    let cpu = 0;
    let pin = |cpu| {
        apply(&RtArgs {
            cpu: Some(cpu),
            ..Default::default()
        })
    };
    let done = Arc::new(AtomicBool::new(false));
    let turns = Arc::new(AtomicU64::new(0));
    let neighbour = {
        let (done, turns) = (done.clone(), turns.clone());
        std::thread::spawn(move || {
            pin(cpu);
            while !done.load(Ordering::Relaxed) {
                turns.fetch_add(1, Ordering::Relaxed);
                std::thread::yield_now();
            }
        })
    };
    let seen = turns.clone();
    let pacer_thread = std::thread::spawn(move || {
        pin(cpu);
        let mut p = TickPacer::starting_in(25_000, 50_000, 1_000_000).yielding(Some(3_000));
        let (mut last, mut ticks_with_a_turn) = (seen.load(Ordering::Relaxed), 0);
        for k in 0..400 {
            let t = p.wait(k);
            assert!(t.wake_ns >= t.deadline_ns, "tick {k}");
            let now = seen.load(Ordering::Relaxed);
            ticks_with_a_turn += u32::from(now > last);
            last = now;
        }
        ticks_with_a_turn
    });
    let ticks_with_a_turn = pacer_thread.join().unwrap();
    done.store(true, Ordering::Relaxed);
    neighbour.join().unwrap();
    assert!(
        ticks_with_a_turn >= 200,
        "the neighbour had a turn before {ticks_with_a_turn} of 400 ticks"
    );
}
