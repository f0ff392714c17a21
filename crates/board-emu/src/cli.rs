//! The `board-emu` command line: a configuration file and a few overrides in, the run,
//! one summary line out.
//!
//! Exit codes (`node_runtime::exit`): 0 the run ended (its samples done, a `Disarm` of
//! a bounded run, SIGINT/SIGTERM); 2 bad input (the configuration, the drive file); 1
//! anything else (the socket, the result files). Errors are one line on stderr,
//! `board-emu: …`, naming the field and the allowed range.

use std::ffi::OsString;
use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use node_runtime::ExitCode as Exit;

use crate::config::{BoardClock, BoardConfig};
use crate::run::{BoundBoard, RunError};

/// The DSP board of the bridge, emulated: the drive behind the dsa-protocol over UDP.
///
/// It answers `Hello` with `HelloAck` (or `Reject`), ticks from `Arm` on (a `Sample`
/// per tick, the command for tick k applied at t_k + Td + D·Ts), keeps the drive's
/// amplifier watchdog (M misses) and its own link watchdog (W silent ticks), and writes
/// `truth.csv` and `summary.json` into `out_dir`. It prints `board-emu: listening on
/// ADDR` once bound, and one summary line at the end.
#[derive(Parser, Debug)]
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
    /// Override `out_dir`.
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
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
        Ok(c)
    }
}

fn exit_of(e: &RunError) -> Exit {
    match e {
        RunError::Config(_) | RunError::Drive(_) => Exit::BadInput,
        RunError::Bind(_) | RunError::Socket(_) | RunError::Output { .. } => Exit::Failure,
    }
}

/// The whole command line: `args` with argv\[0\] first; returns the exit code.
pub fn main<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let args = match Args::try_parse_from(args) {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                Exit::BadInput.into()
            } else {
                Exit::Ok.into()
            };
        }
    };
    let fail = |e: RunError| -> ExitCode {
        eprintln!("board-emu: {e}");
        exit_of(&e).into()
    };
    let config = match args.config() {
        Ok(c) => c,
        Err(e) => return fail(e.into()),
    };
    let stop = match node_runtime::rt::stop_flag() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("board-emu: {e}");
            return Exit::Failure.into();
        }
    };
    if let Err(e) = args.rt.validate() {
        eprintln!("board-emu: {e}");
        return Exit::BadInput.into();
    }
    node_runtime::rt::apply(&args.rt).warn("board-emu");
    let board = match BoundBoard::bind(&config) {
        Ok(b) => b,
        Err(e) => return fail(e),
    };
    println!("board-emu: listening on {}", board.local_addr());
    let _ = std::io::stdout().flush();
    match board.run(&stop) {
        Ok(summary) => {
            if !args.quiet {
                println!("{}", summary.line());
            }
            Exit::Ok.into()
        }
        Err(e) => fail(e),
    }
}
