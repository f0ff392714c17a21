//! What a run showed: settling of each seek, PES of each track-following stretch, and
//! the loop's timing, computed from the complete traces the nodes write (or the
//! in-process runner produces) with the monitor library's metrics.

use monitor::{pes_stats, seek_metrics};
use serde::Serialize;
use wire::{PlantTruth, ServoTelemetry};

use crate::scenario::{Scenario, SeekEntry, Stretch};

/// Percentiles of a latency, ns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Percentiles {
    /// Values recorded.
    pub count: u64,
    /// Median, ns.
    pub p50_ns: u64,
    /// 99th percentile, ns.
    pub p99_ns: u64,
    /// 99.9th percentile, ns.
    pub p999_ns: u64,
    /// Largest, ns.
    pub max_ns: u64,
}

impl Percentiles {
    /// Percentiles of `values` (HdrHistogram, 3 significant digits).
    pub fn of(values: impl Iterator<Item = u64>) -> Option<Percentiles> {
        let mut h = hdrhistogram::Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)
            .expect("static histogram bounds are valid");
        for v in values {
            h.saturating_record(v.max(1));
        }
        (!h.is_empty()).then(|| Percentiles {
            count: h.len(),
            p50_ns: h.value_at_quantile(0.5),
            p99_ns: h.value_at_quantile(0.99),
            p999_ns: h.value_at_quantile(0.999),
            max_ns: h.max(),
        })
    }
}

/// One seek of the schedule, as it went.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeekReport {
    /// Sample at which the reference changed.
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
    /// Overshoot, % of the length.
    pub overshoot_pct: f64,
    /// 10–90 % rise time, ms.
    pub rise_time_ms: Option<f64>,
    /// Largest |yP| during the seek, µm.
    pub pzt_stroke_um: Option<f64>,
}

/// One track-following stretch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PesReport {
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
}

/// The loop's timing (an ipc run).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimingReport {
    /// Ticks the plant made.
    pub ticks: u64,
    /// Ticks whose command came by t_k + Td.
    pub answered: u64,
    /// Ticks whose command did not (held), including refused commands.
    pub missed: u64,
    /// missed / ticks, %.
    pub miss_pct: f64,
    /// Samples the servo skipped (a newer one was waiting).
    pub skipped: u64,
    /// The longest run of consecutive misses, ticks: an outage of the servo (or of the
    /// machine under it) during which the plant held one command.
    pub longest_miss_run: u64,
    /// Sample published → command at the plant, answered ticks.
    pub round_trip: Option<Percentiles>,
    /// Plant wake-up minus its deadline (cyclictest's latency), realtime only.
    pub lateness: Option<Percentiles>,
    /// Sample published → servo has it.
    pub servo_wake: Option<Percentiles>,
    /// The servo's computation per sample.
    pub servo_compute: Option<Percentiles>,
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
    /// Controller mode.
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
    pub seeks: Vec<SeekReport>,
    /// Per track-following stretch.
    pub track_following: Vec<PesReport>,
    /// The loop's timing (ipc only).
    pub timing: Option<TimingReport>,
    /// Real-time knobs as the nodes reported them (ipc only).
    pub rt: Option<serde_json::Value>,
    /// Where the run's files are.
    pub run_dir: Option<String>,
    /// How the monitor ended, when it failed (killed, or an error): the loop ran on
    /// without it, this report is complete, and the monitor's run directory is missing
    /// or partial. `None` when it succeeded or did not run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub monitor_failed: Option<String>,
    /// What the monitor recorded, when it ran: its run directory, its own loss and its
    /// CPU use.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub monitor: Option<MonitorBrief>,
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

fn ms(s: Option<f64>) -> Option<f64> {
    // Rounded to the ns, so that a whole number of samples prints as such.
    s.map(|s| (s * 1e6).round() / 1e3)
}

/// Seek metrics of each scheduled seek: from its sample to the next seek, to the sample
/// where the runout starts (`quiet_until`, when the seek began on a quiet drive), or to
/// the end, on the true head position, started from the position just before it; the
/// same call as the paper's reproduction.
pub fn seek_reports(
    truth: &[PlantTruth],
    seeks: &[SeekEntry],
    ts_s: f64,
    quiet_until: u64,
) -> Vec<SeekReport> {
    let mut out = Vec::with_capacity(seeks.len());
    let mut prev_yr = 0.0;
    for (i, s) in seeks.iter().enumerate() {
        let from = s.at_sample as usize;
        let mut to = seeks
            .get(i + 1)
            .map_or(truth.len(), |n| (n.at_sample as usize).min(truth.len()));
        if s.at_sample < quiet_until {
            to = to.min(quiet_until as usize);
        }
        if from >= to {
            break;
        }
        let y: Vec<f64> = truth[from..to].iter().map(|t| t.y_um).collect();
        let yp: Vec<f64> = truth[from..to].iter().map(|t| t.yp_um).collect();
        let y_start = if from == 0 { 0.0 } else { truth[from - 1].y_um };
        let m = seek_metrics(&y, Some(&yp), ts_s, y_start, s.yr_um, 0.05);
        let length_um = s.yr_um - prev_yr;
        match m {
            Ok(m) => out.push(SeekReport {
                at_sample: s.at_sample,
                from_um: prev_yr,
                to_um: s.yr_um,
                length_um,
                settling_time_ms: ms(m.settling_time_s),
                overshoot_pct: m.overshoot_pct,
                rise_time_ms: ms(m.rise_time_s),
                pzt_stroke_um: m.pzt_stroke_um,
            }),
            Err(_) => out.push(SeekReport {
                at_sample: s.at_sample,
                from_um: prev_yr,
                to_um: s.yr_um,
                length_um,
                settling_time_ms: None,
                overshoot_pct: f64::NAN,
                rise_time_ms: None,
                pzt_stroke_um: None,
            }),
        }
        prev_yr = s.yr_um;
    }
    out
}

/// The reference in effect at sample `k` under a seek schedule (0 before the first).
pub fn reference_at(seeks: &[SeekEntry], k: u64) -> f64 {
    seeks
        .iter()
        .take_while(|s| s.at_sample <= k)
        .last()
        .map_or(0.0, |s| s.yr_um)
}

/// PES statistics of each stretch: PES = y − d − yr, the head against the centre of the
/// track it should follow (µm in, nm out).
pub fn pes_reports(
    truth: &[PlantTruth],
    seeks: &[SeekEntry],
    stretches: &[Stretch],
) -> Vec<PesReport> {
    stretches
        .iter()
        .filter_map(|st| {
            let (a, b) = (
                st.from_sample as usize,
                (st.to_sample as usize).min(truth.len()),
            );
            if a >= b {
                return None;
            }
            let pes: Vec<f64> = truth[a..b]
                .iter()
                .map(|t| t.y_um - t.d_um - reference_at(seeks, t.seq))
                .collect();
            let p = pes_stats(&pes).ok()?;
            Some(PesReport {
                from_sample: st.from_sample,
                to_sample: b as u64,
                mean_nm: p.mean * 1e3,
                sigma_nm: p.std_dev * 1e3,
                three_sigma_nm: p.three_sigma * 1e3,
            })
        })
        .collect()
}

/// The loop's timing from the complete traces of an ipc run.
pub fn timing_report(
    truth: &[PlantTruth],
    telemetry: &[ServoTelemetry],
    realtime: bool,
) -> TimingReport {
    let ticks = truth.len() as u64;
    let missed = truth.iter().filter(|t| t.miss != 0).count() as u64;
    TimingReport {
        ticks,
        answered: ticks - missed,
        missed,
        miss_pct: if ticks > 0 {
            100.0 * missed as f64 / ticks as f64
        } else {
            0.0
        },
        skipped: telemetry.last().map_or(0, |t| t.skipped_total),
        longest_miss_run: truth
            .iter()
            .scan(0u64, |run, t| {
                *run = if t.miss != 0 { *run + 1 } else { 0 };
                Some(*run)
            })
            .max()
            .unwrap_or(0),
        round_trip: Percentiles::of(
            truth
                .iter()
                .filter(|t| t.miss == 0)
                .map(|t| t.round_trip_ns),
        ),
        lateness: if realtime {
            Percentiles::of(truth.iter().map(|t| t.lateness_ns.max(0) as u64))
        } else {
            None
        },
        servo_wake: Percentiles::of(
            telemetry
                .iter()
                .map(|t| t.received_ns.saturating_sub(t.sample_published_ns)),
        ),
        servo_compute: Percentiles::of(telemetry.iter().map(|t| t.compute_ns)),
    }
}

/// The report of a run from its traces.
pub fn build(
    scenario: &Scenario,
    truth: &[PlantTruth],
    telemetry: &[ServoTelemetry],
    ipc: bool,
) -> RunReport {
    let f = &scenario.file;
    let ts_s = scenario.ts_s();
    RunReport {
        scenario: f.name.clone(),
        instance: scenario.instance.to_string(),
        clock: f.clock.as_str().into(),
        transport: if ipc { "ipc" } else { "inproc" }.into(),
        mode: mode_name(scenario.controller.mode).into(),
        seed: f.seed,
        samples: truth.len() as u64,
        ts_s,
        td_s: scenario.drive.timing.td_s,
        seeks: seek_reports(truth, &f.seek, ts_s, f.disturbances_from_sample),
        track_following: pes_reports(truth, &f.seek, &f.track_following),
        timing: ipc.then(|| {
            timing_report(
                truth,
                telemetry,
                f.clock == crate::scenario::ClockMode::Realtime,
            )
        }),
        rt: None,
        run_dir: None,
        monitor_failed: None,
        monitor: None,
    }
}

/// The mode's name in files and on command lines.
pub fn mode_name(m: servo_node::Mode) -> &'static str {
    match m {
        servo_node::Mode::Proposed => "proposed",
        servo_node::Mode::Conventional => "conventional",
        servo_node::Mode::VcmOnly => "vcm-only",
    }
}

fn us(ns: u64) -> String {
    format!("{:.1} µs", ns as f64 / 1e3)
}

fn tails(p: &Option<Percentiles>) -> String {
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

/// The report as text for a terminal.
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
    for t in &r.track_following {
        s.push_str(&format!(
            "\ntrack following {:.3}–{:.3} s: PES 3σ {:.1} nm (σ {:.1} nm, mean {:.1} nm)\n",
            t.from_sample as f64 * r.ts_s,
            t.to_sample as f64 * r.ts_s,
            t.three_sigma_nm,
            t.sigma_nm,
            t.mean_nm
        ));
    }
    if let Some(t) = &r.timing {
        s.push_str(&format!(
            "\ntiming: {} ticks, {} answered, {} missed ({:.3} %), {} skipped by the servo; longest outage {} ticks ({:.3} ms)\n",
            t.ticks,
            t.answered,
            t.missed,
            t.miss_pct,
            t.skipped,
            t.longest_miss_run,
            t.longest_miss_run as f64 * r.ts_s * 1e3
        ));
        s.push_str(&format!(
            "  round trip (sample → command at plant): {}\n",
            tails(&t.round_trip)
        ));
        if t.lateness.is_some() {
            s.push_str(&format!(
                "  plant tick lateness (wake − deadline):   {}\n",
                tails(&t.lateness)
            ));
        }
        s.push_str(&format!(
            "  servo wake-up (sample → servo has it):  {}\n",
            tails(&t.servo_wake)
        ));
        s.push_str(&format!(
            "  servo compute:                          {}\n",
            tails(&t.servo_compute)
        ));
    }
    if let Some(rt) = &r.rt {
        for node in ["plant", "servo"] {
            if let Some(v) = rt.get(node) {
                s.push_str(&format!("  rt {node}: {}\n", rt_line(v)));
            }
        }
    }
    if let Some(d) = &r.run_dir {
        s.push_str(&format!("\nrun directory: {d}\n"));
    }
    if let Some(m) = &r.monitor {
        s.push_str(&format!(
            "monitor: {} (lost {} messages; {:.1} % of a core)\n",
            m.dir, m.lost, m.cpu_pct
        ));
    }
    if let Some(how) = &r.monitor_failed {
        s.push_str(&format!(
            "monitor: FAILED ({how}); the loop ran on without it, its record is missing or partial\n"
        ));
    }
    s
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
