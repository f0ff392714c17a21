//! The schema hash: FNV-1a 32 over a canonical text of the whole message set.
//!
//! The text lists the header and every message, in kind order, with every field's name
//! and wire type in wire order. Both sides put the hash in every header, so a peer built
//! from another message set is refused even when it claims the same version. A test
//! checks the text against the encoded lengths of the Rust types, and the golden-bytes
//! tests pin the field order; a change to any message must change this text, and so the
//! hash (and, by the version rules in PROTOCOL.md, the major version).

/// The canonical description of the message set that [`SCHEMA_HASH`] is computed over.
///
/// One line per item, `\n`-terminated, no trailing spaces: `header:` or `<kind> <Name>:`,
/// then `<field> <type>` pairs separated by `, `. Types: `u8`, `u16le`, `u32le`, `u64le`,
/// `i64le`, `f64le` (IEEE 754 binary64, little-endian), `[u8;N]` (N raw bytes).
pub const SCHEMA_TEXT: &str = "\
dsa-protocol schema 1
header: magic [u8;4], major u8, minor u8, schema_hash u32le, kind u16le
1 Hello: session_id u64le, ts_ns u32le, td_ns u32le, delay_periods u16le, software_major u16le, software_minor u16le, software_patch u16le
2 HelloAck: board_id [u8;16], session_id u64le, ts_ns u32le, td_ns u32le, delay_periods u16le, software_major u16le, software_minor u16le, software_patch u16le
3 Reject: session_id u64le, reason_code u16le, sender_major u8, sender_minor u8, sender_schema_hash u32le, received_major u8, received_minor u8, received_schema_hash u32le
4 Sample: tick u32le, latch_time_ns u64le, y_meas_um f64le, status u32le, last_tick_applied u32le, miss_count u32le, error_count u32le
5 Command: answers_tick u32le, for_tick u32le, u_vcm_v f64le, u_pzt_v f64le, host_rx_ns u64le, host_tx_ns u64le, flags u32le
6 Arm: session_id u64le
7 Disarm: session_id u64le
8 Reset: session_id u64le
9 Fault: code u16le, tick u32le
10 Stats: tick u32le, received u32le, dropped u32le, late u32le, duplicate u32le, out_of_order u32le, bad u32le, rtt_mean_ns u32le, rtt_max_ns u32le, clock_offset_ns i64le
";

/// FNV-1a, 32 bits: offset basis 0x811C9DC5, prime 0x01000193, one byte at a time
/// (`hash ^= byte; hash *= prime`, wrapping). `const`, so [`SCHEMA_HASH`] is computed at
/// compile time.
pub const fn fnv1a_32(bytes: &[u8]) -> u32 {
    let mut hash: u32 = 0x811C_9DC5;
    let mut i = 0;
    while i < bytes.len() {
        hash ^= bytes[i] as u32;
        hash = hash.wrapping_mul(0x0100_0193);
        i += 1;
    }
    hash
}

/// `fnv1a_32(SCHEMA_TEXT)`: sent in every header and checked by [`crate::decode`].
pub const SCHEMA_HASH: u32 = fnv1a_32(SCHEMA_TEXT.as_bytes());

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::{Kind, HEADER_LEN};
    use std::string::String;
    use std::vec::Vec;

    /// Bytes on the wire of one type of the schema text.
    fn type_len(ty: &str) -> usize {
        match ty {
            "u8" => 1,
            "u16le" => 2,
            "u32le" => 4,
            "u64le" | "i64le" | "f64le" => 8,
            array => array
                .strip_prefix("[u8;")
                .and_then(|rest| rest.strip_suffix(']'))
                .and_then(|n| n.parse().ok())
                .unwrap_or_else(|| panic!("unknown type {array:?} in SCHEMA_TEXT")),
        }
    }

    /// `(label, total length)` of every `header:` or `<kind> <Name>:` line.
    fn declared_lengths() -> Vec<(String, usize)> {
        SCHEMA_TEXT
            .lines()
            .skip(1)
            .map(|line| {
                let (label, fields) = line.split_once(": ").expect("`label: fields`");
                let len = fields
                    .split(", ")
                    .map(|field| {
                        let (_, ty) = field.split_once(' ').expect("`name type`");
                        type_len(ty)
                    })
                    .sum();
                (String::from(label), len)
            })
            .collect()
    }

    #[test]
    fn fnv1a_32_matches_the_published_test_vectors() {
        // From the FNV reference test suite (draft-eastlake-fnv): "", "a", "foobar".
        assert_eq!(fnv1a_32(b""), 0x811C_9DC5);
        assert_eq!(fnv1a_32(b"a"), 0xE40C_292C);
        assert_eq!(fnv1a_32(b"foobar"), 0xBF9C_F968);
    }

    #[test]
    fn the_schema_hash_is_pinned() {
        // If this fails the message set changed: bump PROTOCOL_MAJOR, update PROTOCOL.md
        // and the golden bytes (their header carries the hash).
        assert_eq!(SCHEMA_HASH, 0xF394_8762, "schema hash {SCHEMA_HASH:#010X}");
    }

    #[test]
    fn adding_a_field_to_the_text_changes_the_hash() {
        let added = SCHEMA_TEXT.replace(
            "6 Arm: session_id u64le",
            "6 Arm: session_id u64le, spare u8",
        );
        assert_ne!(added, SCHEMA_TEXT);
        assert_ne!(fnv1a_32(added.as_bytes()), SCHEMA_HASH);
        let reordered = SCHEMA_TEXT.replace("code u16le, tick u32le", "tick u32le, code u16le");
        assert_ne!(reordered, SCHEMA_TEXT);
        assert_ne!(fnv1a_32(reordered.as_bytes()), SCHEMA_HASH);
    }

    #[test]
    fn the_text_declares_the_header_and_every_kind_with_their_lengths() {
        let declared = declared_lengths();
        assert_eq!(declared[0], (String::from("header"), HEADER_LEN));
        assert_eq!(declared.len(), 1 + Kind::ALL.len());
        for (kind, (label, len)) in Kind::ALL.iter().zip(&declared[1..]) {
            assert_eq!(label, &std::format!("{} {}", *kind as u16, kind.name()));
            assert_eq!(*len, kind.body_len(), "{}", kind.name());
        }
    }
}
