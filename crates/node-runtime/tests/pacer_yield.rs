//! The pacer's yielding wait, alone in its own test binary: the unit tests pin spinning
//! threads to every CPU (the doctor's probes), which would take the turns this test
//! counts.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

use node_runtime::pacer::TickPacer;
use node_runtime::rt::{apply, RtArgs};

/// Ticks of each pacer here (100 ms at 40 kHz): long enough that a host busy with other
/// work still leaves some waits with time before their deadline.
const TICKS: u64 = 4_000;

fn pin(cpu: usize) {
    apply(&RtArgs {
        cpu: Some(cpu),
        ..Default::default()
    });
}

/// Runs `TICKS` waits of `p` on CPU 0 beside a neighbour pinned there that counts its
/// turns and yields after each; gives the pacer back with the ticks on which the
/// neighbour had a turn.
fn beside_a_neighbour(p: TickPacer) -> (TickPacer, u64) {
    let done = Arc::new(AtomicBool::new(false));
    let turns = Arc::new(AtomicU64::new(0));
    let neighbour = {
        let (done, turns) = (done.clone(), turns.clone());
        std::thread::spawn(move || {
            pin(0);
            while !done.load(Ordering::Relaxed) {
                turns.fetch_add(1, Ordering::Relaxed);
                std::thread::yield_now();
            }
        })
    };
    let seen = turns.clone();
    let pacer = std::thread::spawn(move || {
        pin(0);
        let mut p = p;
        let (mut last, mut ticks_with_a_turn) = (seen.load(Ordering::Relaxed), 0);
        for k in 0..TICKS {
            let t = p.wait(k);
            assert!(t.wake_ns >= t.deadline_ns, "tick {k}");
            let now = seen.load(Ordering::Relaxed);
            ticks_with_a_turn += u64::from(now > last);
            last = now;
        }
        (p, ticks_with_a_turn)
    });
    let out = pacer.join().unwrap();
    done.store(true, Ordering::Relaxed);
    neighbour.join().unwrap();
    out
}

#[test]
fn a_yielding_pacer_hands_the_cpu_over_between_ticks_and_still_wakes_on_time() {
    // Every wake at or after its deadline (asserted inside), on any host. A yielding
    // pacer gives the CPU up on the waits that have time before deadline − margin, a
    // spinning one on none: counted by the pacer itself, so the verdict does not depend
    // on what else the host runs. How often the neighbour got its turn is the host's
    // (on a quiet 2-core VM nearly every tick, against 4 of 400 with a spinning pacer; with
    // a second build on both cores 5 of 400): printed, not asserted.
    let (yielding, turns_yielding) =
        beside_a_neighbour(TickPacer::starting_in(25_000, 50_000, 1_000_000).yielding(Some(3_000)));
    let (spinning, turns_spinning) =
        beside_a_neighbour(TickPacer::starting_in(25_000, 50_000, 1_000_000));
    println!(
        "the neighbour had a turn before {turns_yielding} of {TICKS} ticks beside the \
         yielding pacer, {turns_spinning} beside the spinning one"
    );
    assert_eq!(yielding.waits(), TICKS);
    assert_eq!(spinning.yielded(), 0);
    assert!(
        yielding.yielded() > 0 && yielding.yielded() <= TICKS,
        "the yielding pacer yielded on {} of {TICKS} waits",
        yielding.yielded()
    );
}
