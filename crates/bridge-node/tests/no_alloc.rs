//! The bridge's per-tick work allocates nothing: a counting global allocator around a
//! run of board samples in and servo commands out through the `Forwarder` (its own test
//! binary, so no other test allocates concurrently). The adapter around it adds the
//! transports' calls: iceoryx2 allocates once in every `loan_uninit` (see plant-node's
//! `node_no_alloc` test), and bridge-link's endpoint allocates nothing per datagram (its
//! own test).

use bridge_link::{LeakyConfig, LeakyCounter};
use bridge_node::forward::{Contract, Forwarder};
use dsa_protocol::messages::{STATUS_ARMED, STATUS_HELD};
use dsa_protocol::Sample;
use test_support::alloc;

test_support::count_allocations!();

#[test]
fn samples_commands_truths_and_refusals_allocate_nothing() {
    alloc::count_this_thread(true);
    alloc::set_counting(true);
    let contract = Contract {
        ts_ns: 25_000,
        td_ns: 10_000,
        delay_periods: 3,
        session_id: 42,
    };
    let leaky = LeakyCounter::new(LeakyConfig {
        limit: 1000,
        ..LeakyConfig::default()
    })
    .unwrap();
    let mut f = Forwarder::new(contract, false, 5_000, Some(9_999), leaky);
    let before = alloc::thread_allocations();
    let mut acc = 0u64;
    // From just below the wrap, with a lost sample, a held tick and a refused datagram
    // now and then: every branch of the per-tick work.
    let first = u32::MAX - 100;
    let mut tick = first;
    for k in 0..10_000u64 {
        tick = tick.wrapping_add(if k % 977 == 5 { 2 } else { 1 });
        let s = Sample {
            tick,
            latch_time_ns: k * 25_000,
            y_meas_um: 0.001 * (k % 89) as f64,
            status: STATUS_ARMED | if k % 613 == 7 { STATUS_HELD } else { 0 },
            last_tick_applied: tick.wrapping_sub(3),
            miss_count: 0,
            error_count: 0,
        };
        let now = k * 25_000;
        if let Some(fresh) = f.on_sample(&s, now) {
            f.published(fresh.sample.seq, now + 300);
            let c = wire::Command {
                seq: fresh.sample.seq,
                u_vcm_v: 0.1,
                ..Default::default()
            };
            if let Some(frame) = f.on_command(&c, now + 2_000) {
                acc += u64::from(frame.for_tick);
            }
            acc += f.servo_round_trip_ns(c.seq, now + 2_000).unwrap_or(0);
            acc += fresh.truth_before.map_or(0, |t| t.seq);
        }
        if k % 1013 == 3 {
            f.refused();
        }
    }
    acc += f.last_truth().map_or(0, |t| t.seq);
    let after = alloc::thread_allocations();
    assert!(acc > 0);
    // The counter works: a heap allocation right after is seen.
    let v = std::hint::black_box(vec![acc; 4]);
    assert!(alloc::thread_allocations() > after && v.len() == 4);
    assert_eq!(after - before, 0, "the forwarder allocated per tick");
    let c = f.counts();
    assert!(
        c.lost_samples > 0 && c.board_held > 0 && c.refused_datagrams > 0,
        "{c:?}"
    );
}
