//! Running the cases of a plan: one seek from rest per case on the in-process closed
//! loop, every case on its own (so any subset, in any order, on any core, gives the same
//! rows), the figures from the monitor's metrics. Every case runs the plan's law
//! ([`Plan::law`]: the built-in one unless [`Plan::with_law`] gave another).

use std::io::IsTerminal;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use monitor::report::{DEFAULT_TRACK_PITCH_NM, DEFAULT_TRACK_WINDOW_FRACTION};
use monitor::settling_time_abs_s;
use plant_node::family::Variation;
use plant_node::DriveConfig;
use rayon::prelude::*;
use servo_node::{ControllerConfig, Mode};

use super::grid::{CaseIndex, Plan};
use crate::inproc::ClosedLoopError;
use crate::seek::{SeekRunError, SeekRunner};

/// Half-width of the track window, µm: ±`DEFAULT_TRACK_WINDOW_FRACTION` of
/// `DEFAULT_TRACK_PITCH_NM` (the monitor's report uses the same).
pub fn track_window_half_width_um() -> f64 {
    DEFAULT_TRACK_PITCH_NM * 1e-3 * DEFAULT_TRACK_WINDOW_FRACTION
}

/// One row of `cases.csv`: a case and what it gave.
#[derive(Clone, Debug, PartialEq)]
pub struct CaseRow {
    /// The case's number in the sweep.
    pub case: usize,
    /// The controller: the file as given (`paper`, a path) for the built-in law, the
    /// law's label ([`crate::law::LabLaw::label`]) for a law of your own.
    pub controller: String,
    /// The mode.
    pub mode: Mode,
    /// The drive's label (a drive file or a family).
    pub drive: String,
    /// The member of the family, `None` for a drive file.
    pub member: Option<usize>,
    /// What the member changes in its family's base drive (its `td_s` is always `None`:
    /// the case's Td is `td_us`).
    pub variation: Variation,
    /// The computation delay of the case, µs.
    pub td_us: f64,
    /// The seed.
    pub seed: u64,
    /// Signed seek length, µm.
    pub length_um: f64,
    /// Settling time into ±5 % of the length, ms; `None`: not settled in the record.
    pub settling_5pct_ms: Option<f64>,
    /// Settling time into the track window, ms; `None`: not settled in the record.
    pub settling_track_ms: Option<f64>,
    /// Overshoot past the target, µm (>= 0).
    pub overshoot_um: f64,
    /// Overshoot in % of the length.
    pub overshoot_pct: f64,
    /// Rise time 10–90 %, ms; `None`: never reached 90 %.
    pub rise_time_ms: Option<f64>,
    /// Largest |yP| during the record, µm.
    pub pzt_stroke_um: f64,
}

impl CaseRow {
    /// The series this row belongs to in the plots and tables: `controller mode`, the
    /// controller by its file's stem (`tuned` for `controllers/tuned.toml`).
    pub fn series(&self) -> String {
        let path = std::path::Path::new(&self.controller);
        let name = path.file_stem().map_or_else(
            || self.controller.clone(),
            |s| s.to_string_lossy().into_owned(),
        );
        format!("{name} {}", self.mode)
    }
}

/// A time in s as ms rounded to the ns, so that a whole number of 25 µs samples prints
/// as such (0.3, not 0.30000000000000004), as `launch paper` prints it.
pub fn s_to_ms(s: f64) -> f64 {
    (s * 1e6).round() / 1e3
}

/// What one seek gave, in the units of `cases.csv`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeekFigures {
    /// Settling time into ±5 % of the length, ms.
    pub settling_5pct_ms: Option<f64>,
    /// Settling time into the track window, ms.
    pub settling_track_ms: Option<f64>,
    /// Overshoot, µm.
    pub overshoot_um: f64,
    /// Overshoot, % of the length.
    pub overshoot_pct: f64,
    /// Rise time 10–90 %, ms.
    pub rise_time_ms: Option<f64>,
    /// Largest |yP|, µm.
    pub pzt_stroke_um: f64,
}

pub use crate::seek::SeekProtocol;

/// One seek from rest at 0 to `length_um` on `drive` with the built-in law of `ctrl`
/// (its mode and Td as given: the caller sets them), measured on y − d (y on a quiet
/// drive) with the monitor's metrics.
///
/// # Errors
/// [`ClosedLoopError`] if the loop cannot be built.
pub fn run_seek(
    drive: &DriveConfig,
    ctrl: &ControllerConfig,
    seed: u64,
    length_um: f64,
    protocol: &SeekProtocol,
) -> Result<SeekFigures, SeekRunError> {
    run_seek_by(
        crate::seek::run_seek,
        drive,
        ctrl,
        seed,
        length_um,
        protocol,
    )
}

/// [`run_seek`] with the law of `runner` ([`crate::seek::SeekRunner`]).
///
/// # Errors
/// [`ClosedLoopError`] if the loop cannot be built.
pub fn run_seek_by(
    runner: SeekRunner,
    drive: &DriveConfig,
    ctrl: &ControllerConfig,
    seed: u64,
    length_um: f64,
    protocol: &SeekProtocol,
) -> Result<SeekFigures, SeekRunError> {
    let run = runner(drive, ctrl, seed, length_um, protocol)?;
    let m = run.metrics;
    let track = settling_time_abs_s(
        &run.error_um,
        run.ts_s,
        length_um,
        track_window_half_width_um(),
    );
    Ok(SeekFigures {
        settling_5pct_ms: m.settling_time_s.map(s_to_ms),
        settling_track_ms: track.map(s_to_ms),
        overshoot_um: m.overshoot_um,
        overshoot_pct: m.overshoot_pct,
        rise_time_ms: m.rise_time_s.map(|s| s * 1e3),
        pzt_stroke_um: m.pzt_stroke_um.unwrap_or(0.0),
    })
}

/// Runs case `idx` of `plan` ([`run_seek_by`] the plan's law with the case's
/// controller, mode, drive, Td and seed; the controller is told the case's Td).
///
/// # Errors
/// [`ClosedLoopError`] if the loop cannot be built (a Td the controller refuses).
pub fn run_case(plan: &Plan, idx: &CaseIndex) -> Result<CaseRow, ClosedLoopError> {
    let g = &plan.grid;
    let ctrl_case = &plan.controllers[idx.controller];
    let drive_case = &plan.drives[idx.drive];
    let mut drive = drive_case.config.clone();
    if let Some(td_us) = idx.td_us {
        // Division: 10 µs gives exactly the 10e-6 of a drive file.
        drive.timing.td_s = td_us / 1e6;
    }
    let mut ctrl = ctrl_case.config.clone();
    ctrl.mode = idx.mode;
    ctrl.timing.td_s = drive.timing.td_s;
    let protocol = SeekProtocol {
        pre_seek_samples: g.pre_seek_samples,
        record_samples: g.record_samples,
        disturbances: g.disturbances,
    };
    // A case whose loop diverges (a drive of the family the controller cannot hold) is
    // a row that never settled, with no figures: it never stops the sweep.
    let f = match run_seek_by(
        plan.law.seek,
        &drive,
        &ctrl,
        idx.seed,
        idx.length_um,
        &protocol,
    ) {
        Ok(f) => f,
        Err(SeekRunError::Loop(e)) => return Err(e),
        Err(SeekRunError::Metrics { .. }) => SeekFigures {
            settling_5pct_ms: None,
            settling_track_ms: None,
            overshoot_um: f64::NAN,
            overshoot_pct: f64::NAN,
            rise_time_ms: None,
            pzt_stroke_um: f64::NAN,
        },
    };
    Ok(CaseRow {
        case: idx.case,
        controller: plan.controller_label(idx),
        mode: idx.mode,
        drive: drive_case.label.clone(),
        member: drive_case.member,
        // The case's Td has its own column.
        variation: Variation {
            td_s: None,
            ..drive_case.variation
        },
        td_us: (drive.timing.td_s * 1e12).round() / 1e6,
        seed: idx.seed,
        length_um: idx.length_um,
        settling_5pct_ms: f.settling_5pct_ms,
        settling_track_ms: f.settling_track_ms,
        overshoot_um: f.overshoot_um,
        overshoot_pct: f.overshoot_pct,
        rise_time_ms: f.rise_time_ms,
        pzt_stroke_um: f.pzt_stroke_um,
    })
}

/// Runs the cases `indices` of `plan` on rayon's current pool, ticking `progress` once
/// per case; the rows come back in the order of `indices`.
///
/// # Errors
/// The first [`ClosedLoopError`] in case order.
pub fn run_cases(
    plan: &Plan,
    indices: &[usize],
    progress: &ProgressBar,
) -> Result<Vec<CaseRow>, ClosedLoopError> {
    indices
        .par_iter()
        .map(|&i| {
            let row = run_case(plan, &plan.case(i));
            progress.inc(1);
            row
        })
        .collect()
}

/// A progress bar on stderr when it is a terminal, hidden otherwise.
pub fn progress_bar(len: usize, enabled: bool) -> ProgressBar {
    if !enabled || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::with_draw_target(Some(len as u64), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template(
        "{elapsed_precise} [{bar:40}] {pos}/{len} cases ({per_sec}, eta {eta})",
    ) {
        pb.set_style(style.progress_chars("=> "));
    }
    pb
}

/// A rayon pool of `jobs` threads (every core when `None`).
pub fn pool(jobs: Option<usize>) -> anyhow::Result<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        anyhow::ensure!(j >= 1, "--jobs = {j} is out of range (allowed: >= 1)");
        b = b.num_threads(j);
    }
    b.build().context("starting the worker threads")
}
