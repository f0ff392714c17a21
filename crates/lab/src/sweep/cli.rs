//! The `launch sweep` command line: `launch sweep [FILE] [overrides]`, `launch sweep
//! merge`, `launch sweep tune` and `launch sweep goals`.

use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, Subcommand};
use servo_node::Mode;

use super::grid::{Directions, Plan, SweepFile};
use super::run::{pool, progress_bar};
use super::shard::Shard;
use crate::law::LabLaw;

/// Runs seeks over a grid of seek lengths, modes, controllers, drives or drive
/// families, Td and seeds, in process on every core, and writes `cases.csv` (one row per
/// case), `summary.txt` and SVG plots of settling time against seek length.
///
/// Every key of the sweep file (launch/sweeps/default.toml documents them) has a
/// command-line override. Without any: 40 log-spaced lengths 0.05–20 µm plus Table I's,
/// both directions, all three modes, the paper's controller on the default drive.
///
/// An executable whose servo runs a law of your own (`launch::cli::main_with_law`) runs
/// every case with that law: give one mode (the law ignores it); `cases.csv` names the
/// rows by the law's label.
#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Subcommand, Debug)]
enum SweepCommand {
    /// Merges the directories of the N shards of one sweep (`--shard I/N`) into the
    /// directory the unsharded sweep would have written, byte for byte.
    Merge {
        /// Output directory.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// The shard directories, in any order.
        #[arg(required = true, value_name = "SHARD_DIR")]
        shards: Vec<PathBuf>,
    },
    /// Searches the tuned schedule ζ1(L), β(L) over a drive family and writes it as a
    /// controller file (see docs/guide.md, "A tuned schedule").
    Tune(super::tune::TuneArgs),
    /// Checks the goals of a tuned schedule against conventional control and the
    /// paper's schedule, and prints the goals table.
    Goals(super::goals::GoalsArgs),
}

/// The grid and where it goes.
#[derive(Args, Debug)]
struct RunArgs {
    /// A sweep file (TOML); default: every key at its default.
    #[arg(value_name = "FILE")]
    file: Option<PathBuf>,
    /// Seek lengths, µm (> 0; `--directions` gives the signs), instead of the
    /// log-spaced ones.
    #[arg(long, value_delimiter = ',', value_name = "L,L,...")]
    lengths_um: Option<Vec<f64>>,
    /// Log-spaced seek lengths MIN:MAX:N, µm.
    #[arg(long, value_name = "MIN:MAX:N", conflicts_with = "lengths_um")]
    log_lengths: Option<String>,
    /// Add (true) or leave out (false) the six lengths of Table I.
    #[arg(long, value_name = "BOOL")]
    table1: Option<bool>,
    /// Seek directions.
    #[arg(long, value_enum)]
    directions: Option<Directions>,
    /// Modes (proposed, conventional, vcm-only, decoupled).
    #[arg(long = "mode", value_delimiter = ',', value_parser = parse_mode_arg, value_name = "MODE")]
    modes: Option<Vec<Mode>>,
    /// Controller files, or built-in names (`paper`, `tuned`, `adaptive`,
    /// `robust-notch`, `decoupled`; repeat for several).
    #[arg(long = "controller", value_name = "NAME|FILE")]
    controllers: Option<Vec<String>>,
    /// Drive files, or `paper` (repeat for several).
    #[arg(long = "drive", value_name = "FILE|paper")]
    drives: Option<Vec<String>>,
    /// Drive family files (repeat for several); each member is a drive case.
    #[arg(long = "family", value_name = "FILE")]
    families: Option<Vec<String>>,
    /// Computation delays, µs, given to drive and controller alike.
    #[arg(long, value_delimiter = ',', value_name = "TD,TD,...")]
    td_us: Option<Vec<f64>>,
    /// Seeds.
    #[arg(long = "seed", value_delimiter = ',', value_name = "SEED,...")]
    seeds: Option<Vec<u64>>,
    /// Record after each seek, ms.
    #[arg(long)]
    record_ms: Option<f64>,
    /// Keep the runout and noise during the seeks (settling on y − d).
    #[arg(long)]
    disturbances: bool,
    /// Run only shard I of N (1-based, round robin over the case numbers).
    #[arg(long, value_name = "I/N")]
    shard: Option<Shard>,
    /// Worker threads (default: every core).
    #[arg(long)]
    jobs: Option<usize>,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "runs/sweep")]
    out: PathBuf,
    /// No progress bar even on a terminal.
    #[arg(long)]
    no_progress: bool,
}

fn parse_mode_arg(s: &str) -> Result<Mode, String> {
    Mode::from_name(s).ok_or_else(|| {
        format!(
            "{s:?} is not a mode (allowed: {})",
            Mode::ALL
                .iter()
                .map(|m| m.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )
    })
}

fn apply(args: &RunArgs) -> anyhow::Result<SweepFile> {
    let mut f = match &args.file {
        Some(p) => SweepFile::load(p)?,
        None => SweepFile::default(),
    };
    if let Some(v) = &args.lengths_um {
        f.lengths.values_um = Some(v.clone());
        f.lengths.log_min_um = None;
        f.lengths.log_max_um = None;
        f.lengths.log_points = None;
    }
    if let Some(s) = &args.log_lengths {
        let parts: Vec<&str> = s.split(':').collect();
        let bad = || anyhow::anyhow!("--log-lengths {s:?}: expected MIN:MAX:N (e.g. 0.05:20:40)");
        if parts.len() != 3 {
            return Err(bad());
        }
        f.lengths.values_um = None;
        f.lengths.log_min_um = Some(parts[0].parse().map_err(|_| bad())?);
        f.lengths.log_max_um = Some(parts[1].parse().map_err(|_| bad())?);
        f.lengths.log_points = Some(parts[2].parse().map_err(|_| bad())?);
    }
    if let Some(v) = args.table1 {
        f.lengths.table1 = Some(v);
    }
    if let Some(v) = args.directions {
        f.lengths.directions = Some(v);
    }
    if let Some(v) = &args.modes {
        f.modes = Some(v.clone());
    }
    if let Some(v) = &args.controllers {
        f.controllers = Some(v.clone());
    }
    if args.drives.is_some() || args.families.is_some() {
        // Drives named on the command line replace the file's drives and families.
        f.drives = Some(args.drives.clone().unwrap_or_default());
        f.families = args.families.clone();
    }
    if let Some(v) = &args.td_us {
        f.td_us = Some(v.clone());
    }
    if let Some(v) = &args.seeds {
        f.seeds = Some(v.clone());
    }
    if let Some(v) = args.record_ms {
        f.record_ms = Some(v);
    }
    if args.disturbances {
        f.disturbances = Some(true);
    }
    Ok(f)
}

fn run_sweep(args: &RunArgs, law: LabLaw) -> anyhow::Result<()> {
    let file = apply(args)?;
    let plan = Plan::resolve(&file)?.with_law(law)?;
    let total = plan.grid.cases;
    let indices: Vec<usize> = match args.shard {
        Some(s) => s.cases(total),
        None => (0..total).collect(),
    };
    let pool = pool(args.jobs)?;
    let threads = pool.current_num_threads();
    let pb = progress_bar(indices.len(), !args.no_progress);
    let t0 = Instant::now();
    let rows = pool.install(|| super::run::run_cases(&plan, &indices, &pb))?;
    pb.finish_and_clear();
    let wall_s = t0.elapsed().as_secs_f64();
    let text = super::write_outputs(&args.out, &plan.grid, &rows, args.shard)?;
    print!("{text}");
    // Timing goes to stderr: it differs from run to run, the outputs must not.
    eprintln!(
        "launch sweep: {} case(s){} in {wall_s:.2} s on {threads} thread(s): {:.0} cases/s, \
         {:.0} cases/s per thread; wrote {}",
        rows.len(),
        args.shard.map_or_else(String::new, |s| format!(
            " (shard {s} of a {total}-case sweep)"
        )),
        rows.len() as f64 / wall_s,
        rows.len() as f64 / wall_s / threads as f64,
        args.out.display()
    );
    Ok(())
}

fn merge(out: &std::path::Path, shards: &[PathBuf]) -> anyhow::Result<()> {
    let mut parts = Vec::with_capacity(shards.len());
    for d in shards {
        let (m, rows) = super::shard::read_dir(d)?;
        parts.push((d.clone(), m, rows));
    }
    let (grid, rows) = super::shard::merge(parts)?;
    let text = super::write_outputs(out, &grid, &rows, None)?;
    print!("{text}");
    eprintln!(
        "launch sweep merge: {} shard(s), {} case(s); wrote {}",
        shards.len(),
        rows.len(),
        out.display()
    );
    Ok(())
}

/// Runs `launch sweep …` with the built-in law ([`main_with`] with [`LabLaw::builtin`]).
///
/// # Errors
/// Any error of the grid, the runs or the outputs, with its context.
pub fn main(args: &SweepArgs) -> anyhow::Result<()> {
    main_with(args, LabLaw::builtin())
}

/// Runs `launch sweep …`, its cases with `law` (a law of your own ignores each case's
/// mode: its sweep lists one). `merge` reads what the shards wrote; `tune` and `goals`
/// search and check the paper's controller's schedule, so they run the built-in law
/// whatever `law` is.
///
/// # Errors
/// Any error of the grid, the runs or the outputs, with its context.
pub fn main_with(args: &SweepArgs, law: LabLaw) -> anyhow::Result<()> {
    match &args.command {
        None => run_sweep(&args.run, law),
        Some(SweepCommand::Merge { out, shards }) => merge(out, shards),
        Some(SweepCommand::Tune(a)) => super::tune::main(a),
        Some(SweepCommand::Goals(a)) => super::goals::main(a),
    }
}
