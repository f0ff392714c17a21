//! Frames: the header, [`encode`] into a caller's buffer, [`decode`] with its checks in
//! order, and [`peek_reject`] for a `Reject` of another version.

use core::fmt;

use serde::{Deserialize, Serialize};

use crate::messages::{
    Arm, Command, Disarm, Fault, Hello, HelloAck, Kind, Message, ProtocolId, Reject, Reset, Sample,
    Stats,
};
use crate::{HEADER_LEN, MAGIC, PROTOCOL_MAJOR, PROTOCOL_MINOR, SCHEMA_HASH};

/// The 12-byte header, in wire order. Its layout is the same in every major version.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
struct Header {
    magic: [u8; 4],
    major: u8,
    minor: u8,
    #[serde(with = "postcard::fixint::le")]
    schema_hash: u32,
    #[serde(with = "postcard::fixint::le")]
    kind: u16,
}

/// One datagram: a message and the minor version its sender speaks.
///
/// [`encode`] always writes this crate's magic, major version and schema hash;
/// [`decode`] accepts another minor version and reports it here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// The sender's protocol minor version ([`PROTOCOL_MINOR`] for frames we build).
    pub sender_minor: u8,
    /// The message.
    pub message: Message,
}

impl Frame {
    /// A frame of this crate's version.
    pub const fn new(message: Message) -> Frame {
        Frame {
            sender_minor: PROTOCOL_MINOR,
            message,
        }
    }

    /// Whether the sender speaks another minor version than this crate (accepted, but
    /// worth a line in the log: it may set status bits or codes we do not know).
    pub const fn minor_differs(&self) -> bool {
        self.sender_minor != PROTOCOL_MINOR
    }
}

/// Why [`encode`] failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EncodeError {
    /// The buffer is shorter than the frame.
    BufferTooSmall {
        /// The message kind being encoded.
        kind: Kind,
        /// The frame's length, bytes.
        needed: usize,
        /// The buffer's length, bytes.
        available: usize,
    },
    /// postcard refused the value (not expected with these types; reported, not hidden).
    Serialize {
        /// The message kind being encoded.
        kind: Kind,
        /// postcard's error.
        error: postcard::Error,
    },
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EncodeError::BufferTooSmall {
                kind,
                needed,
                available,
            } => write!(
                f,
                "cannot encode {}: the frame is {needed} bytes, the buffer {available}",
                kind.name()
            ),
            EncodeError::Serialize { kind, error } => {
                write!(f, "cannot encode {}: postcard: {error}", kind.name())
            }
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for EncodeError {}

/// Why [`decode`] refused a datagram: the first check that failed, in the order they run,
/// with the values found and expected.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DecodeError {
    /// Shorter than a header.
    TooShort {
        /// The datagram's length, bytes.
        len: usize,
        /// [`HEADER_LEN`].
        header_len: usize,
    },
    /// The first 4 bytes are not [`MAGIC`]: not one of our datagrams.
    BadMagic {
        /// The bytes found.
        found: [u8; 4],
        /// [`MAGIC`].
        expected: [u8; 4],
    },
    /// Another major version: refused (the layouts may differ).
    MajorMismatch {
        /// The sender's version and schema hash, from its header.
        found: ProtocolId,
        /// Ours ([`ProtocolId::OURS`]).
        expected: ProtocolId,
    },
    /// Same major version, another schema hash: built from another message set.
    SchemaMismatch {
        /// The sender's version and schema hash, from its header.
        found: ProtocolId,
        /// Ours ([`ProtocolId::OURS`]).
        expected: ProtocolId,
    },
    /// A kind tag this version does not know.
    UnknownKind {
        /// The tag found.
        tag: u16,
    },
    /// The body's length is not this kind's.
    BodyLength {
        /// The kind from the header.
        kind: Kind,
        /// The body's length, bytes.
        found: usize,
        /// [`Kind::body_len`].
        expected: usize,
    },
    /// postcard refused the body (not expected with these fixed-width types).
    Body {
        /// The kind from the header.
        kind: Kind,
        /// postcard's error.
        error: postcard::Error,
    },
}

/// `major.minor (schema 0x…)`, for error messages.
struct Named(ProtocolId);

impl fmt::Display for Named {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}.{} (schema {:#010x})",
            self.0.major, self.0.minor, self.0.schema_hash
        )
    }
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::TooShort { len, header_len } => write!(
                f,
                "datagram of {len} bytes is shorter than the {header_len}-byte header"
            ),
            DecodeError::BadMagic { found, expected } => write!(
                f,
                "bad magic: found {found:02x?}, expected {expected:02x?} (\"DSA1\")"
            ),
            DecodeError::MajorMismatch { found, expected } => write!(
                f,
                "protocol major version mismatch: the peer speaks {}, we speak {}",
                Named(*found),
                Named(*expected)
            ),
            DecodeError::SchemaMismatch { found, expected } => write!(
                f,
                "schema hash mismatch: the peer speaks {}, we speak {}",
                Named(*found),
                Named(*expected)
            ),
            DecodeError::UnknownKind { tag } => write!(f, "unknown message kind tag {tag}"),
            DecodeError::BodyLength {
                kind,
                found,
                expected,
            } => write!(
                f,
                "{} body is {found} bytes, expected {expected}",
                kind.name()
            ),
            DecodeError::Body { kind, error } => {
                write!(f, "{} body does not decode: postcard: {error}", kind.name())
            }
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for DecodeError {}

/// Encode a frame into `buf`; returns the datagram, `buf`'s first
/// [`Kind::frame_len`] bytes.
pub fn encode<'a>(frame: &Frame, buf: &'a mut [u8]) -> Result<&'a [u8], EncodeError> {
    let kind = frame.message.kind();
    let needed = kind.frame_len();
    if buf.len() < needed {
        return Err(EncodeError::BufferTooSmall {
            kind,
            needed,
            available: buf.len(),
        });
    }
    let header = Header {
        magic: MAGIC,
        major: PROTOCOL_MAJOR,
        minor: frame.sender_minor,
        schema_hash: SCHEMA_HASH,
        kind: kind as u16,
    };
    let (head, body) = buf[..needed].split_at_mut(HEADER_LEN);
    let serialize = |error| EncodeError::Serialize { kind, error };
    postcard::to_slice(&header, head).map_err(serialize)?;
    match &frame.message {
        Message::Hello(m) => postcard::to_slice(m, body),
        Message::HelloAck(m) => postcard::to_slice(m, body),
        Message::Reject(m) => postcard::to_slice(m, body),
        Message::Sample(m) => postcard::to_slice(m, body),
        Message::Command(m) => postcard::to_slice(m, body),
        Message::Arm(m) => postcard::to_slice(m, body),
        Message::Disarm(m) => postcard::to_slice(m, body),
        Message::Reset(m) => postcard::to_slice(m, body),
        Message::Fault(m) => postcard::to_slice(m, body),
        Message::Stats(m) => postcard::to_slice(m, body),
    }
    .map_err(serialize)?;
    Ok(&buf[..needed])
}

/// Decode one datagram. Checks, in order: length (at least a header), magic, major
/// version, schema hash, kind tag, body length for that kind, body. Another minor
/// version is accepted and reported in [`Frame::sender_minor`]. Never panics.
pub fn decode(bytes: &[u8]) -> Result<Frame, DecodeError> {
    let header = read_header(bytes)?;
    let found = ProtocolId {
        major: header.major,
        minor: header.minor,
        schema_hash: header.schema_hash,
    };
    if header.major != PROTOCOL_MAJOR {
        return Err(DecodeError::MajorMismatch {
            found,
            expected: ProtocolId::OURS,
        });
    }
    if header.schema_hash != SCHEMA_HASH {
        return Err(DecodeError::SchemaMismatch {
            found,
            expected: ProtocolId::OURS,
        });
    }
    let kind = read_kind(&header)?;
    let body = body_of(bytes, kind)?;
    let error = |error| DecodeError::Body { kind, error };
    let message = match kind {
        Kind::Hello => Message::Hello(postcard::from_bytes::<Hello>(body).map_err(error)?),
        Kind::HelloAck => Message::HelloAck(postcard::from_bytes::<HelloAck>(body).map_err(error)?),
        Kind::Reject => Message::Reject(postcard::from_bytes::<Reject>(body).map_err(error)?),
        Kind::Sample => Message::Sample(postcard::from_bytes::<Sample>(body).map_err(error)?),
        Kind::Command => Message::Command(postcard::from_bytes::<Command>(body).map_err(error)?),
        Kind::Arm => Message::Arm(postcard::from_bytes::<Arm>(body).map_err(error)?),
        Kind::Disarm => Message::Disarm(postcard::from_bytes::<Disarm>(body).map_err(error)?),
        Kind::Reset => Message::Reset(postcard::from_bytes::<Reset>(body).map_err(error)?),
        Kind::Fault => Message::Fault(postcard::from_bytes::<Fault>(body).map_err(error)?),
        Kind::Stats => Message::Stats(postcard::from_bytes::<Stats>(body).map_err(error)?),
    };
    Ok(Frame {
        sender_minor: header.minor,
        message,
    })
}

/// Read a `Reject` whatever its sender's major version or schema hash, so a peer that
/// refuses us can be reported with both versions named. Checks length, magic, kind tag
/// (must be `Reject`: `None` otherwise) and body length; the header layout and the
/// `Reject` kind tag and body are frozen across major versions (PROTOCOL.md).
pub fn peek_reject(bytes: &[u8]) -> Option<Reject> {
    let header = read_header(bytes).ok()?;
    if header.kind != Kind::Reject as u16 {
        return None;
    }
    postcard::from_bytes(body_of(bytes, Kind::Reject).ok()?).ok()
}

fn read_header(bytes: &[u8]) -> Result<Header, DecodeError> {
    let too_short = DecodeError::TooShort {
        len: bytes.len(),
        header_len: HEADER_LEN,
    };
    let Some(head) = bytes.get(..HEADER_LEN) else {
        return Err(too_short);
    };
    // 12 bytes of fixed-width fields always deserialize; the error arm is unreachable
    // in practice, and reported as too short rather than hidden behind a panic.
    let header: Header = postcard::from_bytes(head).map_err(|_| too_short)?;
    if header.magic != MAGIC {
        return Err(DecodeError::BadMagic {
            found: header.magic,
            expected: MAGIC,
        });
    }
    Ok(header)
}

fn read_kind(header: &Header) -> Result<Kind, DecodeError> {
    Kind::from_tag(header.kind).ok_or(DecodeError::UnknownKind { tag: header.kind })
}

fn body_of(bytes: &[u8], kind: Kind) -> Result<&[u8], DecodeError> {
    let body = &bytes[HEADER_LEN..];
    if body.len() != kind.body_len() {
        return Err(DecodeError::BodyLength {
            kind,
            found: body.len(),
            expected: kind.body_len(),
        });
    }
    Ok(body)
}
