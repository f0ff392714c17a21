//! What the drive's protections and the servo's edge did in a run ([`SafetyBrief`], a
//! part of the run's report), from the scenario's `[safety]` and the complete traces.

use monitor::report::PositionSource;
use serde::Serialize;
use wire::{PlantTruth, SafeStateCode, ServoTelemetry, SAFE_NONE};

use crate::scenario::Scenario;

/// What the drive's protections and the servo's edge did in a run, from its complete
/// traces (the last truth's counters, every answer's telemetry): the same figures for
/// both transports. For a board that writes no truth, the safe states are the board's
/// (its status in every sample) and the drive's own counters, which only the plant's
/// truth has, are absent.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SafetyBrief {
    /// The amplifier watchdog's safe output in this run (`coast`, `hold`, `retract`).
    pub safe_output: String,
    /// Missed commands in a row at which it trips.
    pub trip_after_misses: u32,
    /// Watchdog trips (the plant's truth only: absent for a board without truth, whose
    /// faults are the link's, `link.faults`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub watchdog_trips: Option<u64>,
    /// Crash-stop impacts (the plant's truth only: absent for a board without truth).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub crash_stops: Option<u64>,
    /// The drive's safe state at the end (`none` … `parked`): the board's own status for
    /// a board without truth.
    pub final_safe_state: SafeStateCode,
    /// Ticks the drive (or the board) spent in a safe state.
    pub safe_state_ticks: u64,
    /// Samples the servo refused at its edge (non-finite or out of range).
    pub samples_refused: u64,
    /// Plant restarts the servo detected and resynchronised to.
    pub plant_restarts: u64,
    /// Share of the track-following stretches' answered samples on which the servo
    /// inhibited writes (its on-track flag was 0), %; none without a stretch.
    pub writes_inhibited_pct: Option<f64>,
    /// What the drive's edge did with the servo's commands (an ipc run: the plant's
    /// summary); none in process.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub commands: Option<CommandsBrief>,
}

/// The commands the drive did not apply as sent, from the plant's summary
/// (`plant.json`): a bad servo is the drive's business, and each case is counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct CommandsBrief {
    /// Commands refused for a non-finite voltage (each tick a miss).
    pub rejected: u64,
    /// Commands for an earlier tick that came after their deadline.
    pub late: u64,
    /// Commands for a tick not yet sampled, or a second answer to one tick.
    pub unexpected: u64,
}

impl CommandsBrief {
    /// The plant summary's counts (`rejected_commands`, `late_commands`,
    /// `unexpected_commands`); none when one is missing.
    pub fn of_plant_summary(v: &serde_json::Value) -> Option<Self> {
        let n = |k: &str| v.get(k).and_then(serde_json::Value::as_u64);
        Some(Self {
            rejected: n("rejected_commands")?,
            late: n("late_commands")?,
            unexpected: n("unexpected_commands")?,
        })
    }

    /// The report's words, or none when every command came as it should.
    pub fn line(&self) -> Option<String> {
        (self.rejected + self.late + self.unexpected > 0).then(|| {
            format!(
                "the drive refused {} non-finite commands and dropped {} late and {} unexpected ones (a command for the wrong tick)",
                self.rejected, self.late, self.unexpected
            )
        })
    }
}

impl SafetyBrief {
    pub(crate) fn of(
        scenario: &Scenario,
        truth: &[PlantTruth],
        telemetry: &[ServoTelemetry],
        position: PositionSource,
    ) -> Self {
        let p = &scenario.drive.protection;
        let last = truth.last();
        let truth_only = !position.is_measured();
        let in_stretch = |seq: u64| {
            scenario
                .file
                .track_following
                .iter()
                .any(|t| (t.from_sample..t.to_sample).contains(&seq))
        };
        let (n, off) = telemetry
            .iter()
            .filter(|m| in_stretch(m.seq))
            .fold((0u64, 0u64), |(n, off), m| {
                (n + 1, off + u64::from(m.on_track == 0))
            });
        Self {
            safe_output: p.safe_output.as_str().into(),
            trip_after_misses: p.trip_after_misses,
            watchdog_trips: truth_only.then(|| last.map_or(0, |t| t.watchdog_trips_total)),
            crash_stops: truth_only.then(|| last.map_or(0, |t| t.crash_stops_total)),
            final_safe_state: SafeStateCode(last.map_or(SAFE_NONE, |t| t.safe_state)),
            safe_state_ticks: truth.iter().filter(|t| t.safe_state != SAFE_NONE).count() as u64,
            samples_refused: telemetry.last().map_or(0, |m| m.samples_refused_total),
            plant_restarts: telemetry.last().map_or(0, |m| m.plant_restarts_total),
            writes_inhibited_pct: (n > 0).then(|| 100.0 * off as f64 / n as f64),
            commands: None,
        }
    }
}
