//! What every fault trial checks, on the files its surviving processes wrote and on the
//! machine: nothing left running or in shared memory, ticks = answered + missed, the
//! survivors' reports complete, the arm inside its stroke, the safe state entered at the
//! M-th missed command (`plant_node::protection::verify_trace`, the plant's own check).

use std::path::Path;
use std::time::Duration;

use loop_ipc::services::instance_services_exist;
use plant_node::node::PlantSummary;
use plant_node::protection::{verify_trace, Protection, TraceSafety};
use servo_node::node::ServoSummary;
use wire::trace::read_csv;
use wire::{PlantTruth, ServoTelemetry, SAFE_NONE};

use super::procs::wait_none_left;

/// A plant that wrote its record: summary, trace, and what the trace showed.
pub struct PlantRecord {
    /// `plant.json`.
    pub summary: PlantSummary,
    /// `truth.csv`.
    pub trace: Vec<PlantTruth>,
    /// Trips and the stroke.
    pub safety: TraceSafety,
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, String> {
    let text =
        std::fs::read_to_string(path).map_err(|e| format!("{} is missing: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{} does not read: {e}", path.display()))
}

/// The plant's record in `dir` (`plant.json`, `truth.csv`), checked: complete (the trace
/// holds every tick), `ticks == answered + missed`, and the protections' promises.
pub fn plant_record(dir: &Path, p: &Protection) -> Result<PlantRecord, String> {
    let summary: PlantSummary = read_json(&dir.join("plant.json"))?;
    let trace: Vec<PlantTruth> = read_csv(&dir.join("truth.csv"))
        .map_err(|e| format!("{}: {e}", dir.join("truth.csv").display()))?;
    let s = &summary;
    if s.ticks != s.answered + s.missed {
        return Err(format!(
            "plant.json: ticks {} != answered {} + missed {}",
            s.ticks, s.answered, s.missed
        ));
    }
    if trace.len() as u64 != s.ticks || s.trace_dropped != 0 {
        return Err(format!(
            "truth.csv has {} rows for {} ticks ({} dropped)",
            trace.len(),
            s.ticks,
            s.trace_dropped
        ));
    }
    let missed = trace.iter().filter(|t| t.miss != 0).count() as u64;
    if missed != s.missed {
        return Err(format!(
            "truth.csv has {missed} misses, plant.json {}",
            s.missed
        ));
    }
    let safety = verify_trace(&trace, p).map_err(|e| format!("truth.csv: {e}"))?;
    if safety.trips != s.watchdog_trips {
        return Err(format!(
            "truth.csv shows {} trips, plant.json {}",
            safety.trips, s.watchdog_trips
        ));
    }
    Ok(PlantRecord {
        summary,
        trace,
        safety,
    })
}

/// The servo's record in `dir` (`servo.json`, `telemetry.csv`), checked complete.
pub fn servo_record(dir: &Path) -> Result<(ServoSummary, Vec<ServoTelemetry>), String> {
    let summary: ServoSummary = read_json(&dir.join("servo.json"))?;
    let tele: Vec<ServoTelemetry> = read_csv(&dir.join("telemetry.csv"))
        .map_err(|e| format!("{}: {e}", dir.join("telemetry.csv").display()))?;
    if tele
        .iter()
        .any(|m| !(m.u_vcm_v.is_finite() && m.u_pzt_v.is_finite()))
    {
        return Err("telemetry.csv: a command that is not finite".into());
    }
    Ok((summary, tele))
}

/// The monitor's record in `dir/monitor`, checked complete (its summary reads as its
/// type).
pub fn monitor_record(dir: &Path) -> Result<(), String> {
    crate::report::MonitorBrief::read(&dir.join("monitor")).map(|_| ())
}

/// Nothing of `instance` is left: no process names it (after at most `limit`), and no
/// iceoryx2 resource of it is in shared memory.
pub fn nothing_left(instance: &wire::Instance, limit: Duration) -> Result<(), String> {
    wait_none_left(instance.as_str(), limit)?;
    if instance_services_exist(instance) {
        return Err(format!(
            "iceoryx2 resources of instance {instance} were left"
        ));
    }
    Ok(())
}

/// The ticks from the last answered tick before `from_tick` on to the safe state: the
/// detection time of a servo that stopped answering there. `None` when the trace never
/// left [`SAFE_NONE`] after it.
pub fn ticks_to_safe_state(trace: &[PlantTruth], from_tick: usize) -> Option<u64> {
    let last = trace[..from_tick.min(trace.len())]
        .iter()
        .rposition(|t| t.miss == 0)?;
    let safe = trace[last..]
        .iter()
        .position(|t| t.safe_state != SAFE_NONE)?;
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
        if best.map_or(true, |(a, b)| k - start > b - a) {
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
mod tests {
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
