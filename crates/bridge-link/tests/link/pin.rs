//! Pinning through real sockets.

use std::time::Duration;

use bridge_link::{Endpoint, PinCounts, PinFilter, Verdict};
use dsa_protocol::{Arm, Frame, Message, Reset, MAX_FRAME_LEN};

use crate::rig::{hello, loopback, sample, until};

/// Sends `messages` from `from` to `to`.
fn send_all(from: &Endpoint, to: &Endpoint, messages: &[Message]) {
    let mut buf = [0u8; MAX_FRAME_LEN];
    for m in messages {
        from.send_frame(&Frame::new(*m), &mut buf, to.local_addr())
            .unwrap();
    }
}

/// Classifies everything arriving at `ep` until `n` datagrams have been.
fn classify_n(ep: &Endpoint, filter: &mut PinFilter, n: u64) -> Vec<Frame> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let mut accepted = Vec::new();
    until("every datagram classified", || {
        let _ = ep.wait_readable(Duration::from_millis(10));
        while let Some((len, from)) = ep.recv(&mut buf).unwrap() {
            if let Verdict::Accepted(f) = filter.classify_received(&buf, len, from) {
                accepted.push(f);
            }
        }
        filter.counts().total() >= n
    });
    accepted
}

#[test]
fn a_third_socket_sending_valid_frames_changes_nothing_but_the_foreign_counter() {
    let host = loopback();
    let board = loopback();
    let stranger = loopback();
    let session = 0xC0FFEE;
    let board_frames: Vec<Message> = (0..50).map(sample).collect();
    // The stranger sends what a real board would, with the right session.
    let stranger_frames = [
        sample(3),
        hello(session),
        Message::Arm(Arm {
            session_id: session,
        }),
        Message::Reset(Reset {
            session_id: session,
        }),
        sample(4),
    ];

    let mut clean = PinFilter::new();
    clean.arm(board.local_addr(), session);
    send_all(&board, &host, &board_frames);
    let alone = classify_n(&host, &mut clean, 50);

    let mut noisy = PinFilter::new();
    noisy.arm(board.local_addr(), session);
    for chunk in board_frames.chunks(10) {
        send_all(&board, &host, chunk);
        send_all(&stranger, &host, &stranger_frames);
    }
    let with_stranger = classify_n(&host, &mut noisy, 75);

    assert_eq!(
        with_stranger, alone,
        "the board's frames, all of them, in order"
    );
    assert_eq!(
        clean.counts(),
        PinCounts {
            accepted: 50,
            ..PinCounts::default()
        }
    );
    assert_eq!(
        noisy.counts(),
        PinCounts {
            accepted: 50,
            foreign_peer: 25,
            ..PinCounts::default()
        }
    );
}

#[test]
fn the_pinned_peer_with_another_session_is_counted_as_a_foreign_session() {
    let host = loopback();
    let board = loopback();
    let mut filter = PinFilter::new();
    filter.arm(board.local_addr(), 1);
    send_all(
        &board,
        &host,
        &[Message::Arm(Arm { session_id: 2 }), sample(1)],
    );
    board.send_to(b"not a frame", host.local_addr()).unwrap();
    let accepted = classify_n(&host, &mut filter, 3);
    assert_eq!(accepted.len(), 1);
    assert_eq!(
        filter.counts(),
        PinCounts {
            accepted: 1,
            foreign_session: 1,
            undecodable: 1,
            ..PinCounts::default()
        }
    );
}
