//! The messages of the loop, as they lie in shared memory.
//!
//! Every message is `#[repr(C)]`, fixed size, made only of `u64`/`i64`/`f64`/`u32` fields
//! laid out without implicit padding, and (feature `ipc`) iceoryx2's `ZeroCopySend`. Its type name
//! carries the contract version (`hdd-dual-stage/wire/v3/…`), so a node built from a
//! different contract is refused when it opens the service, instead of misreading bytes
//! (see `loop_ipc::services`). Field names carry their units.
//!
//! Timestamps named `*_ns` are `CLOCK_MONOTONIC` nanoseconds (`node_runtime::clock`), one clock
//! that every process of the machine shares, so a difference of two stamps taken in two
//! processes is a latency.

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// The version of this contract. Every message type name contains `/v{CONTRACT_VERSION}/`;
/// bump it (and the type names) whenever a message's layout or meaning changes.
pub const CONTRACT_VERSION: u32 = 3;

/// Common to every message of the contract. With feature `ipc`, a message is also
/// iceoryx2's `ZeroCopySend`, under the type name [`Message::TYPE_NAME`].
#[cfg(feature = "ipc")]
pub trait Message: ZeroCopySend + Copy + Default + core::fmt::Debug + 'static {
    /// The topic (service) this message travels on.
    const TOPIC: crate::names::Topic;
    /// The type name the services compare on open (`hdd-dual-stage/wire/v3/…`).
    const TYPE_NAME: &'static str;
    /// What the message is, its doc comment (`CONTRACT.md` and the bindings show it).
    const DOC: &'static str;
    /// Every field in memory order, with its offset (`core::mem::offset_of!`), size and
    /// doc comment: the layout the C header and the Python structures are generated from
    /// ([`crate::layout`]).
    const FIELDS: &'static [crate::layout::Field];
}

/// Common to every message of the contract. With feature `ipc`, a message is also
/// iceoryx2's `ZeroCopySend`, under the type name [`Message::TYPE_NAME`].
#[cfg(not(feature = "ipc"))]
pub trait Message: Copy + Default + core::fmt::Debug + 'static {
    /// The topic (service) this message travels on.
    const TOPIC: crate::names::Topic;
    /// The type name the services compare on open (`hdd-dual-stage/wire/v3/…`).
    const TYPE_NAME: &'static str;
    /// What the message is, its doc comment (`CONTRACT.md` and the bindings show it).
    const DOC: &'static str;
    /// Every field in memory order, with its offset (`core::mem::offset_of!`), size and
    /// doc comment: the layout the C header and the Python structures are generated from
    /// ([`crate::layout`]).
    const FIELDS: &'static [crate::layout::Field];
}

macro_rules! message {
    (
        $(#[doc = $doc:literal])*
        pub struct $name:ident : $topic:ident = $tname:literal {
            $( $(#[doc = $fdoc:literal])* pub $field:ident : $ty:ident, )*
        }
    ) => {
        #[repr(C)]
        #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
        #[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
        #[cfg_attr(feature = "ipc", type_name($tname))]
        $(#[doc = $doc])*
        pub struct $name {
            $( $(#[doc = $fdoc])* pub $field: $ty, )*
        }

        impl Message for $name {
            const TOPIC: crate::names::Topic = crate::names::Topic::$topic;
            const TYPE_NAME: &'static str = $tname;
            const DOC: &'static str = concat!($($doc),*);
            const FIELDS: &'static [crate::layout::Field] = &[
                $( crate::layout::Field {
                    name: stringify!($field),
                    scalar: <$ty as crate::layout::ScalarType>::SCALAR,
                    offset: core::mem::offset_of!($name, $field),
                    size: core::mem::size_of::<$ty>(),
                    doc: concat!($($fdoc),*),
                }, )*
            ];
        }

        crate::csv_record!($name { $($field),* });
        crate::packed_record!($name { $($field: $ty),* });
    };
}

/// [`PositionSample::flags`]: the plant's last sample of the run; the servo answers it and
/// ends.
pub const FLAG_LAST: u32 = 1;
/// [`PositionSample::flags`]: the plant runs in lockstep (it waits for every command).
pub const FLAG_LOCKSTEP: u32 = 2;
/// [`PositionSample::flags`]: the tick before this sample did not apply the command due
/// at it (none came in time, or it was refused, or a safe output was applied): the drive
/// held the command it applied before (or its safe output). A servo that fits a model to
/// the commands it sent (the adaptive notches) takes the held one instead. Added in v3
/// without a layout change: a servo that does not know this bit ignores it.
pub const FLAG_HELD: u32 = 4;

message! {
    /// plant → servo, monitor: the measured head position at tick k (t_k = k·Ts).
    pub struct PositionSample: Sample = "hdd-dual-stage/wire/v3/PositionSample" {
        /// Tick number k, from 0, one per sample period.
        pub seq: u64,
        /// Simulated time t_k = k·Ts, s.
        pub t_s: f64,
        /// Measured position y − d + noise, quantized by the ADC, µm.
        pub y_meas_um: f64,
        /// When the plant published this sample, monotonic ns.
        pub published_ns: u64,
        /// The plant's sample period Ts, ns (the servo refuses a plant whose timing differs from its own).
        pub ts_ns: u32,
        /// The plant's computation delay Td, ns: command k is applied at t_k + Td.
        pub td_ns: u32,
        /// [`FLAG_LAST`], [`FLAG_LOCKSTEP`], [`FLAG_HELD`].
        pub flags: u32,
        /// The safe output the plant applies at this tick: [`SAFE_NONE`] while it applies
        /// the servo's commands (or holds the last one for fewer than M ticks),
        /// [`SAFE_HOLD`], [`SAFE_COAST`], [`SAFE_RETRACT`] or [`SAFE_PARKED`] once its
        /// amplifier watchdog has tripped. A servo that sees it leave [`SAFE_NONE`] knows
        /// the drive did not get its commands and resynchronises its estimator.
        pub safe_state: u32,
        /// Drawn at random when the plant starts: a new value is a new plant (its seq
        /// starts again from 0), which the servo detects and resynchronises to.
        pub plant_run_id: u64,
        /// The link delay D, whole periods: command k is applied at t_k + Td + D·Ts (0 for
        /// the emulated drive; a board behind a network link runs D ≥ 1). The servo
        /// refuses a plant whose D differs from its own, since its prediction spans
        /// Td + D·Ts.
        pub delay_periods: u32,
        /// Always 0 (keeps the layout free of implicit padding).
        pub reserved: u32,
    }
}

message! {
    /// servo → plant, monitor: the command that answers sample `seq`.
    pub struct Command: Command = "hdd-dual-stage/wire/v3/Command" {
        /// The sample this command answers.
        pub seq: u64,
        /// VCM amplifier input, V (after the notch).
        pub u_vcm_v: f64,
        /// PZT amplifier input, V (after the notches).
        pub u_pzt_v: f64,
        /// When the servo had the sample, monotonic ns.
        pub received_ns: u64,
        /// When the servo sent this command, monotonic ns.
        pub sent_ns: u64,
        /// Samples the servo left unanswered so far (the seq gaps between the samples it
        /// answered: passed over for a newer one, or dropped from its buffer while it
        /// was descheduled).
        pub skipped_total: u64,
        /// [`CMD_RESET`]: release a latched retract (the drive applies commands again).
        pub flags: u32,
        /// Zero.
        pub reserved: u32,
    }
}

/// [`Command::flags`]: release the plant's latched safe state (a retract, parked or not);
/// the command itself is applied as usual.
pub const CMD_RESET: u32 = 1;

/// [`PositionSample::safe_state`], [`PlantTruth::safe_state`]: no safe output; the plant
/// applies the servo's commands (or holds the last one, for fewer than M missed ticks).
pub const SAFE_NONE: u32 = 0;
/// The watchdog tripped and the plant holds the last command (`safe_output = "hold"`,
/// the old behaviour, kept for comparison).
pub const SAFE_HOLD: u32 = 1;
/// The watchdog tripped and both amplifiers are at 0 V (`safe_output = "coast"`); a
/// command that arrives again is applied again.
pub const SAFE_COAST: u32 = 2;
/// The watchdog tripped and the VCM is driven at the retract voltage toward the parking
/// crash stop (`safe_output = "retract"`); latched until a command with [`CMD_RESET`].
pub const SAFE_RETRACT: u32 = 3;
/// A retract reached the parking stop: the head is parked, 0 V on both amplifiers;
/// latched until a command with [`CMD_RESET`].
pub const SAFE_PARKED: u32 = 4;

/// Every safe state of the contract and its name, as summaries and reports spell it.
pub const SAFE_STATES: [(u32, &str); 5] = [
    (SAFE_NONE, "none"),
    (SAFE_HOLD, "hold"),
    (SAFE_COAST, "coast"),
    (SAFE_RETRACT, "retract"),
    (SAFE_PARKED, "parked"),
];

/// The name of a safe-state code (`None` for a code no state has).
pub fn safe_state_name(code: u32) -> Option<&'static str> {
    SAFE_STATES
        .iter()
        .find(|(c, _)| *c == code)
        .map(|(_, n)| *n)
}

/// A safe-state code that reads and writes as its name (`"coast"`) in summaries and
/// reports, through [`SAFE_STATES`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SafeStateCode(pub u32);

/// One bit of [`PlantTruth::events`] that reads and writes as its name
/// (`"watchdog-tripped"`), through [`EVENTS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct EventBit(pub u32);

macro_rules! named_code {
    ($ty:ident, $table:ident, $what:literal) => {
        impl Serialize for $ty {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                match $table.iter().find(|(c, _)| *c == self.0) {
                    Some((_, name)) => s.serialize_str(name),
                    None => Err(serde::ser::Error::custom(format_args!(
                        "{} is not a {} code",
                        self.0, $what
                    ))),
                }
            }
        }

        impl<'de> Deserialize<'de> for $ty {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let name = <std::borrow::Cow<'de, str>>::deserialize(d)?;
                match $table.iter().find(|(_, n)| *n == name) {
                    Some((c, _)) => Ok($ty(*c)),
                    None => Err(serde::de::Error::custom(format_args!(
                        "`{name}` is not a {}: one of {:?}",
                        $what,
                        $table.map(|(_, n)| n)
                    ))),
                }
            }
        }
    };
}

named_code!(SafeStateCode, SAFE_STATES, "safe state");
named_code!(EventBit, EVENTS, "safety event");

/// [`PlantTruth::events`]: the amplifier watchdog tripped at this tick (M consecutive
/// missed commands); the safe output applies from this tick on.
pub const EVENT_WATCHDOG_TRIPPED: u32 = 1;
/// A command arrived again after the watchdog had tripped and is applied (hold, coast).
pub const EVENT_RECOVERED: u32 = 2;
/// A retract reached the parking stop.
pub const EVENT_PARKED: u32 = 4;
/// The head hit a crash stop during the period that ended at this tick.
pub const EVENT_CRASH_STOP: u32 = 8;
/// A command with [`CMD_RESET`] released a latched retract.
pub const EVENT_RESET: u32 = 16;

/// Every event bit of [`PlantTruth::events`] and its name.
pub const EVENTS: [(u32, &str); 5] = [
    (EVENT_WATCHDOG_TRIPPED, "watchdog-tripped"),
    (EVENT_RECOVERED, "recovered"),
    (EVENT_PARKED, "parked"),
    (EVENT_CRASH_STOP, "crash-stop"),
    (EVENT_RESET, "reset"),
];

/// [`ServoTelemetry::mode`] of `Mode::Proposed`.
pub const MODE_PROPOSED: u32 = 0;
/// [`ServoTelemetry::mode`] of `Mode::Conventional`.
pub const MODE_CONVENTIONAL: u32 = 1;
/// [`ServoTelemetry::mode`] of `Mode::VcmOnly`.
pub const MODE_VCM_ONLY: u32 = 2;
/// [`ServoTelemetry::mode`] of `Mode::Decoupled`: servo-node's second built-in law, the
/// linear decoupled master–slave dual-stage loop (`servo_node::decoupled`).
pub const MODE_DECOUPLED: u32 = 3;
/// [`ServoTelemetry::mode`] of a control law of the user's own (servo-node's
/// `ControlLaw` trait, or a servo process in another language).
pub const MODE_USER: u32 = 100;

/// Every servo mode of the contract: its [`ServoTelemetry::mode`] code and its name, as
/// controller files, scenario files, command lines and reports spell it. The one table
/// of mode names: everything else converts through [`mode_name`] and [`mode_code`].
pub const MODES: [(u32, &str); 5] = [
    (MODE_PROPOSED, "proposed"),
    (MODE_CONVENTIONAL, "conventional"),
    (MODE_VCM_ONLY, "vcm-only"),
    (MODE_DECOUPLED, "decoupled"),
    (MODE_USER, "user"),
];

/// The name of a mode code (`None` for a code no mode has).
pub fn mode_name(code: u32) -> Option<&'static str> {
    MODES.iter().find(|(c, _)| *c == code).map(|(_, n)| *n)
}

/// The code of a mode name (`None` for a name no mode has).
pub fn mode_code(name: &str) -> Option<u32> {
    MODES.iter().find(|(_, n)| *n == name).map(|(c, _)| *c)
}

message! {
    /// servo → monitor: what the controller did with sample `seq`.
    pub struct ServoTelemetry: Telemetry = "hdd-dual-stage/wire/v3/ServoTelemetry" {
        /// The sample answered.
        pub seq: u64,
        /// Reference position yr, µm.
        pub yr_um: f64,
        /// Measured position the controller used, µm.
        pub y_meas_um: f64,
        /// Estimated VCM position, µm.
        pub yv_hat_um: f64,
        /// Estimated VCM velocity, µm/s.
        pub vv_hat_um_per_s: f64,
        /// Estimated PZT position, µm.
        pub yp_hat_um: f64,
        /// Estimated PZT velocity, µm/s.
        pub vp_hat_um_per_s: f64,
        /// CNF weight γ (eq. 35).
        pub gamma: f64,
        /// Damping ratio ζ1 of the PTOS linear region in use (eq. 36).
        pub zeta1: f64,
        /// VCM law output before the notch, V.
        pub u1_law_v: f64,
        /// PZT law output before the notches, V.
        pub u2_law_v: f64,
        /// VCM command sent, V.
        pub u_vcm_v: f64,
        /// PZT command sent, V.
        pub u_pzt_v: f64,
        /// When the plant published the sample, monotonic ns (copied from it).
        pub sample_published_ns: u64,
        /// When the servo had the sample, monotonic ns.
        pub received_ns: u64,
        /// When the servo sent the command, monotonic ns.
        pub sent_ns: u64,
        /// Controller computation time for this sample (seek handling and the law), ns.
        pub compute_ns: u64,
        /// Samples left unanswered so far (the seq gaps between answered samples; the
        /// servo never answers a stale sample).
        pub skipped_total: u64,
        /// Seek requests applied so far.
        pub seeks_applied: u64,
        /// Seek requests refused so far (non-finite target, or the queue was full).
        pub seeks_rejected: u64,
        /// Samples refused at the servo's edge so far (non-finite or out of the drive's
        /// range, or from a plant of another timing): they never reach the law, and the
        /// estimator coasts over them.
        pub samples_refused_total: u64,
        /// Plant restarts detected so far (a new `plant_run_id`, or seq going back);
        /// at each the estimator was re-initialised from the measured position.
        pub plant_restarts_total: u64,
        /// [`MODE_PROPOSED`], [`MODE_CONVENTIONAL`], [`MODE_VCM_ONLY`], [`MODE_DECOUPLED`]
        /// or [`MODE_USER`].
        pub mode: u32,
        /// 1 when the head is on track and writes are allowed: |PES| within the write
        /// window (±10 % of the track pitch by default) for the last N samples in a row;
        /// 0 when writes are inhibited.
        pub on_track: u32,
    }
}

/// [`PlantTruth::clock`]: ticks paced on the wall clock at 1/Ts.
pub const CLOCK_REALTIME: u32 = 0;
/// [`PlantTruth::clock`]: every command awaited; simulated time only.
pub const CLOCK_LOCKSTEP: u32 = 1;

message! {
    /// plant → monitor: what really happened at tick `seq`, which the servo never sees.
    pub struct PlantTruth: Truth = "hdd-dual-stage/wire/v3/PlantTruth" {
        /// Tick number k.
        pub seq: u64,
        /// Simulated time t_k, s.
        pub t_s: f64,
        /// True head position y = yV + yP at t_k, µm.
        pub y_um: f64,
        /// True VCM position at t_k, µm.
        pub yv_um: f64,
        /// True PZT position at t_k, µm.
        pub yp_um: f64,
        /// Track runout d at t_k, µm.
        pub d_um: f64,
        /// Measured position published in sample k, µm.
        pub y_meas_um: f64,
        /// VCM input applied from t_k + Td on (after clip and DAC), V.
        pub u_vcm_applied_v: f64,
        /// PZT input applied from t_k + Td on (after clip and DAC), V.
        pub u_pzt_applied_v: f64,
        /// The wall-clock deadline of tick k, monotonic ns (lockstep: the wake-up itself).
        pub deadline_ns: u64,
        /// When the plant woke for tick k, monotonic ns.
        pub wake_ns: u64,
        /// Wake-up minus deadline, ns, as cyclictest reports it (lockstep: 0).
        pub lateness_ns: i64,
        /// When sample k was published, monotonic ns.
        pub published_ns: u64,
        /// When command k reached the plant, monotonic ns; 0 if it did not by t_k + Td.
        pub command_arrival_ns: u64,
        /// Command arrival minus sample publication, ns; 0 on a miss.
        pub round_trip_ns: u64,
        /// Deadline misses so far, this one included.
        pub misses_total: u64,
        /// Commands that arrived after their deadline and were dropped, so far.
        pub late_commands_total: u64,
        /// 1 when command k was not there by t_k + Td and the previous command was held.
        pub miss: u32,
        /// [`CLOCK_REALTIME`] or [`CLOCK_LOCKSTEP`].
        pub clock: u32,
        /// Crash-stop impacts so far, this tick's included.
        pub crash_stops_total: u64,
        /// Amplifier-watchdog trips so far, this tick's included.
        pub watchdog_trips_total: u64,
        /// The safe output applied from t_k + Td on ([`SAFE_NONE`] … [`SAFE_PARKED`]).
        pub safe_state: u32,
        /// What happened at this tick: a bit set of [`EVENT_WATCHDOG_TRIPPED`],
        /// [`EVENT_RECOVERED`], [`EVENT_PARKED`], [`EVENT_CRASH_STOP`], [`EVENT_RESET`].
        pub events: u32,
    }
}

message! {
    /// anyone → servo, monitor: move the head (a seek), or change the track to follow.
    pub struct SeekRequest: Reference = "hdd-dual-stage/wire/v3/SeekRequest" {
        /// Chosen by the sender; echoed in nothing, for the sender's own records.
        pub request_id: u64,
        /// New absolute reference position yr, µm. Non-finite values are refused.
        pub yr_um: f64,
        /// The seek takes effect at the first sample with seq ≥ `at_seq` (0: the next sample).
        pub at_seq: u64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [&str; 5] = [
        PositionSample::TYPE_NAME,
        Command::TYPE_NAME,
        ServoTelemetry::TYPE_NAME,
        PlantTruth::TYPE_NAME,
        SeekRequest::TYPE_NAME,
    ];

    #[test]
    fn every_type_name_carries_the_contract_version() {
        let tag = format!("/v{CONTRACT_VERSION}/");
        for name in ALL {
            assert!(name.contains(&tag), "{name} lacks {tag}");
            assert_eq!(
                crate::names::contract_version_of(name),
                Some(CONTRACT_VERSION)
            );
        }
    }

    #[cfg(feature = "ipc")]
    #[test]
    fn iceoryx2_sees_the_same_type_names() {
        fn type_name<T: ZeroCopySend>() -> &'static str {
            // SAFETY: type_name only returns the string set by the derive.
            unsafe { <T as ZeroCopySend>::type_name() }
        }
        let seen = [
            type_name::<PositionSample>(),
            type_name::<Command>(),
            type_name::<ServoTelemetry>(),
            type_name::<PlantTruth>(),
            type_name::<SeekRequest>(),
        ];
        assert_eq!(seen, ALL);
    }

    #[test]
    fn mode_names_and_codes_are_one_table() {
        for (code, name) in MODES {
            assert_eq!(mode_name(code), Some(name));
            assert_eq!(mode_code(name), Some(code));
        }
        assert_eq!(mode_name(MODE_VCM_ONLY), Some("vcm-only"));
        assert_eq!(mode_name(MODE_DECOUPLED), Some("decoupled"));
        assert_eq!(mode_name(99), None);
        assert_eq!(mode_code("vcm_only"), None);
    }

    #[test]
    fn safe_states_and_events_are_one_table_each() {
        for (code, name) in SAFE_STATES {
            assert_eq!(safe_state_name(code), Some(name));
        }
        assert_eq!(safe_state_name(SAFE_PARKED + 1), None);
        let mut all = 0;
        for (bit, _) in EVENTS {
            assert_eq!(bit.count_ones(), 1, "an event is one bit");
            assert_eq!(all & bit, 0, "two events share bit {bit}");
            all |= bit;
        }
    }

    #[test]
    fn codes_read_and_write_as_their_names() {
        let j =
            serde_json::to_string(&(SafeStateCode(SAFE_COAST), EventBit(EVENT_PARKED))).unwrap();
        assert_eq!(j, r#"["coast","parked"]"#);
        let back: (SafeStateCode, EventBit) = serde_json::from_str(&j).unwrap();
        assert_eq!(back, (SafeStateCode(SAFE_COAST), EventBit(EVENT_PARKED)));
        assert!(serde_json::to_string(&SafeStateCode(99)).is_err());
        let e = serde_json::from_str::<EventBit>(r#""tripped""#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("watchdog-tripped"), "{e}");
    }

    #[test]
    fn layouts_have_no_implicit_padding() {
        // Sum of the field sizes equals the struct size: no hidden bytes that a
        // different compiler could fill differently.
        assert_eq!(core::mem::size_of::<PositionSample>(), 5 * 8 + 6 * 4);
        assert_eq!(core::mem::size_of::<Command>(), 6 * 8 + 2 * 4);
        assert_eq!(core::mem::size_of::<ServoTelemetry>(), 22 * 8 + 2 * 4);
        assert_eq!(core::mem::size_of::<PlantTruth>(), 19 * 8 + 4 * 4);
        assert_eq!(core::mem::size_of::<SeekRequest>(), 3 * 8);
    }

    #[test]
    fn postcard_round_trips_a_message() {
        let t = PlantTruth {
            seq: 7,
            y_um: 1.25,
            lateness_ns: -3,
            miss: 1,
            ..Default::default()
        };
        let bytes = postcard::to_allocvec(&t).unwrap();
        let back: PlantTruth = postcard::from_bytes(&bytes).unwrap();
        assert_eq!(back, t);
    }
}
