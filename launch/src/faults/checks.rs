//! What every fault trial checks, on the files its surviving processes wrote and on the
//! machine: nothing left running or in shared memory, ticks = answered + missed, the
//! survivors' reports complete, the arm inside its stroke, the safe state entered at the
//! M-th missed command (`plant_node::protection::verify_trace`, the plant's own check).

use std::path::Path;
use std::time::Duration;

use loop_ipc::services::instance_services_exist;
use plant_node::node::PlantSummary;
use plant_node::protection::{verify_trace, Protection, TraceSafety};
// The physics of an outage on a truth trace, the plant's own (the in-process fault tests
// use the same functions).
pub use plant_node::protection::{
    coast_drift, ticks_to_safe_state, CoastDrift, FREE_FLIGHT_RESIDUAL_UM,
};
use servo_node::node::ServoSummary;
use wire::trace::read_csv;
use wire::{PlantTruth, ServoTelemetry};

use node_runtime::procs::scan::wait_none_left;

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
