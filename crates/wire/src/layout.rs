//! The contract's memory layout as data: every message with its fields, their offsets,
//! sizes and doc comments as the compiler laid them out (`core::mem::offset_of!`), and
//! every constant a peer needs. The C header, the Python module and the layout tables
//! of `CONTRACT.md` are rendered from this ([`crate::bindings`]), and a test compiles
//! and runs both against it, so that Rust stays the one source of truth.
//!
//! ```
//! use wire::layout::{messages, Scalar};
//!
//! let sample = &messages()[0];
//! assert_eq!(sample.name, "PositionSample");
//! assert_eq!((sample.size, sample.align), (64, 8));
//! let y = sample.fields.iter().find(|f| f.name == "y_meas_um").unwrap();
//! assert_eq!((y.offset, y.size, y.scalar), (16, 8, Scalar::F64));
//! ```

use crate::messages::{
    Command, Message, PlantTruth, PositionSample, SeekRequest, ServoTelemetry, CLOCK_LOCKSTEP,
    CLOCK_REALTIME, CMD_RESET, CONTRACT_VERSION, EVENT_CRASH_STOP, EVENT_PARKED, EVENT_RECOVERED,
    EVENT_RESET, EVENT_WATCHDOG_TRIPPED, FLAG_HELD, FLAG_LAST, FLAG_LOCKSTEP, MODE_CONVENTIONAL,
    MODE_DECOUPLED, MODE_PROPOSED, MODE_USER, MODE_VCM_ONLY, SAFE_COAST, SAFE_HOLD, SAFE_NONE,
    SAFE_PARKED, SAFE_RETRACT,
};
use crate::names::{
    Topic, EVENT_MAX_LISTENERS, EVENT_MAX_NOTIFIERS, HISTORY_SIZE, INSTANCE_MAX_LEN, LOOP_BUFFER,
    MAX_NODES, MAX_SUBSCRIBERS, RECORDER_BUFFER, REFERENCE_BUFFER, SAFE_OVERFLOW,
    SUBSCRIBER_MAX_BORROWED_SAMPLES,
};

/// The scalar types a message is made of (all little-endian on every supported host,
/// naturally aligned).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scalar {
    /// `u32`, C `uint32_t`.
    U32,
    /// `u64`, C `uint64_t`.
    U64,
    /// `i64`, C `int64_t`.
    I64,
    /// `f64`, IEEE 754 binary64, C `double`.
    F64,
}

impl Scalar {
    /// The Rust spelling.
    pub fn rust(self) -> &'static str {
        match self {
            Scalar::U32 => "u32",
            Scalar::U64 => "u64",
            Scalar::I64 => "i64",
            Scalar::F64 => "f64",
        }
    }

    /// The C spelling (`<stdint.h>`).
    pub fn c(self) -> &'static str {
        match self {
            Scalar::U32 => "uint32_t",
            Scalar::U64 => "uint64_t",
            Scalar::I64 => "int64_t",
            Scalar::F64 => "double",
        }
    }

    /// The Python `struct` format character (with `<`: little-endian, standard sizes).
    pub fn struct_char(self) -> char {
        match self {
            Scalar::U32 => 'I',
            Scalar::U64 => 'Q',
            Scalar::I64 => 'q',
            Scalar::F64 => 'd',
        }
    }

    /// The Python `ctypes` spelling.
    pub fn ctypes(self) -> &'static str {
        match self {
            Scalar::U32 => "ctypes.c_uint32",
            Scalar::U64 => "ctypes.c_uint64",
            Scalar::I64 => "ctypes.c_int64",
            Scalar::F64 => "ctypes.c_double",
        }
    }
}

/// A Rust type a message field may have.
pub trait ScalarType {
    /// Which one.
    const SCALAR: Scalar;
}

impl ScalarType for u32 {
    const SCALAR: Scalar = Scalar::U32;
}
impl ScalarType for u64 {
    const SCALAR: Scalar = Scalar::U64;
}
impl ScalarType for i64 {
    const SCALAR: Scalar = Scalar::I64;
}
impl ScalarType for f64 {
    const SCALAR: Scalar = Scalar::F64;
}

/// One field of a message, as the compiler laid it out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// Its name (units in the name: `_um`, `_v`, `_ns`, `_s`).
    pub name: &'static str,
    /// Its type.
    pub scalar: Scalar,
    /// Bytes from the start of the message (`core::mem::offset_of!`).
    pub offset: usize,
    /// Bytes it takes.
    pub size: usize,
    /// Its doc comment, the lines joined (intra-doc links as written).
    pub doc: &'static str,
}

/// One message of the contract, as the compiler laid it out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageLayout {
    /// The Rust name (the last part of the type name).
    pub name: &'static str,
    /// The iceoryx2 type name, with the contract version.
    pub type_name: &'static str,
    /// The topic it travels on.
    pub topic: Topic,
    /// `size_of`, bytes.
    pub size: usize,
    /// `align_of`, bytes.
    pub align: usize,
    /// Its doc comment.
    pub doc: &'static str,
    /// Its fields, in memory order.
    pub fields: &'static [Field],
}

impl MessageLayout {
    /// The layout of `T`.
    pub fn of<T: Message>() -> Self {
        let name = T::TYPE_NAME.rsplit('/').next().unwrap_or(T::TYPE_NAME);
        MessageLayout {
            name,
            type_name: T::TYPE_NAME,
            topic: T::TOPIC,
            size: core::mem::size_of::<T>(),
            align: core::mem::align_of::<T>(),
            doc: T::DOC,
            fields: T::FIELDS,
        }
    }
}

/// Every message of the contract, in the order `CONTRACT.md` gives them.
pub fn messages() -> [MessageLayout; 5] {
    [
        MessageLayout::of::<PositionSample>(),
        MessageLayout::of::<Command>(),
        MessageLayout::of::<ServoTelemetry>(),
        MessageLayout::of::<PlantTruth>(),
        MessageLayout::of::<SeekRequest>(),
    ]
}

/// Every topic, in the order of [`messages`].
pub const TOPICS: [Topic; 5] = [
    Topic::Sample,
    Topic::Command,
    Topic::Telemetry,
    Topic::Truth,
    Topic::Reference,
];

/// A named number of the contract.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Constant {
    /// Its Rust name (`FLAG_LAST`).
    pub name: &'static str,
    /// Its value.
    pub value: u64,
    /// What it means, in one line.
    pub doc: &'static str,
}

const fn c(name: &'static str, value: u64, doc: &'static str) -> Constant {
    Constant { name, value, doc }
}

/// Every constant a peer of the contract needs, grouped as `CONTRACT.md` lists them.
pub const CONSTANTS: &[Constant] = &[
    c(
        "CONTRACT_VERSION",
        CONTRACT_VERSION as u64,
        "the contract version in every type name (`/v3/`)",
    ),
    c(
        "FLAG_LAST",
        FLAG_LAST as u64,
        "PositionSample.flags: the plant's last sample; answer it, then end",
    ),
    c(
        "FLAG_LOCKSTEP",
        FLAG_LOCKSTEP as u64,
        "PositionSample.flags: the plant waits for command k before tick k+1",
    ),
    c(
        "FLAG_HELD",
        FLAG_HELD as u64,
        "PositionSample.flags: the tick before held the drive's previous command (or its safe output) instead of the one due",
    ),
    c(
        "CMD_RESET",
        CMD_RESET as u64,
        "Command.flags: release the plant's latched retract (or parked state)",
    ),
    c(
        "SAFE_NONE",
        SAFE_NONE as u64,
        "safe_state: none; the plant applies the commands",
    ),
    c(
        "SAFE_HOLD",
        SAFE_HOLD as u64,
        "safe_state: the watchdog tripped; the last command is held",
    ),
    c(
        "SAFE_COAST",
        SAFE_COAST as u64,
        "safe_state: the watchdog tripped; 0 V on both amplifiers",
    ),
    c(
        "SAFE_RETRACT",
        SAFE_RETRACT as u64,
        "safe_state: the watchdog tripped; retracting to the parking stop (latched)",
    ),
    c(
        "SAFE_PARKED",
        SAFE_PARKED as u64,
        "safe_state: parked at the parking stop, 0 V (latched)",
    ),
    c(
        "EVENT_WATCHDOG_TRIPPED",
        EVENT_WATCHDOG_TRIPPED as u64,
        "PlantTruth.events: the amplifier watchdog tripped",
    ),
    c(
        "EVENT_RECOVERED",
        EVENT_RECOVERED as u64,
        "PlantTruth.events: a command applies again after a trip",
    ),
    c(
        "EVENT_PARKED",
        EVENT_PARKED as u64,
        "PlantTruth.events: a retract reached the parking stop",
    ),
    c(
        "EVENT_CRASH_STOP",
        EVENT_CRASH_STOP as u64,
        "PlantTruth.events: the head hit a crash stop",
    ),
    c(
        "EVENT_RESET",
        EVENT_RESET as u64,
        "PlantTruth.events: a CMD_RESET released a latched retract",
    ),
    c(
        "MODE_PROPOSED",
        MODE_PROPOSED as u64,
        "ServoTelemetry.mode: the paper's proposed control",
    ),
    c(
        "MODE_CONVENTIONAL",
        MODE_CONVENTIONAL as u64,
        "ServoTelemetry.mode: the paper's conventional control",
    ),
    c(
        "MODE_VCM_ONLY",
        MODE_VCM_ONLY as u64,
        "ServoTelemetry.mode: the VCM alone",
    ),
    c(
        "MODE_DECOUPLED",
        MODE_DECOUPLED as u64,
        "ServoTelemetry.mode: servo-node's decoupled master-slave law",
    ),
    c(
        "MODE_USER",
        MODE_USER as u64,
        "ServoTelemetry.mode: a control law of the user's own",
    ),
    c(
        "CLOCK_REALTIME",
        CLOCK_REALTIME as u64,
        "PlantTruth.clock: ticks paced on the wall clock",
    ),
    c(
        "CLOCK_LOCKSTEP",
        CLOCK_LOCKSTEP as u64,
        "PlantTruth.clock: every command awaited",
    ),
    c(
        "LOOP_BUFFER",
        LOOP_BUFFER as u64,
        "subscriber buffer of the loop (a servo on sample, the plant on command)",
    ),
    c(
        "RECORDER_BUFFER",
        RECORDER_BUFFER as u64,
        "subscriber_max_buffer_size of sample, command, telemetry, truth",
    ),
    c(
        "REFERENCE_BUFFER",
        REFERENCE_BUFFER as u64,
        "subscriber_max_buffer_size of reference, and a servo's buffer on it",
    ),
    c(
        "MAX_SUBSCRIBERS",
        MAX_SUBSCRIBERS as u64,
        "max_subscribers of every publish-subscribe service",
    ),
    c("MAX_NODES", MAX_NODES as u64, "max_nodes of every service"),
    c(
        "SUBSCRIBER_MAX_BORROWED_SAMPLES",
        SUBSCRIBER_MAX_BORROWED_SAMPLES as u64,
        "subscriber_max_borrowed_samples of every publish-subscribe service",
    ),
    c(
        "HISTORY_SIZE",
        HISTORY_SIZE as u64,
        "history_size of every publish-subscribe service",
    ),
    c(
        "SAFE_OVERFLOW",
        SAFE_OVERFLOW as u64,
        "enable_safe_overflow of every publish-subscribe service (1: true)",
    ),
    c(
        "EVENT_MAX_NOTIFIERS",
        EVENT_MAX_NOTIFIERS as u64,
        "max_notifiers of the sample and command event services",
    ),
    c(
        "EVENT_MAX_LISTENERS",
        EVENT_MAX_LISTENERS as u64,
        "max_listeners of the sample and command event services",
    ),
    c(
        "INSTANCE_MAX_LEN",
        INSTANCE_MAX_LEN as u64,
        "the longest instance name (A-Z a-z 0-9 . _ -)",
    ),
];

/// A doc comment as plain text: the lines joined, intra-doc links as their text
/// (`[`FLAG_LAST`]` → `FLAG_LAST`), backquotes kept, surrounding space trimmed.
pub fn plain(doc: &str) -> String {
    let mut s = doc.split_whitespace().collect::<Vec<_>>().join(" ");
    while let Some(start) = s.find("[`") {
        let Some(len) = s[start..].find("`]") else {
            break;
        };
        let inner = s[start + 1..start + len + 1].to_string();
        s.replace_range(start..start + len + 2, &inner);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_message_is_covered_without_padding() {
        for m in messages() {
            let mut at = 0;
            for f in m.fields {
                assert_eq!(
                    f.offset, at,
                    "{}.{} starts where the last ended",
                    m.name, f.name
                );
                assert_eq!(f.offset % f.size, 0, "{}.{} is aligned", m.name, f.name);
                assert!(
                    !plain(f.doc).is_empty(),
                    "{}.{} has a doc comment",
                    m.name,
                    f.name
                );
                at += f.size;
            }
            assert_eq!(at, m.size, "{}: no trailing padding", m.name);
            assert_eq!(m.align, 8, "{}", m.name);
            assert_eq!(
                m.topic,
                TOPICS[messages().iter().position(|x| x == &m).unwrap()]
            );
        }
        assert_eq!(
            messages()[1].fields[1].offset,
            core::mem::offset_of!(Command, u_vcm_v)
        );
    }

    #[test]
    fn doc_comments_read_as_plain_text() {
        assert_eq!(
            plain(" [`FLAG_LAST`], [`FLAG_LOCKSTEP`].\n more"),
            "`FLAG_LAST`, `FLAG_LOCKSTEP`. more"
        );
        assert_eq!(plain(" A [`Topic::Sample`] x"), "A `Topic::Sample` x");
    }

    #[test]
    fn constant_names_are_unique() {
        for (i, a) in CONSTANTS.iter().enumerate() {
            assert!(
                CONSTANTS[i + 1..].iter().all(|b| b.name != a.name),
                "{}",
                a.name
            );
        }
    }
}
