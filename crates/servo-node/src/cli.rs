//! The command line of `servo-node`: `run` (the 40 kHz loop) and `seek` (one seek
//! request to a running servo).
//!
//! Exit codes: 0 the run ended normally (last sample, SIGINT/SIGTERM, the plant ended);
//! 2 bad input (arguments, controller file, plant timing); 3 no peer within its timeout;
//! 4 contract mismatch; 1 anything else. Errors go to stderr as one line.

use std::ffi::OsString;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};
use node_runtime::rt::RtArgs;
use wire::Instance;

use crate::node::{
    self, NodeError, RunOptions, WaitMode, DEFAULT_PEER_TIMEOUT_S, DEFAULT_SEEK_TIMEOUT_S,
    DEFAULT_TRACE_CAPACITY,
};
use crate::Mode;

#[derive(Debug, Parser)]
#[command(
    name = "servo-node",
    version,
    about = "The dual-stage HDD servo controller as a 40 kHz iceoryx2 node"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Answer every position sample of a plant-node with a command, until its last sample,
    /// SIGINT/SIGTERM, or its disappearance.
    Run(RunArgs),
    /// Ask the running servo of an instance to seek to YR_UM (µm, absolute).
    Seek(SeekArgs),
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ModeArg {
    Proposed,
    Conventional,
    VcmOnly,
}

impl From<ModeArg> for Mode {
    fn from(m: ModeArg) -> Self {
        match m {
            ModeArg::Proposed => Mode::Proposed,
            ModeArg::Conventional => Mode::Conventional,
            ModeArg::VcmOnly => Mode::VcmOnly,
        }
    }
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum WaitArg {
    Spin,
    Event,
}

#[derive(Debug, Args)]
struct RunArgs {
    /// The setup to join (1-64 of A-Z a-z 0-9 . _ -).
    #[arg(long, value_name = "NAME", default_value = "default")]
    instance: Instance,
    /// Controller parameters (TOML of ControllerConfig); default: the paper's controller.
    #[arg(long, value_name = "FILE")]
    controller: Option<PathBuf>,
    /// Overrides the controller file's mode.
    #[arg(long, value_enum)]
    mode: Option<ModeArg>,
    /// Busy-poll the sample subscriber, or block on the sample event.
    #[arg(long, value_enum, default_value = "spin")]
    wait: WaitArg,
    /// How long to wait for the first sample, s, in (0, 3600].
    #[arg(long, value_name = "S", default_value_t = DEFAULT_PEER_TIMEOUT_S)]
    peer_timeout_s: f64,
    /// Write every ServoTelemetry of the run here as CSV after the run.
    #[arg(long, value_name = "FILE")]
    trace: Option<PathBuf>,
    /// Telemetry rows the trace holds (allocated up front); later ones are counted as dropped.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_TRACE_CAPACITY)]
    trace_capacity: usize,
    /// Write the run's summary here as JSON.
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,
    /// Print nothing on success.
    #[arg(long)]
    quiet: bool,
    /// Pin the process to this CPU.
    #[arg(long, value_name = "N")]
    cpu: Option<usize>,
    /// Lock all memory (mlockall) before the first sample.
    #[arg(long)]
    lock_memory: bool,
    /// Run under SCHED_FIFO at this priority, 1..=99.
    #[arg(long, value_name = "P")]
    priority: Option<i32>,
}

#[derive(Debug, Args)]
struct SeekArgs {
    /// The setup whose servo seeks.
    #[arg(long, value_name = "NAME", default_value = "default")]
    instance: Instance,
    /// The seek takes effect at the first sample with seq >= N (0: the next sample).
    #[arg(long, value_name = "N", default_value_t = 0)]
    at_seq: u64,
    /// How long to wait for a servo to listen, s, in (0, 3600].
    #[arg(long, value_name = "S", default_value_t = DEFAULT_SEEK_TIMEOUT_S)]
    timeout_s: f64,
    /// The new absolute reference position, µm (finite; negative allowed).
    #[arg(value_name = "YR_UM", allow_negative_numbers = true)]
    yr_um: f64,
}

fn run_options(a: RunArgs) -> Result<RunOptions, NodeError> {
    Ok(RunOptions {
        instance: a.instance,
        controller_file: a.controller,
        mode: a.mode.map(Mode::from),
        wait: match a.wait {
            WaitArg::Spin => WaitMode::Spin,
            WaitArg::Event => WaitMode::Event,
        },
        peer_timeout: node::timeout_from_s("--peer-timeout-s", a.peer_timeout_s)?,
        trace: a.trace,
        trace_capacity: a.trace_capacity,
        summary: a.summary,
        quiet: a.quiet,
        rt: RtArgs {
            cpu: a.cpu,
            lock_memory: a.lock_memory,
            priority: a.priority,
        },
    })
}

fn run_command(a: RunArgs) -> Result<(), NodeError> {
    let opts = run_options(a)?;
    opts.validate()?;
    let stop = node_runtime::rt::stop_flag().map_err(NodeError::Other)?;
    node::run(&opts, &stop).map(|_| ())
}

fn seek_command(a: SeekArgs) -> Result<(), NodeError> {
    let timeout = node::timeout_from_s("--timeout-s", a.timeout_s)?;
    node::send_seek(&a.instance, a.yr_um, a.at_seq, timeout)
}

/// The `servo-node` command line: parses `args` (the first is the program name), runs
/// the subcommand, and returns its exit status. clap's `--help` and `--version` print as
/// usual (exit 0); a usage error exits 2.
pub fn main<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    // iceoryx2 warns on every start that it found no config file (its defaults are what
    // the contract expects); its errors still show, and IOX2_LOG_LEVEL overrides.
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2));
        }
    };
    let result = match cli.command {
        Cmd::Run(a) => run_command(a),
        Cmd::Seek(a) => seek_command(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("servo-node: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(args: &[&str]) -> Result<Cli, clap::Error> {
        Cli::try_parse_from(std::iter::once("servo-node").chain(args.iter().copied()))
    }

    #[test]
    fn run_flags_have_their_documented_defaults() {
        let Cmd::Run(a) = parse(&["run"]).unwrap().command else {
            panic!("not run")
        };
        let o = run_options(a).unwrap();
        assert_eq!(o, RunOptions::default());
        assert_eq!(o.instance.as_str(), "default");
        assert_eq!(o.peer_timeout.as_secs_f64(), 30.0);
        assert_eq!(o.trace_capacity, 4_000_000);
        assert_eq!(o.wait, WaitMode::Spin);
    }

    #[test]
    fn every_run_flag_reaches_the_options() {
        let Cmd::Run(a) = parse(&[
            "run",
            "--instance",
            "bench-1",
            "--controller",
            "c.toml",
            "--mode",
            "vcm-only",
            "--wait",
            "event",
            "--peer-timeout-s",
            "0.5",
            "--trace",
            "t.csv",
            "--trace-capacity",
            "10",
            "--summary",
            "s.json",
            "--quiet",
            "--cpu",
            "0",
            "--lock-memory",
            "--priority",
            "50",
        ])
        .unwrap()
        .command
        else {
            panic!("not run")
        };
        let o = run_options(a).unwrap();
        assert_eq!(o.instance.as_str(), "bench-1");
        assert_eq!(o.controller_file, Some(PathBuf::from("c.toml")));
        assert_eq!(o.mode, Some(Mode::VcmOnly));
        assert_eq!(o.wait, WaitMode::Event);
        assert_eq!(o.peer_timeout.as_millis(), 500);
        assert_eq!(o.trace, Some(PathBuf::from("t.csv")));
        assert_eq!(o.trace_capacity, 10);
        assert_eq!(o.summary, Some(PathBuf::from("s.json")));
        assert!(o.quiet);
        assert_eq!(
            o.rt,
            RtArgs {
                cpu: Some(0),
                lock_memory: true,
                priority: Some(50)
            }
        );
    }

    #[test]
    fn bad_run_arguments_are_usage_errors_naming_the_argument() {
        for (args, name) in [
            (&["run", "--mode", "fast"][..], "--mode"),
            (&["run", "--wait", "sleep"][..], "--wait"),
            (&["run", "--instance", "a b"][..], "--instance"),
            (&["run", "--trace-capacity", "many"][..], "--trace-capacity"),
            (&["run", "--bogus"][..], "--bogus"),
        ] {
            let e = parse(args).unwrap_err();
            assert_eq!(e.exit_code(), 2, "{args:?}");
            assert!(e.to_string().contains(name), "{args:?}: {e}");
        }
        let Cmd::Run(a) = parse(&["run", "--peer-timeout-s", "0"]).unwrap().command else {
            panic!("not run")
        };
        let e = run_options(a).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert_eq!(e.to_string(), "--peer-timeout-s 0 is outside (0, 3600]");
    }

    #[test]
    fn a_seek_takes_negative_targets_and_defaults() {
        let Cmd::Seek(a) = parse(&["seek", "-2.5"]).unwrap().command else {
            panic!("not seek")
        };
        assert_eq!(a.yr_um, -2.5);
        assert_eq!(a.at_seq, 0);
        assert_eq!(a.timeout_s, 2.0);
        assert_eq!(a.instance.as_str(), "default");
        let Cmd::Seek(a) = parse(&["seek", "--at-seq", "7", "--instance", "x", "--", "-1"])
            .unwrap()
            .command
        else {
            panic!("not seek")
        };
        assert_eq!((a.yr_um, a.at_seq, a.instance.as_str()), (-1.0, 7, "x"));
        assert_eq!(parse(&["seek"]).unwrap_err().exit_code(), 2);
        assert_eq!(parse(&["seek", "abc"]).unwrap_err().exit_code(), 2);
    }

    #[test]
    fn help_and_version_exit_0() {
        assert_eq!(parse(&["--help"]).unwrap_err().exit_code(), 0);
        assert_eq!(parse(&["--version"]).unwrap_err().exit_code(), 0);
        assert_eq!(parse(&["run", "--help"]).unwrap_err().exit_code(), 0);
    }
}
