//! What a run showed: settling of each seek, PES of each track-following stretch, and
//! the loop's timing, from the complete traces the nodes write (or the in-process runner
//! produces). The analysis is the monitor library's ([`monitor::report::analyze_traces`],
//! the code of the monitor's own report); this module only arranges its figures in the
//! rows the launcher prints. About 600 lines: the report's rows, their text and the
//! link of a `[bridge]` run, one concept (what the launcher prints of a run).

use std::path::Path;

use monitor::report::{
    analyze_traces, files, read_summary, LoopTiming, MonitorCost, RunTraces, SeekReport, SeqRange,
    StretchReport, Summary,
};
use node_runtime::host::sched::HostSample;
use node_runtime::stats::LatencyStats;
use serde::Serialize;
use wire::{PlantTruth, SeekRequest, ServoTelemetry};

mod outages;
mod safety;

pub use outages::OUTAGES_LISTED;
pub use safety::{CommandsBrief, SafetyBrief};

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
    /// Largest |yP| during the seek, µm.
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
        seeks: analysis.tracking.seeks.iter().map(SeekRow::of).collect(),
        track_following: analysis
            .tracking
            .track_following
            .iter()
            .filter_map(PesRow::of)
            .collect(),
        timing: ipc.then_some(analysis.timing),
        safety: SafetyBrief::of(scenario, truth, telemetry),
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

fn us(ns: u64) -> String {
    format!("{:.1} µs", ns as f64 / 1e3)
}

fn tails(p: &Option<LatencyStats>) -> String {
    match p {
        Some(p) => format!(
            "p50 {}  p99 {}  p99.9 {}  max {}",
            us(p.p50_ns),
            us(p.p99_ns),
            us(p.p999_ns),
            us(p.max_ns)
        ),
        None => "none recorded".into(),
    }
}

/// The report as text for a terminal: the run's line, the seek table, the PES of each
/// track-following stretch, the loop's timing, safety and host, the link, and where the
/// files are (with what failed).
pub fn render_text(r: &RunReport) -> String {
    let mut s = format!(
        "scenario `{}`: {} {} run, {} control, seed {}, {} samples ({:.3} s), Ts {} µs, Td {} µs, instance `{}`\n",
        r.scenario,
        r.clock,
        r.transport,
        r.mode,
        r.seed,
        r.samples,
        r.samples as f64 * r.ts_s,
        r.ts_s * 1e6,
        r.td_s * 1e6,
        r.instance
    );
    push_seeks(&mut s, r);
    push_track_following(&mut s, r);
    if let Some(t) = &r.timing {
        push_timing(&mut s, t, r.ts_s);
    }
    push_safety_and_host(&mut s, r);
    push_endings(&mut s, r);
    s
}

/// The seek table (none without seeks).
fn push_seeks(s: &mut String, r: &RunReport) {
    if !r.seeks.is_empty() {
        s.push_str("\nseek        at (s)   length (µm)   settling ±5 % (ms)   overshoot (%)   PZT stroke (µm)\n");
        for (i, k) in r.seeks.iter().enumerate() {
            s.push_str(&format!(
                "{:<10} {:>7.3} {:>13.3} {:>20} {:>15.1} {:>17}\n",
                format!("#{}", i + 1),
                k.at_sample as f64 * r.ts_s,
                k.length_um,
                k.settling_time_ms
                    .map_or("not settled".into(), |v| format!("{v:.3}")),
                k.overshoot_pct,
                k.pzt_stroke_um.map_or("-".into(), |v| format!("{v:.3}")),
            ));
        }
    }
}

/// The PES of each track-following stretch (and without its outages, if any).
fn push_track_following(s: &mut String, r: &RunReport) {
    for t in &r.track_following {
        s.push_str(&format!(
            "\ntrack following {:.3}–{:.3} s: PES 3σ {:.1} nm (σ {:.1} nm, mean {:.1} nm)\n",
            t.from_sample as f64 * r.ts_s,
            t.to_sample as f64 * r.ts_s,
            t.three_sigma_nm,
            t.sigma_nm,
            t.mean_nm
        ));
        if t.outages > 0 {
            if let Some(u) = t.untouched_three_sigma_nm {
                let n = t.to_sample.saturating_sub(t.from_sample);
                s.push_str(&format!(
                    "  without its {} outages (each and the 1 ms after it, {:.1} % of the stretch): PES 3σ {:.1} nm\n",
                    t.outages,
                    100.0 * t.untouched_excluded_samples as f64 / n.max(1) as f64,
                    u
                ));
            }
        }
    }
}

/// The loop's timing: ticks, misses, outages and the latency tails.
fn push_timing(s: &mut String, t: &LoopTiming, ts_s: f64) {
    s.push_str(&format!(
        "\ntiming: {} ticks, {} answered, {} missed ({:.3} %), {} skipped by the servo; longest outage {} ticks ({:.3} ms)\n",
        t.ticks,
        t.answered,
        t.missed,
        t.miss_pct,
        t.skipped,
        t.longest_miss_run,
        t.longest_miss_run as f64 * ts_s * 1e3
    ));
    s.push_str(&outages::text(t));
    // The latency tails, one line each (the plant's lateness only where it was measured).
    let lateness = t
        .lateness
        .is_some()
        .then_some(("  plant tick lateness (wake − deadline):   ", &t.lateness));
    let tails_rows = [
        Some(("  round trip (sample → command at plant): ", &t.round_trip)),
        lateness,
        Some(("  servo wake-up (sample → servo has it):  ", &t.servo_wake)),
        Some((
            "  servo compute:                          ",
            &t.servo_compute,
        )),
        Some((
            "  command return (servo send → plant):    ",
            &t.command_return,
        )),
    ];
    for (label, p) in tails_rows.into_iter().flatten() {
        s.push_str(&format!("{label}{}\n", tails(p)));
    }
}

/// The safety line, the host's verdict, the nodes' real-time knobs and the link.
fn push_safety_and_host(s: &mut String, r: &RunReport) {
    let g = &r.safety;
    s.push_str(&format!(
        "safety: {} after {} missed commands; {} watchdog trips, {} crash stops, ends in {}; the servo refused {} samples, saw {} plant restarts{}\n",
        g.safe_output,
        g.trip_after_misses,
        g.watchdog_trips,
        g.crash_stops,
        wire::safe_state_name(g.final_safe_state.0).unwrap_or("?"),
        g.samples_refused,
        g.plant_restarts,
        g.writes_inhibited_pct
            .map_or(String::new(), |p| format!(", inhibited writes on {p:.1} % of the track following")),
    ));
    if let Some(line) = g.commands.as_ref().and_then(CommandsBrief::line) {
        s.push_str(&format!("  commands: {line}\n"));
    }
    if let Some(d) = &r.doctor {
        s.push_str(&format!("host: {}\n", d.line()));
    }
    if let Some(rt) = &r.rt {
        for node in ["plant", "servo"] {
            if let Some(v) = rt.get(node) {
                s.push_str(&format!("  rt {node}: {}\n", rt_line(v)));
            }
        }
    }
    if let Some(l) = &r.link {
        s.push_str(&link_lines(l));
    }
}

/// Where the run's files are, the monitor's cost, and what failed.
fn push_endings(s: &mut String, r: &RunReport) {
    if let Some(d) = &r.run_dir {
        s.push_str(&format!("\nrun directory: {d}\n"));
    }
    if let Some(m) = &r.monitor {
        s.push_str(&format!(
            "monitor: {} (lost {} messages; {:.1} % of a core)\n",
            m.dir, m.lost, m.cpu_pct
        ));
    }
    if let Some(how) = &r.servo_failed {
        s.push_str(&format!(
            "servo: FAILED ({how}); the plant ran on in its safe state (servo_exit = keep-running)\n"
        ));
    }
    if let Some(how) = &r.link_failed {
        s.push_str(&format!(
            "link: FAULTED ({how}); the bridge's error counter passed its limit, the board took its safe state; this report covers the run up to the fault\n"
        ));
    }
    if let Some(how) = &r.monitor_failed {
        s.push_str(&format!(
            "monitor: FAILED ({how}); the loop ran on without it, its record is missing or partial\n"
        ));
    }
}

/// The link of a `[bridge]` run, from the bridge's summary.
fn link_lines(l: &serde_json::Value) -> String {
    let n = |v: &serde_json::Value| v.as_u64().map_or("?".to_string(), |x| x.to_string());
    let us = |v: &serde_json::Value| {
        v.as_u64()
            .map_or("?".to_string(), |x| format!("{:.1} µs", x as f64 / 1e3))
    };
    let t = &l["link_test"];
    let c = &l["counts"];
    let rt = &t["round_trip_ns"];
    let faults = l["faults"].as_array().map_or(0, Vec::len);
    format!(
        "link: bridge → board {}, D = {}: link test {} pings, {} lost, round trip p50 {} p99.9 {} max {}; {}\n  \
         samples {}, lost {}, stale {}; commands {} forwarded, {} after the host-side deadline; \
         the board held {} ticks; {} datagrams refused; {} board faults; outcome {}\n",
        l["board"].as_str().unwrap_or("?"),
        n(&l["delay_periods"]),
        n(&t["sent"]),
        n(&t["lost"]),
        us(&rt["p50_ns"]),
        us(&rt["p999_ns"]),
        us(&rt["max_ns"]),
        t["verdict"].as_str().unwrap_or("no verdict"),
        n(&c["samples"]),
        n(&c["lost_samples"]),
        n(&c["stale_samples"]),
        n(&c["commands_forwarded"]),
        n(&c["commands_late"]),
        n(&c["board_held"]),
        n(&c["refused_datagrams"]),
        faults,
        l["outcome"].as_str().unwrap_or("?"),
    )
}

fn rt_line(v: &serde_json::Value) -> String {
    let knob = |k: &str| -> String {
        match v.get(k) {
            Some(serde_json::Value::Object(o)) => {
                let state = o.get("state").and_then(|s| s.as_str()).unwrap_or("?");
                match (state, o.get("detail").and_then(|d| d.as_str())) {
                    ("applied", Some(d)) => d.to_string(),
                    ("refused", Some(d)) => format!("REFUSED ({d})"),
                    ("not_requested", _) => "off".into(),
                    (s, _) => s.to_string(),
                }
            }
            Some(serde_json::Value::String(s)) => s.clone(),
            _ => "?".into(),
        }
    };
    let mut line = format!(
        "cpu={} mlock={} fifo={} slack={}",
        knob("cpu"),
        knob("lock_memory"),
        knob("priority"),
        knob("timer_slack")
    );
    if let Some(t) = v.get("rt_throttle").and_then(|t| t.as_str()) {
        line.push_str(&format!(" rt-throttle={t}"));
    }
    line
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
