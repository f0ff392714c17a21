//! The `board-emu` command line: a configuration file and a few overrides in, the run,
//! one summary line out.
//!
//! Exit codes (`node_runtime::exit`): 0 the run ended (its samples done, a `Disarm` of
//! a bounded run, SIGINT/SIGTERM); 2 bad input (the configuration, the drive file); 1
//! anything else (the socket, the result files). Errors are one line on stderr,
//! `board-emu: …`, naming the field and the allowed range. The path from the arguments
//! to the exit code is every node's ([`node_shell::main`]).

use std::ffi::OsString;
use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use node_runtime::ExitCode as Exit;
use node_shell::{Ended, Failed};

use crate::config::{BoardClock, BoardConfig};
use crate::run::{BoundBoard, RunError};

/// The DSP board of the bridge, emulated: the drive behind the dsa-protocol over UDP.
///
/// It answers `Hello` with `HelloAck` (or `Reject`), ticks from `Arm` on (a `Sample`
/// per tick, the command for tick k applied at t_k + Td + D·Ts), keeps the drive's
/// amplifier watchdog (M misses) and its own link watchdog (W silent ticks), and writes
/// `truth.csv` (unless `--no-truth`) and `summary.json` into `out_dir` (`--out`). It prints `board-emu: listening on
/// ADDR` once bound, and one summary line at the end.
#[derive(clap::Parser, Debug)]
#[command(name = "board-emu", bin_name = "board-emu", version)]
pub struct Args {
    /// The board's configuration (TOML; every field optional, unknown fields refused).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override `listen.bind`.
    #[arg(long, value_name = "ADDR")]
    pub listen: Option<SocketAddr>,
    /// Override `clock`.
    #[arg(long, value_enum)]
    pub clock: Option<BoardClock>,
    /// Override `samples`.
    #[arg(long, value_name = "N")]
    pub samples: Option<u64>,
    /// Override `first_tick`.
    #[arg(long, value_name = "TICK")]
    pub first_tick: Option<u32>,
    /// Override `out_dir`: the run directory, `--out` as the monitor's (`--out-dir`
    /// is its older spelling).
    #[arg(long = "out", alias = "out-dir", value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// Write no `truth.csv` (override `truth = false`): a board as hardware is, whose
    /// true head position nobody knows; the launcher then reports the run from the
    /// measured position, labelled "measured (no truth)".
    #[arg(long)]
    pub no_truth: bool,
    /// Do not print the summary line.
    #[arg(long)]
    pub quiet: bool,
    /// Real-time knobs (`--cpu`, `--lock-memory`, `--priority`), best effort, as the
    /// other nodes take them: a board emulated on the host wants a core of its own.
    #[command(flatten)]
    pub rt: node_runtime::RtArgs,
}

impl Args {
    /// The configuration file with the overrides applied.
    pub fn config(&self) -> Result<BoardConfig, crate::config::ConfigError> {
        let mut c = match &self.config {
            Some(path) => BoardConfig::load(path)?,
            None => BoardConfig::default(),
        };
        if let Some(a) = self.listen {
            c.listen.bind = a;
        }
        if let Some(v) = self.clock {
            c.clock = v;
        }
        if let Some(v) = self.samples {
            c.samples = Some(v);
        }
        if let Some(v) = self.first_tick {
            c.first_tick = v;
        }
        if let Some(v) = &self.out_dir {
            c.out_dir = Some(v.clone());
        }
        if self.no_truth {
            c.truth = false;
        }
        Ok(c)
    }
}

impl node_shell::Failure for RunError {
    fn exit_code(&self) -> Exit {
        match self {
            RunError::Config(_) | RunError::Drive(_) => Exit::BadInput,
            RunError::Bind(_) | RunError::Socket(_) | RunError::Output { .. } => Exit::Failure,
        }
    }
}

/// The whole command line: `args` with argv\[0\] first; returns the exit code.
pub fn main<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    node_shell::main("board-emu", args, |args: Args| {
        let config = match args.config() {
            Ok(c) => c,
            Err(e) => return Ended::failed(true, &RunError::from(e)),
        };
        let stop = match node_shell::stop_flag() {
            Ok(s) => s,
            Err(e) => return Ended::failed(true, &e),
        };
        if let Err(e) = args.rt.validate() {
            return Ended::failed(true, &Failed::bad_input(e));
        }
        node_runtime::rt::apply(&args.rt).warn("board-emu");
        let board = match BoundBoard::bind(&config) {
            Ok(b) => b,
            Err(e) => return Ended::failed(true, &e),
        };
        println!("board-emu: listening on {}", board.local_addr());
        let _ = std::io::stdout().flush();
        Ended::of(args.quiet, board.run(&stop), |s| s.line())
    })
}
