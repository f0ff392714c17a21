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
    fn verify_trace_catches_a_late_trip_a_missing_event_and_a_head_past_a_stop() {
        use wire::{PlantTruth, EVENT_WATCHDOG_TRIPPED, SAFE_COAST};
        let p = check(|_| {}).unwrap();
        let mut trace: Vec<PlantTruth> = (0..10u64)
            .map(|k| PlantTruth {
                seq: k,
                ..Default::default()
            })
            .collect();
        let mut misses = 0;
        for t in &mut trace[2..8] {
            misses += 1;
            t.miss = 1;
            t.misses_total = misses;
            t.safe_state = if misses >= 4 { SAFE_COAST } else { 0 };
        }
        trace[5].events = EVENT_WATCHDOG_TRIPPED;
        let ok = verify_trace(&trace, &p).unwrap();
        assert_eq!(ok.trips, 1);
        let mut late = trace.clone();
        late[5].safe_state = 0;
        assert!(verify_trace(&late, &p)
            .unwrap_err()
            .contains("tick 5: miss 4 in a row"));
        let mut silent = trace.clone();
        silent[5].events = 0;
        assert!(verify_trace(&silent, &p)
            .unwrap_err()
            .contains("without a watchdog-tripped"));
        let mut early = trace.clone();
        early[3].safe_state = SAFE_COAST;
        assert!(verify_trace(&early, &p)
            .unwrap_err()
            .contains("before the M = 4th"));
        let mut past = trace;
        past[9].yv_um = 30_000.001;
        assert!(verify_trace(&past, &p)
            .unwrap_err()
            .contains("past the stroke"));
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

/// What [`verify_trace`] found in a truth trace.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TraceSafety {
    /// Runs of at least M consecutive misses (each must have tripped the watchdog).
    pub trips: u64,
    /// The largest |yV| excursion past a stop, µm (0 when the arm stayed inside).
    pub worst_past_stop_um: f64,
}

/// Checks the protections' promises on a truth trace (every tick, in order) of a drive
/// with `p`:
///
/// - the arm never passes a crash stop (by more than [`crate::STOP_TOLERANCE_UM`]);
/// - on every run of consecutive misses, the first M − 1 hold with no safe state, and
///   from the M-th the drive is in its safe output (`hold`, `coast`, or a latched
///   retract), entered exactly at the M-th (event watchdog-tripped), unless a safe state
///   was already latched;
/// - `misses_total` counts the misses.
///
/// The error says which tick broke which promise. The fault-injection suite and the
/// plant's own tests run it.
pub fn verify_trace(trace: &[wire::PlantTruth], p: &Protection) -> Result<TraceSafety, String> {
    use wire::{EVENT_WATCHDOG_TRIPPED, SAFE_NONE, SAFE_PARKED, SAFE_RETRACT};
    let m = p.trip_after_misses as usize;
    let tol = crate::STOP_TOLERANCE_UM;
    let mut out = TraceSafety::default();
    let mut misses = 0u64;
    let mut run = 0usize;
    for t in trace {
        let past = (p.inner_um - t.yv_um).max(t.yv_um - p.outer_um).max(0.0);
        out.worst_past_stop_um = out.worst_past_stop_um.max(past);
        if past > tol {
            return Err(format!(
                "tick {}: yV = {} µm is past the stroke [{}, {}] µm",
                t.seq, t.yv_um, p.inner_um, p.outer_um
            ));
        }
        if t.miss == 0 {
            run = 0;
            continue;
        }
        misses += 1;
        if t.misses_total != misses {
            return Err(format!(
                "tick {}: misses_total {} but {misses} misses so far in the trace",
                t.seq, t.misses_total
            ));
        }
        run += 1;
        let latched = t.safe_state == SAFE_RETRACT || t.safe_state == SAFE_PARKED;
        if run < m {
            if t.safe_state != SAFE_NONE && !latched {
                return Err(format!(
                    "tick {}: safe state {} at miss {run} of a run, before the M = {m}th",
                    t.seq, t.safe_state
                ));
            }
        } else {
            if t.safe_state == SAFE_NONE {
                return Err(format!(
                    "tick {}: miss {run} in a row and no safe state (M = {m})",
                    t.seq
                ));
            }
            if run == m {
                out.trips += 1;
                let tripped = t.events & EVENT_WATCHDOG_TRIPPED != 0;
                if !tripped && !latched {
                    return Err(format!(
                        "tick {}: the M = {m}th miss in a row without a watchdog-tripped event",
                        t.seq
                    ));
                }
            }
        }
    }
    Ok(out)
}
