//! The servo's safety parameters: what it refuses at its edge ([`EdgeConfig`]) and when
//! it allows writes ([`WriteGateConfig`]). Neither changes the control law; both act
//! around it in [`crate::task::ServoTask`].

use serde::{Deserialize, Serialize};

use super::error::{check, ControllerConfigError};

/// Largest [`EdgeConfig::hold_refused_samples`]: the estimator coasts at most
/// [`crate::task::MAX_COAST_SAMPLES`] samples, and holding a command longer than the
/// estimator can follow it is not holding, it is flying blind.
pub const MAX_HOLD_REFUSED_SAMPLES: u32 = 40;

/// Largest [`WriteGateConfig::on_track_samples`] (25 ms at 40 kHz).
pub const MAX_ON_TRACK_SAMPLES: u32 = 1000;

/// What the servo refuses at its edge, before a sample reaches the estimator or the law.
///
/// A refused sample (non-finite `y_meas_um`, |y_meas_um| > `max_abs_y_um`, or a plant of
/// another timing) is counted; the estimator coasts over it (eq. 8 without its
/// measurement term). The servo answers it with the command it sent last, unchanged, for
/// up to `hold_refused_samples` refused samples in a row, and then stops answering, so
/// that the drive's amplifier watchdog (M missed commands) applies its safe output: a
/// glitch of a few samples is bridged, a sensor that stays broken hands the drive to its
/// own protection instead of being servoed on a guess.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EdgeConfig {
    /// Largest |y_meas_um| accepted \[µm\], > 0. Default 50 000: the emulated drive's
    /// stroke is ±30 000 µm between its crash stops, so no real measurement comes near
    /// it, while a corrupted one (a wrong scale, a flipped high bit) is far beyond.
    pub max_abs_y_um: f64,
    /// Refused samples in a row that are still answered with the held previous command,
    /// 0..=40. Default 4: one M of the drive's watchdog (M = 4), so a glitch shorter than
    /// 100 µs costs nothing, and a longer fault reaches the drive's safe state 2·M
    /// samples (200 µs) after its first bad sample.
    pub hold_refused_samples: u32,
}

impl Default for EdgeConfig {
    fn default() -> Self {
        Self {
            max_abs_y_um: 50_000.0,
            hold_refused_samples: 4,
        }
    }
}

/// The on-track (write-gate) flag: `on_track` = 1 when |PES| = |y_meas − yr| ≤
/// `window_fraction`·`track_pitch_um` for the last `on_track_samples` samples in a row,
/// as a drive's firmware gates writes; 0 otherwise (writes inhibited). A refused sample,
/// or one taken while the drive applies a safe output, breaks the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WriteGateConfig {
    /// Track pitch \[µm\], in (0, 100]. Default 0.25 (ASSUMED: the paper states no track
    /// pitch): the project's one pitch, the same as the monitor's write-settle window
    /// (`monitor::report::DEFAULT_TRACK_PITCH_NM`; `launch` refuses a scenario whose
    /// monitor is given another, and a test checks the two defaults agree). With the
    /// ±10 % window the gate opens at ±25 nm: at the paper's track-following PES (3σ
    /// 143 nm with both stages) writes are inhibited most of the time, which is what a
    /// drive of that pitch would do with that PES.
    pub track_pitch_um: f64,
    /// Half-width of the write window as a fraction of the track pitch, in (0, 0.5]
    /// (beyond half a pitch the head is over the neighbouring track). Default 0.1, the
    /// usual ±10 % write-fault threshold.
    pub window_fraction: f64,
    /// Consecutive samples within the window before writes are allowed, 1..=1000.
    /// Default 5 (125 µs at 40 kHz): one sample inside the window during a settle is no
    /// proof of being on track.
    pub on_track_samples: u32,
}

impl Default for WriteGateConfig {
    fn default() -> Self {
        Self {
            track_pitch_um: 0.25,
            window_fraction: 0.1,
            on_track_samples: 5,
        }
    }
}

impl WriteGateConfig {
    /// The write window's half-width \[µm\].
    pub fn window_um(&self) -> f64 {
        self.track_pitch_um * self.window_fraction
    }
}

/// Checks `edge.*` and `write_gate.*`.
pub(super) fn validate(
    edge: &EdgeConfig,
    gate: &WriteGateConfig,
) -> Result<(), ControllerConfigError> {
    check("edge.max_abs_y_um", edge.max_abs_y_um, |v| v > 0.0, "> 0")?;
    count(
        "edge.hold_refused_samples",
        edge.hold_refused_samples,
        0,
        MAX_HOLD_REFUSED_SAMPLES,
    )?;
    check(
        "write_gate.track_pitch_um",
        gate.track_pitch_um,
        |v| v > 0.0 && v <= 100.0,
        "0 < track_pitch_um <= 100",
    )?;
    check(
        "write_gate.window_fraction",
        gate.window_fraction,
        |v| v > 0.0 && v <= 0.5,
        "0 < window_fraction <= 0.5 (of the track pitch)",
    )?;
    count(
        "write_gate.on_track_samples",
        gate.on_track_samples,
        1,
        MAX_ON_TRACK_SAMPLES,
    )?;
    Ok(())
}

fn count(field: &str, value: u32, min: u32, max: u32) -> Result<(), ControllerConfigError> {
    if (min..=max).contains(&value) {
        return Ok(());
    }
    Err(ControllerConfigError::OutOfRange {
        field: field.to_owned(),
        value: f64::from(value),
        allowed: format!("{min}..={max}"),
    })
}
