//! What the board refuses, and how it says so: another major or schema hash (a
//! `Reject` naming both versions), and a contract it cannot run (Ts, Td, D).

use std::time::Duration;

use crate::rig::{hello, virtual_config, Rig, SESSION};
use dsa_protocol::{
    encode, peek_reject, Frame, ProtocolId, RejectReason, MAX_FRAME_LEN, SCHEMA_HASH,
};

/// A `Hello` datagram with its header claiming `major.minor` and `hash`, as
/// dsa-protocol's refusal tests patch them.
fn hello_claiming(major: u8, minor: u8, hash: u32) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let mut d = encode(&Frame::new(hello(SESSION, 25_000, 10_000, 3)), &mut buf)
        .unwrap()
        .to_vec();
    d[4] = major;
    d[5] = minor;
    d[6..10].copy_from_slice(&hash.to_le_bytes());
    d
}

fn reject_of(rig: &mut Rig, datagram: &[u8]) -> dsa_protocol::Reject {
    rig.host.send_to(datagram, rig.board).unwrap();
    let mut buf = [0u8; MAX_FRAME_LEN];
    let deadline = std::time::Instant::now() + crate::rig::WATCHDOG;
    loop {
        if let Some((len, _)) = rig.host.recv(&mut buf).unwrap() {
            return peek_reject(&buf[..len]).expect("a Reject");
        }
        assert!(std::time::Instant::now() < deadline, "watchdog: no Reject");
        rig.host.wait_readable(Duration::from_millis(5)).unwrap();
    }
}

#[test]
fn a_hello_of_another_major_or_schema_hash_is_refused_naming_both_versions() {
    let mut rig = Rig::start("versions", virtual_config(10));
    let r = reject_of(&mut rig, &hello_claiming(2, 3, SCHEMA_HASH));
    assert_eq!(r.reason(), Ok(RejectReason::MajorMismatch));
    assert_eq!(r.sender, ProtocolId::OURS);
    let theirs = ProtocolId {
        major: 2,
        minor: 3,
        schema_hash: SCHEMA_HASH,
    };
    assert_eq!(r.received, theirs);
    let r = reject_of(&mut rig, &hello_claiming(1, 0, 0xDEAD_BEEF));
    assert_eq!(r.reason(), Ok(RejectReason::SchemaMismatch));
    assert_eq!(r.sender, ProtocolId::OURS);
    assert_eq!(r.received.schema_hash, 0xDEAD_BEEF);
    // Nothing was accepted: an Arm of that session is an unknown session.
    rig.send(dsa_protocol::Message::Arm(dsa_protocol::Arm {
        session_id: SESSION,
    }));
    match rig.recv() {
        dsa_protocol::Message::Reject(r) => {
            assert_eq!(r.reason(), Ok(RejectReason::UnknownSession))
        }
        m => panic!("{m:?}"),
    }
    rig.stop();
    let (summary, rows) = rig.finish();
    assert!(rows.is_empty());
    assert_eq!(summary.pin.undecodable, 2);
    let reasons: Vec<_> = summary.refusals.iter().map(|r| r.reason).collect();
    assert_eq!(
        reasons,
        ["major-mismatch", "schema-mismatch", "unknown-session"]
    );
    assert_eq!(
        (
            summary.refusals[1].refusal.asked,
            summary.refusals[1].refusal.supported
        ),
        (0xDEAD_BEEF, u64::from(SCHEMA_HASH))
    );
}

#[test]
fn a_hello_asking_another_ts_td_or_too_long_a_delay_is_refused_with_its_reason() {
    let mut rig = Rig::start("contract", virtual_config(10));
    for (m, reason) in [
        (
            hello(SESSION, 20_000, 10_000, 3),
            RejectReason::TsUnsupported,
        ),
        (
            hello(SESSION, 25_000, 12_000, 3),
            RejectReason::TdUnsupported,
        ),
        (
            hello(SESSION, 25_000, 10_000, 9),
            RejectReason::DelayUnsupported,
        ),
    ] {
        rig.send(m);
        match rig.recv() {
            dsa_protocol::Message::Reject(r) => {
                assert_eq!((r.reason(), r.session_id), (Ok(reason), SESSION));
                assert_eq!((r.sender, r.received), (ProtocolId::OURS, ProtocolId::OURS));
            }
            m => panic!("{m:?}"),
        }
    }
    // The link test: every repeated Hello of one session gets its HelloAck.
    for _ in 0..5 {
        rig.send(hello(SESSION, 25_000, 10_000, 3));
        assert!(
            matches!(rig.recv(), dsa_protocol::Message::HelloAck(a) if a.session_id == SESSION)
        );
    }
    rig.stop();
    let (summary, _) = rig.finish();
    let named: Vec<_> = summary
        .refusals
        .iter()
        .map(|r| (r.reason, r.refusal.asked, r.refusal.supported))
        .collect();
    assert_eq!(
        named,
        [
            ("ts-unsupported", 20_000, 25_000),
            ("td-unsupported", 12_000, 10_000),
            ("delay-unsupported", 9, 8),
        ]
    );
    assert_eq!(summary.board.hello_acks, 5);
    assert_eq!(summary.ticks, 0);
}
