//! `launch`: the command that runs the servo against the emulated drive.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use launch::paper::{render_text, reproduce, PaperSetup};
use plant_node::DriveConfig;
use servo_node::ControllerConfig;

/// Runs the dual-stage servo of Zheng, Fu, Wang and Du (IEEE TCST 2008) against an
/// emulated hard-disk drive.
#[derive(Parser, Debug)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Reproduces the paper's Table I (settling times of conventional and proposed
    /// control for seeks of 0.5–10 µm) and its track-following comparison (PES 3σ, VCM
    /// alone against both stages), in-process on the full emulated drive: resonances,
    /// notches, estimator, computation delay Td and sensor quantization. Prints both
    /// beside the paper's numbers. Deterministic for a given seed.
    Paper {
        /// Print the results as JSON instead of tables.
        #[arg(long)]
        json: bool,
        /// Drive model (TOML, schema of crates/plant-node/drives/paper.toml); default: the paper's drive.
        #[arg(long, value_name = "FILE")]
        plant: Option<PathBuf>,
        /// Controller parameters (TOML, schema of crates/servo-node/controllers/paper.toml); default: the paper's.
        #[arg(long, value_name = "FILE")]
        controller: Option<PathBuf>,
        /// Seed of the drive's runout and noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Paper {
            json,
            plant,
            controller,
            seed,
        } => {
            let mut setup = PaperSetup {
                seed,
                ..PaperSetup::default()
            };
            if let Some(p) = plant {
                setup.drive = DriveConfig::load(&p)
                    .with_context(|| format!("loading the drive model {}", p.display()))?;
            }
            if let Some(p) = controller {
                setup.controller = ControllerConfig::load(&p)
                    .with_context(|| format!("loading the controller {}", p.display()))?;
            }
            let report = reproduce(&setup)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{}", render_text(&report));
            }
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("launch: {e:#}");
            ExitCode::FAILURE
        }
    }
}
