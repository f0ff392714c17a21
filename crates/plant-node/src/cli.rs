//! The whole `plant-node` command line: `run` (the 40 kHz node), `replay` and `bode`.
//!
//! [`main`] takes the arguments (argv\[0\] first, whatever it is) and returns the exit
//! code, so the `plant-node` binary and a launcher's child process share it:
//! `plant_node::cli::main(["plant-node", "run", "--samples", "40000"])`.
//!
//! Exit codes: 0 the run ended normally (bounded run finished, SIGINT/SIGTERM); 2 bad
//! input (arguments, drive file, command file); 3 the servo never appeared within the peer
//! timeout, stopped answering (lockstep) or vanished; 4 a service speaks another contract
//! version; 1 anything else. Errors are one line on stderr, `plant-node: …`, naming the
//! flag or field and the allowed range. The path from the arguments to the exit code is
//! every node's ([`node_shell::main`]).

use std::ffi::OsString;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use node_shell::{Ended, Failed};

use crate::node::{self, RunArgs};
use crate::replay::ReplayError;
use crate::{bode, replay, Drive, DriveConfig, DriveModelError};

/// The emulated dual-stage (VCM + PZT) hard-disk drive of Zheng et al. (2008): a 40 kHz
/// sampled, exactly discretized continuous plant with amplifier clipping, runout and a
/// noisy quantized position sensor.
#[derive(Parser, Debug)]
#[command(name = "plant-node", bin_name = "plant-node", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

// Parsed once per process: the size of the `run` variant costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand, Debug)]
enum Command {
    /// Run the drive as the clock master of a servo loop over iceoryx2 shared memory.
    ///
    /// At tick k (t_k = k·Ts; Ts = 25 µs, 40 kHz, for the default drive) the plant samples
    /// the head position and publishes sample k on `hdd-servo/{instance}/sample`
    /// (then notifies the event of that name); it waits for command k from the servo-node
    /// on `…/command` and applies it at t_k + Td (Td = 10 µs by default): the previous
    /// command acts on [t_k, t_k+Td), the new one on [t_k+Td, t_{k+1}), integrated exactly.
    /// What really happened (true positions in µm, runout, applied volts, deadline,
    /// lateness, round trip in ns, misses) goes out on `…/truth` and into --trace.
    ///
    /// --clock realtime paces the ticks on CLOCK_MONOTONIC at 1/Ts; a command not there
    /// by t_k + Td is a deadline miss: the previous command is held and the miss counted
    /// and published, never hidden; a command arriving later is dropped as late.
    /// --clock lockstep waits for every command and runs as fast as the two processes
    /// allow; its trace is bit-identical to the same controller run in process. A command
    /// with a non-finite voltage is refused (held, counted as a miss and as rejected).
    ///
    /// The plant waits up to --peer-timeout-s for a ready servo (one whose command
    /// publisher exists) before its first tick. It ends after --samples/--duration-s (the
    /// last sample carries FLAG_LAST), or at SIGINT/SIGTERM at a tick boundary (exit 0),
    /// and prints one summary line. Exit 3 when no servo came, or it stopped answering
    /// (lockstep) or vanished; 2 on bad input; 4 on a contract mismatch.
    Run(RunArgs),
    /// Drive the model open loop from a command file and record the head position.
    ///
    /// The input is a CSV with header exactly `t_s,u_vcm_v,u_pzt_v` and one row per sample
    /// (row k at t_s = k·Ts within 1e-9 s; Ts = 25 µs, 40 kHz, for the default drive):
    /// the VCM and PZT voltages computed for sample k. The drive clips them at its
    /// amplifier limits (±3.5 V VCM driver, ±1.5 V PZT amplifier by default) and applies
    /// them after the computation delay Td: on [t_k, t_k+Td) the previous row's command is
    /// still held, on [t_k+Td, t_{k+1}) row k's command acts (zero-order hold, integrated
    /// exactly). The drive starts at rest with 0 V held.
    ///
    /// The output is a CSV `t_s,y_um,yv_um,yp_um,y_meas_um,d_um` with one row per input
    /// row: output row k is the state at t_k BEFORE row k's command takes effect (it
    /// reflects input rows 0..k-1). y = yV + yP is the true head position (µm), yV and yP
    /// the two stages' contributions, d the track runout (RRO + NRRO, µm), y_meas = y − d +
    /// sensor noise, ADC-quantized (the PES for a zero reference).
    ///
    /// A malformed input (wrong header, wrong column count, non-numeric or non-finite cell,
    /// time not increasing or not on the 40 kHz grid) is refused with its line number, and
    /// nothing is written; the output appears atomically (temporary file, then rename).
    Replay {
        /// Drive description (TOML, schema of crates/plant-node/drives/paper.toml);
        /// default: the paper's drive with its default disturbances.
        #[arg(long, value_name = "FILE")]
        plant: Option<PathBuf>,
        /// Command file (CSV `t_s,u_vcm_v,u_pzt_v`).
        #[arg(long, value_name = "FILE")]
        input: PathBuf,
        /// Where to write the position record (CSV); replaced atomically.
        #[arg(long, value_name = "FILE")]
        output: PathBuf,
        /// Seed of every random disturbance (NRRO, sensor noise, VCM force); the same
        /// seed gives the same output on every machine.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Print the frequency response of both actuator paths as CSV on stdout.
    ///
    /// Columns `freq_hz,vcm_mag_db,vcm_phase_deg,pzt_mag_db,pzt_phase_deg`: magnitude in dB
    /// of µm/V and phase in degrees (unwrapped along the sweep, starting in (−270°, 90°]),
    /// at log-spaced frequencies from 100 Hz to 20 kHz (the Nyquist frequency). It is the
    /// continuous model (nominal parts, modes and series resonances), without sampling,
    /// delay or clipping.
    ///
    /// With --compensated each path is multiplied by its resonance-compensation notches
    /// F(s) = Π (s² + 2ζ1 ω s + ω²)/(s² + 2ζ2 ω s + ω²), one per mode or resonance at its
    /// frequency with ζ1 = its (pole) damping and ζ2 the actuator's `notch_damping`
    /// (defaults 0.05 VCM and 0.05 PZT, the controller's default notches): the plant as
    /// the control law sees it (the paper's Fig. 2).
    Bode {
        /// Drive description (TOML); default: the paper's drive.
        #[arg(long, value_name = "FILE")]
        plant: Option<PathBuf>,
        /// Multiply each path by its compensation notches.
        #[arg(long)]
        compensated: bool,
        /// Number of frequencies (log-spaced, both ends included).
        #[arg(long, default_value_t = 400, value_parser = clap::value_parser!(u32).range(2..=1_000_000))]
        points: u32,
    },
}

/// Parses `args` (argv\[0\] first) and runs the command; returns the process exit code.
/// Help and version go to stdout (exit 0); a usage error is clap's message on stderr
/// (exit 2).
pub fn main<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    node_shell::main("plant-node", args, |cli: Cli| match cli.command {
        Command::Run(args) => run(args),
        Command::Replay {
            plant,
            input,
            output,
            seed,
        } => report(replay_cmd(plant, &input, &output, seed)),
        Command::Bode {
            plant,
            compensated,
            points,
        } => report(bode_cmd(plant, compensated, points)),
    })
}

fn run(args: RunArgs) -> Ended {
    let quiet = args.node.quiet;
    if let Err(e) = args.validate() {
        return Ended::failed(quiet, &e);
    }
    let stop = match node_shell::stop_flag() {
        Ok(s) => s,
        Err(e) => return Ended::failed(quiet, &e),
    };
    Ended::of(quiet, node::run(&args, &stop), |s| s.line())
}

/// Why `replay` or `bode` failed, with its exit code.
enum CmdError {
    /// The drive file or the command file is unusable (exit 2).
    BadInput(String),
    /// Anything else (exit 1): the error and what was being done.
    Other(std::io::Error, String),
}

fn report(r: Result<(), CmdError>) -> Ended {
    match r {
        Ok(()) => Ended::ok(),
        Err(CmdError::BadInput(m)) => Ended::failed(true, &Failed::bad_input(m)),
        // A reader that closed the pipe early (`plant-node bode | head`) got what it
        // wanted: end quietly, as other Unix tools do.
        Err(CmdError::Other(e, _)) if e.kind() == std::io::ErrorKind::BrokenPipe => Ended::ok(),
        Err(CmdError::Other(e, what)) => {
            Ended::failed(true, &Failed::other(format!("{what}: {e}")))
        }
    }
}

fn drive_config(plant: Option<&PathBuf>) -> Result<DriveConfig, CmdError> {
    match plant {
        Some(p) => DriveConfig::load(p)
            .map_err(|e| CmdError::BadInput(format!("loading drive {}: {e}", p.display()))),
        None => Ok(DriveConfig::default()),
    }
}

fn model_error(e: DriveModelError) -> CmdError {
    CmdError::BadInput(e.to_string())
}

fn replay_cmd(
    plant: Option<PathBuf>,
    input: &std::path::Path,
    output: &std::path::Path,
    seed: u64,
) -> Result<(), CmdError> {
    let cfg = drive_config(plant.as_ref())?;
    let mut drive = Drive::new(&cfg, seed).map_err(model_error)?;
    let rows = replay::read_input(input, drive.ts_s()).map_err(replay_error)?;
    let samples = replay::replay(&mut drive, &rows);
    replay::write_output_atomic(output, &samples).map_err(replay_error)
}

/// An unreadable or malformed command file is bad input; a failed write is not.
fn replay_error(e: ReplayError) -> CmdError {
    match e {
        ReplayError::Write { path, source } => {
            CmdError::Other(source, format!("cannot write {}", path.display()))
        }
        e @ (ReplayError::Read { .. } | ReplayError::Malformed { .. }) => {
            CmdError::BadInput(e.to_string())
        }
    }
}

fn bode_cmd(plant: Option<PathBuf>, compensated: bool, points: u32) -> Result<(), CmdError> {
    let cfg = drive_config(plant.as_ref())?;
    let drive = Drive::new(&cfg, 0).map_err(model_error)?;
    let table = bode::bode(&drive, points as usize, compensated);
    bode::write_bode_csv(std::io::stdout().lock(), &table)
        .map_err(|e| CmdError::Other(e, "writing stdout".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(args: &[&str]) -> Result<Cli, clap::Error> {
        Cli::try_parse_from(args)
    }

    #[test]
    fn run_flags_reach_the_node_options() {
        let Command::Run(a) = parse(&[
            "p",
            "run",
            "--clock",
            "lockstep",
            "--samples",
            "5",
            "--cpu",
            "0",
        ])
        .unwrap()
        .command
        else {
            panic!("not run")
        };
        assert_eq!(a.clock, node_runtime::ClockMode::Lockstep);
        assert_eq!((a.samples, a.rt.cpu), (Some(5), Some(0)));
        assert_eq!(a.node.peer_timeout_s, 10.0);
    }

    #[test]
    fn samples_and_duration_exclude_each_other() {
        let e = parse(&["p", "run", "--samples", "5", "--duration-s", "1"]).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("--duration-s"), "{e}");
    }

    #[test]
    fn a_bad_instance_names_the_flag() {
        let e = parse(&["p", "run", "--instance", "a/b"]).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("--instance"), "{e}");
    }
}
