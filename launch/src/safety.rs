//! The scenario's `[safety]` table: how the drive protects itself in this run (its
//! amplifier watchdog's safe output and trip count, over the drive file's
//! `[protection]`), and what the plant does when the servo exits; and what the
//! protections did in a run ([`SafetyBrief`], a part of the run's report).

use node_runtime::safety::{check_trip_after_misses, SafeOutput};
use plant_node::node::ServoLoss;
use plant_node::DriveConfig;
use serde::{Deserialize, Serialize};
use wire::{PlantTruth, SafeStateCode, ServoTelemetry};

/// `[safety]` of a scenario. Every key is optional.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyConfig {
    /// The amplifier watchdog's safe output (`"coast"`, `"hold"`, `"retract"`), instead
    /// of the drive file's `protection.safe_output` (default `"coast"`).
    #[serde(default)]
    pub safe_output: Option<SafeOutput>,
    /// Missed commands in a row at which the watchdog trips (1..=40000), instead of the
    /// drive file's `protection.trip_after_misses` (default 4).
    #[serde(default)]
    pub trip_after_misses: Option<u32>,
    /// When the servo exits: `"stop"` (the plant ends the run; the default) or
    /// `"keep-running"` (realtime: the plant ticks on in its safe state and hands the
    /// drive to the next servo that answers; the launcher reports the servo's failure
    /// and lets the run end).
    #[serde(default)]
    pub servo_exit: ServoLoss,
}

impl SafetyConfig {
    /// Checks the keys; the error is (dotted key, value, what is allowed).
    pub fn check(&self, clock: node_runtime::ClockMode) -> Result<(), (String, String, String)> {
        if let Some(m) = self.trip_after_misses {
            check_trip_after_misses("safety.trip_after_misses", m).map_err(|_| {
                (
                    "safety.trip_after_misses".to_string(),
                    m.to_string(),
                    "must be in 1..=40000 ticks".to_string(),
                )
            })?;
        }
        if self.servo_exit == ServoLoss::KeepRunning && clock == node_runtime::ClockMode::Lockstep {
            return Err((
                "safety.servo_exit".into(),
                "\"keep-running\"".into(),
                "needs clock = \"realtime\": a lockstep plant waits for every command".into(),
            ));
        }
        Ok(())
    }

    /// The drive of the run: `drive` with this table's overrides.
    pub fn apply_to(&self, drive: &mut DriveConfig) {
        if let Some(o) = self.safe_output {
            drive.protection.safe_output = o;
        }
        if let Some(m) = self.trip_after_misses {
            drive.protection.trip_after_misses = m;
        }
    }
}

/// What the drive's protections and the servo's edge did in a run, from its complete
/// traces (the last truth's counters, every answer's telemetry): the same figures for
/// both transports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SafetyBrief {
    /// The amplifier watchdog's safe output in this run (`coast`, `hold`, `retract`).
    pub safe_output: String,
    /// Missed commands in a row at which it trips.
    pub trip_after_misses: u32,
    /// Watchdog trips.
    pub watchdog_trips: u64,
    /// Crash-stop impacts.
    pub crash_stops: u64,
    /// The drive's safe state at the end (`none` … `parked`).
    pub final_safe_state: SafeStateCode,
    /// Samples the servo refused at its edge (non-finite or out of range).
    pub samples_refused: u64,
    /// Plant restarts the servo detected and resynchronised to.
    pub plant_restarts: u64,
    /// Share of the track-following stretches' answered samples on which the servo
    /// inhibited writes (its on-track flag was 0), %; none without a stretch.
    pub writes_inhibited_pct: Option<f64>,
}

impl SafetyBrief {
    pub(crate) fn of(
        scenario: &crate::scenario::Scenario,
        truth: &[PlantTruth],
        telemetry: &[ServoTelemetry],
    ) -> Self {
        let p = &scenario.drive.protection;
        let last = truth.last();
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
            watchdog_trips: last.map_or(0, |t| t.watchdog_trips_total),
            crash_stops: last.map_or(0, |t| t.crash_stops_total),
            final_safe_state: SafeStateCode(last.map_or(wire::SAFE_NONE, |t| t.safe_state)),
            samples_refused: telemetry.last().map_or(0, |m| m.samples_refused_total),
            plant_restarts: telemetry.last().map_or(0, |m| m.plant_restarts_total),
            writes_inhibited_pct: (n > 0).then(|| 100.0 * off as f64 / n as f64),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use node_runtime::ClockMode;

    #[test]
    fn the_servo_gates_writes_on_the_pitch_the_monitor_settles_on() {
        let servo_um = servo_node::ControllerConfig::default()
            .write_gate
            .track_pitch_um;
        assert_eq!(servo_um * 1e3, monitor::report::DEFAULT_TRACK_PITCH_NM);
        let s = crate::scenario::Scenario::default_scenario().unwrap();
        assert_eq!(s.track_pitch_nm(), monitor::report::DEFAULT_TRACK_PITCH_NM);
        let mut f = s.file.clone();
        f.monitor.track_pitch_nm = Some(300.0);
        let e = crate::scenario::Scenario::from_file(
            f,
            std::path::Path::new("t.toml"),
            std::path::Path::new("."),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("monitor.track_pitch_nm") && e.contains("write_gate.track_pitch_um"),
            "{e}"
        );
    }

    #[test]
    fn the_keys_are_checked_and_override_the_drive_file() {
        let s: SafetyConfig =
            toml::from_str("safe_output = \"retract\"\ntrip_after_misses = 8").unwrap();
        s.check(ClockMode::Lockstep).unwrap();
        let mut d = DriveConfig::default();
        s.apply_to(&mut d);
        assert_eq!(
            (d.protection.safe_output, d.protection.trip_after_misses),
            (SafeOutput::Retract, 8)
        );
        let bad = SafetyConfig {
            trip_after_misses: Some(0),
            ..Default::default()
        };
        assert_eq!(
            bad.check(ClockMode::Realtime).unwrap_err().0,
            "safety.trip_after_misses"
        );
        let keep: SafetyConfig = toml::from_str("servo_exit = \"keep-running\"").unwrap();
        keep.check(ClockMode::Realtime).unwrap();
        assert_eq!(
            keep.check(ClockMode::Lockstep).unwrap_err().0,
            "safety.servo_exit"
        );
        let e = toml::from_str::<SafetyConfig>("servo_exit = \"restart\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("keep-running"), "{e}");
    }
}
