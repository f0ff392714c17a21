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
