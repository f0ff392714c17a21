//! The drive's protections, validated: its crash stops, and the amplifier watchdog with
//! its safe output (the state machine itself is `node_runtime::safety`, shared with the
//! coming board emulator).

use node_runtime::safety::{check_trip_after_misses, SafeOutput, SafetyMachine};

use crate::config::{ParkAt, ProtectionConfig};
use crate::error::DriveModelError;

/// A validated `[protection]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Protection {
    /// Inner crash stop, µm (yV never goes below it).
    pub inner_um: f64,
    /// Outer crash stop, µm (yV never goes above it).
    pub outer_um: f64,
    /// Missed commands in a row at which the watchdog trips.
    pub trip_after_misses: u32,
    /// What the amplifiers do once it has tripped.
    pub safe_output: SafeOutput,
    /// The stop a retract drives to.
    pub park_at: ParkAt,
    /// The VCM voltage of a retract, signed toward the parking stop, V.
    pub retract_vcm_v: f64,
    /// The watchdog and safe-output state machine as the drive starts (no safe state).
    pub machine: SafetyMachine,
}

impl Protection {
    /// Validates `cfg`; `vcm_limit_v` is the VCM amplifier limit the retract voltage must
    /// stay within. Errors name the field (`protection.stroke_inner_um` …).
    pub fn from_config(cfg: &ProtectionConfig, vcm_limit_v: f64) -> Result<Self, DriveModelError> {
        let inner = cfg.stroke_inner_um;
        let outer = cfg.stroke_outer_um;
        if !(inner.is_finite() && inner < 0.0) {
            return Err(DriveModelError::range(
                "protection.stroke_inner_um",
                inner,
                "finite and < 0 µm (the run starts at yV = 0, between the stops)",
            ));
        }
        if !(outer.is_finite() && outer > 0.0) {
            return Err(DriveModelError::range(
                "protection.stroke_outer_um",
                outer,
                "finite and > 0 µm (the run starts at yV = 0, between the stops)",
            ));
        }
        let invalid_trip = |e: node_runtime::ArgError| {
            DriveModelError::invalid("protection.trip_after_misses", e.to_string())
        };
        check_trip_after_misses("protection.trip_after_misses", cfg.trip_after_misses)
            .map_err(invalid_trip)?;
        let machine =
            SafetyMachine::new(cfg.safe_output, cfg.trip_after_misses).map_err(invalid_trip)?;
        let r = cfg.retract_v;
        if !(r.is_finite() && r > 0.0 && r <= vcm_limit_v) {
            return Err(DriveModelError::range(
                "protection.retract_v",
                r,
                format!("0 < retract_v <= vcm.amplifier_limit_v = {vcm_limit_v} V"),
            ));
        }
        Ok(Self {
            inner_um: inner,
            outer_um: outer,
            trip_after_misses: cfg.trip_after_misses,
            safe_output: cfg.safe_output,
            park_at: cfg.park_at,
            retract_vcm_v: match cfg.park_at {
                ParkAt::Inner => -r,
                ParkAt::Outer => r,
            },
            machine,
        })
    }

    /// The parking stop.
    pub fn park_stop(&self) -> crate::drive::Stop {
        match self.park_at {
            ParkAt::Inner => crate::drive::Stop::Inner,
            ParkAt::Outer => crate::drive::Stop::Outer,
        }
    }

    /// The position of the parking stop, µm.
    pub fn park_um(&self) -> f64 {
        match self.park_at {
            ParkAt::Inner => self.inner_um,
            ParkAt::Outer => self.outer_um,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(f: impl FnOnce(&mut ProtectionConfig)) -> Result<Protection, String> {
        let mut c = ProtectionConfig::default();
        f(&mut c);
        Protection::from_config(&c, 3.5).map_err(|e| e.to_string())
    }

    #[test]
    fn the_defaults_are_a_60_mm_stroke_coast_after_4_misses_and_parking_inside() {
        let p = check(|_| {}).unwrap();
        assert_eq!((p.inner_um, p.outer_um), (-30_000.0, 30_000.0));
        assert_eq!((p.trip_after_misses, p.safe_output), (4, SafeOutput::Coast));
        assert_eq!((p.park_um(), p.retract_vcm_v), (-30_000.0, -0.05));
        let p = check(|c| c.park_at = ParkAt::Outer).unwrap();
        assert_eq!((p.park_um(), p.retract_vcm_v), (30_000.0, 0.05));
    }

    #[test]
    fn every_bad_field_is_named_with_its_range() {
        type Edit = Box<dyn FnOnce(&mut ProtectionConfig)>;
        let cases: [(&str, Edit); 7] = [
            (
                "protection.stroke_inner_um",
                Box::new(|c| c.stroke_inner_um = 0.0),
            ),
            (
                "protection.stroke_inner_um",
                Box::new(|c| c.stroke_inner_um = f64::NAN),
            ),
            (
                "protection.stroke_outer_um",
                Box::new(|c| c.stroke_outer_um = -1.0),
            ),
            (
                "protection.stroke_outer_um",
                Box::new(|c| c.stroke_outer_um = f64::INFINITY),
            ),
            (
                "protection.trip_after_misses",
                Box::new(|c| c.trip_after_misses = 0),
            ),
            ("protection.retract_v", Box::new(|c| c.retract_v = 0.0)),
            ("protection.retract_v", Box::new(|c| c.retract_v = 3.6)),
        ];
        for (field, f) in cases {
            let e = check(f).unwrap_err();
            assert!(e.contains(field), "{field}: {e}");
        }
    }
}
