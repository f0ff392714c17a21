//! The run directory: written from a recording (`monitor record`), read back and drawn
//! again (`monitor report`).

use std::collections::BTreeMap;
use std::fs;
use std::io;
use std::path::Path;

use hdrhistogram::Histogram;
use node_runtime::summary::{write_atomic, write_json_atomic};
use wire::trace::{read_csv, write_csv};

use super::timing::linuxcnc_bar;
use super::tracking::mode_label;
use super::{
    analyze_tracking, files, hgrm_file_name, io_err, machine, versions, LoopAccounting,
    OptionOverrides, ReportError, ReportOptions, RunMeta, ScenarioSeen, Summary, TimingStats,
    Tracking, TrackingAnalysis, LINUXCNC_VERY_NICE_MAX_JITTER_US, SUMMARY_FORMAT,
};
use crate::hgrm::write_percentile_distribution;
use crate::hlog::{read_log, write_header};
use crate::plot::{latency_svg, pes_svg, seek_response_svg, PesSeries, SeekPlot};
use crate::recorder::{new_timing_histogram, Recording, TimingFigure};
use crate::trace::{SeekRecord, TraceRow};

/// Writes a file of the run directory whole or not at all (the runtime's atomic write).
fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    write_atomic(path, bytes).map_err(io_err(path))
}

/// Writes `value` as JSON, whole or not at all.
fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), ReportError> {
    write_json_atomic(path, value).map_err(io_err(path))
}

/// Draws every plot of a run into `dir`: `seek_NN.svg` per seek with metrics, `pes.svg`
/// when a stretch has samples, `latency.svg` when a histogram is non-empty. `beside`
/// adds the stretches of another run to the PES plot (e.g. VCM-only beside
/// dual-stage). Returns the file names written.
///
/// # Errors
/// [`ReportError`] when a plot or a file fails.
pub fn write_plots(
    dir: &Path,
    rows: &[TraceRow],
    analysis: &TrackingAnalysis,
    totals: &[(TimingFigure, &Histogram<u64>)],
    beside: Option<(&str, &[TraceRow], &TrackingAnalysis)>,
) -> Result<Vec<String>, ReportError> {
    // Over 120 lines on purpose: one block per plot kind (each seek, the PES, the
    // latency), each a few lines around its plot function in `crate::plot`, in the order
    // of the files a run directory lists.
    let mut written = Vec::new();
    let opts = &analysis.report.options;
    let ts_s = opts.ts_s();
    let source = analysis.report.position;
    for (seek, range) in analysis.report.seeks.iter().zip(&analysis.seek_rows) {
        let Some(m) = &seek.paper_band else { continue };
        let w = &rows[range.clone()];
        let col = |f: fn(&TraceRow) -> f64| -> Vec<f64> { w.iter().map(f).collect() };
        let y: Vec<f64> = w.iter().map(|r| source.y_um(r)).collect();
        // Each stage's own position is the plant's truth: none without it.
        let (yv, yp) = if source.is_measured() {
            (Vec::new(), Vec::new())
        } else {
            (col(|r| r.yv_um), col(|r| r.yp_um))
        };
        let u = col(|r| r.u_pzt_v);
        let title = format!(
            "Seek {} of {:.3} µm at sample {} ({}{}): settling {} (±5 %), {} (±{:.0} nm)",
            seek.index,
            m.length_um,
            seek.effective_seq,
            mode_label(&seek.mode),
            if source.is_measured() {
                ", measured (no truth)"
            } else {
                ""
            },
            m.settling_time_s
                .map_or_else(|| "never".to_string(), |s| format!("{:.3} ms", s * 1e3)),
            seek.settling_time_track_window_s
                .map_or_else(|| "never".to_string(), |s| format!("{:.3} ms", s * 1e3)),
            seek.track_window_half_width_um * 1e3,
        );
        let svg = seek_response_svg(&SeekPlot {
            title: &title,
            ts_s,
            y_um: &y,
            yv_um: &yv,
            yp_um: &yp,
            u_pzt_v: &u,
            y_target_um: seek.y_target_um,
            band_half_width_um: seek.paper_band_half_width_um,
            settling_s: m.settling_time_s,
            track_settling_s: seek.settling_time_track_window_s,
        })?;
        let name = format!("seek_{:02}.svg", seek.index);
        write_file(&dir.join(&name), svg.as_bytes())?;
        written.push(name);
    }

    let mut series: Vec<PesSeries<'_>> = Vec::new();
    for (s, (pes, psd)) in analysis
        .report
        .track_following
        .iter()
        .zip(analysis.stretch_pes.iter().zip(&analysis.stretch_psd))
    {
        series.push(PesSeries {
            label: format!("{}, seq {}..{}", mode_label(&s.mode), s.from_seq, s.to_seq),
            ts_s,
            pes_um: pes,
            psd: psd.as_ref(),
        });
    }
    if let Some((name, _, other)) = beside {
        let other_ts = other.report.options.ts_s();
        for (s, (pes, psd)) in other
            .report
            .track_following
            .iter()
            .zip(other.stretch_pes.iter().zip(&other.stretch_psd))
        {
            series.push(PesSeries {
                label: format!(
                    "{name}: {}, seq {}..{}",
                    mode_label(&s.mode),
                    s.from_seq,
                    s.to_seq
                ),
                ts_s: other_ts,
                pes_um: pes,
                psd: psd.as_ref(),
            });
        }
    }
    // A board without truth: the measured PES, y_meas − yr (the summary's `position`).
    if series
        .iter()
        .any(|s| s.pes_um.iter().any(|v| v.is_finite()))
    {
        let title = if source.is_measured() {
            "Track following: PES = y_meas − yr, measured (no truth), and its PSD"
        } else {
            "Track following: PES = y − d − yr and its PSD"
        };
        let svg = pes_svg(title, &series)?;
        write_file(&dir.join(files::PES_SVG), svg.as_bytes())?;
        written.push(files::PES_SVG.to_string());
    }

    let named: Vec<(&str, &Histogram<u64>)> = totals.iter().map(|(t, h)| (t.name(), *h)).collect();
    if named.iter().any(|(_, h)| !h.is_empty()) {
        let svg = latency_svg(
            "Latency percentiles (HdrHistogram), µs",
            &named,
            Some((
                "LinuxCNC 'very nice' max jitter, 20 µs",
                LINUXCNC_VERY_NICE_MAX_JITTER_US,
            )),
        )?;
        write_file(&dir.join(files::LATENCY_SVG), svg.as_bytes())?;
        written.push(files::LATENCY_SVG.to_string());
    }
    Ok(written)
}

/// Writes a whole run directory from a recording: `trace.csv`, `seeks.csv`,
/// `timing.hlog`, one `.hgrm` per figure, the plots and `summary.json` (written last, so
/// its presence says the directory is complete). Returns the summary.
///
/// # Errors
/// [`ReportError`] when a file cannot be written or an option is out of range.
pub fn write_run_dir(
    dir: &Path,
    rec: &Recording,
    opts: &ReportOptions,
    meta: &RunMeta,
) -> Result<Summary, ReportError> {
    opts.validate()?;
    fs::create_dir_all(dir).map_err(io_err(dir))?;
    let mut written = Vec::new();

    write_csv(&dir.join(files::TRACE), &rec.rows)?;
    written.push(files::TRACE.to_string());
    write_csv(&dir.join(files::SEEKS), &rec.seeks)?;
    written.push(files::SEEKS.to_string());

    let mut hlog = Vec::with_capacity(rec.hlog_body.len() + 1024);
    let comments = vec![
        format!(
            "hdd-servo monitor {}: per-second interval histograms of the loop's timing, ns",
            env!("CARGO_PKG_VERSION")
        ),
        format!(
            "tags: {} (definitions in summary.json); intervals are seconds of the plant's clock (seq x Ts)",
            TimingFigure::ALL.map(|t| t.name()).join(", ")
        ),
    ];
    write_header(&mut hlog, &comments, rec.base_time, rec.base_time).map_err(io_err(dir))?;
    hlog.extend_from_slice(&rec.hlog_body);
    write_file(&dir.join(files::HLOG), &hlog)?;
    written.push(files::HLOG.to_string());

    for t in TimingFigure::ALL {
        let mut text = Vec::new();
        write_percentile_distribution(&rec.totals[t.index()], &mut text, 5, 1000.0)
            .map_err(io_err(dir))?;
        let name = hgrm_file_name(t);
        write_file(&dir.join(&name), &text)?;
        written.push(name);
    }

    let analysis = analyze_tracking(&rec.rows, &rec.seeks, opts);
    let totals: Vec<(TimingFigure, &Histogram<u64>)> = TimingFigure::ALL
        .iter()
        .map(|&t| (t, &rec.totals[t.index()]))
        .collect();
    written.extend(write_plots(dir, &rec.rows, &analysis, &totals, None)?);
    written.push(files::SUMMARY.to_string());

    let c = rec.counts;
    let summary = Summary {
        format: SUMMARY_FORMAT,
        run: meta.clone(),
        scenario: ScenarioSeen {
            name: meta.scenario_name.clone(),
            clock: match rec.lockstep {
                Some(true) => "lockstep",
                Some(false) => "realtime",
                None => "unknown",
            }
            .to_string(),
            ts_s: opts.ts_s(),
            configured_ts_s: rec.configured_ts_s,
            td_s: rec.td_s,
            expected_samples: rec.expected_samples,
            saw_last_sample: rec.saw_last_sample,
            monitor_listened_from_tick_0: rec.listened_from_start,
            seek_requests: rec.seeks.clone(),
        },
        machine: machine(),
        versions: versions(),
        definitions: TimingFigure::ALL
            .iter()
            .map(|t| (t.name().to_string(), t.definition().to_string()))
            .collect(),
        loop_: LoopAccounting {
            ticks: c.ticks,
            answered: c.ticks.saturating_sub(c.deadline_misses),
            deadline_misses: c.deadline_misses,
            miss_pct: if c.ticks > 0 {
                100.0 * c.deadline_misses as f64 / c.ticks as f64
            } else {
                0.0
            },
            late_commands: c.late_commands,
            servo_skipped_samples: c.servo_skipped_samples,
        },
        counts: c,
        monitor_lost_total: c.monitor_lost_total(),
        timing: TimingFigure::ALL
            .iter()
            .map(|&t| {
                let stats = TimingStats::of(t, &rec.totals[t.index()]);
                (t.name().to_string(), stats)
            })
            .collect(),
        linuxcnc_bar: linuxcnc_bar(&rec.totals, rec.lockstep),
        tracking: analysis.report,
        files: written,
    };
    write_json(&dir.join(files::SUMMARY), &summary)?;
    Ok(summary)
}

/// Options of `summary.json` in `dir`, if it has them.
fn options_of(dir: &Path) -> Result<Option<ReportOptions>, ReportError> {
    let path = dir.join(files::SUMMARY);
    let text = match fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(ReportError::Io { path, source }),
    };
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| ReportError::Summary {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    let Some(o) = v.get("tracking").and_then(|t| t.get("options")) else {
        return Ok(None);
    };
    serde_json::from_value(o.clone())
        .map(Some)
        .map_err(|e| ReportError::Summary {
            path,
            reason: format!("tracking.options: {e}"),
        })
}

/// A run directory read back: its trace, seeks, options and the totals of its interval
/// log.
#[derive(Debug)]
pub struct RunDir {
    /// The trace.
    pub rows: Vec<TraceRow>,
    /// The seek requests.
    pub seeks: Vec<SeekRecord>,
    /// The options (recorded, then overridden).
    pub options: ReportOptions,
    /// Whole-run histograms summed from `timing.hlog`, by figure (absent without the file).
    pub totals: BTreeMap<String, Histogram<u64>>,
}

/// Reads `dir/trace.csv`, `dir/seeks.csv` (optional), the options of
/// `dir/summary.json` (optional: defaults, with the period from the trace's `t_s`) and
/// `dir/timing.hlog` (optional), applying `over`.
///
/// # Errors
/// [`ReportError`] when a file is unreadable or malformed, or an option is out of range.
pub fn read_run_dir(dir: &Path, over: &OptionOverrides) -> Result<RunDir, ReportError> {
    let rows: Vec<TraceRow> = read_csv(&dir.join(files::TRACE))?;
    let seeks_path = dir.join(files::SEEKS);
    let seeks: Vec<SeekRecord> = if seeks_path.exists() {
        read_csv(&seeks_path)?
    } else {
        Vec::new()
    };
    let mut options = match options_of(dir)? {
        Some(o) => o,
        None => {
            let mut o = ReportOptions::default();
            // The period from two consecutive truths, when the trace has them.
            if let Some(w) = rows
                .windows(2)
                .find(|w| w[0].seq + 1 == w[1].seq && w[0].has_truth == 1 && w[1].has_truth == 1)
            {
                o.ts_ns = ((w[1].t_s - w[0].t_s) * 1e9).round().max(0.0) as u64;
            }
            o
        }
    };
    if let Some(ts) = over.ts_s {
        if !(ts.is_finite() && (1e-7..=1.0).contains(&ts)) {
            return Err(ReportError::Option {
                field: "--ts-s",
                value: ts.to_string(),
                allowed: "1e-7 ..= 1 (s)",
            });
        }
        options.ts_ns = (ts * 1e9).round() as u64;
    }
    if let Some(p) = over.track_pitch_nm {
        options.track_pitch_nm = p;
    }
    if !over.track_following.is_empty() {
        options.track_following = over.track_following.clone();
    }
    if over.samples_per_rev.is_some() {
        options.samples_per_rev = over.samples_per_rev;
    }
    if let Some(q) = over.quiet_until_seq {
        options.quiet_until_seq = (q > 0).then_some(q);
    }
    options.validate()?;
    let hlog_path = dir.join(files::HLOG);
    let totals = match fs::read(&hlog_path) {
        Ok(bytes) => read_log(&bytes)
            .and_then(|log| log.totals_by_tag())
            .map_err(|source| ReportError::Hlog {
                path: hlog_path.clone(),
                source,
            })?,
        Err(e) if e.kind() == io::ErrorKind::NotFound => BTreeMap::new(),
        Err(source) => {
            return Err(ReportError::Io {
                path: hlog_path,
                source,
            })
        }
    };
    Ok(RunDir {
        rows,
        seeks,
        options,
        totals,
    })
}

/// `monitor report`: re-reads the run in `dir` and writes its plots and `tracking.json`
/// into `out` (created if needed; it may be `dir`). `beside`, another run directory,
/// adds its track-following stretches to the PES plot. Returns the tracking figures and
/// the files written.
///
/// # Errors
/// [`ReportError`] when a file is unreadable or malformed, an option is out of range, or
/// an output cannot be written.
pub fn report_dir(
    dir: &Path,
    out: &Path,
    over: &OptionOverrides,
    beside: Option<&Path>,
) -> Result<(Tracking, Vec<String>), ReportError> {
    let run = read_run_dir(dir, over)?;
    let analysis = analyze_tracking(&run.rows, &run.seeks, &run.options);
    let other = match beside {
        Some(b) => {
            let r = read_run_dir(b, &OptionOverrides::default())?;
            let a = analyze_tracking(&r.rows, &r.seeks, &r.options);
            let name = b.file_name().map_or_else(
                || b.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            );
            Some((name, r, a))
        }
        None => None,
    };
    fs::create_dir_all(out).map_err(io_err(out))?;
    let empty = new_timing_histogram();
    let totals: Vec<(TimingFigure, &Histogram<u64>)> = if run.totals.is_empty() {
        Vec::new()
    } else {
        TimingFigure::ALL
            .iter()
            .map(|&t| (t, run.totals.get(t.name()).unwrap_or(&empty)))
            .collect()
    };
    let mut written = write_plots(
        out,
        &run.rows,
        &analysis,
        &totals,
        other
            .as_ref()
            .map(|(n, r, a)| (n.as_str(), r.rows.as_slice(), a)),
    )?;
    write_json(&out.join(files::TRACKING), &analysis.report)?;
    written.push(files::TRACKING.to_string());
    Ok((analysis.report, written))
}
