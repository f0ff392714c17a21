//! The drive's protections, validated: its crash stops, and the amplifier watchdog with
//! its safe output (the state machine itself is `node_runtime::safety`, shared with the
//! coming board emulator); and what a truth trace shows of an outage: [`verify_trace`]
//! (the protections kept their promises), [`ticks_to_safe_state`] (the detection time)
//! and [`coast_drift`] (a coasting arm in free flight).

use node_runtime::safety::{check_trip_after_misses, SafeOutput, SafetyMachine};
use wire::PlantTruth;

use crate::config::{ParkAt, ProtectionConfig};
use crate::error::DriveModelError;

/// One of the two crash stops of the VCM arm.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// `protection.stroke_inner_um`.
    Inner,
    /// `protection.stroke_outer_um`.
    Outer,
}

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
    pub fn park_stop(&self) -> Stop {
        match self.park_at {
            ParkAt::Inner => Stop::Inner,
            ParkAt::Outer => Stop::Outer,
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
pub fn verify_trace(trace: &[PlantTruth], p: &Protection) -> Result<TraceSafety, String> {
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

/// The ticks from the last answered tick before `from_tick` on to the safe state: the
/// detection time of a servo that stopped answering there. `None` when the trace never
/// left [`wire::SAFE_NONE`] after it.
pub fn ticks_to_safe_state(trace: &[PlantTruth], from_tick: usize) -> Option<u64> {
    let last = trace[..from_tick.min(trace.len())]
        .iter()
        .rposition(|t| t.miss == 0)?;
    let safe = trace[last..]
        .iter()
        .position(|t| t.safe_state != wire::SAFE_NONE)?;
    Some(safe as u64)
}

/// The largest departure of a coasting arm from free flight that the drive's
/// resonances explain, µm. With 0 V on both amplifiers no force acts on the rigid body:
/// yV(t) is a straight line, plus the ringing of the 4.2 kHz resonance (in the series
/// form of the default drive, an amplitude of about 0.023 µm per volt of the last
/// command step, under 0.08 µm at the 3.5 V limit) and its slow decay (ζ = 0.004, 9.5 ms).
pub const FREE_FLIGHT_RESIDUAL_UM: f64 = 0.1;

/// What a coasting stretch showed: the head's drift, the free-flight bound, and how far
/// yV was from a straight line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoastDrift {
    /// The largest |y(t) − y(c)| over the stretch, µm (c: its first tick at 0 V).
    pub drift_um: f64,
    /// |v|·T + 1.2·|yP(c)| + [`FREE_FLIGHT_RESIDUAL_UM`], µm: free flight at the fitted
    /// velocity v for the stretch's length T, the PZT relaxing from its displacement
    /// toward 0 (with the paper's ζ ≈ 0.49 it overshoots by under 20 %).
    pub bound_um: f64,
    /// The largest |yV(t) − (a + v·t)| from the least-squares line, µm.
    pub residual_um: f64,
    /// The fitted velocity, µm/s.
    pub velocity_um_s: f64,
}

/// A coasting arm is in free flight. Over the longest coasting stretch of `trace`
/// (from the tick after the trip, the first wholly at 0 V), fits yV(t) = a + v·t by
/// least squares and gives the drift, the bound and the residual ([`CoastDrift`]). A
/// force during the stretch (an amplifier not at 0 V) bends the line, and the residual
/// grows past [`FREE_FLIGHT_RESIDUAL_UM`]. `None` without a stretch of at least 3 ticks.
pub fn coast_drift(trace: &[PlantTruth]) -> Option<CoastDrift> {
    let coasting = |t: &PlantTruth| t.safe_state == wire::SAFE_COAST && t.miss != 0;
    let (mut best, mut k) = (None::<(usize, usize)>, 0);
    while k < trace.len() {
        if !coasting(&trace[k]) {
            k += 1;
            continue;
        }
        let start = k;
        while k < trace.len() && coasting(&trace[k]) {
            k += 1;
        }
        if best.is_none_or(|(a, b)| k - start > b - a) {
            best = Some((start, k));
        }
    }
    let (start, end) = best?;
    // The trip tick applies 0 V from t + Td; the first tick wholly at 0 V is the next.
    let c = start + 1;
    if end < c + 3 {
        return None;
    }
    let run = &trace[c..end];
    let t0 = run[0].t_s;
    let n = run.len() as f64;
    let (st, sy) = run
        .iter()
        .fold((0.0, 0.0), |(a, b), r| (a + (r.t_s - t0), b + r.yv_um));
    let (mt, my) = (st / n, sy / n);
    let (sxy, sxx) = run.iter().fold((0.0, 0.0), |(a, b), r| {
        let dt = r.t_s - t0 - mt;
        (a + dt * (r.yv_um - my), b + dt * dt)
    });
    let v = sxy / sxx;
    let residual_um = run
        .iter()
        .map(|r| (r.yv_um - (my + v * (r.t_s - t0 - mt))).abs())
        .fold(0.0, f64::max);
    let (y0, yp0) = (run[0].y_um, run[0].yp_um);
    let drift_um = run.iter().map(|r| (r.y_um - y0).abs()).fold(0.0, f64::max);
    let span = run[run.len() - 1].t_s - t0;
    Some(CoastDrift {
        drift_um,
        bound_um: v.abs() * span + 1.2 * yp0.abs() + FREE_FLIGHT_RESIDUAL_UM,
        residual_um,
        velocity_um_s: v,
    })
}

#[cfg(test)]
mod outage_tests {
    use super::*;

    #[test]
    fn free_flight_fits_a_line_and_a_push_does_not() {
        // 100 coasting ticks at 200 µm/s, a PZT relaxing from −0.3 µm (both move +).
        let trace: Vec<PlantTruth> = (0..120u64)
            .map(|k| {
                let coast = (10..110).contains(&k);
                let tc = k.saturating_sub(11) as f64 * 25e-6;
                let yp = if coast {
                    -0.3 * (-(tc * 3e4)).exp()
                } else {
                    -0.3
                };
                let yv = 5.0 + 200.0 * tc;
                PlantTruth {
                    seq: k,
                    t_s: k as f64 * 25e-6,
                    yv_um: yv,
                    yp_um: yp,
                    y_um: yv + yp,
                    miss: u32::from(coast),
                    safe_state: if coast { wire::SAFE_COAST } else { 0 },
                    ..Default::default()
                }
            })
            .collect();
        let d = coast_drift(&trace).unwrap();
        assert!(d.drift_um <= d.bound_um, "{d:?}");
        assert!(
            d.drift_um > 0.7,
            "{d:?}: 0.49 µm of flight, 0.3 µm of the PZT's relaxation"
        );
        assert!((d.velocity_um_s - 200.0).abs() < 1e-6, "{d:?}");
        assert!(d.residual_um < 1e-9, "{d:?}");
        // A force during the outage (an accelerating arm) breaks it.
        let mut pushed = trace.clone();
        for (i, t) in pushed[12..110].iter_mut().enumerate() {
            t.yv_um += 1e-3 * (i * i) as f64;
            t.y_um += 1e-3 * (i * i) as f64;
        }
        let d = coast_drift(&pushed).unwrap();
        assert!(d.residual_um > FREE_FLIGHT_RESIDUAL_UM, "{d:?}");
    }

    #[test]
    fn the_detection_time_counts_from_the_last_answered_tick() {
        let trace: Vec<PlantTruth> = (0..20u64)
            .map(|k| PlantTruth {
                seq: k,
                miss: u32::from(k >= 8),
                safe_state: if k >= 11 { wire::SAFE_COAST } else { 0 },
                ..Default::default()
            })
            .collect();
        assert_eq!(ticks_to_safe_state(&trace, 9), Some(4));
        assert_eq!(ticks_to_safe_state(&trace[..10], 9), None);
    }
}
