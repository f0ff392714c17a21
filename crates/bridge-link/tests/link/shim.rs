//! The fault shim through real sockets: what a test of a bridge relies on.

use std::collections::BTreeSet;

use bridge_link::shim::{Action, Blackout, Direction, Faults, ShimReport, WrongVersion};
use dsa_protocol::{
    decode, encode, DecodeError, Frame, Message, ProtocolId, Reject, RejectReason, MAX_FRAME_LEN,
};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::rig::{command_ticks, loopback, sample, until, Rig};

/// The datagrams (by arrival index) a direction's stream drops at `rate`: the first of
/// the seven documented draws per datagram below the rate.
fn oracle_drops(seed: u64, stream: u64, rate: f64, n: u64) -> BTreeSet<u64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    (0..n)
        .filter(|_| {
            let first = rng.gen::<f64>();
            for _ in 0..5 {
                rng.gen::<f64>();
            }
            rng.next_u32();
            first < rate
        })
        .collect()
}

fn dropped_commands(report: &ShimReport) -> BTreeSet<u32> {
    report
        .entries(Direction::HostToBoard, |a| *a == Action::Dropped)
        .filter_map(|e| e.frame_tick)
        .collect()
}

fn drop_commands(seed: u64) -> (ShimReport, Vec<Vec<u8>>) {
    let mut rig = Rig::new(|c| {
        c.seed = seed;
        c.host_to_board.drop = 0.2;
    });
    rig.run(0..300);
    let (report, _, at_board) = rig.stop();
    (report, at_board)
}

#[test]
fn exactly_the_commands_the_shim_dropped_never_reached_the_board() {
    let (report, at_board) = drop_commands(11);
    let received: BTreeSet<u32> = command_ticks(&at_board).into_iter().collect();
    let dropped = dropped_commands(&report);
    assert!(received.is_disjoint(&dropped));
    let all: BTreeSet<u32> = received.union(&dropped).copied().collect();
    assert_eq!(all, (0..300).collect());
    let c = report.counts.host_to_board;
    assert_eq!(c.received, 301, "the Hello and 300 commands");
    // The drops are the seed's documented draws: seq 0 is the Hello, seq k + 1 the
    // command of tick k.
    let expected = oracle_drops(11, 0, 0.2, 301);
    let expected_commands: BTreeSet<u32> = expected
        .iter()
        .filter(|&&s| s > 0)
        .map(|&s| s as u32 - 1)
        .collect();
    assert_eq!(dropped, expected_commands);
    let logged: BTreeSet<u64> = report
        .entries(Direction::HostToBoard, |a| *a == Action::Dropped)
        .map(|e| e.seq)
        .collect();
    assert_eq!(logged, expected);
    assert_eq!(c.dropped, expected.len() as u64);
    assert!(c.balances(), "{}", report.counts);
    assert_eq!(report.counts.board_to_host.forwarded, 300);
}

#[test]
fn another_seed_drops_other_commands() {
    let (a, _) = drop_commands(11);
    let (b, _) = drop_commands(12);
    assert_ne!(dropped_commands(&a), dropped_commands(&b));
    assert_eq!(
        b.counts.host_to_board.dropped,
        oracle_drops(12, 0, 0.2, 301).len() as u64
    );
}

fn everything(seed: u64) -> (ShimReport, Vec<Vec<u8>>, Vec<Vec<u8>>) {
    let faults = Faults {
        drop: 0.05,
        corrupt: 0.05,
        wrong_hello: 0.0,
        wrong_hello_as: WrongVersion::default(),
        delay: 0.05,
        delay_ticks: 2,
        reorder: 0.05,
        duplicate: 0.05,
        blackout: Some(Blackout {
            start_tick: 100,
            ticks: 7,
        }),
    };
    // The command blackout after the sample one: commands of blacked-out samples are
    // never sent, so the same span would find no command to drop.
    let later = Some(Blackout {
        start_tick: 150,
        ticks: 7,
    });
    let mut rig = Rig::new(|c| {
        c.seed = seed;
        c.host_to_board = Faults {
            blackout: later,
            ..faults
        };
        c.board_to_host = faults;
        c.log_forwarded = true;
    });
    rig.run(0..250);
    rig.stop()
}

#[test]
fn one_seed_gives_the_same_log_and_the_same_datagrams_twice() {
    let (a, a_host, a_board) = everything(7);
    let (b, b_host, b_board) = everything(7);
    assert_eq!(a.log, b.log);
    assert_eq!(a.counts, b.counts);
    assert_eq!((a_host, a_board), (b_host, b_board));
    for d in Direction::BOTH {
        let c = a.counts.of(d);
        assert!(c.balances(), "{}", a.counts);
        assert!(
            c.dropped > 0 && c.corrupted > 0 && c.delayed > 0,
            "{}",
            a.counts
        );
        assert!(
            c.reordered > 0 && c.duplicated > 0 && c.blacked_out > 0,
            "{}",
            a.counts
        );
    }
    let (c, _, _) = everything(8);
    assert_ne!(a.log, c.log);
}

#[test]
fn a_command_delayed_two_ticks_reaches_the_board_after_it_sent_sample_k_plus_2() {
    let mut rig = Rig::new(|c| {
        c.host_to_board.delay = 1.0;
        c.host_to_board.delay_ticks = 2;
    });
    rig.run(0..21);
    let seen = rig.board_seen_at_sample.clone();
    let (report, _, at_board) = rig.stop();
    // Sample k + 2 released command k (and sample 2 the Hello, which came before any
    // clock and so counted from sample 0): 19 commands by the end of sample 20.
    assert_eq!(command_ticks(&at_board), (0..19).collect::<Vec<u32>>());
    // When the board sent sample k it held nothing before k = 3, then the Hello and the
    // commands 0..=k-3.
    for (k, &had) in seen.iter().enumerate() {
        let expected = if k < 3 { 0 } else { k - 1 };
        assert_eq!(
            had, expected,
            "datagrams at the board when it sent sample {k}"
        );
    }
    let released: Vec<(Option<u32>, Option<u32>)> = report
        .entries(Direction::HostToBoard, |a| *a == Action::Released)
        .filter(|e| e.frame_tick.is_some())
        .map(|e| (e.tick, e.frame_tick))
        .collect();
    assert_eq!(
        released,
        (0..19).map(|k| (Some(k + 2), Some(k))).collect::<Vec<_>>()
    );
}

#[test]
fn a_blackout_drops_exactly_the_samples_of_its_span() {
    let mut rig = Rig::new(|c| {
        c.board_to_host.blackout = Some(Blackout {
            start_tick: 30,
            ticks: 12,
        })
    });
    rig.run(0..80);
    let (report, at_host, _) = rig.stop();
    let ticks: Vec<u32> = at_host
        .iter()
        .map(|d| match decode(d) {
            Ok(Frame {
                message: Message::Sample(s),
                ..
            }) => s.tick,
            other => panic!("not a sample: {other:?}"),
        })
        .collect();
    assert_eq!(
        ticks,
        (0..80)
            .filter(|k| !(30..42).contains(k))
            .collect::<Vec<_>>()
    );
    assert_eq!(report.counts.board_to_host.blacked_out, 12);
    let blacked: Vec<u32> = report
        .entries(Direction::BoardToHost, |a| *a == Action::BlackedOut)
        .filter_map(|e| e.frame_tick)
        .collect();
    assert_eq!(blacked, (30..42).collect::<Vec<_>>());
}

#[test]
fn corrupted_frames_reach_the_board_and_fail_decode() {
    let mut rig = Rig::new(|c| {
        c.seed = 3;
        c.host_to_board.corrupt = 0.3;
    });
    rig.run(0..100);
    let (report, _, at_board) = rig.stop();
    let refused = at_board.iter().filter(|d| decode(d).is_err()).count();
    assert_eq!(refused as u64, report.counts.host_to_board.corrupted);
    assert!(refused > 0);
    for d in at_board.iter().filter(|d| decode(d).is_err()) {
        assert!(matches!(decode(d), Err(DecodeError::BadMagic { .. })));
    }
}

#[test]
fn a_board_refuses_the_wrong_hello_and_the_host_reads_both_versions() {
    let mut rig = Rig::new(|c| {
        c.host_to_board.wrong_hello = 1.0;
        c.host_to_board.wrong_hello_as = WrongVersion::Major(2);
    });
    // The Hello the rig sent first reached the board claiming major 2.
    let err = decode(&rig.at_board[0]).unwrap_err();
    let DecodeError::MajorMismatch { found, expected } = err else {
        panic!("{err:?}")
    };
    assert_eq!((found.major, expected), (2, ProtocolId::OURS));
    // The board answers as PROTOCOL.md says; the host reads the Reject through the shim.
    let session = u64::from_le_bytes(rig.at_board[0][12..20].try_into().unwrap());
    assert_eq!(session, 0x5E55, "the body is the host's");
    let reject = Message::Reject(Reject {
        session_id: session,
        reason_code: RejectReason::MajorMismatch as u16,
        sender: ProtocolId::OURS,
        received: found,
    });
    rig.board_sends(reject);
    let (_, at_host, _) = rig.stop();
    let Ok(Frame {
        message: Message::Reject(r),
        ..
    }) = decode(&at_host[0])
    else {
        panic!()
    };
    assert_eq!((r.sender.major, r.received.major), (1, 2));
    assert_eq!(r.reason(), Ok(RejectReason::MajorMismatch));
}

#[test]
fn a_stranger_on_the_board_side_is_counted_and_not_forwarded() {
    let mut rig = Rig::new(|_| {});
    let stranger = loopback();
    let mut buf = [0u8; MAX_FRAME_LEN];
    let datagram = encode(&Frame::new(sample(9)), &mut buf).unwrap().to_vec();
    stranger
        .send_to(&datagram, rig.shim.board_side_addr())
        .unwrap();
    until("the shim counts the stranger", || {
        rig.shim.counts().foreign == 1
    });
    rig.run(0..3);
    let (report, at_host, _) = rig.stop();
    assert_eq!(at_host.len(), 3);
    assert_eq!(report.counts.board_to_host.received, 3);
}
