//! The scenario's `[safety]` table: how the drive protects itself in this run (its
//! amplifier watchdog's safe output and trip count, over the drive file's
//! `[protection]`), and what the plant does when the servo exits. What the protections
//! did in a run is the report's ([`crate::report::SafetyBrief`]).

use node_runtime::safety::{check_trip_after_misses, SafeOutput};
use plant_node::node::ServoLoss;
use plant_node::DriveConfig;
use serde::{Deserialize, Serialize};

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

#[cfg(test)]
mod tests {
    use super::*;
    use node_runtime::ClockMode;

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
