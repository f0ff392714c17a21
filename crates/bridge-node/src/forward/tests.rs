//! The forwarder without sockets: seqs across the wrap, late commands, held ticks, the
//! leaky counter, the deadlines of backlogged samples.

use super::*;
use bridge_link::LeakyConfig;
use dsa_protocol::messages::STATUS_ARMED;

fn fwd(last: Option<u64>) -> Forwarder {
    let c = Contract {
        ts_ns: 25_000,
        td_ns: 10_000,
        delay_periods: 2,
        session_id: 0xABCD,
    };
    Forwarder::new(
        c,
        false,
        5_000,
        last,
        LeakyCounter::new(LeakyConfig::default()).unwrap(),
    )
}

fn sample(tick: u32, status: u32) -> Sample {
    Sample {
        tick,
        latch_time_ns: 0,
        y_meas_um: tick as f64 * 0.5,
        status,
        last_tick_applied: 0,
        miss_count: 0,
        error_count: 0,
    }
}

#[test]
fn ticks_become_seqs_across_the_wrap_and_gaps_are_counted_as_lost() {
    let mut f = fwd(None);
    let first = u32::MAX - 1;
    let a = f.on_sample(&sample(first, STATUS_ARMED), 100).unwrap();
    assert_eq!((a.sample.seq, a.sample.delay_periods), (0, 2));
    assert_eq!(a.sample.plant_run_id, 0xABCD);
    assert!(a.truth_before.is_none());
    let b = f.on_sample(&sample(u32::MAX, STATUS_ARMED), 200).unwrap();
    assert_eq!(b.sample.seq, 1);
    // 0 and 1 lost: ticks MAX → 2 is a step of 3.
    let c = f.on_sample(&sample(2, STATUS_ARMED), 300).unwrap();
    assert_eq!(c.sample.seq, 4);
    assert_eq!(f.tick_of(4), 2);
    assert!(
        f.on_sample(&sample(1, STATUS_ARMED), 400).is_none(),
        "stale"
    );
    let n = f.counts();
    assert_eq!((n.samples, n.lost_samples, n.stale_samples), (3, 2, 1));
    assert_eq!(n.leaky_errors, 3);
}

#[test]
fn a_command_maps_back_to_its_tick_and_late_ones_are_counted() {
    let mut f = fwd(None);
    f.on_sample(&sample(10, STATUS_ARMED), 1_000).unwrap();
    f.published(0, 1_100);
    // Budget: Td + 2 Ts − 5 µs median round trip = 55 µs after the arrival.
    let c = wire::Command {
        seq: 0,
        u_vcm_v: 0.25,
        ..Default::default()
    };
    let frame = f.on_command(&c, 2_000).unwrap();
    assert_eq!((frame.answers_tick, frame.for_tick), (10, 10));
    assert_eq!(
        (frame.host_rx_ns, frame.host_tx_ns, frame.u_vcm_v),
        (1_000, 2_000, 0.25)
    );
    assert_eq!(f.counts().commands_late, 0);
    f.on_command(&c, 1_000 + 55_001).unwrap();
    assert_eq!(f.counts().commands_late, 1);
    let unknown = wire::Command {
        seq: 7,
        ..Default::default()
    };
    assert!(f.on_command(&unknown, 0).is_none());
    assert_eq!(f.counts().commands_unmapped, 1);
    // The next sample says tick 10 was held: its truth is a miss with the round trip.
    let next = f
        .on_sample(&sample(11, STATUS_ARMED | STATUS_HELD), 26_000)
        .unwrap();
    let t = next.truth_before.unwrap();
    assert_eq!((t.seq, t.miss, t.round_trip_ns), (0, 1, 900));
    // And the servo is told, as the emulated drive tells it.
    assert_eq!(next.sample.flags & wire::FLAG_HELD, wire::FLAG_HELD);
    assert!(t.y_um.is_nan() && t.u_vcm_applied_v.is_nan(), "no physics");
    assert_eq!(t.y_meas_um, 5.0);
}

#[test]
fn the_board_safe_state_reaches_the_servo_and_the_last_sample_is_marked() {
    let mut f = fwd(Some(1));
    let a = f.on_sample(&sample(0, STATUS_ARMED), 0).unwrap();
    assert_eq!(
        (a.sample.safe_state, a.sample.flags & FLAG_LAST),
        (SAFE_NONE, 0)
    );
    let status = STATUS_ARMED | STATUS_SAFE_STATE | (wire::SAFE_RETRACT << 8);
    let b = f.on_sample(&sample(1, status), 0).unwrap();
    assert_eq!(b.sample.safe_state, wire::SAFE_RETRACT);
    assert_eq!(b.sample.flags & FLAG_LAST, FLAG_LAST);
    assert_eq!(safe_state_of(STATUS_SAFE_STATE), SAFE_COAST);
    assert_eq!(
        safe_state_of(15 << 8),
        SAFE_NONE,
        "an unknown code is ignored"
    );
}

#[test]
fn repeated_errors_trip_the_leaky_counter_at_hm2_eths_limit() {
    let mut f = fwd(None);
    f.on_sample(&sample(0, STATUS_ARMED), 0).unwrap();
    // Each refused datagram is +2; the limit 10 is reached at the fifth.
    for n in 1..=4 {
        assert!(!f.refused(), "{n}");
    }
    assert!(f.refused());
    assert!(f.leaky().is_tripped());
    f.request_safe_state();
    let c = wire::Command::default();
    assert_eq!(f.on_command(&c, 1).unwrap().flags, FLAG_SAFE_STATE_REQUEST);
}

#[test]
fn a_backlogged_sample_keeps_its_latchs_deadline_and_a_late_latch_moves_it() {
    // The board latches tick k at 1 s + k·Ts on its clock; the host's clock reads
    // 7 ms more, and the link takes 4 µs (6 µs for one sample that queued a little).
    let mut f = fwd(None);
    let latch = |k: u64| 1_000_000_000 + k * 25_000;
    let host = |k: u64| latch(k) + 7_000_000;
    let s = |f: &mut Forwarder, k: u64, rx_ns: u64| {
        let mut m = sample(k as u32, STATUS_ARMED);
        m.latch_time_ns = latch(k);
        f.on_sample(&m, rx_ns).unwrap();
    };
    s(&mut f, 0, host(0) + 6_000);
    s(&mut f, 1, host(1) + 4_000);
    s(&mut f, 2, host(2) + 4_000);
    // Budget after arrival: Td + 2 Ts − the 5 µs median round trip = 55 µs.
    assert_eq!(f.command_deadline_ns(2), host(2) + 4_000 + 55_000);
    assert_eq!(
        f.command_deadline_ns(0),
        host(0) + 4_000 + 55_000,
        "the fastest arrival places every latch"
    );
    // Ticks 3..=5 wait in the socket while the bridge is off its CPU for 150 µs: read
    // at once afterwards, their deadlines are their latches', two of them past.
    let back = host(5) + 40_000;
    for k in 3..=5 {
        s(&mut f, k, back);
    }
    for k in 3..=5 {
        assert_eq!(f.command_deadline_ns(k), host(k) + 4_000 + 55_000);
    }
    assert!(f.command_deadline_ns(3) < back && f.command_deadline_ns(5) > back);
    // A command sent after its deadline is counted late; one in time is not.
    let c = |seq| wire::Command {
        seq,
        ..Default::default()
    };
    f.on_command(&c(3), back + 1).unwrap();
    f.on_command(&c(5), back + 1).unwrap();
    assert_eq!(f.counts().commands_late, 1);
    // A board that itself latched tick 6 late by 30 µs gives it 30 µs more.
    let mut m = sample(6, STATUS_ARMED);
    m.latch_time_ns = latch(6) + 30_000;
    f.on_sample(&m, host(6) + 34_000).unwrap();
    assert_eq!(f.command_deadline_ns(6), host(6) + 30_000 + 4_000 + 55_000);
    assert_eq!(f.command_deadline_ns(99), 0, "no such sample");
}
