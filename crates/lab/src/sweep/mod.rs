//! `launch sweep`: seeks over a grid of lengths, modes, controllers, drives (or drive
//! families), computation delays and seeds, in process on every core.
//!
//! - [`grid`]: the sweep file, the command line's overrides and the resolved [`Plan`]
//!   that numbers the cases.
//! - [`run`]: one case (a seek from rest on the in-process closed loop, its figures from
//!   the monitor's metrics) and many in parallel (a rayon pool, a progress bar).
//! - [`csv`]: `cases.csv`, one row per case, written to read back exactly.
//! - [`summary`]: worst and best settling per series and length (or shift), the text
//!   tables of `summary.txt`.
//! - [`plot`]: the SVG plots of settling time against length (and shift).
//! - [`shard`]: `--shard I/N` and `launch sweep merge`.
//! - [`tune`]: the search of the tuned schedule (`launch sweep tune`).
//! - [`goals`]: the issue's goals for a tuned schedule, checked (`launch sweep goals`).
//! - [`cli`]: the `launch sweep` command line.
//!
//! A sweep writes a directory:
//!
//! | file | what |
//! |---|---|
//! | `cases.csv` | one row per case (see [`csv`]) |
//! | `sweep.json` | the resolved grid (and the shard, for a shard) |
//! | `summary.txt` | the tables it printed |
//! | `settling_5pct.svg`, `settling_track.svg` | settling time against |length|, both windows |
//! | `settling_vs_shift.svg` | against the resonance shift, when the drives shift it |
//!
//! A shard writes only `cases.csv` and `sweep.json`; `launch sweep merge` writes the rest,
//! the same bytes as the unsharded sweep.
//!
//! ```
//! use lab::sweep::grid::{LengthsFile, Plan, SweepFile};
//! use lab::sweep::run::run_case;
//! use servo_node::Mode;
//!
//! let file = SweepFile {
//!     lengths: LengthsFile { values_um: Some(vec![2.0]), ..LengthsFile::default() },
//!     modes: Some(vec![Mode::Proposed]),
//!     ..SweepFile::default()
//! };
//! let plan = Plan::resolve(&file).unwrap();
//! assert_eq!(plan.grid.cases, 2); // +2 µm and −2 µm
//! let row = run_case(&plan, &plan.case(0)).unwrap();
//! assert_eq!(row.settling_5pct_ms, Some(0.3)); // as `launch paper`
//! ```

pub mod cli;
pub mod csv;
pub mod goals;
pub mod grid;
pub mod plot;
pub mod run;
pub mod shard;
pub mod summary;
pub mod tune;

use std::path::Path;

use grid::Grid;
use run::CaseRow;
use shard::{Manifest, Shard};
use summary::Window;

pub use grid::Plan;

/// The files of a sweep directory.
pub mod files {
    /// One row per case.
    pub const CASES: &str = "cases.csv";
    /// The grid (and shard).
    pub const MANIFEST: &str = "sweep.json";
    /// The printed tables.
    pub const SUMMARY: &str = "summary.txt";
    /// Settling (±5 %) against length.
    pub const SETTLING_5PCT_SVG: &str = "settling_5pct.svg";
    /// Settling (track window) against length.
    pub const SETTLING_TRACK_SVG: &str = "settling_track.svg";
    /// Settling (±5 %) against the resonance shift.
    pub const SETTLING_SHIFT_SVG: &str = "settling_vs_shift.svg";
}

/// Why a sweep's outputs could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// A file could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A plot could not be drawn.
    #[error(transparent)]
    Plot(#[from] monitor::plot::PlotError),
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), OutputError> {
    let path = dir.join(name);
    std::fs::write(&path, bytes).map_err(|source| OutputError::Io { path, source })
}

/// Writes a sweep directory: `cases.csv` and `sweep.json`, and, for a whole sweep
/// (`shard` is `None`), `summary.txt` and the plots. Returns the summary text (empty
/// for a shard).
///
/// # Errors
/// [`OutputError`] naming the file.
pub fn write_outputs(
    dir: &Path,
    grid: &Grid,
    rows: &[CaseRow],
    shard: Option<Shard>,
) -> Result<String, OutputError> {
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Io {
        path: dir.to_owned(),
        source,
    })?;
    write(dir, files::CASES, csv::to_string(rows).as_bytes())?;
    let manifest = Manifest::new(grid.clone(), shard);
    let mut json = serde_json::to_string_pretty(&manifest).expect("the manifest serializes");
    json.push('\n');
    write(dir, files::MANIFEST, json.as_bytes())?;
    if shard.is_some() {
        return Ok(String::new());
    }
    let text = summary::render(rows);
    write(dir, files::SUMMARY, text.as_bytes())?;
    for (window, name) in [
        (Window::Paper5Pct, files::SETTLING_5PCT_SVG),
        (Window::Track, files::SETTLING_TRACK_SVG),
    ] {
        let series = summary::by_length(rows, window);
        let title = format!(
            "settling time into {} (worst over each length's cases; thin: best)",
            window.describe()
        );
        let svg = plot::settling_svg(&plot::SettlingPlot {
            title: &title,
            x_desc: "|seek length|, µm",
            log_x: true,
            series: &series,
        })?;
        write(dir, name, svg.as_bytes())?;
    }
    if let Some(series) = summary::by_shift(rows, Window::Paper5Pct) {
        let svg = plot::settling_svg(&plot::SettlingPlot {
            title: "settling time into ±5 %, worst over the sweep's lengths (thin: best)",
            x_desc: "resonance shift of the drive against its notches, %",
            log_x: false,
            series: &series,
        })?;
        write(dir, files::SETTLING_SHIFT_SVG, svg.as_bytes())?;
    }
    Ok(text)
}
