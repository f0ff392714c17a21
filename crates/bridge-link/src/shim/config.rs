//! The shim's configuration: one [`Faults`] per direction, the addresses, the seed and
//! the sizes of what it preallocates; raw serde structs, checked by
//! [`ShimConfig::validate`] before anything is bound.

use std::net::SocketAddr;

use dsa_protocol::{PROTOCOL_MAJOR, SCHEMA_HASH};
use serde::{Deserialize, Serialize};

use crate::endpoint::EndpointConfig;

/// The version a rewritten `Hello` claims (see [`Faults::wrong_hello`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum WrongVersion {
    /// Another protocol major version (byte 4 of the header). Not [`PROTOCOL_MAJOR`].
    Major(u8),
    /// Our major with another schema hash (bytes 6..10). Not [`SCHEMA_HASH`].
    SchemaHash(u32),
}

impl Default for WrongVersion {
    fn default() -> Self {
        WrongVersion::Major(PROTOCOL_MAJOR.wrapping_add(1))
    }
}

/// A span of the board's ticks during which a direction is dead: every datagram that
/// arrives while the shim's clock is in `[start_tick, start_tick + ticks)` (wrapping) is
/// dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Blackout {
    /// The first tick of the span.
    pub start_tick: u32,
    /// Its length, ticks. At least 1.
    pub ticks: u32,
}

impl Blackout {
    /// Whether `tick` is in the span.
    pub fn covers(&self, tick: u32) -> bool {
        let into = tick.wrapping_sub(self.start_tick);
        into < self.ticks
    }
}

/// The faults of one direction. Every probability is per datagram, in `[0, 1]`; all
/// default to 0 (a clean link). The decisions are drawn per datagram whatever the rates
/// (see [`crate::shim`]), so changing one rate does not reshuffle the others' draws.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Faults {
    /// Probability that a datagram is dropped.
    #[serde(default)]
    pub drop: f64,
    /// Probability that a datagram is corrupted: one byte of its magic flipped (all 8
    /// bits), so that any receiver's `decode` refuses it.
    #[serde(default)]
    pub corrupt: f64,
    /// Probability that a `Hello` is rewritten to claim `wrong_hello_as`, its header
    /// otherwise the protocol's and its body untouched, so that a board must refuse it
    /// naming both versions.
    #[serde(default)]
    pub wrong_hello: f64,
    /// The version a rewritten `Hello` claims. Default: major [`PROTOCOL_MAJOR`] + 1.
    #[serde(default)]
    pub wrong_hello_as: WrongVersion,
    /// Probability that a datagram is held for `delay_ticks` ticks of the board's clock.
    #[serde(default)]
    pub delay: f64,
    /// How long a delayed datagram is held, ticks. Default 1. At least 1.
    #[serde(default = "Faults::default_delay_ticks")]
    pub delay_ticks: u32,
    /// Probability that a datagram swaps places with the next one of its direction.
    #[serde(default)]
    pub reorder: f64,
    /// Probability that a datagram is sent twice, back to back.
    #[serde(default)]
    pub duplicate: f64,
    /// A span of ticks in which every datagram of this direction is dropped. Default none.
    #[serde(default)]
    pub blackout: Option<Blackout>,
}

impl Faults {
    fn default_delay_ticks() -> u32 {
        1
    }

    /// A clean link: no fault at all.
    pub const NONE: Faults = Faults {
        drop: 0.0,
        corrupt: 0.0,
        wrong_hello: 0.0,
        wrong_hello_as: WrongVersion::Major(PROTOCOL_MAJOR.wrapping_add(1)),
        delay: 0.0,
        delay_ticks: 1,
        reorder: 0.0,
        duplicate: 0.0,
        blackout: None,
    };

    /// Checks the ranges documented on each field; `direction` prefixes the field
    /// names in the error (`host_to_board`, `board_to_host`).
    pub fn validate(&self, direction: &'static str) -> Result<(), ShimConfigError> {
        let rates = [
            ("drop", self.drop),
            ("corrupt", self.corrupt),
            ("wrong_hello", self.wrong_hello),
            ("delay", self.delay),
            ("reorder", self.reorder),
            ("duplicate", self.duplicate),
        ];
        for (field, value) in rates {
            if !(0.0..=1.0).contains(&value) {
                return Err(ShimConfigError::Probability {
                    direction,
                    field,
                    value,
                });
            }
        }
        if self.delay_ticks == 0 {
            return Err(ShimConfigError::DelayTicksZero { direction });
        }
        if let Some(b) = self.blackout {
            if b.ticks == 0 {
                return Err(ShimConfigError::BlackoutTicksZero { direction });
            }
        }
        match self.wrong_hello_as {
            WrongVersion::Major(major) if major == PROTOCOL_MAJOR => {
                Err(ShimConfigError::WrongMajorIsOurs { direction, major })
            }
            WrongVersion::SchemaHash(hash) if hash == SCHEMA_HASH => {
                Err(ShimConfigError::WrongHashIsOurs { direction, hash })
            }
            _ => Ok(()),
        }
    }
}

impl Default for Faults {
    fn default() -> Self {
        Faults::NONE
    }
}

/// The largest `log_capacity`.
pub const MAX_LOG_CAPACITY: usize = 1 << 20;
/// The largest `queue_capacity`.
pub const MAX_QUEUE_CAPACITY: usize = 1 << 16;

/// Everything the shim needs, as written in a configuration file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShimConfig {
    /// The board's address: where host datagrams go, and the only address board
    /// datagrams are taken from.
    pub board: SocketAddr,
    /// The socket the host sends to (the host's "board address"). Default loopback, a
    /// port the kernel picks. The host's address is learned from what arrives here (the
    /// latest sender); board datagrams that come before are dropped as `no_host`.
    #[serde(default)]
    pub listen: EndpointConfig,
    /// The socket that talks to the board. Default loopback, a port the kernel picks.
    #[serde(default)]
    pub board_side: EndpointConfig,
    /// The seed of every decision. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Faults of the datagrams from the host to the board.
    #[serde(default)]
    pub host_to_board: Faults,
    /// Faults of the datagrams from the board to the host.
    #[serde(default)]
    pub board_to_host: Faults,
    /// Entries the action log holds (preallocated); later actions are counted in
    /// `log_overflow` only. Default 4096, at most [`MAX_LOG_CAPACITY`].
    #[serde(default = "ShimConfig::default_log_capacity")]
    pub log_capacity: usize,
    /// Whether plain forwards are logged too (off: only faults and their releases).
    /// Default false: at 40 kHz plain forwards fill any log in a moment.
    #[serde(default)]
    pub log_forwarded: bool,
    /// Datagrams the delay queue holds (preallocated); one delayed beyond it is dropped
    /// as `queue_full`. Default 256, 1 to [`MAX_QUEUE_CAPACITY`].
    #[serde(default = "ShimConfig::default_queue_capacity")]
    pub queue_capacity: usize,
}

impl ShimConfig {
    fn default_log_capacity() -> usize {
        4096
    }
    fn default_queue_capacity() -> usize {
        256
    }

    /// A clean shim in front of `board`: loopback sockets, seed 0, no faults.
    pub fn new(board: SocketAddr) -> ShimConfig {
        ShimConfig {
            board,
            listen: EndpointConfig::default(),
            board_side: EndpointConfig::default(),
            seed: 0,
            host_to_board: Faults::NONE,
            board_to_host: Faults::NONE,
            log_capacity: Self::default_log_capacity(),
            log_forwarded: false,
            queue_capacity: Self::default_queue_capacity(),
        }
    }

    /// Checks every range (both directions' faults, the sizes, the endpoints' policy).
    pub fn validate(&self) -> Result<(), ShimConfigError> {
        self.host_to_board.validate("host_to_board")?;
        self.board_to_host.validate("board_to_host")?;
        if self.log_capacity > MAX_LOG_CAPACITY {
            return Err(ShimConfigError::LogCapacity {
                value: self.log_capacity,
            });
        }
        if !(1..=MAX_QUEUE_CAPACITY).contains(&self.queue_capacity) {
            return Err(ShimConfigError::QueueCapacity {
                value: self.queue_capacity,
            });
        }
        for (field, endpoint) in [("listen", &self.listen), ("board_side", &self.board_side)] {
            endpoint
                .validate()
                .map_err(|source| ShimConfigError::Endpoint { field, source })?;
        }
        Ok(())
    }
}

/// Why a [`ShimConfig`] was refused.
#[derive(Debug, thiserror::Error)]
pub enum ShimConfigError {
    /// A probability outside `[0, 1]` (or NaN).
    #[error("{direction}.{field} = {value}: a probability per datagram; allowed: 0 to 1")]
    Probability {
        /// `host_to_board` or `board_to_host`.
        direction: &'static str,
        /// The field.
        field: &'static str,
        /// The value found.
        value: f64,
    },
    /// `delay_ticks` is 0.
    #[error("{direction}.delay_ticks = 0: a delay of no tick; allowed: 1 or more")]
    DelayTicksZero {
        /// `host_to_board` or `board_to_host`.
        direction: &'static str,
    },
    /// A blackout of 0 ticks.
    #[error("{direction}.blackout.ticks = 0: a blackout of no tick; allowed: 1 or more")]
    BlackoutTicksZero {
        /// `host_to_board` or `board_to_host`.
        direction: &'static str,
    },
    /// The "wrong" major is ours.
    #[error(
        "{direction}.wrong_hello_as.major = {major}: that is our own major; allowed: any \
         other (0 to 255 but {PROTOCOL_MAJOR})"
    )]
    WrongMajorIsOurs {
        /// `host_to_board` or `board_to_host`.
        direction: &'static str,
        /// The major found.
        major: u8,
    },
    /// The "wrong" schema hash is ours.
    #[error(
        "{direction}.wrong_hello_as.schema_hash = {hash:#010x}: that is our own schema \
         hash; allowed: any other"
    )]
    WrongHashIsOurs {
        /// `host_to_board` or `board_to_host`.
        direction: &'static str,
        /// The hash found.
        hash: u32,
    },
    /// `log_capacity` too large.
    #[error("log_capacity = {value}: allowed: 0 to {MAX_LOG_CAPACITY}")]
    LogCapacity {
        /// The value found.
        value: usize,
    },
    /// `queue_capacity` out of range.
    #[error("queue_capacity = {value}: allowed: 1 to {MAX_QUEUE_CAPACITY}")]
    QueueCapacity {
        /// The value found.
        value: usize,
    },
    /// An endpoint refused by its policy.
    #[error("{field}.{source}")]
    Endpoint {
        /// `listen` or `board_side`.
        field: &'static str,
        /// The endpoint's refusal.
        source: crate::endpoint::EndpointError,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_config_file_needs_only_the_board_and_refuses_unknown_keys() {
        let c: ShimConfig = toml::from_str("board = \"127.0.0.1:9000\"").unwrap();
        assert_eq!(c, ShimConfig::new("127.0.0.1:9000".parse().unwrap()));
        c.validate().unwrap();
        let text = "board = \"127.0.0.1:9000\"\nseed = 7\n[host_to_board]\ndrop = 0.1\n\
                    wrong_hello_as = { schema_hash = 3735928559 }\n\
                    [board_to_host]\nblackout = { start_tick = 100, ticks = 40 }\n";
        let c: ShimConfig = toml::from_str(text).unwrap();
        assert_eq!(c.seed, 7);
        assert_eq!(c.host_to_board.drop, 0.1);
        assert_eq!(
            c.host_to_board.wrong_hello_as,
            WrongVersion::SchemaHash(0xDEAD_BEEF)
        );
        assert_eq!(
            c.board_to_host.blackout,
            Some(Blackout {
                start_tick: 100,
                ticks: 40
            })
        );
        let err =
            toml::from_str::<ShimConfig>("board = \"127.0.0.1:1\"\n[host_to_board]\ndorp = 1")
                .unwrap_err();
        assert!(err.to_string().contains("dorp"), "{err}");
    }

    #[test]
    fn every_refusal_names_the_field_the_value_and_the_range() {
        let board = "127.0.0.1:9000".parse().unwrap();
        let refuse = |edit: &dyn Fn(&mut ShimConfig)| {
            let mut c = ShimConfig::new(board);
            edit(&mut c);
            c.validate().unwrap_err().to_string()
        };
        assert_eq!(
            refuse(&|c| c.host_to_board.drop = 1.5),
            "host_to_board.drop = 1.5: a probability per datagram; allowed: 0 to 1"
        );
        assert_eq!(
            refuse(&|c| c.board_to_host.reorder = -0.1),
            "board_to_host.reorder = -0.1: a probability per datagram; allowed: 0 to 1"
        );
        assert!(refuse(&|c| c.board_to_host.duplicate = f64::NAN)
            .starts_with("board_to_host.duplicate = NaN"));
        assert_eq!(
            refuse(&|c| c.host_to_board.delay_ticks = 0),
            "host_to_board.delay_ticks = 0: a delay of no tick; allowed: 1 or more"
        );
        assert!(refuse(&|c| c.board_to_host.blackout = Some(Blackout {
            start_tick: 3,
            ticks: 0
        }))
        .starts_with("board_to_host.blackout.ticks = 0"));
        assert_eq!(
            refuse(&|c| c.host_to_board.wrong_hello_as = WrongVersion::Major(PROTOCOL_MAJOR)),
            "host_to_board.wrong_hello_as.major = 1: that is our own major; allowed: any other (0 to 255 but 1)"
        );
        assert!(
            refuse(&|c| c.host_to_board.wrong_hello_as = WrongVersion::SchemaHash(SCHEMA_HASH))
                .starts_with("host_to_board.wrong_hello_as.schema_hash = 0xf3948762")
        );
        assert_eq!(
            refuse(&|c| c.queue_capacity = 0),
            "queue_capacity = 0: allowed: 1 to 65536"
        );
        assert_eq!(
            refuse(&|c| c.log_capacity = MAX_LOG_CAPACITY + 1),
            "log_capacity = 1048577: allowed: 0 to 1048576"
        );
        assert!(refuse(&|c| c.listen.bind = "0.0.0.0:0".parse().unwrap())
            .starts_with("listen.bind = 0.0.0.0:0 listens on every interface"));
    }

    #[test]
    fn a_blackout_covers_its_span_across_the_wrap() {
        let b = Blackout {
            start_tick: u32::MAX - 1,
            ticks: 4,
        };
        let covered: Vec<u32> = [u32::MAX - 2, u32::MAX - 1, u32::MAX, 0, 1, 2]
            .into_iter()
            .filter(|&t| b.covers(t))
            .collect();
        assert_eq!(covered, vec![u32::MAX - 1, u32::MAX, 0, 1]);
    }
}
