//! The board's configuration: a raw serde struct as written in a TOML file
//! ([`BoardConfig`], unknown fields refused), checked into a [`Plan`] (every range, the
//! drive file loaded and validated) before anything is bound.

use std::path::{Path, PathBuf};

use bridge_link::{EndpointConfig, EndpointError};
use node_runtime::config_file::{self, LoadError, TomlError};
use node_runtime::safety::{check_trip_after_misses, SafeOutput};
use node_runtime::{ArgError, Timing};
use plant_node::{DriveConfig, DriveModelError};
use serde::{Deserialize, Serialize};

/// The board id a configuration without one gets (16 bytes, as `HelloAck` carries it).
pub const DEFAULT_BOARD_ID: &str = "BOARD-EMU-000001";
/// The default link watchdog W, ticks without a valid datagram: 200, 5 ms at 40 kHz
/// (LinuxCNC hm2_eth's default).
pub const DEFAULT_WATCHDOG_TICKS: u32 = 200;
/// The accepted W: 1 tick to 400 000 (10 s at 40 kHz).
pub const WATCHDOG_TICKS_MAX: u32 = 400_000;
/// The default virtual-clock loss timeout, wall ms.
pub const DEFAULT_LOSS_TIMEOUT_MS: u64 = 100;
/// The longest virtual-clock loss timeout, wall ms (1 min).
pub const LOSS_TIMEOUT_MAX_MS: u64 = 60_000;
/// Largest bounded run, samples (as plant-node's: 289 days at 40 kHz).
pub const SAMPLES_MAX: u64 = 1_000_000_000_000;
/// Truth rows kept by an unbounded run unless told otherwise: 400 000, 10 s at 40 kHz
/// (about 75 MB, allocated and touched before the first tick).
pub const DEFAULT_TRACE_CAPACITY: u64 = 400_000;
/// Largest truth buffer, rows.
pub const TRACE_CAPACITY_MAX: u64 = 100_000_000;
/// Largest spin margin, µs (one period of the default drive and more never sleeps).
pub const SPIN_MARGIN_MAX_US: u64 = 25_000;

/// How the board's ticks are paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum BoardClock {
    /// Ticks at 1/Ts on `CLOCK_MONOTONIC` (the shared `TickPacer`); a command not there
    /// by t_k + Td (+ D·Ts for its own tick) is a miss.
    #[default]
    Realtime,
    /// No wall pacing: at tick k the board waits for the host's answer to sample k (or
    /// proof it was lost, or the loss timeout), lockstep, so a lossless run is
    /// deterministic to the bit; the answer still acts D ticks later.
    Virtual,
}

impl BoardClock {
    /// `realtime` or `virtual`, as files and command lines spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            BoardClock::Realtime => "realtime",
            BoardClock::Virtual => "virtual",
        }
    }
}

/// Everything the board needs, as written in its TOML file. Every field has a default:
/// an empty file is the paper's drive on loopback in real time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoardConfig {
    /// The board's UDP socket. Default `127.0.0.1:0` (loopback, a port the kernel picks;
    /// the binary prints it).
    #[serde(default)]
    pub listen: EndpointConfig,
    /// Drive description (TOML, schema of crates/plant-node/drives/paper.toml), relative
    /// to the working directory; default: the paper's drive with its disturbances.
    #[serde(default)]
    pub drive: Option<PathBuf>,
    /// Seed of every random disturbance. Default 1 (as plant-node).
    #[serde(default = "BoardConfig::default_seed")]
    pub seed: u64,
    /// Keep the drive quiet (no runout, VCM force or sensor noise) before sample N.
    /// Default 0.
    #[serde(default)]
    pub disturbances_from_sample: u64,
    /// The board id `HelloAck` carries: at most 16 bytes of text, padded with zero bytes.
    /// Default `BOARD-EMU-000001`.
    #[serde(default = "BoardConfig::default_board_id")]
    pub board_id: String,
    /// M, missed commands in a row at which the amplifier watchdog takes the safe output
    /// (1..=40000), instead of the drive file's `protection.trip_after_misses`.
    #[serde(default)]
    pub trip_after_misses: Option<u32>,
    /// The safe output (hold, coast, retract) instead of the drive file's
    /// `protection.safe_output`.
    #[serde(default)]
    pub safe_output: Option<SafeOutput>,
    /// W, the link watchdog: armed ticks in a row without a valid datagram from the
    /// pinned host, after which the board latches `Fault` WATCHDOG and takes the safe
    /// output at once. Default 200 (5 ms at 40 kHz), 1..=400000.
    #[serde(default = "BoardConfig::default_watchdog_ticks")]
    pub watchdog_ticks: u32,
    /// `realtime` (default) or `virtual`.
    #[serde(default)]
    pub clock: BoardClock,
    /// Virtual clock: how long tick k waits for its due command before it counts as a
    /// miss, wall ms. Default 100, 1..=60000.
    #[serde(default = "BoardConfig::default_loss_timeout_ms")]
    pub loss_timeout_ms: u64,
    /// The board tick of the first armed tick (u32, wraps). Default 0; a test starts near
    /// `u32::MAX` to cross the wrap.
    #[serde(default)]
    pub first_tick: u32,
    /// Run exactly N ticks (1..=1000000000000), then end; without it the board runs until
    /// SIGINT/SIGTERM (or a `Disarm` of a bounded run).
    #[serde(default)]
    pub samples: Option<u64>,
    /// Where `truth.csv` and `summary.json` go (created if missing); none: no files.
    #[serde(default)]
    pub out_dir: Option<PathBuf>,
    /// Truth rows kept (1..=100000000); default the run's sample count, or 400000 when
    /// unbounded. What does not fit is counted in the summary.
    #[serde(default)]
    pub trace_capacity: Option<u64>,
    /// Write `truth.csv` (the physics: the true head, the runout, what reached the
    /// amplifiers). Default true; false is a board as hardware is, which nobody can ask
    /// the true head position: the host's report is then the measured one
    /// ("measured (no truth)"). `summary.json` is written either way.
    #[serde(default = "BoardConfig::default_truth")]
    pub truth: bool,
    /// Realtime: sleep until each deadline minus this, µs, then spin. Default 50,
    /// 0..=25000.
    #[serde(default = "BoardConfig::default_spin_margin_us")]
    pub spin_margin_us: u64,
}

impl Default for BoardConfig {
    fn default() -> Self {
        BoardConfig {
            listen: EndpointConfig::default(),
            drive: None,
            seed: Self::default_seed(),
            disturbances_from_sample: 0,
            board_id: Self::default_board_id(),
            trip_after_misses: None,
            safe_output: None,
            watchdog_ticks: Self::default_watchdog_ticks(),
            clock: BoardClock::default(),
            loss_timeout_ms: Self::default_loss_timeout_ms(),
            first_tick: 0,
            samples: None,
            out_dir: None,
            trace_capacity: None,
            truth: true,
            spin_margin_us: Self::default_spin_margin_us(),
        }
    }
}

/// Why a configuration was refused. Each message names the field, the value and what
/// is allowed.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read the board configuration {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The system's error.
        source: std::io::Error,
    },
    /// Not TOML of this schema (an unknown field, a wrong type).
    /// The error keeps the file (or `<text>`), the line and the column.
    #[error("board configuration {0}")]
    Parse(#[source] TomlError),
    /// A field out of its range or unusable.
    #[error("board configuration: {0}")]
    Field(#[from] ArgError),
    /// The bind policy refused `listen`.
    #[error("board configuration: listen.{0}")]
    Listen(EndpointError),
    /// The drive file was refused.
    #[error("board configuration: drive {}: {source}", .path.as_ref().map_or("<default>".into(), |p| p.display().to_string()))]
    Drive {
        /// The drive file (none: the default drive).
        path: Option<PathBuf>,
        /// Why.
        source: DriveModelError,
    },
}

/// A checked configuration, in the loop's units, with the drive loaded.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The configuration it came from.
    pub config: BoardConfig,
    /// The drive, overrides applied.
    pub drive: DriveConfig,
    /// Ts and Td of the drive.
    pub timing: Timing,
    /// The board id, 16 bytes.
    pub board_id: [u8; 16],
    /// Truth rows to keep (0 without truth).
    pub trace_capacity: usize,
}

impl BoardConfig {
    fn default_seed() -> u64 {
        1
    }
    fn default_truth() -> bool {
        true
    }
    fn default_board_id() -> String {
        DEFAULT_BOARD_ID.into()
    }
    fn default_watchdog_ticks() -> u32 {
        DEFAULT_WATCHDOG_TICKS
    }
    fn default_loss_timeout_ms() -> u64 {
        DEFAULT_LOSS_TIMEOUT_MS
    }
    fn default_spin_margin_us() -> u64 {
        node_runtime::pacer::DEFAULT_SPIN_MARGIN_US
    }

    /// Reads a TOML file (nothing is checked but the schema: see [`BoardConfig::plan`]).
    pub fn load(path: &Path) -> Result<BoardConfig, ConfigError> {
        config_file::load(path).map_err(|e| match e {
            LoadError::Io { path, source } => ConfigError::Io { path, source },
            LoadError::Parse(e) => ConfigError::Parse(e),
        })
    }

    /// Reads TOML text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<BoardConfig, ConfigError> {
        config_file::parse_str(text, Some(Path::new(origin))).map_err(ConfigError::Parse)
    }

    /// The board id as `HelloAck` carries it: the text's bytes, zero-padded to 16.
    pub fn board_id_bytes(&self) -> Result<[u8; 16], ArgError> {
        let b = self.board_id.as_bytes();
        if b.is_empty() || b.len() > 16 {
            return Err(ArgError::invalid(
                "board_id",
                format!(
                    "{:?} is {} bytes; allowed: 1 to 16 bytes of text",
                    self.board_id,
                    b.len()
                ),
            ));
        }
        let mut id = [0u8; 16];
        id[..b.len()].copy_from_slice(b);
        Ok(id)
    }

    /// Checks every field and loads the drive.
    pub fn plan(&self) -> Result<Plan, ConfigError> {
        self.listen.validate().map_err(ConfigError::Listen)?;
        let board_id = self.board_id_bytes()?;
        let range = |field: &str, value: u64, lo: u64, hi: u64| -> Result<(), ArgError> {
            if (lo..=hi).contains(&value) {
                Ok(())
            } else {
                Err(ArgError::range(field, value, format!("{lo}..={hi}")))
            }
        };
        range(
            "watchdog_ticks",
            self.watchdog_ticks.into(),
            1,
            WATCHDOG_TICKS_MAX.into(),
        )?;
        range(
            "loss_timeout_ms",
            self.loss_timeout_ms,
            1,
            LOSS_TIMEOUT_MAX_MS,
        )?;
        range("spin_margin_us", self.spin_margin_us, 0, SPIN_MARGIN_MAX_US)?;
        if let Some(n) = self.samples {
            range("samples", n, 1, SAMPLES_MAX)?;
        }
        if let Some(n) = self.trace_capacity {
            range("trace_capacity", n, 1, TRACE_CAPACITY_MAX)?;
        }
        let mut drive = match &self.drive {
            Some(path) => DriveConfig::load(path).map_err(|source| ConfigError::Drive {
                path: Some(path.clone()),
                source,
            })?,
            None => DriveConfig::default(),
        };
        if let Some(m) = self.trip_after_misses {
            check_trip_after_misses("trip_after_misses", m)?;
            drive.protection.trip_after_misses = m;
        }
        if let Some(o) = self.safe_output {
            drive.protection.safe_output = o;
        }
        drive.validate().map_err(|source| ConfigError::Drive {
            path: self.drive.clone(),
            source,
        })?;
        let timing = Timing::from_seconds(drive.timing.ts_s, drive.timing.td_s)?;
        if self.clock == BoardClock::Realtime && timing.td_ns == 0 {
            return Err(ArgError::invalid(
                "timing.td_s",
                "0 leaves the host no time to answer in realtime: give the drive td_s > 0, \
                 or use clock = \"virtual\"",
            )
            .into());
        }
        // No truth, no truth buffer.
        let trace_capacity = if self.truth {
            self.trace_capacity
                .or(self.samples)
                .unwrap_or(DEFAULT_TRACE_CAPACITY)
                .min(TRACE_CAPACITY_MAX) as usize
        } else {
            0
        };
        Ok(Plan {
            config: self.clone(),
            drive,
            timing,
            board_id,
            trace_capacity,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_file_is_the_default_board() {
        let c = BoardConfig::parse("", "<text>").unwrap();
        assert_eq!(c, BoardConfig::default());
        let p = c.plan().unwrap();
        assert_eq!((p.timing.ts_ns, p.timing.td_ns), (25_000, 10_000));
        assert_eq!(&p.board_id, b"BOARD-EMU-000001");
        assert_eq!(p.config.watchdog_ticks, 200);
        assert_eq!(p.trace_capacity, DEFAULT_TRACE_CAPACITY as usize);
    }

    #[test]
    fn unknown_fields_are_refused_by_name() {
        let e = BoardConfig::parse("watchdog = 3", "<text>").unwrap_err();
        assert!(e.to_string().contains("watchdog"), "{e}");
    }

    #[test]
    fn out_of_range_fields_are_named_with_value_and_range() {
        for (text, needles) in [
            ("watchdog_ticks = 0", ["watchdog_ticks", "0", "1..=400000"]),
            ("loss_timeout_ms = 0", ["loss_timeout_ms", "0", "1..=60000"]),
            ("samples = 0", ["samples", "0", "1..=1000000000000"]),
            (
                "trip_after_misses = 0",
                ["trip_after_misses", "0", "1..=40000"],
            ),
            (
                "spin_margin_us = 30000",
                ["spin_margin_us", "30000", "0..=25000"],
            ),
            (
                "board_id = \"0123456789abcdefX\"",
                ["board_id", "17 bytes", "1 to 16"],
            ),
        ] {
            let e = BoardConfig::parse(text, "<text>")
                .unwrap()
                .plan()
                .unwrap_err()
                .to_string();
            for n in needles {
                assert!(e.contains(n), "{text}: {e} lacks {n}");
            }
        }
    }

    #[test]
    fn overrides_replace_the_drives_protection() {
        let c = BoardConfig::parse(
            "trip_after_misses = 9\nsafe_output = \"retract\"\nsamples = 12",
            "<text>",
        )
        .unwrap();
        let p = c.plan().unwrap();
        assert_eq!(p.drive.protection.trip_after_misses, 9);
        assert_eq!(p.drive.protection.safe_output, SafeOutput::Retract);
        assert_eq!(p.trace_capacity, 12);
    }

    #[test]
    fn any_interface_is_refused_unless_allowed() {
        let c = BoardConfig::parse("[listen]\nbind = \"0.0.0.0:0\"", "<text>").unwrap();
        let e = c.plan().unwrap_err().to_string();
        assert!(e.contains("allow_any_interface"), "{e}");
    }
}
