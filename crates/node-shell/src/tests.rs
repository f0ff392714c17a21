use clap::{Parser, ValueEnum};
use node_runtime::rt::Sched;
use node_runtime::safety::SafeOutput;
use node_runtime::{ClockMode, WaitMode};

use super::args::TRACE_CAPACITY_MAX;
use super::*;

#[derive(Parser, Debug)]
struct Cli {
    #[command(flatten)]
    node: NodeArgs<30>,
    #[command(flatten)]
    trace: TraceArgs,
    #[command(flatten)]
    rt: RtArgs,
}

fn parse_cli(args: &[String]) -> Result<Cli, clap::Error> {
    Cli::try_parse_from(std::iter::once("node".to_string()).chain(args.iter().cloned()))
}

#[test]
fn the_flags_parse_back_to_the_same_options() {
    let plain = parse_cli(&[]).unwrap();
    assert_eq!(plain.node, NodeArgs::<30>::default());
    assert_eq!(plain.node.peer_timeout_s, 30.0);
    assert_eq!(plain.trace, TraceArgs::default());
    assert_eq!(plain.rt, RtArgs::default());
    let node = NodeArgs::<30> {
        instance: wire::Instance::new("bench-1").unwrap(),
        peer_timeout_s: 0.25,
        quiet: true,
    };
    let trace = TraceArgs {
        trace: Some("a b/t.csv".into()),
        trace_capacity: Some(7),
    };
    for rt in [
        RtArgs::default(),
        RtArgs {
            cpu: Some(1),
            lock_memory: true,
            priority: Some(80),
        },
        RtArgs {
            cpu: None,
            lock_memory: true,
            priority: None,
        },
    ] {
        let mut argv = node.to_args();
        argv.extend(trace.to_args());
        argv.extend(rt.to_args());
        let back = parse_cli(&argv).unwrap();
        assert_eq!(
            (back.node, back.trace, back.rt),
            (node.clone(), trace.clone(), rt)
        );
    }
}

#[test]
fn a_bad_instance_is_a_usage_error_naming_the_flag() {
    let e = parse_cli(&["--instance".into(), "a/b".into()]).unwrap_err();
    assert_eq!(e.exit_code(), 2);
    assert!(e.to_string().contains("--instance"), "{e}");
}

#[test]
fn the_peer_timeout_is_in_0_to_3600_s() {
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 3600.5] {
        let n = NodeArgs::<10> {
            peer_timeout_s: bad,
            ..Default::default()
        };
        let e = n.validate().unwrap_err().to_string();
        assert_eq!(e, format!("--peer-timeout-s {bad} is outside (0, 3600]"));
    }
    let n = NodeArgs::<10> {
        peer_timeout_s: 0.5,
        ..Default::default()
    };
    assert_eq!(
        n.peer_timeout().unwrap(),
        std::time::Duration::from_millis(500)
    );
    assert_eq!(NodeArgs::<10>::DEFAULT_PEER_TIMEOUT_S, 10.0);
}

#[test]
fn trace_rows_follow_the_capacity_the_run_or_the_default() {
    let dir = std::env::temp_dir();
    let t = |capacity| TraceArgs {
        trace: Some(dir.join("t.csv")),
        trace_capacity: capacity,
    };
    assert_eq!(
        TraceArgs::default().rows(Some(10)).unwrap(),
        0,
        "no --trace, no rows"
    );
    assert_eq!(t(None).rows(Some(10_000)).unwrap(), 10_000);
    assert_eq!(t(None).rows(None).unwrap(), 4_000_000);
    assert_eq!(t(Some(7)).rows(Some(10_000)).unwrap(), 7);
    let e = t(Some(0)).rows(None).unwrap_err().to_string();
    assert_eq!(e, "--trace-capacity 0 is outside 1..=100000000");
    let e = TraceArgs {
        trace_capacity: Some(100_000_001),
        ..Default::default()
    };
    assert!(e.rows(None).is_err(), "checked without --trace too");
    let e = t(None).rows(Some(TRACE_CAPACITY_MAX + 1)).unwrap_err();
    assert!(e.to_string().contains("--trace-capacity"), "{e}");
    let e = TraceArgs {
        trace: Some("/nonexistent-shell-dir/t.csv".into()),
        trace_capacity: None,
    };
    assert!(e
        .rows(None)
        .unwrap_err()
        .to_string()
        .starts_with("--trace /nonexistent-shell-dir/t.csv: folder"));
}

#[test]
fn the_runtimes_enums_are_spelled_on_command_lines_as_in_files() {
    fn check<T: ValueEnum + named::Named>() {
        for v in T::value_variants() {
            assert_eq!(v.to_possible_value().unwrap().get_name(), v.name());
            assert_eq!(
                T::from_str(v.name(), false).ok().map(|x| x.name()),
                Some(v.name())
            );
        }
    }
    check::<ClockMode>();
    check::<WaitMode>();
    check::<SafeOutput>();
    check::<Sched>();
}

/// `as_str` of the runtime's enums, as one trait for the test above.
mod named {
    pub trait Named {
        fn name(&self) -> &'static str;
    }
    macro_rules! named {
        ($($t:ty),*) => {$(impl Named for $t {
            fn name(&self) -> &'static str {
                let s = self.as_str();
                // Files spell it the same (serde).
                assert_eq!(serde_json::to_string(self).unwrap(), format!("\"{s}\""));
                s
            }
        })*};
    }
    use node_runtime::rt::Sched;
    use node_runtime::safety::SafeOutput;
    use node_runtime::{ClockMode, WaitMode};
    named!(ClockMode, WaitMode, SafeOutput, Sched);
}

#[test]
fn help_version_and_usage_errors_have_their_exit_codes() {
    assert_eq!(
        parse::<Cli, _, _>(["node", "--help"]).unwrap_err(),
        ExitCode::Ok
    );
    assert_eq!(
        parse::<Cli, _, _>(["node", "--bogus"]).unwrap_err(),
        ExitCode::BadInput
    );
    let ended = Ended::failed(false, &Failed::bad_input("x"));
    assert_eq!(ended.code(), ExitCode::BadInput);
    assert_eq!(Ended::with_line(true, || unreachable!()), Ended::ok());
}
