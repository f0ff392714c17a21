//! `dsa-protocol`: the wire protocol between the bridge (host) and a DSP board over UDP,
//! one message per datagram. `no_std`, no allocation: frames are encoded into and decoded
//! from the caller's buffers.
//!
//! - Every datagram is a 12-byte header (magic `b"DSA1"`, protocol major and minor
//!   version, [`SCHEMA_HASH`], kind tag) and a body of fixed length per kind.
//! - Bodies are postcard with every integer fixed-width little-endian
//!   (`postcard::fixint::le`) and `f64` as 8 little-endian bytes, so every frame of one
//!   kind has one length ([`Kind::frame_len`]).
//! - [`messages`]: `Hello`/`HelloAck`/`Reject`, `Sample`, `Command`, `Arm`, `Disarm`,
//!   `Reset`, `Fault`, `Stats`.
//! - [`encode`] and [`decode`]; decode names the check that failed with the values found
//!   and expected ([`DecodeError`]) and never panics.
//! - Ticks wrap: compare them with [`tick_delta`] and [`tick_after`].
//!
//! `PROTOCOL.md` beside this crate is the byte layout, enough to write the board side in
//! C; its worked examples are the golden bytes of `tests/it/golden.rs`.
//!
//! Feature `std` (off by default) implements `std::error::Error` for the error enums.
//!
//! ```
//! use dsa_protocol::{decode, encode, Arm, Frame, Kind, Message, MAX_FRAME_LEN};
//!
//! let mut buf = [0u8; MAX_FRAME_LEN];
//! let frame = Frame::new(Message::Arm(Arm { session_id: 0x1234 }));
//! let datagram = encode(&frame, &mut buf).expect("MAX_FRAME_LEN holds any frame");
//! assert_eq!(datagram.len(), Kind::Arm.frame_len());
//! assert_eq!(&datagram[..4], b"DSA1");
//! assert_eq!(decode(datagram), Ok(frame));
//! ```
#![no_std]
#![deny(missing_docs)]

#[cfg(feature = "std")]
extern crate std;

mod codec;
pub mod messages;
mod schema;
mod tick;

pub use codec::{decode, encode, peek_reject, DecodeError, EncodeError, Frame};
pub use messages::{
    Arm, Command, Disarm, Fault, Hello, HelloAck, Kind, Message, ProtocolId, Reject, RejectReason,
    Reset, Sample, SoftwareVersion, Stats,
};
pub use schema::{fnv1a_32, SCHEMA_HASH, SCHEMA_TEXT};
pub use tick::{tick_after, tick_delta};

/// The first 4 bytes of every datagram.
pub const MAGIC: [u8; 4] = *b"DSA1";

/// Protocol major version: a peer with another major is refused. Bumped with every
/// change of [`SCHEMA_TEXT`] (every change of a layout).
pub const PROTOCOL_MAJOR: u8 = 1;

/// Protocol minor version: a peer with another minor is accepted. Bumped for changes
/// that keep every layout: new status or flag bits, new reject or fault codes.
pub const PROTOCOL_MINOR: u8 = 0;

/// The header's length, bytes, the same in every version.
pub const HEADER_LEN: usize = 12;

/// The longest frame of this version, bytes: a buffer this long holds any of them.
pub const MAX_FRAME_LEN: usize = {
    let mut max = 0;
    let mut i = 0;
    while i < Kind::ALL.len() {
        let len = Kind::ALL[i].frame_len();
        if len > max {
            max = len;
        }
        i += 1;
    }
    max
};
