//! The messages: one plain struct per kind, every integer fixed-width little-endian
//! (`postcard::fixint::le`), so every frame of one kind has one length
//! ([`Kind::body_len`]). PROTOCOL.md gives the byte offsets.

use serde::{Deserialize, Serialize};

/// The message kind: the `kind` field of the header (u16, little-endian). 0 is never a
/// kind, so an all-zero datagram is refused as an unknown kind after the other checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u16)]
pub enum Kind {
    /// [`Hello`], host → board.
    Hello = 1,
    /// [`HelloAck`], board → host.
    HelloAck = 2,
    /// [`Reject`], either way (usually board → host, answering a `Hello`).
    Reject = 3,
    /// [`Sample`], board → host, once per tick.
    Sample = 4,
    /// [`Command`], host → board, once per tick.
    Command = 5,
    /// [`Arm`], host → board.
    Arm = 6,
    /// [`Disarm`], host → board.
    Disarm = 7,
    /// [`Reset`], host → board.
    Reset = 8,
    /// [`Fault`], board → host.
    Fault = 9,
    /// [`Stats`], either way, once a second.
    Stats = 10,
}

impl Kind {
    /// Every kind, in tag order.
    pub const ALL: [Kind; 10] = [
        Kind::Hello,
        Kind::HelloAck,
        Kind::Reject,
        Kind::Sample,
        Kind::Command,
        Kind::Arm,
        Kind::Disarm,
        Kind::Reset,
        Kind::Fault,
        Kind::Stats,
    ];

    /// The kind with this header tag, or `None` for a tag this version does not know.
    pub const fn from_tag(tag: u16) -> Option<Kind> {
        match tag {
            1 => Some(Kind::Hello),
            2 => Some(Kind::HelloAck),
            3 => Some(Kind::Reject),
            4 => Some(Kind::Sample),
            5 => Some(Kind::Command),
            6 => Some(Kind::Arm),
            7 => Some(Kind::Disarm),
            8 => Some(Kind::Reset),
            9 => Some(Kind::Fault),
            10 => Some(Kind::Stats),
            _ => None,
        }
    }

    /// The message's name, as in the schema text and PROTOCOL.md.
    pub const fn name(self) -> &'static str {
        match self {
            Kind::Hello => "Hello",
            Kind::HelloAck => "HelloAck",
            Kind::Reject => "Reject",
            Kind::Sample => "Sample",
            Kind::Command => "Command",
            Kind::Arm => "Arm",
            Kind::Disarm => "Disarm",
            Kind::Reset => "Reset",
            Kind::Fault => "Fault",
            Kind::Stats => "Stats",
        }
    }

    /// The body length in bytes (the datagram is [`crate::HEADER_LEN`] more).
    pub const fn body_len(self) -> usize {
        match self {
            Kind::Hello => 24,
            Kind::HelloAck => 40,
            Kind::Reject => 22,
            Kind::Sample => 36,
            Kind::Command => 44,
            Kind::Arm | Kind::Disarm | Kind::Reset => 8,
            Kind::Fault => 6,
            Kind::Stats => 44,
        }
    }

    /// The whole datagram's length in bytes: header plus body.
    pub const fn frame_len(self) -> usize {
        crate::HEADER_LEN + self.body_len()
    }
}

/// A program's own version (not the protocol's): the host's crate version or the
/// board's firmware version, so a report can name what was talking.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct SoftwareVersion {
    /// Major version.
    #[serde(with = "postcard::fixint::le")]
    pub major: u16,
    /// Minor version.
    #[serde(with = "postcard::fixint::le")]
    pub minor: u16,
    /// Patch version.
    #[serde(with = "postcard::fixint::le")]
    pub patch: u16,
}

/// The host opens a session: the timing contract it asks for. The host's protocol
/// version is the frame header's; its program version is `software`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    /// Random, chosen by the host for this session; every later host frame that names a
    /// session must carry it, and an armed board drops datagrams of any other.
    #[serde(with = "postcard::fixint::le")]
    pub session_id: u64,
    /// The sample period Ts, ns (25 000 at 40 kHz).
    #[serde(with = "postcard::fixint::le")]
    pub ts_ns: u32,
    /// The computation delay Td, ns: the command for tick k is applied at
    /// t_k + Td + D·Ts.
    #[serde(with = "postcard::fixint::le")]
    pub td_ns: u32,
    /// D: whole sample periods of extra delay for the link (0 is the in-process contract).
    #[serde(with = "postcard::fixint::le")]
    pub delay_periods: u16,
    /// The host program's version.
    pub software: SoftwareVersion,
}

/// The board accepts a [`Hello`]: the contract it will run (equal to the one asked for;
/// a board that cannot run it answers [`Reject`] instead).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HelloAck {
    /// The board's identity (serial number or UUID), raw bytes.
    pub board_id: [u8; 16],
    /// The `Hello`'s session id, echoed.
    #[serde(with = "postcard::fixint::le")]
    pub session_id: u64,
    /// The accepted sample period Ts, ns.
    #[serde(with = "postcard::fixint::le")]
    pub ts_ns: u32,
    /// The accepted computation delay Td, ns.
    #[serde(with = "postcard::fixint::le")]
    pub td_ns: u32,
    /// The accepted extra delay D, whole sample periods.
    #[serde(with = "postcard::fixint::le")]
    pub delay_periods: u16,
    /// The board firmware's version (its protocol version is the frame header's).
    pub software: SoftwareVersion,
}

/// One side's protocol identity, as a header carries it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ProtocolId {
    /// Protocol major version.
    pub major: u8,
    /// Protocol minor version.
    pub minor: u8,
    /// Schema hash of the message set ([`crate::SCHEMA_HASH`] for this crate).
    #[serde(with = "postcard::fixint::le")]
    pub schema_hash: u32,
}

impl ProtocolId {
    /// This crate's protocol identity.
    pub const OURS: ProtocolId = ProtocolId {
        major: crate::PROTOCOL_MAJOR,
        minor: crate::PROTOCOL_MINOR,
        schema_hash: crate::SCHEMA_HASH,
    };
}

/// Why a [`Reject`] was sent: its `reason_code` (u16). Codes a receiver does not know
/// (a newer minor version may add some) are reported by number.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u16)]
pub enum RejectReason {
    /// The received frame's major version is not the sender's.
    MajorMismatch = 1,
    /// Same major, another schema hash: the two were built from different message sets.
    SchemaMismatch = 2,
    /// The board cannot run the asked sample period Ts.
    TsUnsupported = 3,
    /// The board cannot run the asked computation delay Td.
    TdUnsupported = 4,
    /// The board cannot run the asked extra delay D.
    DelayUnsupported = 5,
    /// The board is armed with another session and host.
    Busy = 6,
    /// The frame named a session the board does not have.
    UnknownSession = 7,
}

impl RejectReason {
    /// The reason with this code, or `None` for a code this version does not know.
    pub const fn from_code(code: u16) -> Option<RejectReason> {
        match code {
            1 => Some(RejectReason::MajorMismatch),
            2 => Some(RejectReason::SchemaMismatch),
            3 => Some(RejectReason::TsUnsupported),
            4 => Some(RejectReason::TdUnsupported),
            5 => Some(RejectReason::DelayUnsupported),
            6 => Some(RejectReason::Busy),
            7 => Some(RejectReason::UnknownSession),
            _ => None,
        }
    }
}

/// A refusal, with both sides' protocol identities so the mismatch can be reported with
/// both versions named. Its layout is frozen across major versions ([`crate::peek_reject`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Reject {
    /// The session id of the refused frame, or 0 if it carried none or was unreadable.
    #[serde(with = "postcard::fixint::le")]
    pub session_id: u64,
    /// A [`RejectReason`] code ([`Reject::reason`]).
    #[serde(with = "postcard::fixint::le")]
    pub reason_code: u16,
    /// The refusing side's protocol identity.
    pub sender: ProtocolId,
    /// The protocol identity found in the refused frame's header.
    pub received: ProtocolId,
}

impl Reject {
    /// The reason, or `Err(code)` for a code this version does not know.
    pub const fn reason(&self) -> Result<RejectReason, u16> {
        match RejectReason::from_code(self.reason_code) {
            Some(reason) => Ok(reason),
            None => Err(self.reason_code),
        }
    }
}

/// [`Sample::status`]: the board is armed (commands are applied).
pub const STATUS_ARMED: u32 = 1 << 0;
/// [`Sample::status`]: a [`Fault`] is latched; only [`Reset`] clears it.
pub const STATUS_FAULT_LATCHED: u32 = 1 << 1;
/// [`Sample::status`]: the outputs are in the safe state (hold, coast or retract).
pub const STATUS_SAFE_STATE: u32 = 1 << 2;
/// [`Sample::status`]: the board's watchdog tripped (W ticks without a valid datagram).
pub const STATUS_WATCHDOG_TRIPPED: u32 = 1 << 3;
/// [`Sample::status`]: no command was applied at the tick just past; the output held.
pub const STATUS_HELD: u32 = 1 << 4;
/// [`Sample::status`]: `last_tick_applied` is valid (a command has been applied since
/// `Arm`); while clear, `last_tick_applied` is 0 and means nothing.
pub const STATUS_APPLIED_VALID: u32 = 1 << 5;

/// [`Sample::status`] bits 8–11: the safe-state code the board's outputs are in (the
/// drive contract's codes: 0 none, 1 hold, 2 coast, 3 retract, 4 parked; 5–15 are
/// reserved), so a host can tell its servo which safe state the drive took. Added in a
/// minor-compatible way: a receiver that does not know these bits ignores them.
pub const STATUS_SAFE_STATE_CODE_SHIFT: u32 = 8;
/// The mask of [`STATUS_SAFE_STATE_CODE_SHIFT`]'s four bits, `0xF00`.
pub const STATUS_SAFE_STATE_CODE_MASK: u32 = 0xF << STATUS_SAFE_STATE_CODE_SHIFT;

/// The safe-state code in a [`Sample::status`] (bits 8–11).
pub const fn status_safe_state_code(status: u32) -> u32 {
    (status & STATUS_SAFE_STATE_CODE_MASK) >> STATUS_SAFE_STATE_CODE_SHIFT
}

/// One ADC latch of the board, sent at once.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// The board's tick k (wrapping; compare with [`crate::tick_delta`]).
    #[serde(with = "postcard::fixint::le")]
    pub tick: u32,
    /// When the ADC latched, on the board's clock, ns.
    #[serde(with = "postcard::fixint::le")]
    pub latch_time_ns: u64,
    /// Measured head position, µm.
    pub y_meas_um: f64,
    /// `STATUS_*` bits; bits not defined here are sent as 0 and ignored.
    #[serde(with = "postcard::fixint::le")]
    pub status: u32,
    /// The `for_tick` of the last command applied (valid with [`STATUS_APPLIED_VALID`]).
    #[serde(with = "postcard::fixint::le")]
    pub last_tick_applied: u32,
    /// Ticks since `Arm` at which no valid command was there to apply (wrapping).
    #[serde(with = "postcard::fixint::le")]
    pub miss_count: u32,
    /// Datagrams since `Arm` the board dropped: undecodable, foreign, late, duplicate or
    /// out of order (wrapping).
    #[serde(with = "postcard::fixint::le")]
    pub error_count: u32,
}

/// [`Command::flags`]: the host asks the board to take its safe state now.
pub const FLAG_SAFE_STATE_REQUEST: u32 = 1 << 0;
/// [`Command::flags`]: the controller restarted; this command does not continue the
/// previous one (the board must not extrapolate across it).
pub const FLAG_RESYNC: u32 = 1 << 1;

/// The host's answer to one [`Sample`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// The tick of the sample this command was computed from.
    #[serde(with = "postcard::fixint::le")]
    pub answers_tick: u32,
    /// The tick it is for: applied at t_for + Td + D·Ts; late, duplicate or out of order
    /// it is dropped and counted.
    #[serde(with = "postcard::fixint::le")]
    pub for_tick: u32,
    /// VCM amplifier input, V.
    pub u_vcm_v: f64,
    /// PZT amplifier input, V.
    pub u_pzt_v: f64,
    /// When the host received sample `answers_tick`, on the host's clock, ns.
    #[serde(with = "postcard::fixint::le")]
    pub host_rx_ns: u64,
    /// When the host sent this command, on the host's clock, ns.
    #[serde(with = "postcard::fixint::le")]
    pub host_tx_ns: u64,
    /// `FLAG_*` bits; bits not defined here are sent as 0 and ignored.
    #[serde(with = "postcard::fixint::le")]
    pub flags: u32,
}

/// Start applying commands for this session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Arm {
    /// The session of the accepted `Hello`.
    #[serde(with = "postcard::fixint::le")]
    pub session_id: u64,
}

/// Stop applying commands and take the safe state; the session stays open.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Disarm {
    /// The session of the accepted `Hello`.
    #[serde(with = "postcard::fixint::le")]
    pub session_id: u64,
}

/// Clear a latched fault and the watchdog; the board comes back disarmed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Reset {
    /// The session of the accepted `Hello`.
    #[serde(with = "postcard::fixint::le")]
    pub session_id: u64,
}

/// [`Fault::code`]: M consecutive ticks without a command to apply.
pub const FAULT_COMMAND_MISSES: u16 = 1;
/// [`Fault::code`]: the board's watchdog, W ticks without a valid datagram.
pub const FAULT_WATCHDOG: u16 = 2;
/// [`Fault::code`]: the board's leaky error counter passed its limit.
pub const FAULT_ERROR_COUNTER: u16 = 3;
/// [`Fault::code`]: the host asked for it ([`FLAG_SAFE_STATE_REQUEST`]).
pub const FAULT_HOST_REQUEST: u16 = 4;
/// [`Fault::code`]: codes from here up are the board's own (amplifier, ADC, ...).
pub const FAULT_BOARD_SPECIFIC_MIN: u16 = 0x8000;

/// The name of a [`Fault::code`], as reports print it: `command misses`, `watchdog`,
/// `error counter`, `host request`, `board specific` (0x8000 and up), `unknown`.
///
/// ```
/// use dsa_protocol::messages::{fault_name, FAULT_WATCHDOG};
/// assert_eq!(fault_name(FAULT_WATCHDOG), "watchdog");
/// assert_eq!(fault_name(0x8001), "board specific");
/// assert_eq!(fault_name(9), "unknown");
/// ```
pub const fn fault_name(code: u16) -> &'static str {
    match code {
        FAULT_COMMAND_MISSES => "command misses",
        FAULT_WATCHDOG => "watchdog",
        FAULT_ERROR_COUNTER => "error counter",
        FAULT_HOST_REQUEST => "host request",
        c if c >= FAULT_BOARD_SPECIFIC_MIN => "board specific",
        _ => "unknown",
    }
}

/// The board latched a fault and took its safe state; it stays latched until [`Reset`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Fault {
    /// A `FAULT_*` code.
    #[serde(with = "postcard::fixint::le")]
    pub code: u16,
    /// The tick at which it latched.
    #[serde(with = "postcard::fixint::le")]
    pub tick: u32,
}

/// Link statistics, sent by each side once a second. Counts are of datagrams the
/// sender received, cumulative since `Arm` and wrapping, so a lost `Stats` loses nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Stats {
    /// The sender's latest tick when it took these numbers.
    #[serde(with = "postcard::fixint::le")]
    pub tick: u32,
    /// Valid datagrams received and used.
    #[serde(with = "postcard::fixint::le")]
    pub received: u32,
    /// Expected datagrams that never came (a tick's sample or command).
    #[serde(with = "postcard::fixint::le")]
    pub dropped: u32,
    /// Datagrams that came after the tick they were for.
    #[serde(with = "postcard::fixint::le")]
    pub late: u32,
    /// Datagrams for a tick already served.
    #[serde(with = "postcard::fixint::le")]
    pub duplicate: u32,
    /// Datagrams older than one already received.
    #[serde(with = "postcard::fixint::le")]
    pub out_of_order: u32,
    /// Datagrams refused by `decode` or from a foreign address or session.
    #[serde(with = "postcard::fixint::le")]
    pub bad: u32,
    /// Mean round trip over the last second, ns; 0 if none was measured.
    #[serde(with = "postcard::fixint::le")]
    pub rtt_mean_ns: u32,
    /// Largest round trip over the last second, ns; 0 if none was measured.
    #[serde(with = "postcard::fixint::le")]
    pub rtt_max_ns: u32,
    /// Host clock minus board clock, ns, the latest estimate (PROTOCOL.md, "Timing and clocks").
    #[serde(with = "postcard::fixint::le")]
    pub clock_offset_ns: i64,
}

/// Any message: what a frame carries after its header.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    /// See [`Hello`].
    Hello(Hello),
    /// See [`HelloAck`].
    HelloAck(HelloAck),
    /// See [`Reject`].
    Reject(Reject),
    /// See [`Sample`].
    Sample(Sample),
    /// See [`Command`].
    Command(Command),
    /// See [`Arm`].
    Arm(Arm),
    /// See [`Disarm`].
    Disarm(Disarm),
    /// See [`Reset`].
    Reset(Reset),
    /// See [`Fault`].
    Fault(Fault),
    /// See [`Stats`].
    Stats(Stats),
}

impl Message {
    /// The kind tag this message is sent with.
    pub const fn kind(&self) -> Kind {
        match self {
            Message::Hello(_) => Kind::Hello,
            Message::HelloAck(_) => Kind::HelloAck,
            Message::Reject(_) => Kind::Reject,
            Message::Sample(_) => Kind::Sample,
            Message::Command(_) => Kind::Command,
            Message::Arm(_) => Kind::Arm,
            Message::Disarm(_) => Kind::Disarm,
            Message::Reset(_) => Kind::Reset,
            Message::Fault(_) => Kind::Fault,
            Message::Stats(_) => Kind::Stats,
        }
    }
}
