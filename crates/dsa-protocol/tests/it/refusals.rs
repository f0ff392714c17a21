//! What decode refuses, in which order, and what it says: each test breaks two checks at
//! once and expects the earlier one to be named, with the values found and expected.

use dsa_protocol::{
    decode, encode, peek_reject, Arm, DecodeError, EncodeError, Frame, Kind, Message, ProtocolId,
    Reject, RejectReason, MAGIC, MAX_FRAME_LEN, PROTOCOL_MINOR, SCHEMA_HASH,
};

/// An `Arm` datagram of this version.
fn arm() -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let frame = Frame::new(Message::Arm(Arm { session_id: 7 }));
    encode(&frame, &mut buf).expect("encodes").to_vec()
}

/// `datagram` with another major (byte 4) and schema hash (bytes 6..10).
fn with_id(mut datagram: Vec<u8>, major: u8, minor: u8, hash: u32) -> Vec<u8> {
    datagram[4] = major;
    datagram[5] = minor;
    datagram[6..10].copy_from_slice(&hash.to_le_bytes());
    datagram
}

#[test]
fn shorter_than_a_header_is_refused_by_length_first() {
    assert_eq!(
        decode(&[]),
        Err(DecodeError::TooShort {
            len: 0,
            header_len: 12
        })
    );
    // 11 bytes of an otherwise good header: still the length.
    assert_eq!(
        decode(&arm()[..11]),
        Err(DecodeError::TooShort {
            len: 11,
            header_len: 12
        })
    );
}

#[test]
fn bad_magic_is_named_before_a_bad_major() {
    let mut d = with_id(arm(), 9, 0, SCHEMA_HASH);
    d[3] = b'2';
    assert_eq!(
        decode(&d),
        Err(DecodeError::BadMagic {
            found: *b"DSA2",
            expected: MAGIC
        })
    );
}

#[test]
fn another_major_is_refused_before_the_hash_with_both_versions_named() {
    let d = with_id(arm(), 2, 3, 0xDEAD_BEEF);
    let found = ProtocolId {
        major: 2,
        minor: 3,
        schema_hash: 0xDEAD_BEEF,
    };
    let err = decode(&d).expect_err("another major");
    assert_eq!(
        err,
        DecodeError::MajorMismatch {
            found,
            expected: ProtocolId::OURS
        }
    );
    assert_eq!(
        err.to_string(),
        "protocol major version mismatch: the peer speaks 2.3 (schema 0xdeadbeef), \
         we speak 1.0 (schema 0xf3948762)"
    );
}

#[test]
fn another_schema_hash_is_refused_before_the_kind() {
    let mut d = with_id(arm(), 1, 0, 0x0BAD_F00D);
    d[10] = 0xEE;
    let err = decode(&d).expect_err("another hash");
    assert_eq!(
        err,
        DecodeError::SchemaMismatch {
            found: ProtocolId {
                major: 1,
                minor: 0,
                schema_hash: 0x0BAD_F00D
            },
            expected: ProtocolId::OURS
        }
    );
    assert!(err.to_string().contains("0x0badf00d"), "{err}");
    assert!(err.to_string().contains("0xf3948762"), "{err}");
}

#[test]
fn an_unknown_kind_is_named_before_the_body_length() {
    let mut d = arm();
    d[10..12].copy_from_slice(&0x0100u16.to_le_bytes());
    d.push(0);
    assert_eq!(decode(&d), Err(DecodeError::UnknownKind { tag: 0x0100 }));
    d[10..12].copy_from_slice(&0u16.to_le_bytes());
    assert_eq!(decode(&d), Err(DecodeError::UnknownKind { tag: 0 }));
}

#[test]
fn a_body_one_byte_short_or_long_is_refused_with_both_lengths() {
    let short = &arm()[..19];
    assert_eq!(
        decode(short),
        Err(DecodeError::BodyLength {
            kind: Kind::Arm,
            found: 7,
            expected: 8
        })
    );
    let mut long = arm();
    long.push(0);
    let err = decode(&long).expect_err("too long");
    assert_eq!(
        err,
        DecodeError::BodyLength {
            kind: Kind::Arm,
            found: 9,
            expected: 8
        }
    );
    assert_eq!(err.to_string(), "Arm body is 9 bytes, expected 8");
}

#[test]
fn another_minor_is_accepted_and_reported() {
    let d = with_id(arm(), 1, PROTOCOL_MINOR + 1, SCHEMA_HASH);
    let frame = decode(&d).expect("another minor is accepted");
    assert_eq!(frame.sender_minor, PROTOCOL_MINOR + 1);
    assert!(frame.minor_differs());
    assert!(!decode(&arm()).expect("ours").minor_differs());
}

#[test]
fn a_reject_of_another_major_is_readable_with_peek_reject_only() {
    let reject = Reject {
        session_id: 42,
        reason_code: RejectReason::MajorMismatch as u16,
        sender: ProtocolId {
            major: 2,
            minor: 0,
            schema_hash: 0x1111_2222,
        },
        received: ProtocolId::OURS,
    };
    let mut buf = [0u8; MAX_FRAME_LEN];
    let ours = encode(&Frame::new(Message::Reject(reject)), &mut buf)
        .expect("encodes")
        .to_vec();
    let theirs = with_id(ours, 2, 0, 0x1111_2222);
    assert!(matches!(
        decode(&theirs),
        Err(DecodeError::MajorMismatch { .. })
    ));
    let peeked = peek_reject(&theirs).expect("a Reject of any major");
    assert_eq!(peeked, reject);
    assert_eq!(peeked.reason(), Ok(RejectReason::MajorMismatch));
    // Not a Reject, or not ours at all: nothing.
    assert_eq!(peek_reject(&arm()), None);
    let mut bad_magic = theirs.clone();
    bad_magic[0] = b'X';
    assert_eq!(peek_reject(&bad_magic), None);
    assert_eq!(peek_reject(&theirs[..theirs.len() - 1]), None);
}

#[test]
fn an_unknown_reject_code_is_reported_by_number() {
    let reject = Reject {
        session_id: 0,
        reason_code: 0x7777,
        sender: ProtocolId::OURS,
        received: ProtocolId::OURS,
    };
    assert_eq!(reject.reason(), Err(0x7777));
}

#[test]
fn a_short_buffer_is_refused_with_both_lengths() {
    let mut buf = [0u8; 19];
    let frame = Frame::new(Message::Arm(Arm { session_id: 1 }));
    let err = encode(&frame, &mut buf).expect_err("19 < 20");
    assert_eq!(
        err,
        EncodeError::BufferTooSmall {
            kind: Kind::Arm,
            needed: 20,
            available: 19
        }
    );
    assert_eq!(
        err.to_string(),
        "cannot encode Arm: the frame is 20 bytes, the buffer 19"
    );
}
