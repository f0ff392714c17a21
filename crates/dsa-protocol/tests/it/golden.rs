//! Golden bytes: one fixed value of every message and its exact datagram, as hex. These
//! are the worked examples of PROTOCOL.md (checked there field by field); a C
//! implementation of the board can test itself against them. If one of these fails, the
//! wire format changed: that is a new protocol version, not a test to update.

use dsa_protocol::messages::{FAULT_WATCHDOG, STATUS_APPLIED_VALID, STATUS_ARMED};
use dsa_protocol::{
    decode, encode, Arm, Command, Disarm, Fault, Frame, Hello, HelloAck, Message, ProtocolId,
    Reject, RejectReason, Reset, Sample, SoftwareVersion, Stats, MAX_FRAME_LEN,
};

const SESSION_ID: u64 = 0x0123_4567_89AB_CDEF;

/// Lower-case hex, two digits a byte, one space between bytes.
fn hex(bytes: &[u8]) -> String {
    let digits: Vec<String> = bytes.iter().map(|b| format!("{b:02x}")).collect();
    digits.join(" ")
}

/// Every golden frame: (name, message, datagram as hex).
fn golden() -> Vec<(&'static str, Message, &'static str)> {
    vec![
        (
            "Hello",
            Message::Hello(Hello {
                session_id: SESSION_ID,
                ts_ns: 25_000,
                td_ns: 10_000,
                delay_periods: 3,
                software: SoftwareVersion {
                    major: 0,
                    minor: 1,
                    patch: 0,
                },
            }),
            "44 53 41 31 01 00 62 87 94 f3 01 00 ef cd ab 89 67 45 23 01 a8 61 00 00 10 27 00 00 03 00 00 00 01 00 00 00",
        ),
        (
            "HelloAck",
            Message::HelloAck(HelloAck {
                board_id: *b"DSP-BOARD-000042",
                session_id: SESSION_ID,
                ts_ns: 25_000,
                td_ns: 10_000,
                delay_periods: 3,
                software: SoftwareVersion {
                    major: 2,
                    minor: 4,
                    patch: 1,
                },
            }),
            "44 53 41 31 01 00 62 87 94 f3 02 00 44 53 50 2d 42 4f 41 52 44 2d 30 30 30 30 34 32 ef cd ab 89 67 45 23 01 a8 61 00 00 10 27 00 00 03 00 02 00 04 00 01 00",
        ),
        (
            "Reject",
            Message::Reject(Reject {
                session_id: SESSION_ID,
                reason_code: RejectReason::SchemaMismatch as u16,
                sender: ProtocolId::OURS,
                received: ProtocolId {
                    major: 1,
                    minor: 0,
                    schema_hash: 0xDEAD_BEEF,
                },
            }),
            "44 53 41 31 01 00 62 87 94 f3 03 00 ef cd ab 89 67 45 23 01 02 00 01 00 62 87 94 f3 01 00 ef be ad de",
        ),
        (
            "Sample",
            Message::Sample(Sample {
                tick: 0xFFFF_FFFE,
                latch_time_ns: 123_456_789_000,
                y_meas_um: 1.5,
                status: STATUS_ARMED | STATUS_APPLIED_VALID,
                last_tick_applied: 0xFFFF_FFFB,
                miss_count: 2,
                error_count: 1,
            }),
            "44 53 41 31 01 00 62 87 94 f3 04 00 fe ff ff ff 08 1a 99 be 1c 00 00 00 00 00 00 00 00 00 f8 3f 21 00 00 00 fb ff ff ff 02 00 00 00 01 00 00 00",
        ),
        (
            "Command",
            Message::Command(Command {
                answers_tick: 0xFFFF_FFFE,
                for_tick: 0xFFFF_FFFE,
                u_vcm_v: -0.25,
                u_pzt_v: 3.0,
                host_rx_ns: 5_000_000_123,
                host_tx_ns: 5_000_004_623,
                flags: 0,
            }),
            "44 53 41 31 01 00 62 87 94 f3 05 00 fe ff ff ff fe ff ff ff 00 00 00 00 00 00 d0 bf 00 00 00 00 00 00 08 40 7b f2 05 2a 01 00 00 00 0f 04 06 2a 01 00 00 00 00 00 00 00",
        ),
        (
            "Arm",
            Message::Arm(Arm {
                session_id: SESSION_ID,
            }),
            "44 53 41 31 01 00 62 87 94 f3 06 00 ef cd ab 89 67 45 23 01",
        ),
        (
            "Disarm",
            Message::Disarm(Disarm {
                session_id: SESSION_ID,
            }),
            "44 53 41 31 01 00 62 87 94 f3 07 00 ef cd ab 89 67 45 23 01",
        ),
        (
            "Reset",
            Message::Reset(Reset {
                session_id: SESSION_ID,
            }),
            "44 53 41 31 01 00 62 87 94 f3 08 00 ef cd ab 89 67 45 23 01",
        ),
        (
            "Fault",
            Message::Fault(Fault {
                code: FAULT_WATCHDOG,
                tick: 0x0001_0000,
            }),
            "44 53 41 31 01 00 62 87 94 f3 09 00 02 00 00 00 01 00",
        ),
        (
            "Stats",
            Message::Stats(Stats {
                tick: 40_000,
                received: 39_998,
                dropped: 1,
                late: 1,
                duplicate: 0,
                out_of_order: 0,
                bad: 3,
                rtt_mean_ns: 4_200,
                rtt_max_ns: 33_000,
                clock_offset_ns: -1_500_000,
            }),
            "44 53 41 31 01 00 62 87 94 f3 0a 00 40 9c 00 00 3e 9c 00 00 01 00 00 00 01 00 00 00 00 00 00 00 00 00 00 00 03 00 00 00 68 10 00 00 e8 80 00 00 a0 1c e9 ff ff ff ff ff",
        ),
    ]
}

#[test]
fn every_message_encodes_to_its_golden_bytes() {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let mut wrong = Vec::new();
    for (name, message, expected) in golden() {
        let datagram = encode(&Frame::new(message), &mut buf).expect("encodes");
        if hex(datagram) != expected {
            wrong.push(format!("{name}: \"{}\"", hex(datagram)));
        }
    }
    assert!(
        wrong.is_empty(),
        "not the golden bytes:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn every_golden_datagram_decodes_to_its_message() {
    for (name, message, expected) in golden() {
        let bytes: Vec<u8> = expected
            .split(' ')
            .map(|b| u8::from_str_radix(b, 16).expect("hex byte"))
            .collect();
        assert_eq!(decode(&bytes), Ok(Frame::new(message)), "{name}");
    }
}

#[test]
fn the_golden_set_covers_every_kind_once() {
    let kinds: Vec<_> = golden().iter().map(|(_, m, _)| m.kind()).collect();
    assert_eq!(kinds, dsa_protocol::Kind::ALL.to_vec());
}

#[test]
fn protocol_md_shows_every_golden_frame_the_schema_text_and_its_hash() {
    let md = include_str!("../../PROTOCOL.md");
    for (name, _, expected) in golden() {
        assert!(
            md.contains(&format!("```text\n{expected}\n```")),
            "PROTOCOL.md lacks the {name} example"
        );
    }
    assert!(md.contains(&format!("```text\n{}```", dsa_protocol::SCHEMA_TEXT)));
    assert!(md.contains(&format!("{:#010X}", dsa_protocol::SCHEMA_HASH).replace("0X", "0x")));
}
