//! `plant-node`: command-line front end of the emulated dual-stage drive.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use plant_node::{bode, replay, Drive, DriveConfig};

/// The emulated dual-stage (VCM + PZT) hard-disk drive of Zheng et al. (2008): a 40 kHz
/// sampled, exactly discretized continuous plant with amplifier clipping, runout and a
/// noisy quantized position sensor.
#[derive(Parser, Debug)]
#[command(name = "plant-node", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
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
    /// continuous model (nominal parts plus resonance modes), without sampling, delay or
    /// clipping.
    ///
    /// With --compensated each path is multiplied by its resonance-compensation notches
    /// F(s) = Π (s² + 2ζ1 ω s + ω²)/(s² + 2ζ2 ω s + ω²), one per mode at the mode's
    /// frequency with ζ1 = the mode's damping and ζ2 the actuator's `notch_damping`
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

fn drive_config(plant: Option<&PathBuf>) -> anyhow::Result<DriveConfig> {
    match plant {
        Some(p) => DriveConfig::load(p).with_context(|| format!("loading drive {}", p.display())),
        None => Ok(DriveConfig::default()),
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Replay {
            plant,
            input,
            output,
            seed,
        } => {
            let cfg = drive_config(plant.as_ref())?;
            let mut drive = Drive::new(&cfg, seed)?;
            let rows = replay::read_input(&input, drive.ts_s())?;
            let samples = replay::replay(&mut drive, &rows);
            replay::write_output_atomic(&output, &samples)?;
        }
        Command::Bode {
            plant,
            compensated,
            points,
        } => {
            let cfg = drive_config(plant.as_ref())?;
            let drive = Drive::new(&cfg, 0)?;
            let table = bode::bode(&drive, points as usize, compensated);
            bode::write_bode_csv(std::io::stdout().lock(), &table).context("writing stdout")?;
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        // A reader that closed the pipe early (`plant-node bode | head`) got what it
        // wanted: end quietly, as other Unix tools do.
        Err(e)
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) =>
        {
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("plant-node: {e:#}");
            ExitCode::FAILURE
        }
    }
}
