//! The analysis of a run's complete traces (`analyze_traces`, what the launcher's report
//! uses): the same figures as a recording of the same messages, its stretches exactly
//! those given, and the loop's timing from every tick.

use monitor::recorder::{Recorder, RecorderConfig};
use monitor::report::{
    analyze_traces, analyze_tracking, PositionSource, ReportError, ReportOptions, RunTraces,
    SeekSource, SeqRange, StretchSource, DEFAULT_TRACK_PITCH_NM,
};
use node_runtime::stats::LatencyStats;
use wire::{PlantTruth, SeekRequest, ServoTelemetry, CLOCK_REALTIME, MODE_PROPOSED};

use super::common::{telemetry, truth};

const TS: f64 = 25e-6;

/// 3000 ticks: rest, a seek to 2 µm at 400 and one to 0.5 µm at 1500, each approached to
/// first order with an overshoot; runout from 1000 on; the servo skipped samples 2000
/// and 2001 (no telemetry, the plant held: misses), and the plant missed 2500 too.
fn run() -> (Vec<PlantTruth>, Vec<ServoTelemetry>, Vec<SeekRequest>) {
    let seeks = vec![
        SeekRequest {
            request_id: 0,
            yr_um: 2.0,
            at_seq: 400,
        },
        SeekRequest {
            request_id: 1,
            yr_um: 0.5,
            at_seq: 1500,
        },
    ];
    let (mut truths, mut teles) = (Vec::new(), Vec::new());
    let mut misses = 0;
    for seq in 0..3000u64 {
        let (yr, from, at) = match seq {
            0..=399 => (0.0, 0.0, 0),
            400..=1499 => (2.0, 0.0, 400),
            _ => (0.5, 2.0, 1500),
        };
        let k = (seq - at) as f64;
        let y = if seq < 400 {
            0.0
        } else {
            yr + (from - yr) * (-k / 5.0).exp() * (k / 3.0).cos()
        };
        let skipped = (2000..2002).contains(&seq);
        let miss = skipped || seq == 2500;
        misses += u64::from(miss);
        let mut t = truth(seq, TS, y, miss, misses);
        t.d_um = if seq >= 1000 {
            0.01 * (seq as f64 * 0.05).sin()
        } else {
            0.0
        };
        t.yp_um = 0.1 * (-k / 8.0).exp();
        t.yv_um = y - t.yp_um;
        truths.push(t);
        if !skipped {
            let mut m = telemetry(seq, yr, MODE_PROPOSED);
            m.skipped_total = if seq > 2001 { 2 } else { 0 };
            teles.push(m);
        }
    }
    (truths, teles, seeks)
}

fn traces<'a>(
    truth: &'a [PlantTruth],
    telemetry: &'a [ServoTelemetry],
    seeks: &'a [SeekRequest],
    track_following: &'a [SeqRange],
) -> RunTraces<'a> {
    RunTraces {
        truth,
        telemetry,
        seeks,
        track_following,
        quiet_until_seq: Some(1000),
        ts_ns: 25_000,
        track_pitch_nm: DEFAULT_TRACK_PITCH_NM,
        host: &[],
    }
}

#[test]
fn complete_traces_give_the_figures_of_a_recording_of_the_same_messages() {
    let (truths, teles, seeks) = run();
    let stretches = [SeqRange {
        from_seq: 1800,
        to_seq: 3000,
    }];
    let a = analyze_traces(&traces(&truths, &teles, &seeks, &stretches)).unwrap();

    // The monitor process, fed the same messages: requests first, as a launcher sends
    // its schedule before the plant starts.
    let mut rec = Recorder::new(&RecorderConfig {
        ts_s: TS,
        expected_samples: None,
        quiet_until_seq: None,
    })
    .unwrap();
    for s in &seeks {
        rec.on_seek(s);
    }
    for t in &truths {
        rec.on_truth(t);
        if let Some(m) = teles.iter().find(|m| m.seq == t.seq) {
            rec.on_telemetry(m);
        }
    }
    let recording = rec.finish();
    let opts = ReportOptions {
        track_following: stretches.to_vec(),
        quiet_until_seq: Some(1000),
        ..ReportOptions::default()
    };
    let recorded = analyze_tracking(&recording.rows, &recording.seeks, &opts).report;
    assert_eq!(a.tracking, recorded);

    let s = &a.tracking.seeks;
    assert_eq!(s.len(), 2);
    assert_eq!(
        (s[0].source, s[0].request_id, s[0].effective_seq),
        (SeekSource::Request, Some(0), 400)
    );
    assert_eq!((s[0].yr_before_um, s[0].y_target_um), (0.0, 2.0));
    assert_eq!((s[1].yr_before_um, s[1].y_target_um), (2.0, 0.5));
    // The first seek began on the quiet drive: its record ends where the runout starts.
    assert_eq!(s[0].samples, 600);
    assert_eq!(s[1].samples, 1500);
    assert!(s[0].paper_band.unwrap().settling_time_s.is_some());
    assert_eq!(
        s[1].missing_samples, 0,
        "the servo's skips are not samples missing"
    );
}

#[test]
fn the_stretches_are_exactly_those_given_and_end_with_the_traces() {
    let (truths, teles, seeks) = run();
    // None given: none, where a recording would default to each seek's settled record.
    let a = analyze_traces(&traces(&truths, &teles, &seeks, &[])).unwrap();
    assert!(a.tracking.track_following.is_empty());
    // One past the end is cut there; one that starts past the end is left out.
    let given = [
        SeqRange {
            from_seq: 2000,
            to_seq: 9000,
        },
        SeqRange {
            from_seq: 3000,
            to_seq: 3100,
        },
    ];
    let a = analyze_traces(&traces(&truths, &teles, &seeks, &given)).unwrap();
    let st = &a.tracking.track_following;
    assert_eq!(st.len(), 1);
    assert_eq!((st[0].from_seq, st[0].to_seq), (2000, 3000));
    assert_eq!(st[0].source, StretchSource::Option);
    assert_eq!((st[0].recorded_samples, st[0].missing_samples), (1000, 0));
    // PES = y − d − yr over every tick of the stretch, the skipped ones included (the
    // reference held from the last telemetry).
    let pes: Vec<f64> = truths[2000..]
        .iter()
        .map(|t| t.y_um - t.d_um - 0.5)
        .collect();
    let want = monitor::pes_stats(&pes).unwrap();
    let p = st[0].pes.unwrap();
    assert_eq!(p.three_sigma_nm, want.three_sigma * 1e3);
    assert_eq!(p.mean_nm, want.mean * 1e3);
}

#[test]
fn the_loop_timing_counts_every_tick_and_its_percentiles_are_the_runtimes() {
    let (mut truths, teles, seeks) = run();
    let a = analyze_traces(&traces(&truths, &teles, &seeks, &[])).unwrap();
    let t = &a.timing;
    assert_eq!((t.ticks, t.answered, t.missed), (3000, 2997, 3));
    assert_eq!(t.miss_pct, 0.1);
    assert_eq!((t.skipped, t.longest_miss_run), (2, 2));
    let rt = t.round_trip.unwrap();
    assert_eq!(rt.count, 2997, "answered ticks only");
    assert_eq!(
        rt,
        LatencyStats::of_values(std::iter::repeat_n(2000, 2997)).unwrap()
    );
    assert_eq!(t.servo_wake.unwrap().count, 2998);
    assert_eq!(t.servo_compute.unwrap().p50_ns, 300);
    assert_eq!(t.lateness, None, "a lockstep run has no deadline");
    for x in &mut truths {
        x.clock = CLOCK_REALTIME;
    }
    let a = analyze_traces(&traces(&truths, &teles, &seeks, &[])).unwrap();
    let late = a.timing.lateness.unwrap();
    assert_eq!((late.count, late.max_ns), (3000, 700));
}

#[test]
fn a_trace_out_of_order_is_refused_with_its_row() {
    let (mut truths, teles, seeks) = run();
    truths.swap(10, 11);
    let e = analyze_traces(&traces(&truths, &teles, &seeks, &[])).unwrap_err();
    assert!(matches!(e, ReportError::Order { .. }), "{e:?}");
    assert_eq!(
        e.to_string(),
        "truth trace: seq 10 at row 11 follows seq 11; a trace must be in increasing seq"
    );
    let e = analyze_traces(&RunTraces {
        ts_ns: 0,
        ..traces(&truths[..5], &teles[..5], &seeks, &[])
    })
    .unwrap_err();
    assert!(e.to_string().starts_with("--ts-s"), "{e}");
}

/// `run()` as a bridge in front of a board that writes no truth publishes it: the
/// physics NaN, the measured position y − d (the board's sensor), the link's stamps.
fn without_truth(truths: &[PlantTruth]) -> Vec<PlantTruth> {
    truths
        .iter()
        .map(|t| PlantTruth {
            y_um: f64::NAN,
            yv_um: f64::NAN,
            yp_um: f64::NAN,
            d_um: f64::NAN,
            y_meas_um: t.y_um - t.d_um,
            u_vcm_applied_v: f64::NAN,
            u_pzt_applied_v: f64::NAN,
            clock: CLOCK_REALTIME,
            ..*t
        })
        .collect()
}

#[test]
fn a_board_without_truth_is_reported_from_the_measured_position() {
    let (truths, teles, seeks) = run();
    let bridge = without_truth(&truths);
    let stretches = [SeqRange {
        from_seq: 1800,
        to_seq: 3000,
    }];
    let measured = analyze_traces(&traces(&bridge, &teles, &seeks, &stretches)).unwrap();
    let true_view = analyze_traces(&traces(&truths, &teles, &seeks, &stretches)).unwrap();
    assert_eq!(true_view.tracking.position, PositionSource::Truth);
    let m = &measured.tracking;
    assert_eq!(m.position, PositionSource::Measured);
    assert_eq!(m.position.label(), "measured (no truth)");

    // Seek 0 is on the quiet drive (d = 0): its measured figures are the true ones, but
    // for the PZT stroke, which only the board knows.
    let (ms, ts) = (
        m.seeks[0].paper_band.unwrap(),
        true_view.tracking.seeks[0].paper_band.unwrap(),
    );
    assert_eq!(
        (ms.settling_time_s, ms.overshoot_pct, ms.rise_time_s),
        (ts.settling_time_s, ts.overshoot_pct, ts.rise_time_s)
    );
    assert!(ts.pzt_stroke_um.is_some());
    assert_eq!(ms.pzt_stroke_um, None);
    // Seek 1 is under runout: its figures are those of y_meas, computed independently.
    let y_meas: Vec<f64> = bridge[1500..].iter().map(|t| t.y_meas_um).collect();
    let want = monitor::seek_metrics(&y_meas, None, TS, bridge[1499].y_meas_um, 0.5, 0.05).unwrap();
    assert_eq!(m.seeks[1].paper_band, Some(want));
    assert_eq!(m.seeks[1].y_start_um, bridge[1499].y_meas_um);

    // The PES is the measured one, y_meas − yr: the true PES (y − d − yr) on this
    // noise-free sensor.
    let pes: Vec<f64> = bridge[1800..].iter().map(|t| t.y_meas_um - 0.5).collect();
    let want = monitor::pes_stats(&pes).unwrap();
    let p = m.track_following[0].pes.unwrap();
    assert_eq!(p.three_sigma_nm, want.three_sigma * 1e3);
    let tp = true_view.tracking.track_following[0].pes.unwrap();
    assert!(
        (p.three_sigma_nm - tp.three_sigma_nm).abs() < 1e-9,
        "{p:?} {tp:?}"
    );

    // The host's figures stay; the board's wake-ups are not the host's to know.
    let t = &measured.timing;
    assert_eq!((t.ticks, t.missed), (3000, 3));
    assert_eq!(t.round_trip.unwrap().count, 2997);
    assert_eq!(t.lateness, None, "no lateness without the plant's truth");
    let json = serde_json::to_value(t).unwrap();
    assert!(json.get("lateness").is_none(), "absent, not null: {json}");

    // The monitor's own recording of the same messages falls back the same way.
    let mut rec = Recorder::new(&RecorderConfig {
        ts_s: TS,
        expected_samples: None,
        quiet_until_seq: Some(1000),
    })
    .unwrap();
    for s in &seeks {
        rec.on_seek(s);
    }
    for t in &bridge {
        rec.on_truth(t);
        if let Some(x) = teles.iter().find(|x| x.seq == t.seq) {
            rec.on_telemetry(x);
        }
    }
    let recording = rec.finish();
    let opts = ReportOptions {
        track_following: stretches.to_vec(),
        quiet_until_seq: Some(1000),
        ..ReportOptions::default()
    };
    let recorded = analyze_tracking(&recording.rows, &recording.seeks, &opts).report;
    assert_eq!(&recorded, m);
    let text = monitor::report::tracking_text(&recorded);
    assert!(text.starts_with("positions: measured (no truth)"), "{text}");
}
