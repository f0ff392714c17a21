//! Once armed, the board is pinned to its host's address and session: a third socket's
//! datagrams, valid frames of the right session, change nothing but the foreign count.

use std::time::Duration;

use crate::rig::{command_for, hello, in_process, physics, virtual_config, Rig, SESSION, WATCHDOG};
use bridge_link::{Endpoint, EndpointConfig};
use dsa_protocol::messages::FLAG_SAFE_STATE_REQUEST;
use dsa_protocol::{Arm, Disarm, Frame, Message, RejectReason, Reset, Stats, MAX_FRAME_LEN};

#[test]
fn a_third_sockets_frames_of_the_right_session_change_nothing_but_the_foreign_count() {
    const N: u64 = 120;
    let mut rig = Rig::start("pinning", virtual_config(N));
    rig.hello_arm(3);
    let stranger = Endpoint::bind(&EndpointConfig::default()).unwrap();
    let mut out = [0u8; MAX_FRAME_LEN];
    let mut sent = 0u64;
    let mut n = 0u64;
    while !rig.finished() {
        let Some(Message::Sample(s)) = rig.recv_within(Duration::from_millis(20)) else {
            continue;
        };
        if n == 50 {
            // Before the host's answer to sample 50, so the board reads them first.
            let frames = [
                crate::rig::command(s.tick, 3.0, 1.0, 0),
                crate::rig::command(s.tick.wrapping_sub(2), -3.0, 0.0, 0),
                crate::rig::command(s.tick, 0.0, 0.0, FLAG_SAFE_STATE_REQUEST),
                Message::Arm(Arm {
                    session_id: SESSION,
                }),
                Message::Reset(Reset {
                    session_id: SESSION,
                }),
                Message::Disarm(Disarm {
                    session_id: SESSION,
                }),
                Message::Stats(Stats {
                    tick: s.tick,
                    received: 0,
                    dropped: 0,
                    late: 0,
                    duplicate: 0,
                    out_of_order: 0,
                    bad: 0,
                    rtt_mean_ns: 0,
                    rtt_max_ns: 0,
                    clock_offset_ns: 0,
                }),
                hello(SESSION, 25_000, 10_000, 3),
            ];
            for f in frames {
                stranger
                    .send_frame(&Frame::new(f), &mut out, rig.board)
                    .unwrap();
                sent += 1;
            }
        }
        rig.send(command_for(&s, n));
        if n == 70 {
            // The board counted them all in its error count long since.
            assert_eq!(u64::from(s.error_count), sent);
        }
        n += 1;
    }
    // The stranger's Hello got a Busy, and nothing else came back to it.
    let mut buf = [0u8; MAX_FRAME_LEN];
    let start = std::time::Instant::now();
    let reply = loop {
        if let Some((len, _)) = stranger.recv(&mut buf).unwrap() {
            break dsa_protocol::decode(&buf[..len]).unwrap().message;
        }
        assert!(start.elapsed() < WATCHDOG, "watchdog: no Busy");
        stranger.wait_readable(Duration::from_millis(5)).unwrap();
    };
    assert!(matches!(reply, Message::Reject(r) if r.reason() == Ok(RejectReason::Busy)));
    assert!(stranger.recv(&mut buf).unwrap().is_none());
    let (summary, rows) = rig.finish();
    assert_eq!(summary.pin.foreign_peer, sent);
    assert_eq!(
        (summary.pin.foreign_session, summary.pin.undecodable),
        (0, 0)
    );
    assert_eq!(
        (summary.late, summary.unexpected, summary.missed),
        (0, 0, 0)
    );
    assert!(summary.faults.is_empty(), "{:?}", summary.faults);
    assert_eq!(summary.board.host_requests, 0);
    let oracle = in_process(3, N);
    for (k, (got, want)) in rows.iter().zip(&oracle).enumerate() {
        assert_eq!(physics(got), physics(want), "tick {k} differs");
    }
}
