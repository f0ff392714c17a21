//! Properties of the codec: constant lengths, round trips of every kind, decode never
//! panics and every well-framed body is canonical, tick arithmetic across the wrap.

use dsa_protocol::{
    decode, encode, tick_after, tick_delta, Arm, Command, Disarm, Fault, Frame, Hello, HelloAck,
    Kind, Message, ProtocolId, Reject, Reset, Sample, SoftwareVersion, Stats, MAGIC, MAX_FRAME_LEN,
    PROTOCOL_MAJOR, SCHEMA_HASH,
};
use proptest::prelude::*;

/// Every f64 but NaN (NaN != NaN; the canonical-body property covers NaN bit patterns).
fn f64_not_nan() -> impl Strategy<Value = f64> {
    use proptest::num::f64::*;
    NORMAL | SUBNORMAL | ZERO | INFINITE | POSITIVE | NEGATIVE
}

fn software() -> impl Strategy<Value = SoftwareVersion> {
    any::<(u16, u16, u16)>().prop_map(|(major, minor, patch)| SoftwareVersion {
        major,
        minor,
        patch,
    })
}

fn protocol_id() -> impl Strategy<Value = ProtocolId> {
    any::<(u8, u8, u32)>().prop_map(|(major, minor, schema_hash)| ProtocolId {
        major,
        minor,
        schema_hash,
    })
}

/// Any message of any kind, every field over its whole range (f64 without NaN).
fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        (any::<(u64, u32, u32, u16)>(), software()).prop_map(|((s, ts, td, d), sw)| {
            Message::Hello(Hello {
                session_id: s,
                ts_ns: ts,
                td_ns: td,
                delay_periods: d,
                software: sw,
            })
        }),
        (any::<([u8; 16], u64, u32, u32, u16)>(), software()).prop_map(
            |((id, s, ts, td, d), sw)| Message::HelloAck(HelloAck {
                board_id: id,
                session_id: s,
                ts_ns: ts,
                td_ns: td,
                delay_periods: d,
                software: sw,
            })
        ),
        (any::<(u64, u16)>(), protocol_id(), protocol_id()).prop_map(|((s, r), a, b)| {
            Message::Reject(Reject {
                session_id: s,
                reason_code: r,
                sender: a,
                received: b,
            })
        }),
        (any::<(u32, u64, u32, u32, u32, u32)>(), f64_not_nan()).prop_map(
            |((tick, t, st, last, miss, err), y)| Message::Sample(Sample {
                tick,
                latch_time_ns: t,
                y_meas_um: y,
                status: st,
                last_tick_applied: last,
                miss_count: miss,
                error_count: err,
            })
        ),
        (
            any::<(u32, u32, u64, u64, u32)>(),
            f64_not_nan(),
            f64_not_nan()
        )
            .prop_map(
                |((a, f, rx, tx, flags), vcm, pzt)| Message::Command(Command {
                    answers_tick: a,
                    for_tick: f,
                    u_vcm_v: vcm,
                    u_pzt_v: pzt,
                    host_rx_ns: rx,
                    host_tx_ns: tx,
                    flags,
                })
            ),
        any::<u64>().prop_map(|s| Message::Arm(Arm { session_id: s })),
        any::<u64>().prop_map(|s| Message::Disarm(Disarm { session_id: s })),
        any::<u64>().prop_map(|s| Message::Reset(Reset { session_id: s })),
        any::<(u16, u32)>().prop_map(|(code, tick)| Message::Fault(Fault { code, tick })),
        (any::<[u32; 9]>(), any::<i64>()).prop_map(|(c, off)| Message::Stats(Stats {
            tick: c[0],
            received: c[1],
            dropped: c[2],
            late: c[3],
            duplicate: c[4],
            out_of_order: c[5],
            bad: c[6],
            rtt_mean_ns: c[7],
            rtt_max_ns: c[8],
            clock_offset_ns: off,
        })),
    ]
}

/// One message of `kind` with every integer field `int` (truncated to its width), every
/// f64 `real` and every byte array filled with `int as u8`.
fn uniform(kind: Kind, int: u64, real: f64) -> Message {
    let (u8v, u16v, u32v) = (int as u8, int as u16, int as u32);
    let sw = SoftwareVersion {
        major: u16v,
        minor: u16v,
        patch: u16v,
    };
    let id = ProtocolId {
        major: u8v,
        minor: u8v,
        schema_hash: u32v,
    };
    match kind {
        Kind::Hello => Message::Hello(Hello {
            session_id: int,
            ts_ns: u32v,
            td_ns: u32v,
            delay_periods: u16v,
            software: sw,
        }),
        Kind::HelloAck => Message::HelloAck(HelloAck {
            board_id: [u8v; 16],
            session_id: int,
            ts_ns: u32v,
            td_ns: u32v,
            delay_periods: u16v,
            software: sw,
        }),
        Kind::Reject => Message::Reject(Reject {
            session_id: int,
            reason_code: u16v,
            sender: id,
            received: id,
        }),
        Kind::Sample => Message::Sample(Sample {
            tick: u32v,
            latch_time_ns: int,
            y_meas_um: real,
            status: u32v,
            last_tick_applied: u32v,
            miss_count: u32v,
            error_count: u32v,
        }),
        Kind::Command => Message::Command(Command {
            answers_tick: u32v,
            for_tick: u32v,
            u_vcm_v: real,
            u_pzt_v: real,
            host_rx_ns: int,
            host_tx_ns: int,
            flags: u32v,
        }),
        Kind::Arm => Message::Arm(Arm { session_id: int }),
        Kind::Disarm => Message::Disarm(Disarm { session_id: int }),
        Kind::Reset => Message::Reset(Reset { session_id: int }),
        Kind::Fault => Message::Fault(Fault {
            code: u16v,
            tick: u32v,
        }),
        Kind::Stats => Message::Stats(Stats {
            tick: u32v,
            received: u32v,
            dropped: u32v,
            late: u32v,
            duplicate: u32v,
            out_of_order: u32v,
            bad: u32v,
            rtt_mean_ns: u32v,
            rtt_max_ns: u32v,
            clock_offset_ns: int as i64,
        }),
    }
}

/// A header for `kind` of this version with the given minor.
fn header(kind: u16, minor: u8) -> Vec<u8> {
    let mut h = MAGIC.to_vec();
    h.extend([PROTOCOL_MAJOR, minor]);
    h.extend(SCHEMA_HASH.to_le_bytes());
    h.extend(kind.to_le_bytes());
    h
}

#[test]
fn every_kind_has_its_documented_length_at_zero_max_and_between() {
    let documented = [
        (Kind::Hello, 36),
        (Kind::HelloAck, 52),
        (Kind::Reject, 34),
        (Kind::Sample, 48),
        (Kind::Command, 56),
        (Kind::Arm, 20),
        (Kind::Disarm, 20),
        (Kind::Reset, 20),
        (Kind::Fault, 18),
        (Kind::Stats, 56),
    ];
    assert_eq!(MAX_FRAME_LEN, 56);
    let mut buf = [0u8; MAX_FRAME_LEN];
    for (kind, len) in documented {
        assert_eq!(kind.frame_len(), len, "{}", kind.name());
        for (int, real) in [
            (0, 0.0),
            (u64::MAX, f64::MAX),
            (1, -1.0),
            (127, 1e-300),
            (128, f64::NAN),
            (0x1234_5678_9ABC, f64::NEG_INFINITY),
        ] {
            let frame = Frame::new(uniform(kind, int, real));
            let n = encode(&frame, &mut buf).expect("encodes").len();
            assert_eq!(n, len, "{} with fields {int}, {real}", kind.name());
        }
    }
}

proptest! {
    #[test]
    fn every_message_round_trips_at_its_constant_length(message in message(), minor: u8) {
        let frame = Frame { sender_minor: minor, message };
        let mut buf = [0u8; MAX_FRAME_LEN];
        let datagram = encode(&frame, &mut buf).expect("encodes").to_vec();
        prop_assert_eq!(datagram.len(), message.kind().frame_len());
        prop_assert_eq!(decode(&datagram), Ok(frame));
    }

    #[test]
    fn decode_never_panics_on_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..128)) {
        // Any refusal, but no panic; and whatever is accepted is exactly the encoding
        // of what it decoded to (random bytes pass magic, major and hash 1 in 2^56).
        if let Ok(frame) = decode(&bytes) {
            let mut buf = [0u8; MAX_FRAME_LEN];
            prop_assert_eq!(encode(&frame, &mut buf).expect("encodes"), &bytes[..]);
        }
    }

    #[test]
    fn a_valid_header_with_any_body_decodes_iff_the_length_fits_and_is_canonical(
        tag in 0u16..=12,
        minor: u8,
        bytes in any::<[u8; 64]>(),
        len in 0usize..64,
        fit: bool,
    ) {
        // Half the cases get the kind's exact body length, so the canonical branch runs.
        let len = match Kind::from_tag(tag) {
            Some(kind) if fit => kind.body_len(),
            _ => len,
        };
        let body = &bytes[..len];
        let mut datagram = header(tag, minor);
        datagram.extend(body);
        match (Kind::from_tag(tag), decode(&datagram)) {
            (None, Err(e)) => prop_assert_eq!(e, dsa_protocol::DecodeError::UnknownKind { tag }),
            (Some(kind), Ok(frame)) => {
                prop_assert_eq!(body.len(), kind.body_len());
                prop_assert_eq!(frame.sender_minor, minor);
                // Every bit pattern is a valid body (NaN payloads included), and its
                // re-encoding is the same bytes: the format has one encoding per value.
                let mut buf = [0u8; MAX_FRAME_LEN];
                prop_assert_eq!(encode(&frame, &mut buf).expect("encodes"), &datagram[..]);
            }
            (Some(kind), Err(e)) => prop_assert_eq!(e, dsa_protocol::DecodeError::BodyLength {
                kind,
                found: body.len(),
                expected: kind.body_len(),
            }),
            (None, Ok(frame)) => prop_assert!(false, "unknown tag {} decoded as {:?}", tag, frame),
        }
    }

    #[test]
    fn tick_delta_inverts_a_wrapping_advance(a: u32, d in (i32::MIN + 1)..=i32::MAX) {
        let b = a.wrapping_add(d as u32);
        prop_assert_eq!(tick_delta(b, a), d);
        prop_assert_eq!(tick_delta(a, b), -d);
        prop_assert_eq!(tick_after(b, a), d > 0);
    }
}
