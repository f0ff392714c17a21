//! The command line of `servo-node`: `run` (the 40 kHz loop) and `seek` (one seek
//! request to a running servo).
//!
//! Exit codes: 0 the run ended normally (last sample, SIGINT/SIGTERM, the plant ended or
//! was lost with `--plant-loss stop`: the summary's `ended_by` is `plant_gone` then);
//! 2 bad input (arguments, controller file, plant timing); 3 no peer within its timeout;
//! 4 contract mismatch; 1 anything else. Errors go to stderr as one line. The path from
//! the arguments to the exit code is every node's ([`node_shell::main`]).

use std::ffi::OsString;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use node_shell::Ended;
use wire::Instance;

use crate::law::ControlLaw;
use crate::node::{self, NodeError, RunArgs, DEFAULT_SEEK_TIMEOUT_S};
use crate::{Controller, ControllerConfig, ControllerConfigError};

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
    /// SIGINT/SIGTERM, or its loss (--plant-timeout-ms, --plant-loss).
    Run(RunArgs),
    /// Ask the running servo of an instance to seek to YR_UM (µm, absolute).
    Seek(SeekArgs),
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

fn run_command<L: ControlLaw>(
    opts: RunArgs,
    make_law: impl FnOnce(&ControllerConfig) -> Result<L, ControllerConfigError>,
) -> Ended {
    let quiet = opts.node.quiet;
    let run = || {
        opts.validate()?;
        let stop = node_shell::stop_flag().map_err(|e| NodeError::Other(e.to_string()))?;
        node::run_with(&opts, &stop, make_law)
    };
    Ended::of(quiet, run(), |s| s.line())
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
    main_with("servo-node", args, Controller::new)
}

/// The `servo-node` command line around a law of your own: `NAME run` is the same
/// 40 kHz node (every flag of `servo-node run`: pacing, real-time knobs, liveness,
/// trace, summary, exit codes) running the law `make_law` builds from the controller
/// file (`--controller FILE`: its `timing`, `edge`, `write_gate` and `[user_law]`
/// table); `NAME seek` is `servo-node seek`. `name` prefixes the error lines.
pub fn main_with<L, F, I, T>(name: &str, args: I, make_law: F) -> ExitCode
where
    L: ControlLaw,
    F: FnOnce(&ControllerConfig) -> Result<L, ControllerConfigError>,
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    // iceoryx2 warns on every start that it found no config file (its defaults are what
    // the contract expects); its errors still show, and IOX2_LOG_LEVEL overrides.
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    node_shell::main(name, args, |cli: Cli| match cli.command {
        Cmd::Run(a) => run_command(a, make_law),
        Cmd::Seek(a) => seek_command(a).into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(args: &[&str]) -> Result<Cli, clap::Error> {
        Cli::try_parse_from(std::iter::once("servo-node").chain(args.iter().copied()))
    }

    #[test]
    fn run_flags_have_their_documented_defaults() {
        let Cmd::Run(o) = parse(&["run"]).unwrap().command else {
            panic!("not run")
        };
        assert_eq!(o, RunArgs::default());
        assert_eq!(o.node.instance.as_str(), "default");
        assert_eq!(o.node.peer_timeout_s, 30.0);
        assert_eq!(o.trace.trace_capacity, None, "a trace keeps 4000000 rows");
        assert_eq!(o.wait, node_runtime::WaitMode::Spin);
    }

    #[test]
    fn bad_run_arguments_are_usage_errors_naming_the_argument() {
        for (args, name) in [
            (&["run", "--mode", "fast"][..], "--mode"),
            (&["run", "--mode", "vcm_only"][..], "--mode"),
            (&["run", "--wait", "sleep"][..], "--wait"),
            (&["run", "--instance", "a b"][..], "--instance"),
            (&["run", "--trace-capacity", "many"][..], "--trace-capacity"),
            (&["run", "--bogus"][..], "--bogus"),
        ] {
            let e = parse(args).unwrap_err();
            assert_eq!(e.exit_code(), 2, "{args:?}");
            assert!(e.to_string().contains(name), "{args:?}: {e}");
        }
        let Cmd::Run(o) = parse(&["run", "--peer-timeout-s", "0"]).unwrap().command else {
            panic!("not run")
        };
        let e = o.validate().unwrap_err();
        assert_eq!(e.exit_code(), node_runtime::ExitCode::BadInput);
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
