//! What a run showed: settling of each seek, PES of each track-following stretch, and
//! the loop's timing, from the complete traces the nodes write (or the in-process runner
//! produces). The analysis is the monitor library's ([`monitor::report::analyze_traces`],
//! the code of the monitor's own report); this module only arranges its figures in the
//! rows the launcher prints (their text: [`render_text`]).
//!
//! A board that writes no truth (any board behind the bridge but the emulator) is
//! reported from what the host sees, the bridge's link trace: [`RunReport::position`] is
//! then `measured (no truth)`, the settling, overshoot and PES are those of the measured
//! position, and the fields only the plant's truth can give are absent from
//! `report.json` (not zero): each seek's `pzt_stroke_um`, the safety's `watchdog_trips`
//! and `crash_stops`, the timing's `lateness`.

use std::path::Path;

use monitor::report::{
    analyze_traces, files, read_summary, LoopTiming, MonitorCost, PositionSource, RunTraces,
    SeekReport, SeqRange, StretchReport, Summary,
};
use node_runtime::host::sched::HostSample;
use serde::Serialize;
use wire::{PlantTruth, SeekRequest, ServoTelemetry};

mod outages;
mod safety;
mod text;

pub use outages::OUTAGES_LISTED;
pub use safety::{CommandsBrief, SafetyBrief};
pub use text::render_text;

use crate::scenario::{seek_requests, Scenario};

/// One row of the printed seek table: the monitor's [`SeekReport`] of a seek, in ms and
/// in the reference's terms.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeekRow {
    /// Sample at which the servo's reference changed.
    pub at_sample: u64,
    /// Reference before, µm.
    pub from_um: f64,
    /// Reference after, µm.
    pub to_um: f64,
    /// to − from, µm.
    pub length_um: f64,
    /// Settling time into ±5 % of the length (the paper's criterion), ms; none if the
    /// head had not settled before the next seek or the end.
    pub settling_time_ms: Option<f64>,
    /// Overshoot, % of the length (NaN when the seek has no metrics).
    pub overshoot_pct: f64,
    /// 10–90 % rise time, ms.
    pub rise_time_ms: Option<f64>,
    /// Largest |yP| during the seek, µm: the plant's truth only (absent for a board
    /// without truth, and for a seek without metrics).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pzt_stroke_um: Option<f64>,
}

impl SeekRow {
    /// The row of the monitor's report of one seek.
    pub fn of(s: &SeekReport) -> Self {
        let m = s.paper_band.as_ref();
        SeekRow {
            at_sample: s.effective_seq,
            from_um: s.yr_before_um,
            to_um: s.y_target_um,
            length_um: s.y_target_um - s.yr_before_um,
            settling_time_ms: ms(m.and_then(|m| m.settling_time_s)),
            overshoot_pct: m.map_or(f64::NAN, |m| m.overshoot_pct),
            rise_time_ms: ms(m.and_then(|m| m.rise_time_s)),
            pzt_stroke_um: m.and_then(|m| m.pzt_stroke_um),
        }
    }
}

/// One row of the printed track-following figures: the PES of the monitor's
/// [`StretchReport`] of a stretch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PesRow {
    /// First sample.
    pub from_sample: u64,
    /// One past the last.
    pub to_sample: u64,
    /// Mean of PES = y − d − yr, nm.
    pub mean_nm: f64,
    /// Standard deviation, nm.
    pub sigma_nm: f64,
    /// 3σ, nm.
    pub three_sigma_nm: f64,
    /// The PES 3σ over the samples no outage touched (an outage of 4 missed ticks or
    /// more, and the 1 ms after it), nm: the controller apart from the host.
    pub untouched_three_sigma_nm: Option<f64>,
    /// Samples left out of that figure.
    pub untouched_excluded_samples: u64,
    /// Outages that touched the stretch.
    pub outages: usize,
}

impl PesRow {
    /// The row of the monitor's report of one stretch; `None` when it has no PES.
    pub fn of(s: &StretchReport) -> Option<Self> {
        s.pes.map(|p| PesRow {
            from_sample: s.from_seq,
            to_sample: s.to_seq,
            mean_nm: p.mean_nm,
            sigma_nm: p.sigma_nm,
            three_sigma_nm: p.three_sigma_nm,
            untouched_three_sigma_nm: s.untouched.map(|u| u.pes.three_sigma_nm),
            untouched_excluded_samples: s.untouched.map_or(0, |u| u.excluded_samples),
            outages: s.untouched.map_or(0, |u| u.outages),
        })
    }
}

/// Everything a run showed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunReport {
    /// Scenario name.
    pub scenario: String,
    /// iceoryx2 instance.
    pub instance: String,
    /// `realtime` or `lockstep`.
    pub clock: String,
    /// `ipc` or `inproc`.
    pub transport: String,
    /// The law that ran: the paper's controller's mode (`proposed`, `conventional`,
    /// `vcm-only`), or the name of a law of your own (`launch::law`).
    pub mode: String,
    /// Seed.
    pub seed: u64,
    /// Samples in the trace.
    pub samples: u64,
    /// Sample period, s.
    pub ts_s: f64,
    /// Computation delay, s.
    pub td_s: f64,
    /// Where the positions of the seeks and the PES come from: `truth` (the plant's), or
    /// `measured (no truth)` for a board that writes no truth: then the truth-only
    /// fields are absent.
    pub position: PositionSource,
    /// Per seek.
    pub seeks: Vec<SeekRow>,
    /// Per track-following stretch.
    pub track_following: Vec<PesRow>,
    /// The loop's timing (ipc only).
    pub timing: Option<LoopTiming>,
    /// The drive's protections and the servo's edge.
    pub safety: SafetyBrief,
    /// Real-time knobs as the nodes reported them (ipc only).
    pub rt: Option<serde_json::Value>,
    /// Where the run's files are.
    pub run_dir: Option<String>,
    /// How the monitor ended, when it failed (killed, or an error): the loop ran on
    /// without it, this report is complete, and the monitor's run directory is missing
    /// or partial. `None` when it succeeded or did not run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub monitor_failed: Option<String>,
    /// How the servo ended, when it failed under `servo_exit = "keep-running"`: the
    /// plant ran on in its safe state, and its part of this report is complete.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub servo_failed: Option<String>,
    /// How the bridge ended, when it faulted the link: the board took its safe state at
    /// the bridge's request, and this report covers the run up to the fault.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link_failed: Option<String>,
    /// What the monitor recorded, when it ran: its run directory, its own loss and its
    /// CPU use.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub monitor: Option<MonitorBrief>,
    /// What the quick doctor said of this host before a real-time ipc run (`None`:
    /// lockstep or in process, no real time to judge).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub doctor: Option<host_doctor::DoctorVerdict>,
    /// A `[bridge]` run: the bridge's summary (`bridge.json`: the link test before
    /// arming, the link's counts, the board's faults and statistics).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub link: Option<serde_json::Value>,
}

/// The monitor's run in one line: where its files are, what it lost, what it cost.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MonitorBrief {
    /// Its run directory (summary.json, .hgrm, .hlog, trace.csv, SVG plots).
    pub dir: String,
    /// Messages it lost (its own loss, not the loop's).
    pub lost: u64,
    /// Its CPU use over the run, % of one core.
    pub cpu_pct: f64,
}

impl MonitorBrief {
    /// The brief of the monitor's run directory `dir` ([`read_monitor_summary`]).
    ///
    /// # Errors
    /// Which file, and why it does not read.
    pub fn read(dir: &Path) -> Result<Self, String> {
        let (summary, cost) = read_monitor_summary(dir)?;
        Ok(MonitorBrief {
            dir: dir.display().to_string(),
            lost: summary.monitor_lost_total,
            cpu_pct: cost.cpu_pct,
        })
    }
}

/// The monitor's `summary.json` in its run directory `dir`, read as the monitor's type,
/// with the cost that `monitor record` writes into it.
///
/// # Errors
/// Which file, and why it does not read (a key renamed or missing, another layout, no
/// cost): never a figure of 0 in place of one that is not there.
pub fn read_monitor_summary(dir: &Path) -> Result<(Summary, MonitorCost), String> {
    let path = dir.join(files::SUMMARY);
    let summary = read_summary(&path).map_err(|e| e.to_string())?;
    let cost = summary.run.monitor.clone().ok_or_else(|| {
        format!(
            "{}: run.monitor (the monitor's cost) is missing: not written by `monitor record`",
            path.display()
        )
    })?;
    Ok((summary, cost))
}

/// A duration in s as ms, rounded to the ns so that a whole number of samples prints as
/// such (0.3, not 0.30000000000000004).
fn ms(s: Option<f64>) -> Option<f64> {
    s.map(|s| (s * 1e6).round() / 1e3)
}

/// The report's `mode` of a run whose servo is external (`[servo] command`).
pub const EXTERNAL_MODE: &str = "external";

/// The report of a run from its traces: the monitor library's analysis
/// ([`analyze_traces`]) of the scenario's seek schedule, track-following stretches and
/// quiet drive, and with `ipc` the loop's timing; `host`: the launcher's host samples of
/// a real-time run (empty: none), for where each outage's time went.
///
/// # Errors
/// What [`analyze_traces`] refuses (a trace out of order, a period out of range), as
/// text.
pub fn build(
    scenario: &Scenario,
    truth: &[PlantTruth],
    telemetry: &[ServoTelemetry],
    host: &[HostSample],
    ipc: bool,
) -> Result<RunReport, String> {
    let f = &scenario.file;
    let ts_s = scenario.ts_s();
    // The schedule as the launcher sends it to the servo (`run::supervise`).
    let seeks: Vec<SeekRequest> = seek_requests(scenario);
    let stretches: Vec<SeqRange> = f
        .track_following
        .iter()
        .map(|t| SeqRange {
            from_seq: t.from_sample,
            to_seq: t.to_sample,
        })
        .collect();
    let analysis = analyze_traces(&RunTraces {
        truth,
        telemetry,
        seeks: &seeks,
        track_following: &stretches,
        quiet_until_seq: Some(f.disturbances_from_sample),
        ts_ns: (ts_s * 1e9).round() as u64,
        track_pitch_nm: scenario.track_pitch_nm(),
        host,
    })
    .map_err(|e| format!("the run's traces: {e}"))?;
    Ok(RunReport {
        scenario: f.name.clone(),
        instance: scenario.instance.to_string(),
        clock: f.clock.as_str().into(),
        transport: if ipc { "ipc" } else { "inproc" }.into(),
        mode: match scenario.servo {
            // The law is the external servo's own.
            Some(_) => EXTERNAL_MODE.into(),
            None => (crate::law::servo_law().label)(&scenario.controller),
        },
        seed: f.seed,
        samples: truth.len() as u64,
        ts_s,
        td_s: scenario.drive.timing.td_s,
        position: analysis.tracking.position,
        seeks: analysis.tracking.seeks.iter().map(SeekRow::of).collect(),
        track_following: analysis
            .tracking
            .track_following
            .iter()
            .filter_map(PesRow::of)
            .collect(),
        timing: ipc.then_some(analysis.timing),
        safety: SafetyBrief::of(scenario, truth, telemetry, analysis.tracking.position),
        rt: None,
        run_dir: None,
        monitor_failed: None,
        servo_failed: None,
        link_failed: None,
        monitor: None,
        doctor: None,
        link: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_monitor_summary_that_does_not_read_is_an_error_naming_the_file() {
        let dir = std::env::temp_dir().join(format!("launch-report-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(files::SUMMARY);
        let e = MonitorBrief::read(&dir).unwrap_err();
        assert!(e.starts_with(&path.display().to_string()), "{e}");
        std::fs::write(
            &path,
            format!("{{\"format\": {}}}", monitor::report::SUMMARY_FORMAT),
        )
        .unwrap();
        let e = MonitorBrief::read(&dir).unwrap_err();
        assert!(e.starts_with(&path.display().to_string()), "{e}");
        assert!(e.contains("missing field"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
