//! The `monitor` command: `monitor record` (subscribe to an instance, record, write a
//! run directory, and send the MCAP file, the PlotJuggler stream and the view service
//! asked for), `monitor report DIR` (draw a recorded run again) and `monitor view`
//! (read the view service, here or across a link tunnel).
//!
//! # Exit codes
//! Those of every node ([`node_runtime::ExitCode`]): 0 the run was recorded (the plant
//! ended, or SIGINT/SIGTERM), or the report written; 2 bad input (arguments, an
//! unreadable or malformed run directory); 3 the plant never appeared within
//! `--peer-timeout-s`; 4 contract mismatch (a node of another `wire` contract version
//! holds a service); 1 anything else.
//!
//! How `monitor record` wakes and why (the drain interval): the header of
//! `src/cli/drain.rs`; how it is scheduled (SCHED_BATCH, nice 0): that of
//! `src/cli/record.rs`.

use std::ffi::OsString;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use node_runtime::ExitCode as RunExit;
use wire::WireError;

use crate::report::{report_dir, tracking_text, OptionOverrides, ReportError, SeqRange};

mod drain;
mod mcap_log;
mod outputs;
mod record;
mod sched;
mod udp;
mod view;

pub use mcap_log::{FRAME_SAMPLES, MCAP_FILE};
pub use record::{McapCompression, MonitorNodeArgs, RecordArgs, SHARED_CPU_YIELD_EVERY};
pub use sched::Sched;
pub use udp::DEFAULT_PLOTJUGGLER_ADDR;
pub use view::ViewArgs;

use record::record;

/// Records the timing and tracking of a hardware-in-the-loop servo run (plant-node and
/// servo-node over iceoryx2) without slowing the loop, and draws its plots.
#[derive(Parser, Debug)]
#[command(name = "monitor", version)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Subscribe to the samples, commands, telemetry, plant truth and seek requests of an
    /// instance and record them; at the end (the plant's last sample, its publisher
    /// gone, or SIGINT/SIGTERM) write the run directory: summary.json, trace.csv,
    /// seeks.csv, one .hgrm per timing figure, timing.hlog, and the SVG plots.
    ///
    /// It only reads: it publishes nothing, and a monitor that falls behind loses
    /// messages (counted as its own loss), never slows the loop. It wakes every
    /// --drain-interval-ms and drains everything; each subscriber buffers 4096 messages
    /// (about 100 ms at 40 kHz).
    Record(RecordArgs),
    /// Draw the plots of a recorded run again from its trace.csv and seeks.csv (and the
    /// latency plot from timing.hlog), and write the tracking figures (tracking.json,
    /// and as text on stdout).
    Report(ReportArgs),
    /// Read the decimated view that `monitor record --view-service` publishes
    /// (hdd-servo/INSTANCE/view), here or at the far end of an iceoryx2 link tunnel:
    /// count the frames and the lost ones, measure their age on arrival (one machine
    /// only), optionally hand the samples on to PlotJuggler; print what it got.
    View(ViewArgs),
}

#[derive(clap::Args, Debug)]
struct ReportArgs {
    /// The run directory (written by `monitor record`).
    #[arg(value_name = "DIR")]
    dir: PathBuf,
    /// Where to write the plots and tracking.json (default: DIR itself).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Override the sample period, s.
    #[arg(long, allow_negative_numbers = true, value_name = "S")]
    ts_s: Option<f64>,
    /// Override the track pitch, nm.
    #[arg(long, allow_negative_numbers = true, value_name = "NM")]
    track_pitch_nm: Option<f64>,
    /// Replace the track-following stretches, FROM:TO; repeatable.
    #[arg(long, value_name = "FROM:TO")]
    track_following: Vec<SeqRange>,
    /// Override the servo sectors per revolution.
    #[arg(long, value_name = "N")]
    samples_per_rev: Option<usize>,
    /// Override the sample where the runout starts (see `record`).
    #[arg(long, value_name = "N")]
    disturbances_from_sample: Option<u64>,
    /// Another run directory whose track-following stretches are drawn beside these in
    /// pes.svg (e.g. a VCM-only run beside a dual-stage one).
    #[arg(long, value_name = "DIR")]
    beside: Option<PathBuf>,
}

/// Why the command failed, with its exit code.
#[derive(Debug, thiserror::Error)]
pub(super) enum CliError {
    #[error("{0}")]
    Usage(String),
    #[error("{0}")]
    NoPeer(String),
    #[error("{0}")]
    Contract(String),
    #[error("{0}")]
    Other(String),
}

impl node_shell::Failure for CliError {
    fn exit_code(&self) -> RunExit {
        match self {
            CliError::Usage(_) => RunExit::BadInput,
            CliError::NoPeer(_) => RunExit::Peer,
            CliError::Contract(_) => RunExit::Contract,
            CliError::Other(_) => RunExit::Failure,
        }
    }
}

impl From<WireError> for CliError {
    fn from(e: WireError) -> Self {
        match e {
            WireError::ContractMismatch { .. } => CliError::Contract(e.to_string()),
            WireError::BadInstance { .. } => CliError::Usage(e.to_string()),
            _ => CliError::Other(e.to_string()),
        }
    }
}

impl From<ReportError> for CliError {
    fn from(e: ReportError) -> Self {
        match e {
            ReportError::Option { .. } | ReportError::Summary { .. } | ReportError::Trace(_) => {
                CliError::Usage(e.to_string())
            }
            ReportError::Hlog { .. } => CliError::Usage(e.to_string()),
            ReportError::Io { ref source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
                CliError::Usage(e.to_string())
            }
            _ => CliError::Other(e.to_string()),
        }
    }
}

/// Runs the `monitor` command with `args` (the program name first) and returns its exit
/// code; errors go to stderr as one line starting with `monitor:` (every node's path,
/// [`node_shell::main`]).
pub fn main<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    node_shell::main("monitor", args, |cli: Cli| {
        match cli.command {
            Cmd::Record(a) => record(a),
            Cmd::Report(a) => report(a),
            Cmd::View(a) => view::view(a),
        }
        .into()
    })
}

fn report(a: ReportArgs) -> Result<(), CliError> {
    let over = OptionOverrides {
        ts_s: a.ts_s,
        track_pitch_nm: a.track_pitch_nm,
        track_following: a.track_following,
        samples_per_rev: a.samples_per_rev,
        quiet_until_seq: a.disturbances_from_sample,
    };
    let out = a.out.clone().unwrap_or_else(|| a.dir.clone());
    let (tracking, written) = report_dir(&a.dir, &out, &over, a.beside.as_deref())?;
    print!("{}", tracking_text(&tracking));
    println!("wrote {} in {}", written.join(", "), out.display());
    Ok(())
}
