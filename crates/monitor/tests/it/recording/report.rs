//! The run directory: what `summary.json` says, the traces read back bit-identical, the
//! `.hgrm` and `.hlog` files, and `monitor report` reproducing the plots.

use std::collections::BTreeMap;
use std::path::Path;

use monitor::recorder::{Recorder, RecorderConfig, Recording, TimingFigure};
use monitor::report::{
    files, read_run_dir, read_summary, report_dir, write_run_dir, MonitorCost, OptionOverrides,
    ReportError, ReportOptions, RunMeta, SeqRange, StretchSource, HDRHISTOGRAM_VERSION,
    ICEORYX2_VERSION, PLOTTERS_VERSION, SUMMARY_FORMAT,
};
use monitor::trace::TraceRow;
use wire::{PositionSample, SeekRequest, FLAG_LAST, FLAG_LOCKSTEP, MODE_PROPOSED};

use super::common::{telemetry, truth, Scratch};

/// 0.5 s at 40 kHz of a lockstep run: rest, a 2 µm seek at 400, a -1 µm seek at 8000;
/// the monitor lost truth 15000 (and telemetry 15001), tick 19000 missed.
pub fn recording() -> Recording {
    let ts = 25e-6;
    let mut rec = Recorder::new(&RecorderConfig {
        ts_s: ts,
        expected_samples: Some(20_000),
        quiet_until_seq: None,
    })
    .unwrap();
    rec.on_seek(&SeekRequest {
        request_id: 1,
        yr_um: 2.0,
        at_seq: 400,
    });
    rec.on_seek(&SeekRequest {
        request_id: 2,
        yr_um: 1.0,
        at_seq: 8000,
    });
    let mut misses = 0;
    for seq in 0..20_000_u64 {
        let (from, to, at) = match seq {
            s if s < 400 => (0.0, 0.0, 0),
            s if s < 8000 => (0.0, 2.0, 400),
            _ => (2.0, 1.0, 8000),
        };
        let k = seq.saturating_sub(at) as f64;
        let runout = 0.02 * (2.0 * std::f64::consts::PI * seq as f64 / 333.0).sin();
        let y = to + (from - to) * (-k / 12.0).exp() * (k / 9.0).cos() + runout;
        let miss = seq == 19_000;
        misses += u64::from(miss);
        rec.on_sample(&PositionSample {
            seq,
            t_s: seq as f64 * ts,
            ts_ns: 25_000,
            td_ns: 10_000,
            flags: FLAG_LOCKSTEP | if seq == 19_999 { FLAG_LAST } else { 0 },
            ..Default::default()
        });
        if seq != 15_001 {
            rec.on_telemetry(&telemetry(seq, to, MODE_PROPOSED));
        }
        if seq != 15_000 {
            let mut t = truth(seq, ts, y, miss, misses);
            t.d_um = runout;
            t.yp_um = 0.1 * (-k / 20.0).exp();
            t.yv_um = y - t.yp_um;
            rec.on_truth(&t);
        }
        if seq % 800 == 0 {
            rec.end_batch();
        }
    }
    rec.finish()
}

fn meta() -> RunMeta {
    RunMeta {
        instance: Some("unit".to_string()),
        scenario_name: Some("two seeks".to_string()),
        ..RunMeta::default()
    }
}

fn summary_json(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join(files::SUMMARY)).unwrap()).unwrap()
}

#[test]
fn a_written_summary_reads_back_equal_as_a_type() {
    let dir = Scratch::new("summary-typed");
    let rec = recording();
    let opts = ReportOptions {
        track_following: vec![SeqRange {
            from_seq: 1000,
            to_seq: 8000,
        }],
        samples_per_rev: Some(333),
        quiet_until_seq: Some(300),
        ..ReportOptions::default()
    };
    let meta = RunMeta {
        monitor: Some(MonitorCost {
            drain_interval_ms: 10,
            scheduling: "SCHED_BATCH nice 0".into(),
            cpu: "1".into(),
            wakeups: 12,
            short_wakes: 1,
            max_messages_per_drain: 1600,
            max_drain_us: 87.5,
            cpu_time_s: 0.031,
            cpu_pct: 3.1,
            voluntary_context_switches: 12,
            involuntary_context_switches: 2,
        }),
        outputs: Some(monitor::report::MonitorOutputs {
            view_every: 10,
            view_samples: 400,
            mcap: Some(monitor::report::McapOutput {
                file: "run.mcap".into(),
                bytes: 123_456,
                messages: 800,
                bytes_per_loop_s: Some(1.25e6),
            }),
            plotjuggler: None,
            view_service: Some(monitor::report::ViewServiceOutput {
                service: "hdd-servo/unit/view".into(),
                frames: 10,
            }),
        }),
        ..meta()
    };
    let written = write_run_dir(dir.path(), &rec, &opts, &meta).unwrap();
    // Every part of the summary is there to compare: seeks with and without metrics,
    // a stretch with its PSD and runout split, the monitor's cost, counts with a loss.
    assert_eq!(written.tracking.seeks.len(), 2);
    assert!(written.tracking.track_following[0].runout.is_some());
    assert!(written.tracking.track_following[0].psd.is_some());
    assert_eq!(written.monitor_lost_total, 2);
    let read = read_summary(&dir.path().join(files::SUMMARY)).unwrap();
    assert_eq!(read, written);
    assert_eq!(read.format, SUMMARY_FORMAT);
    assert_eq!(read.run.monitor.unwrap().cpu_pct, 3.1);
}

#[test]
fn a_summary_with_a_renamed_key_or_another_format_is_an_error_naming_the_file_and_the_key() {
    let dir = Scratch::new("summary-bad");
    write_run_dir(dir.path(), &recording(), &ReportOptions::default(), &meta()).unwrap();
    let path = dir.path().join(files::SUMMARY);
    let text = std::fs::read_to_string(&path).unwrap();
    let says = |text: &str, what: &[&str]| {
        std::fs::write(&path, text).unwrap();
        let e = read_summary(&path).unwrap_err();
        assert!(matches!(e, ReportError::Summary { .. }), "{e:?}");
        let msg = e.to_string();
        assert!(msg.starts_with(&path.display().to_string()), "{msg}");
        for w in what {
            assert!(msg.contains(w), "{msg} lacks {w}");
        }
    };
    let renamed = text.replace("\"monitor_lost_total\"", "\"monitor_lost\"");
    assert_ne!(renamed, text);
    says(&renamed, &["unknown field `monitor_lost`"]);
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut missing = v.clone();
    missing
        .as_object_mut()
        .unwrap()
        .remove("monitor_lost_total");
    says(
        &missing.to_string(),
        &["missing field `monitor_lost_total`"],
    );
    let mut old = v;
    old["format"] = 1.into();
    says(
        &old.to_string(),
        &[
            "summary format 1",
            &format!("reads format {SUMMARY_FORMAT}"),
        ],
    );
    says("", &["no summary format"]);
    // A file that is not there: the I/O error, with the path.
    std::fs::remove_file(&path).unwrap();
    let e = read_summary(&path).unwrap_err();
    assert!(matches!(e, ReportError::Io { .. }), "{e:?}");
    assert!(e.to_string().starts_with(&path.display().to_string()));
}

#[test]
fn a_non_finite_seek_request_reads_back_as_nan() {
    let dir = Scratch::new("summary-nan");
    let mut rec = recording();
    rec.seeks.push(monitor::trace::SeekRecord {
        request_id: 9,
        yr_um: f64::NAN,
        at_seq: 100,
        after_seq: 99,
    });
    write_run_dir(dir.path(), &rec, &ReportOptions::default(), &meta()).unwrap();
    let read = read_summary(&dir.path().join(files::SUMMARY)).unwrap();
    let r = read.scenario.seek_requests.last().unwrap();
    assert_eq!((r.request_id, r.at_seq), (9, 100));
    assert!(r.yr_um.is_nan());
    assert!(read.tracking.unapplied_seek_requests[0].yr_um.is_nan());
}

#[test]
fn the_summary_has_every_figure_with_units_definitions_machine_and_versions() {
    let dir = Scratch::new("summary");
    let rec = recording();
    write_run_dir(dir.path(), &rec, &ReportOptions::default(), &meta()).unwrap();
    let s = summary_json(dir.path());
    assert_eq!(s["scenario"]["clock"], "lockstep");
    assert_eq!(s["scenario"]["name"], "two seeks");
    assert_eq!(s["scenario"]["ts_s"], 25e-6);
    assert_eq!(s["scenario"]["td_s"], 1e-5);
    assert_eq!(s["scenario"]["saw_last_sample"], true);
    assert_eq!(s["loop"]["ticks"], 20_000);
    assert_eq!(s["loop"]["deadline_misses"], 1);
    assert_eq!(s["loop"]["answered"], 19_999);
    assert_eq!(s["counts"]["truth"]["lost"], 1);
    assert_eq!(s["counts"]["telemetry"]["lost"], 1);
    assert_eq!(s["monitor_lost_total"], 2);
    for t in TimingFigure::ALL {
        let d = s["definitions"][t.name()].as_str().unwrap();
        assert!(!d.is_empty());
        assert_eq!(s["timing"][t.name()]["definition"], d);
        assert!(s["timing"][t.name()]["p99_ns"].is_u64(), "{}", t.name());
        assert_eq!(
            s["timing"][t.name()]["hgrm_file"],
            format!("{}.hgrm", t.name())
        );
    }
    assert!(s["definitions"]["tick_lateness"]
        .as_str()
        .unwrap()
        .contains("cyclictest"));
    assert!(s["definitions"]["period_jitter"]
        .as_str()
        .unwrap()
        .contains("LinuxCNC"));
    assert_eq!(
        s["timing"]["round_trip"]["count"], 19_998,
        "answered ticks the monitor saw"
    );
    assert_eq!(s["linuxcnc_bar"]["very_nice_max_jitter_us"], 20.0);
    assert!(
        s["linuxcnc_bar"]["period_jitter_under_bar"].is_null(),
        "not applicable in lockstep"
    );
    assert!(!s["machine"]["cpu_model"].as_str().unwrap().is_empty());
    assert!(s["machine"]["cores"].as_u64().unwrap() >= 1);
    assert!(s["machine"]["kernel"]
        .as_str()
        .unwrap()
        .starts_with("Linux"));
    assert_eq!(s["versions"]["iceoryx2"], "0.10.0");
    assert_eq!(s["versions"]["monitor"], env!("CARGO_PKG_VERSION"));
    // Two seeks, matched to their requests; the second's record lost a truth.
    let seeks = s["tracking"]["seeks"].as_array().unwrap();
    assert_eq!(seeks.len(), 2);
    assert_eq!(seeks[0]["effective_seq"], 400);
    assert_eq!(seeks[0]["request_id"], 1);
    assert!(seeks[0]["paper_band"]["settling_time_s"].is_f64());
    assert!(
        seeks[0]["settling_time_track_window_s"].is_f64()
            || seeks[0]["settling_time_track_window_s"].is_null()
    );
    assert_eq!(seeks[1]["missing_samples"], 1);
    assert!(seeks[1]["paper_band"].is_null());
    // Every file listed exists.
    for f in s["files"].as_array().unwrap() {
        assert!(dir.path().join(f.as_str().unwrap()).exists(), "{f}");
    }
    for f in [
        "trace.csv",
        "seeks.csv",
        "timing.hlog",
        "latency.svg",
        "pes.svg",
        "seek_00.svg",
        "round_trip.hgrm",
    ] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
    assert!(
        !dir.path().join("seek_01.svg").exists(),
        "no plot without metrics"
    );
}

#[test]
fn the_trace_and_the_seeks_read_back_bit_identical() {
    let dir = Scratch::new("trace");
    let rec = recording();
    write_run_dir(dir.path(), &rec, &ReportOptions::default(), &meta()).unwrap();
    let back = read_run_dir(dir.path(), &OptionOverrides::default()).unwrap();
    assert_eq!(back.rows.len(), rec.rows.len());
    assert!(back.rows.iter().zip(&rec.rows).all(|(a, b)| a.bit_eq(b)));
    assert_eq!(back.seeks, rec.seeks);
    assert_eq!(back.options, ReportOptions::default());
    // The interval log adds up to the recorder's totals, figure by figure.
    for t in TimingFigure::ALL {
        assert_eq!(back.totals[t.name()], rec.totals[t.index()], "{t:?}");
    }
    // The header names the columns, as pandas will see them.
    let text = std::fs::read_to_string(dir.path().join(files::TRACE)).unwrap();
    let header = text.lines().next().unwrap();
    assert_eq!(
        header,
        <TraceRow as wire::trace::CsvRecord>::COLUMNS.join(",")
    );
    assert!(header.starts_with("seq,t_s,yr_um,y_meas_um,y_um,yv_um,yp_um,d_um,u_vcm_v,u_pzt_v,"));
    // The row whose truth was lost holds NaN, written so that pandas reads NaN.
    let lost = text.lines().find(|l| l.starts_with("15000,")).unwrap();
    assert!(lost.starts_with("15000,NaN,"), "{lost}");
}

#[test]
fn the_hgrm_files_are_the_percentile_distributions_in_microseconds() {
    let dir = Scratch::new("hgrm-files");
    let rec = recording();
    write_run_dir(dir.path(), &rec, &ReportOptions::default(), &meta()).unwrap();
    for t in TimingFigure::ALL {
        let text = std::fs::read_to_string(dir.path().join(format!("{}.hgrm", t.name()))).unwrap();
        let want = monitor::hgrm::percentile_distribution_string(&rec.totals[t.index()], 5, 1000.0);
        assert_eq!(text, want, "{t:?}");
    }
    let rt = std::fs::read_to_string(dir.path().join("round_trip.hgrm")).unwrap();
    assert!(
        rt.contains("#[Max     =        2.000, Total count    =        19998]"),
        "{rt}"
    );
}

#[test]
fn monitor_report_reproduces_the_plots_and_the_tracking_figures() {
    let dir = Scratch::new("report-src");
    let out = Scratch::new("report-out");
    let rec = recording();
    let summary = write_run_dir(dir.path(), &rec, &ReportOptions::default(), &meta()).unwrap();
    let (tracking, written) =
        report_dir(dir.path(), out.path(), &OptionOverrides::default(), None).unwrap();
    let svgs: Vec<&String> = written.iter().filter(|f| f.ends_with(".svg")).collect();
    assert_eq!(svgs.len(), 3, "{written:?}");
    for f in svgs {
        let a = std::fs::read(dir.path().join(f)).unwrap();
        let b = std::fs::read(out.path().join(f)).unwrap();
        assert!(a == b, "{f} differs between record and report");
    }
    assert_eq!(tracking, summary.tracking);
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join(files::TRACKING)).unwrap())
            .unwrap();
    assert_eq!(j, summary_json(dir.path())["tracking"]);
}

#[test]
fn report_options_can_be_overridden_and_bad_ones_are_refused() {
    let dir = Scratch::new("report-over");
    let out = Scratch::new("report-over-out");
    write_run_dir(dir.path(), &recording(), &ReportOptions::default(), &meta()).unwrap();
    let over = OptionOverrides {
        track_pitch_nm: Some(500.0),
        track_following: vec!["1000:8000".parse().unwrap()],
        samples_per_rev: Some(333),
        ..OptionOverrides::default()
    };
    let (t, _) = report_dir(dir.path(), out.path(), &over, None).unwrap();
    assert_eq!(t.seeks[0].track_window_half_width_um, 0.05);
    assert_eq!(t.track_following.len(), 1);
    let st = &t.track_following[0];
    assert_eq!(
        (st.from_seq, st.to_seq, st.source),
        (1000, 8000, StretchSource::Option)
    );
    assert_eq!(st.runout.unwrap().revolutions, 21);
    let bad = OptionOverrides {
        track_pitch_nm: Some(-1.0),
        ..OptionOverrides::default()
    };
    let e = report_dir(dir.path(), out.path(), &bad, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--track-pitch-nm") && e.contains("-1"), "{e}");
    assert!("9:3"
        .parse::<monitor::report::SeqRange>()
        .unwrap_err()
        .contains("FROM must be below TO"));
}

#[test]
fn a_second_run_can_be_drawn_beside() {
    let a = Scratch::new("beside-a");
    let b = Scratch::new("beside-b");
    let out = Scratch::new("beside-out");
    write_run_dir(a.path(), &recording(), &ReportOptions::default(), &meta()).unwrap();
    write_run_dir(b.path(), &recording(), &ReportOptions::default(), &meta()).unwrap();
    report_dir(
        a.path(),
        out.path(),
        &OptionOverrides::default(),
        Some(b.path()),
    )
    .unwrap();
    let svg = std::fs::read_to_string(out.path().join(files::PES_SVG)).unwrap();
    let name = b.path().file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        svg.contains(&format!("PES {name}: ")),
        "the other run's stretches are labelled with its folder"
    );
}

#[test]
fn the_versions_in_the_summary_are_those_of_cargo_lock() {
    let lock =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../Cargo.lock"))
            .unwrap();
    let mut versions: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
    let mut name = None;
    for line in lock.lines() {
        if let Some(n) = line.strip_prefix("name = ") {
            name = Some(n.trim_matches('"'));
        } else if let (Some(v), Some(n)) = (line.strip_prefix("version = "), name) {
            versions.entry(n).or_default().push(v.trim_matches('"'));
        }
    }
    assert_eq!(versions["iceoryx2"], [ICEORYX2_VERSION]);
    assert_eq!(versions["hdrhistogram"], [HDRHISTOGRAM_VERSION]);
    assert_eq!(versions["plotters"], [PLOTTERS_VERSION]);
}
