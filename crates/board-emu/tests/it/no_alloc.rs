//! The board's tick allocates nothing: a counting global allocator around armed ticks of
//! the socket-free `Board` (sample out, a command in, the tick's end), with the D
//! pipeline, misses, a safe state and its recovery (counted on this test's thread only,
//! so the other tests of the binary may allocate meanwhile). The UDP adapter adds
//! bridge-link's endpoint, which allocates nothing per datagram (its own test).

use std::net::SocketAddr;

use board_emu::{Board, BoardSetup, Outbox};
use dsa_protocol::{encode, Arm, Command, Frame, Hello, Message, SoftwareVersion, MAX_FRAME_LEN};
use plant_node::task::TickStamps;
use plant_node::{Drive, DriveConfig};
use test_support::alloc;

test_support::count_allocations!();

fn datagram(m: Message, buf: &mut [u8; MAX_FRAME_LEN]) -> usize {
    encode(&Frame::new(m), buf).unwrap().len()
}

#[test]
fn armed_ticks_with_commands_misses_and_a_safe_state_allocate_nothing() {
    let host: SocketAddr = "127.0.0.1:4000".parse().unwrap();
    let mut b = Board::new(BoardSetup {
        drive: Drive::new(&DriveConfig::default(), 1).unwrap(),
        disturbances_from_sample: 0,
        board_id: *b"TEST-BOARD-00001",
        first_tick: u32::MAX - 50,
        watchdog_ticks: 200,
        virtual_clock: true,
    });
    let mut out = Outbox::new();
    let mut buf = [0u8; MAX_FRAME_LEN];
    let hello = Message::Hello(Hello {
        session_id: 9,
        ts_ns: 25_000,
        td_ns: 10_000,
        delay_periods: 3,
        software: SoftwareVersion::default(),
    });
    let len = datagram(hello, &mut buf);
    b.on_datagram(&buf, len, host, 0, &mut out);
    let len = datagram(Message::Arm(Arm { session_id: 9 }), &mut buf);
    b.on_datagram(&buf, len, host, 0, &mut out);
    out.drain().for_each(drop);
    assert!(b.armed());

    alloc::count_this_thread(true);
    alloc::set_counting(true);
    let before = alloc::thread_allocations();
    let mut acc = 0.0;
    for k in 0..5_000u64 {
        b.begin_tick(k * 25_000, &mut out);
        let tick = match out.drain().next() {
            Some((Message::Sample(s), _)) => s.tick,
            other => panic!("tick {k}: {other:?}"),
        };
        // Every command but a run of 6 (the 4th miss in a row coasts; commands bring
        // the drive back) and one answered twice.
        if !(1000..1006).contains(&k) {
            let c = Message::Command(Command {
                answers_tick: tick,
                for_tick: tick,
                u_vcm_v: 0.01,
                u_pzt_v: 0.0,
                host_rx_ns: 0,
                host_tx_ns: 0,
                flags: 0,
            });
            let len = datagram(c, &mut buf);
            b.on_datagram(&buf, len, host, k * 25_000 + 5_000, &mut out);
            if k == 2000 {
                b.on_datagram(&buf, len, host, k * 25_000 + 6_000, &mut out);
            }
        }
        let t = b.end_tick(TickStamps::default(), &mut out).expect("a tick");
        acc += t.u_vcm_applied_v;
        out.drain().for_each(drop);
    }
    let after = alloc::thread_allocations();
    assert!(acc.is_finite());
    let v = std::hint::black_box(vec![acc; 4]);
    assert!(alloc::thread_allocations() > after && v.len() == 4);
    assert_eq!(after - before, 0, "the board allocated in its ticks");
    let c = b.plant_counts();
    assert!(
        c.missed >= 6 && c.watchdog_trips == 1 && c.unexpected == 1,
        "{c:?}"
    );
}
