//! What the tracking analysis is asked: the period, the track pitch and its window, the
//! track-following stretches, the quiet drive; and the command-line overrides of a
//! recorded run's options.

use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::{ReportError, DEFAULT_TRACK_PITCH_NM, DEFAULT_TRACK_WINDOW_FRACTION};

/// A range of ticks, `from_seq` included, `to_seq` excluded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeqRange {
    /// First tick.
    pub from_seq: u64,
    /// One past the last tick.
    pub to_seq: u64,
}

impl FromStr for SeqRange {
    type Err = String;
    /// `FROM:TO`, FROM < TO.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (a, b) = s
            .split_once(':')
            .ok_or_else(|| format!("`{s}` is not FROM:TO (two sample numbers, FROM < TO)"))?;
        let from_seq: u64 = a
            .trim()
            .parse()
            .map_err(|_| format!("`{a}` in `{s}` is not a sample number (0 ..= 2^64-1)"))?;
        let to_seq: u64 = b
            .trim()
            .parse()
            .map_err(|_| format!("`{b}` in `{s}` is not a sample number (0 ..= 2^64-1)"))?;
        if from_seq >= to_seq {
            return Err(format!("`{s}`: FROM must be below TO"));
        }
        Ok(Self { from_seq, to_seq })
    }
}

/// What the tracking analysis needs besides the trace.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportOptions {
    /// Sample period, ns (the plant's).
    pub ts_ns: u64,
    /// Track pitch, nm.
    pub track_pitch_nm: f64,
    /// Half-width of the track-pitch window, fraction of the pitch.
    pub track_window_fraction: f64,
    /// Track-following stretches; empty: the default stretches.
    pub track_following: Vec<SeqRange>,
    /// Servo sectors per revolution, for the RPE/NRPE split.
    pub samples_per_rev: Option<usize>,
    /// The sample from which the drive's runout and noise act (the plant's
    /// `--disturbances-from-sample`): the record of a seek that starts on the quiet
    /// drive before it ends there, as the launcher's report ends it, so that the
    /// seek's figures are those of the quiet drive. `None`: disturbances all along.
    #[serde(default)]
    pub quiet_until_seq: Option<u64>,
}

impl Default for ReportOptions {
    fn default() -> Self {
        Self {
            ts_ns: 25_000,
            track_pitch_nm: DEFAULT_TRACK_PITCH_NM,
            track_window_fraction: DEFAULT_TRACK_WINDOW_FRACTION,
            track_following: Vec::new(),
            samples_per_rev: None,
            quiet_until_seq: None,
        }
    }
}

impl ReportOptions {
    /// The sample period, s: the double nearest to `ts_ns`/1e9 (25 000 ns gives the
    /// same `2.5e-5` as a configuration file's `25e-6`).
    pub fn ts_s(&self) -> f64 {
        self.ts_ns as f64 / 1e9
    }

    /// Half-width of the track-pitch window, µm.
    pub fn track_window_half_width_um(&self) -> f64 {
        self.track_pitch_nm * 1e-3 * self.track_window_fraction
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`ReportError::Option`] naming the field and its range.
    pub fn validate(&self) -> Result<(), ReportError> {
        if !(100..=1_000_000_000).contains(&self.ts_ns) {
            return Err(ReportError::Option {
                field: "--ts-s",
                value: format!("{:e}", self.ts_s()),
                allowed: "1e-7 ..= 1 (s)",
            });
        }
        if !(self.track_pitch_nm.is_finite()
            && self.track_pitch_nm > 0.0
            && self.track_pitch_nm <= 1e6)
        {
            return Err(ReportError::Option {
                field: "--track-pitch-nm",
                value: self.track_pitch_nm.to_string(),
                allowed: "0 < pitch <= 1e6 (nm)",
            });
        }
        if !(self.track_window_fraction.is_finite()
            && self.track_window_fraction > 0.0
            && self.track_window_fraction <= 1.0)
        {
            return Err(ReportError::Option {
                field: "track_window_fraction",
                value: self.track_window_fraction.to_string(),
                allowed: "0 < fraction <= 1",
            });
        }
        if let Some(n) = self.samples_per_rev {
            if !(2..=100_000_000).contains(&n) {
                return Err(ReportError::Option {
                    field: "--samples-per-rev",
                    value: n.to_string(),
                    allowed: "2 ..= 100000000",
                });
            }
        }
        Ok(())
    }
}

/// Command-line overrides of the options a run was recorded with.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OptionOverrides {
    /// Sample period, s.
    pub ts_s: Option<f64>,
    /// Track pitch, nm.
    pub track_pitch_nm: Option<f64>,
    /// Stretches (replace the recorded ones when non-empty).
    pub track_following: Vec<SeqRange>,
    /// Sectors per revolution.
    pub samples_per_rev: Option<usize>,
    /// The sample where the runout starts.
    pub quiet_until_seq: Option<u64>,
}
