//! The launcher's report of a run is the monitor library's analysis of its traces, and
//! the scenario's track pitch is the one the servo gates writes on and the monitor
//! settles on.

use std::path::Path;

use launch::report::build;
use launch::run::run_inproc;
use launch::scenario::Scenario;
use monitor::report::{analyze_traces, RunTraces, SeqRange};
use wire::SeekRequest;

const SCENARIO: &str = r#"
name = "report-test"
clock = "lockstep"
transport = "inproc"
samples = 6000
disturbances_from_sample = 3000

[[seek]]
at_sample = 200
yr_um = 2.0

[[seek]]
at_sample = 1200
yr_um = 0.5

[[track_following]]
from_sample = 3500
to_sample = 6000
"#;

#[test]
fn the_printed_rows_are_the_monitors_analysis_of_the_traces() {
    let s = Scenario::from_toml_str(SCENARIO, Path::new("t.toml"), Path::new(".")).unwrap();
    let (truth, tele) = run_inproc(&s).unwrap();
    let rep = build(&s, &truth, &tele, &[], false).unwrap();
    let seeks = [
        SeekRequest {
            request_id: 0,
            yr_um: 2.0,
            at_seq: 200,
        },
        SeekRequest {
            request_id: 1,
            yr_um: 0.5,
            at_seq: 1200,
        },
    ];
    let mon = analyze_traces(&RunTraces {
        truth: &truth,
        telemetry: &tele,
        seeks: &seeks,
        track_following: &[SeqRange {
            from_seq: 3500,
            to_seq: 6000,
        }],
        quiet_until_seq: Some(3000),
        ts_ns: 25_000,
        track_pitch_nm: 250.0,
        host: &[],
    })
    .unwrap();
    assert_eq!(rep.seeks.len(), 2);
    for (row, m) in rep.seeks.iter().zip(&mon.tracking.seeks) {
        let band = m.paper_band.unwrap();
        assert_eq!(row.at_sample, m.effective_seq);
        // The report's ms: rounded to the ns.
        let ms = band.settling_time_s.map(|s| (s * 1e6).round() / 1e3);
        assert_eq!(row.settling_time_ms, ms);
        assert!(row.settling_time_ms.is_some(), "{row:?}");
        assert_eq!(row.overshoot_pct, band.overshoot_pct);
        assert_eq!(row.pzt_stroke_um, band.pzt_stroke_um);
    }
    // The length as commanded: the change of the reference, not of the head.
    assert_eq!(
        (
            rep.seeks[1].from_um,
            rep.seeks[1].to_um,
            rep.seeks[1].length_um
        ),
        (2.0, 0.5, -1.5)
    );
    let p = mon.tracking.track_following[0].pes.unwrap();
    assert_eq!(rep.track_following.len(), 1);
    assert_eq!(rep.track_following[0].three_sigma_nm, p.three_sigma_nm);
    assert_eq!(rep.timing, None, "in process: no timing");
    assert_eq!(rep.mode, "proposed");
}

#[test]
fn the_servo_gates_writes_on_the_pitch_the_monitor_settles_on() {
    let servo_um = servo_node::ControllerConfig::default()
        .write_gate
        .track_pitch_um;
    assert_eq!(servo_um * 1e3, monitor::report::DEFAULT_TRACK_PITCH_NM);
    let s = Scenario::default_scenario().unwrap();
    assert_eq!(s.track_pitch_nm(), monitor::report::DEFAULT_TRACK_PITCH_NM);
    let mut f = s.file.clone();
    f.monitor.track_pitch_nm = Some(300.0);
    let e = Scenario::from_file(f, std::path::Path::new("t.toml"), std::path::Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("monitor.track_pitch_nm") && e.contains("write_gate.track_pitch_um"),
        "{e}"
    );
}

#[test]
fn a_board_without_truth_is_reported_from_the_measured_position_with_the_truth_only_fields_absent()
{
    // The same run as a board behind the bridge would give it to the host: the bridge's
    // link trace has the measured position, the misses, the safe state and the stamps,
    // and no physics.
    let s = Scenario::from_toml_str(SCENARIO, Path::new("t.toml"), Path::new(".")).unwrap();
    let (truth, tele) = run_inproc(&s).unwrap();
    let link: Vec<wire::PlantTruth> = truth
        .iter()
        .map(|t| wire::PlantTruth {
            y_um: f64::NAN,
            yv_um: f64::NAN,
            yp_um: f64::NAN,
            d_um: f64::NAN,
            u_vcm_applied_v: f64::NAN,
            u_pzt_applied_v: f64::NAN,
            crash_stops_total: 0,
            watchdog_trips_total: 0,
            ..*t
        })
        .collect();
    let truth_rep = build(&s, &truth, &tele, &[], true).unwrap();
    let rep = build(&s, &link, &tele, &[], true).unwrap();
    assert_eq!(truth_rep.position, monitor::report::PositionSource::Truth);
    assert_eq!(rep.position, monitor::report::PositionSource::Measured);

    // The measured figures are there. On the quiet drive y_meas is y quantized by the
    // ADC, so each seek settles within a sample (25 µs) of its true settling.
    for (m, t) in rep.seeks.iter().zip(&truth_rep.seeks) {
        let (ms, ts) = (m.settling_time_ms.unwrap(), t.settling_time_ms.unwrap());
        assert!((ms - ts).abs() <= 0.025 + 1e-9, "{m:?} against {t:?}");
        assert!(m.overshoot_pct.is_finite());
        assert!(t.pzt_stroke_um.is_some() && m.pzt_stroke_um.is_none());
    }
    // PES = y_meas − yr: the true PES plus the sensor's noise and quantization, which add
    // in quadrature (independent of the head's motion): a little above the true 3σ
    // (142.95 against 142.62 nm here), within 5 %.
    let (mp, tp) = (&rep.track_following[0], &truth_rep.track_following[0]);
    let excess = mp.three_sigma_nm / tp.three_sigma_nm - 1.0;
    assert!(
        (-0.01..=0.05).contains(&excess),
        "measured {} nm against true {} nm",
        mp.three_sigma_nm,
        tp.three_sigma_nm
    );
    assert_eq!(rep.timing.as_ref().unwrap().ticks, 6000);

    // report.json: the same shape, labelled, the truth-only fields absent (not zero).
    let j = serde_json::to_value(&rep).unwrap();
    let t = serde_json::to_value(&truth_rep).unwrap();
    assert_eq!(j["position"], "measured (no truth)");
    assert_eq!(t["position"], "truth");
    for (path, key) in [
        ("/seeks/0", "pzt_stroke_um"),
        ("/safety", "watchdog_trips"),
        ("/safety", "crash_stops"),
        ("/timing", "lateness"),
    ] {
        assert!(
            j.pointer(path).unwrap().get(key).is_none(),
            "{path}/{key} is truth-only: {}",
            j.pointer(path).unwrap()
        );
    }
    assert!(t["seeks"][0]["pzt_stroke_um"].is_number());
    assert_eq!(t["safety"]["crash_stops"], 0);
    for key in ["settling_time_ms", "overshoot_pct"] {
        assert!(j["seeks"][0][key].is_number(), "{key}: {}", j["seeks"][0]);
    }
    assert!(j["track_following"][0]["three_sigma_nm"].is_number());
    assert_eq!(
        j["safety"]["final_safe_state"],
        t["safety"]["final_safe_state"]
    );
    assert_eq!(j["safety"]["safe_state_ticks"], 0);
    let keys =
        |v: &serde_json::Value| -> Vec<String> { v.as_object().unwrap().keys().cloned().collect() };
    assert_eq!(keys(&j), keys(&t), "the same top-level shape");

    let text = launch::report::render_text(&rep);
    assert!(text.contains("positions: measured (no truth)"), "{text}");
    assert!(
        text.contains("PES 3σ") && text.contains(", measured (no truth)\n"),
        "{text}"
    );
    assert!(text.contains("safety, from the board's status"), "{text}");
}
