//! `plant-node run`'s command line: parsing back, defaults, every range named.

use super::*;
use clap::Parser;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    run: RunArgs,
}

fn parse(args: Vec<String>) -> Result<RunArgs, clap::Error> {
    Cli::try_parse_from(std::iter::once("plant-node".to_string()).chain(args)).map(|c| c.run)
}

fn args() -> RunArgs {
    RunArgs::new(Instance::new("unit").unwrap())
}

fn err(o: &RunArgs) -> String {
    o.validate().unwrap_err().to_string()
}

#[test]
fn the_flags_parse_back_to_the_same_options() {
    let default = RunArgs::new(Instance::new("default").unwrap());
    assert_eq!(parse(vec![]).unwrap(), default);
    let full = RunArgs {
        node: PlantNodeArgs {
            instance: Instance::new("bench-1").unwrap(),
            peer_timeout_s: 0.5,
            quiet: true,
        },
        drive: Some("my drive.toml".into()),
        seed: 9,
        disturbances_from_sample: 4000,
        clock: ClockMode::Lockstep,
        samples: Some(2000),
        duration_s: None,
        spin_margin_us: 0,
        yield_margin_us: Some(3),
        wait: WaitMode::Event,
        trace: TraceArgs {
            trace: Some("t.csv".into()),
            trace_capacity: Some(10),
        },
        summary: Some("s.json".into()),
        safe_output: Some(SafeOutput::Retract),
        trip_after_misses: Some(7),
        servo_loss: ServoLoss::Stop,
        inject_nonfinite_sample: Some(123),
        rt: RtArgs {
            cpu: Some(0),
            lock_memory: true,
            priority: Some(80),
        },
        doctor: Some("run dir/doctor.json".into()),
    };
    let by_duration = RunArgs {
        samples: None,
        duration_s: Some(0.25),
        clock: ClockMode::Realtime,
        servo_loss: ServoLoss::KeepRunning,
        safe_output: Some(SafeOutput::Hold),
        ..full.clone()
    };
    for o in [default, full, by_duration] {
        assert_eq!(parse(o.to_args()).unwrap(), o);
    }
    let e = parse(
        ["--samples", "5", "--duration-s", "1"]
            .map(String::from)
            .to_vec(),
    )
    .unwrap_err();
    assert_eq!(e.exit_code(), 2);
    assert!(e.to_string().contains("--duration-s"), "{e}");
    let e = parse(["--instance", "a/b"].map(String::from).to_vec()).unwrap_err();
    assert!(e.to_string().contains("--instance"), "{e}");
}

#[test]
fn the_defaults_are_valid_and_unbounded() {
    let o = args();
    o.validate().unwrap();
    assert_eq!(o.sample_count().unwrap(), None);
    let p = o.plan().unwrap();
    assert_eq!((p.timing.ts_ns, p.timing.td_ns), (25_000, 10_000));
    assert_eq!(p.spin_margin_ns, 50_000);
    assert_eq!(p.peer_timeout_ns, 10_000_000_000);
    assert_eq!(p.trace_capacity, 0, "no --trace, no buffer");
}

#[test]
fn every_range_is_checked_and_named() {
    let mut o = args();
    o.spin_margin_us = 30_000;
    assert_eq!(err(&o), "--spin-margin-us 30000 is outside 0..=25000");
    let mut o = args();
    o.yield_margin_us = Some(30_000);
    assert_eq!(err(&o), "--yield-margin-us 30000 is outside 0..=25000");
    let mut o = args();
    o.samples = Some(0);
    assert!(
        err(&o).starts_with("--samples 0 is outside 1..="),
        "{}",
        err(&o)
    );
    for bad in [-1.0, 0.0, f64::NAN, f64::INFINITY, 2e6] {
        let mut o = args();
        o.duration_s = Some(bad);
        assert!(err(&o).starts_with("--duration-s"), "{}", err(&o));
    }
    let mut o = args();
    o.duration_s = Some(-1.0);
    assert_eq!(err(&o), "--duration-s -1 is outside (0, 1000000]");
    let mut o = args();
    o.duration_s = Some(1e-6);
    assert!(err(&o).contains("half a sample period"), "{}", err(&o));
    for bad in [0.0, -1.0, 3601.0, f64::NAN] {
        let mut o = args();
        o.node.peer_timeout_s = bad;
        assert!(err(&o).starts_with("--peer-timeout-s"), "{}", err(&o));
    }
    let mut o = args();
    o.trace.trace = Some("t.csv".into());
    o.trace.trace_capacity = Some(0);
    assert!(
        err(&o).starts_with("--trace-capacity 0 is outside"),
        "{}",
        err(&o)
    );
    let mut o = args();
    o.rt.priority = Some(0);
    assert_eq!(err(&o), "--priority 0 is outside 1..=99");
    let mut o = args();
    o.trip_after_misses = Some(0);
    assert_eq!(err(&o), "--trip-after-misses 0 is outside 1..=40000 ticks");
    let mut o = args();
    o.clock = ClockMode::Lockstep;
    o.servo_loss = ServoLoss::KeepRunning;
    assert!(err(&o).starts_with("--servo-loss: keep-running needs --clock realtime"));
    let mut o = args();
    o.samples = Some(100);
    o.inject_nonfinite_sample = Some(100);
    assert_eq!(
        err(&o),
        "--inject-nonfinite-sample 100 is outside 0..=99 (a sample of the run)"
    );
    let mut o = args();
    o.rt.cpu = Some(100_000);
    assert!(
        err(&o).starts_with("--cpu 100000 is outside 0..="),
        "{}",
        err(&o)
    );
    let mut o = args();
    o.drive = Some("/nonexistent/drive.toml".into());
    let e = o.validate().unwrap_err();
    assert!(
        e.to_string()
            .starts_with("--drive /nonexistent/drive.toml: "),
        "{e}"
    );
    assert_eq!(e.exit_code(), node_runtime::ExitCode::BadInput);
}

#[test]
fn a_duration_becomes_whole_samples_and_a_trace_fits_the_run() {
    let mut o = args();
    o.duration_s = Some(0.25);
    o.trace.trace = Some("t.csv".into());
    let p = o.plan().unwrap();
    assert_eq!(p.samples, Some(10_000));
    assert_eq!(p.trace_capacity, 10_000);
    o.duration_s = None;
    assert_eq!(o.plan().unwrap().trace_capacity, 4_000_000);
    o.trace.trace_capacity = Some(7);
    assert_eq!(o.plan().unwrap().trace_capacity, 7);
    o.trace.trace_capacity = None;
    o.samples = Some(TRACE_CAPACITY_MAX + 1);
    assert!(err(&o).contains("--trace-capacity"), "{}", err(&o));
}

#[test]
fn timing_must_be_whole_nanoseconds_and_realtime_needs_a_delay() {
    let with_td = |td_s: f64| {
        let mut d = DriveConfig::default();
        d.timing.td_s = td_s;
        d
    };
    let e = args().plan_with(with_td(0.0)).unwrap_err().to_string();
    assert!(
        e.starts_with("timing.td_s: 0 leaves the servo no time"),
        "{e}"
    );
    let mut o = args();
    o.clock = ClockMode::Lockstep;
    o.plan_with(with_td(0.0)).unwrap();
    let e = args().plan_with(with_td(10.5e-9)).unwrap_err().to_string();
    assert!(e.contains("whole number of nanoseconds"), "{e}");
    let mut d = DriveConfig::default();
    d.timing.ts_s = 5.0;
    let e = args().plan_with(d).unwrap_err().to_string();
    assert!(e.starts_with("timing.ts_s"), "{e}");
}

#[test]
fn result_files_must_have_a_folder_to_go_to() {
    let mut o = args();
    o.trace.trace = Some("/nonexistent-plant-node-dir/t.csv".into());
    assert_eq!(
        err(&o),
        "--trace /nonexistent-plant-node-dir/t.csv: folder /nonexistent-plant-node-dir \
         does not exist"
    );
}
