//! `launch sweep tune`: the search that produced `crates/servo-node/controllers/tuned.toml`.
//!
//! The paper tuned its schedule (ζ1 of eq. 36 and β of eq. 40) by hand at a few lengths.
//! This search picks ζ1 and β for the proposed control at each row length L of a table,
//! over every member of a drive family, by exhaustive search on a grid of candidates:
//!
//! 1. References, per member m: the paper's controller in conventional mode, T_conv(m),
//!    and with the paper's schedule, T_paper(m) (settling into ±5 %, forward seeks: every
//!    block of the loop is odd-symmetric, so −L mirrors +L).
//! 2. Each candidate (ζ1, β) of [`ZETA1_GRID`] × [`BETA_GRID`] runs on every member with
//!    the base controller (its notches and gains) and the schedule fixed at (ζ1, β).
//! 3. Its violations of the goals are counted: on the nominal member (member 0),
//!    T > min(T_conv, T_paper) + 1 sample, and at a Table I length T > T_paper; on any
//!    member where conventional settles, T > T_conv + 1 sample or not settled.
//! 4. The best candidate minimises, in order: violations, unsettled members, the worst
//!    settling time over the family. Among those whose summed settling time is within
//!    half a sample per member of the best, the one nearest the previous (shorter) row's
//!    choice wins, so that interpolating between rows stays between good values.
//! 5. Refinement: the table is then checked at every `--check` length (the default
//!    sweep's lengths) with interpolated values; a length with a violation that a
//!    candidate avoids there becomes a row, and the check repeats (at most
//!    `--refine-rounds` times).
//!
//! Everything is deterministic: the same family and base give the same table.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use node_runtime::config_file::Source;
use plant_node::family::DriveFamily;
use plant_node::DriveConfig;
use rayon::prelude::*;
use servo_node::{ControllerConfig, Mode, ScheduleRow};

use super::run::{run_seek, SeekProtocol};

/// Candidate ζ1: 0.1 to 1.5 in steps of 0.025.
pub const ZETA1_GRID: (f64, f64, usize) = (0.1, 0.025, 57);
/// Candidate β [1/µm]: 0, then 0.05·√2^k for k = 0..=20 (0.05 to 51.2).
pub const BETA_GRID: (f64, f64, usize) = (0.05, std::f64::consts::SQRT_2, 21);

/// ζ1 candidates.
pub fn zeta1_candidates() -> Vec<f64> {
    let (lo, step, n) = ZETA1_GRID;
    // Rounded to the step's digits, so the table prints 0.475, not 0.47500000000000003.
    (0..n)
        .map(|i| ((lo + step * i as f64) * 1e6).round() / 1e6)
        .collect()
}

/// β candidates.
pub fn beta_candidates() -> Vec<f64> {
    let (lo, ratio, n) = BETA_GRID;
    std::iter::once(0.0)
        .chain((0..n).map(|k| {
            let v = lo * ratio.powi(k as i32);
            // Four significant digits.
            let e = v.log10().floor() as i32 - 3;
            let s = 10f64.powi(-e);
            (v * s).round() / s
        }))
        .collect()
}

/// What the search runs on.
#[derive(Clone, Debug)]
pub struct TuneSetup {
    /// The controller whose schedule is tuned (notches, gains, estimator as they are).
    pub base: ControllerConfig,
    /// The drives to be robust over; the first is the nominal one.
    pub drives: Vec<DriveConfig>,
    /// Row lengths of the table, µm, increasing.
    pub rows_um: Vec<f64>,
    /// Lengths at which the interpolated table is checked, µm.
    pub check_um: Vec<f64>,
    /// Most refinement rounds.
    pub refine_rounds: usize,
    /// ζ1 candidates.
    pub zeta1s: Vec<f64>,
    /// β candidates.
    pub betas: Vec<f64>,
    /// How each seek runs.
    pub protocol: SeekProtocol,
}

/// One row of the tuned table, with what it gave.
#[derive(Clone, Debug, PartialEq)]
pub struct TunedRow {
    /// Seek length, µm.
    pub length_um: f64,
    /// Chosen ζ1.
    pub zeta1: f64,
    /// Chosen β, 1/µm.
    pub beta_per_um: f64,
    /// Violations of the goals at this length (0: every goal met).
    pub violations: usize,
    /// On the nominal drive: tuned, conventional and paper's schedule, ms.
    pub nominal_ms: [Option<f64>; 3],
    /// Worst over the family: tuned, conventional and paper's schedule, ms (`None`: some
    /// member did not settle).
    pub worst_ms: [Option<f64>; 3],
    /// Whether the row was added by refinement.
    pub refined: bool,
}

/// The settling times (±5 %) of `ctrl` on every drive at `length_um`.
fn settle_all(
    setup: &TuneSetup,
    ctrl: &ControllerConfig,
    length_um: f64,
) -> anyhow::Result<Vec<Option<f64>>> {
    setup
        .drives
        .iter()
        .map(|d| {
            let mut c = ctrl.clone();
            c.timing.td_s = d.timing.td_s;
            Ok(run_seek(d, &c, 1, length_um, &setup.protocol)?.settling_5pct_ms)
        })
        .collect()
}

fn with_schedule(base: &ControllerConfig, zeta1: f64, beta_per_um: f64) -> ControllerConfig {
    let mut c = base.clone();
    c.mode = Mode::Proposed;
    c.schedule.table = vec![ScheduleRow {
        length_um: 1.0,
        zeta1,
        beta_per_um,
    }];
    c
}

fn worst(v: &[Option<f64>]) -> Option<f64> {
    v.iter().try_fold(0.0_f64, |m, t| t.map(|t| m.max(t)))
}

/// The references at one length: conventional and the paper's schedule on every drive.
struct Refs {
    conv: Vec<Option<f64>>,
    paper: Vec<Option<f64>>,
}

fn refs(setup: &TuneSetup, length_um: f64) -> anyhow::Result<Refs> {
    let conv = ControllerConfig {
        mode: Mode::Conventional,
        ..ControllerConfig::default()
    };
    let paper = ControllerConfig::default();
    Ok(Refs {
        conv: settle_all(setup, &conv, length_um)?,
        paper: settle_all(setup, &paper, length_um)?,
    })
}

/// Violations of the goals by settling times `t` against the references; at a length of
/// Table I the nominal drive must also be at least as fast as the paper's schedule.
fn violations(t: &[Option<f64>], r: &Refs, slack_ms: f64, table1: bool) -> usize {
    let mut n = 0;
    if table1 {
        if let Some(p) = r.paper[0] {
            if t[0].is_none_or(|t| t > p + 1e-9) {
                n += 1;
            }
        }
    }
    // Nominal: no later than conventional + 1 sample and the paper's + 1 sample.
    let bound = [r.conv[0], r.paper[0]]
        .into_iter()
        .flatten()
        .reduce(f64::min);
    if let Some(b) = bound {
        if t[0].is_none_or(|t| t > b + slack_ms) {
            n += 1;
        }
    }
    // Family: no later than conventional + 1 sample where conventional settles.
    for (tm, cm) in t.iter().zip(&r.conv) {
        if let Some(c) = cm {
            if tm.is_none_or(|t| t > c + slack_ms) {
                n += 1;
            }
        }
    }
    n
}

fn is_table1(length_um: f64) -> bool {
    crate::paper::TABLE1_LENGTHS_UM.contains(&length_um)
}

fn distance(a: (f64, f64), b: (f64, f64)) -> f64 {
    let lb = |beta: f64| (beta + 0.05).log2();
    ((a.0 - b.0) / 0.025).abs() + ((lb(a.1) - lb(b.1)) / 0.5).abs()
}

/// A candidate (ζ1, β [1/µm]).
type Candidate = (f64, f64);

/// The search at one length; `previous` is the choice at the row before.
fn search_length(
    setup: &TuneSetup,
    length_um: f64,
    previous: Option<(f64, f64)>,
) -> anyhow::Result<TunedRow> {
    let slack_ms = setup.drives[0].timing.ts_s * 1e3 + 1e-9;
    let r = refs(setup, length_um)?;
    let candidates: Vec<(f64, f64)> = setup
        .zeta1s
        .iter()
        .flat_map(|&z| setup.betas.iter().map(move |&b| (z, b)))
        .collect();
    let results: Vec<(Candidate, Vec<Option<f64>>)> = candidates
        .par_iter()
        .map(|&(z, b)| -> anyhow::Result<_> {
            Ok((
                (z, b),
                settle_all(setup, &with_schedule(&setup.base, z, b), length_um)?,
            ))
        })
        .collect::<anyhow::Result<_>>()?;
    let record_ms = setup.protocol.record_samples as f64 * slack_ms;
    let key = |t: &[Option<f64>]| {
        let unsettled = t.iter().filter(|v| v.is_none()).count();
        let w = worst(t).unwrap_or(f64::INFINITY);
        let sum: f64 = t.iter().map(|v| v.unwrap_or(record_ms)).sum();
        (
            violations(t, &r, slack_ms, is_table1(length_um)),
            unsettled,
            w,
            sum,
        )
    };
    let keys: Vec<(usize, usize, f64, f64)> = results.iter().map(|(_, t)| key(t)).collect();
    let best = keys
        .iter()
        .copied()
        .min_by(|a, b| {
            (a.0, a.1)
                .cmp(&(b.0, b.1))
                .then(a.2.total_cmp(&b.2))
                .then(a.3.total_cmp(&b.3))
        })
        .context("no candidate")?;
    let tolerance = 0.5 * slack_ms * setup.drives.len() as f64;
    let near: Vec<usize> = (0..results.len())
        .filter(|&i| {
            let k = keys[i];
            (k.0, k.1) == (best.0, best.1) && k.2 == best.2 && k.3 <= best.3 + tolerance
        })
        .collect();
    let pick = match previous {
        Some(p) => *near
            .iter()
            .min_by(|&&a, &&b| {
                distance(results[a].0, p)
                    .total_cmp(&distance(results[b].0, p))
                    .then(keys[a].3.total_cmp(&keys[b].3))
            })
            .expect("the best candidate is near itself"),
        None => *near
            .iter()
            .min_by(|&&a, &&b| keys[a].3.total_cmp(&keys[b].3))
            .expect("the best candidate is near itself"),
    };
    let ((zeta1, beta_per_um), t) = &results[pick];
    Ok(TunedRow {
        length_um,
        zeta1: *zeta1,
        beta_per_um: *beta_per_um,
        violations: keys[pick].0,
        nominal_ms: [t[0], r.conv[0], r.paper[0]],
        worst_ms: [worst(t), worst(&r.conv), worst(&r.paper)],
        refined: false,
    })
}

/// The table as a schedule.
pub fn schedule_rows(rows: &[TunedRow]) -> Vec<ScheduleRow> {
    rows.iter()
        .map(|r| ScheduleRow {
            length_um: r.length_um,
            zeta1: r.zeta1,
            beta_per_um: r.beta_per_um,
        })
        .collect()
}

/// Runs the search (see the module docs), calling `log` with a line per row.
///
/// # Errors
/// A loop that cannot be built.
pub fn tune(setup: &TuneSetup, mut log: impl FnMut(&str)) -> anyhow::Result<Vec<TunedRow>> {
    let mut rows: Vec<TunedRow> = Vec::new();
    let mut previous = None;
    for &l in &setup.rows_um {
        let row = search_length(setup, l, previous)?;
        previous = Some((row.zeta1, row.beta_per_um));
        log(&describe(&row));
        rows.push(row);
    }
    let slack_ms = setup.drives[0].timing.ts_s * 1e3 + 1e-9;
    for round in 0..setup.refine_rounds {
        let mut tuned = setup.base.clone();
        tuned.mode = Mode::Proposed;
        tuned.schedule.table = schedule_rows(&rows);
        let mut added = 0;
        for &l in &setup.check_um {
            if rows.iter().any(|r| r.length_um == l) {
                continue;
            }
            let t = settle_all(setup, &tuned, l)?;
            let r = refs(setup, l)?;
            let v = violations(&t, &r, slack_ms, is_table1(l));
            if v == 0 {
                continue;
            }
            // The neighbour below gives the continuity reference.
            let prev = rows
                .iter()
                .rev()
                .find(|r| r.length_um < l)
                .map(|r| (r.zeta1, r.beta_per_um));
            let mut row = search_length(setup, l, prev)?;
            if row.violations < v {
                row.refined = true;
                log(&format!(
                    "refine {}: {v} violation(s) interpolated -> {}",
                    round + 1,
                    describe(&row)
                ));
                let at = rows.partition_point(|r| r.length_um < l);
                rows.insert(at, row);
                added += 1;
                // Re-check from scratch with the new row in the table.
                break;
            }
        }
        if added == 0 {
            break;
        }
    }
    Ok(rows)
}

fn ms(v: Option<f64>) -> String {
    v.map_or_else(|| "never".to_owned(), |x| format!("{x:.3}"))
}

fn describe(r: &TunedRow) -> String {
    format!(
        "L {:>7} µm: zeta1 {:.3} beta {:>7}/µm  nominal tuned {} conv {} paper {}  family worst tuned {} conv {} paper {}  violations {}",
        r.length_um,
        r.zeta1,
        r.beta_per_um,
        ms(r.nominal_ms[0]),
        ms(r.nominal_ms[1]),
        ms(r.nominal_ms[2]),
        ms(r.worst_ms[0]),
        ms(r.worst_ms[1]),
        ms(r.worst_ms[2]),
        r.violations
    )
}

/// The `[schedule]` table of a controller file, one commented row per line.
pub fn render_table(rows: &[TunedRow]) -> String {
    let mut s = String::from("table = [\n");
    for r in rows {
        let _ = writeln!(
            s,
            "    {{ length_um = {}, zeta1 = {}, beta_per_um = {} }}, # nominal: tuned {} ms, conv {} ms, paper {} ms; family worst: tuned {}, conv {}{}",
            r.length_um,
            r.zeta1,
            r.beta_per_um,
            ms(r.nominal_ms[0]),
            ms(r.nominal_ms[1]),
            ms(r.nominal_ms[2]),
            ms(r.worst_ms[0]),
            ms(r.worst_ms[1]),
            if r.refined { " (refined)" } else { "" }
        );
    }
    s.push_str("]\n");
    s
}

/// Arguments of `launch sweep tune`.
#[derive(clap::Args, Debug)]
pub struct TuneArgs {
    /// The controller whose schedule is tuned: a built-in name (`paper`, `adaptive`,
    /// ...) or a controller file (its notches, gains and estimator are kept).
    #[arg(long, default_value = "paper", value_name = "NAME|FILE")]
    base: Source,
    /// The family to be robust over (member 0 should be the nominal drive).
    #[arg(
        long,
        default_value = "crates/plant-node/drives/family-nominal.toml",
        value_name = "FILE"
    )]
    family: PathBuf,
    /// Row lengths, log-spaced MIN:MAX:N µm (the Table I lengths are added).
    #[arg(long, default_value = "0.05:20:24", value_name = "MIN:MAX:N")]
    rows: String,
    /// Check lengths, log-spaced MIN:MAX:N µm (plus Table I), for the refinement.
    #[arg(long, default_value = "0.05:20:40", value_name = "MIN:MAX:N")]
    check: String,
    /// Most refinement rounds (each adds at most one row).
    #[arg(long, default_value_t = 12)]
    refine_rounds: usize,
    /// Worker threads (default: every core).
    #[arg(long)]
    jobs: Option<usize>,
    /// Where to write the `[schedule]` table (TOML fragment); stdout otherwise.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
}

fn log_lengths(s: &str) -> anyhow::Result<Vec<f64>> {
    let parts: Vec<&str> = s.split(':').collect();
    anyhow::ensure!(parts.len() == 3, "{s:?}: expected MIN:MAX:N");
    let l = super::grid::LengthsFile {
        log_min_um: Some(parts[0].parse()?),
        log_max_um: Some(parts[1].parse()?),
        log_points: Some(parts[2].parse()?),
        table1: Some(true),
        directions: Some(super::grid::Directions::Forward),
        ..super::grid::LengthsFile::default()
    };
    Ok(super::grid::resolve_lengths(&l)?)
}

/// Runs `launch sweep tune`.
///
/// # Errors
/// A file that cannot be read or written, a loop that cannot be built.
pub fn main(a: &TuneArgs) -> anyhow::Result<()> {
    let base = ControllerConfig::from_source(&a.base)?;
    base.validate()?;
    let family = DriveFamily::load(&a.family)?;
    let drives = family.members()?.into_iter().map(|m| m.drive).collect();
    let setup = TuneSetup {
        base,
        drives,
        rows_um: log_lengths(&a.rows)?,
        check_um: log_lengths(&a.check)?,
        refine_rounds: a.refine_rounds,
        zeta1s: zeta1_candidates(),
        betas: beta_candidates(),
        protocol: SeekProtocol::default(),
    };
    let pool = super::run::pool(a.jobs)?;
    let rows = pool.install(|| tune(&setup, |line| eprintln!("{line}")))?;
    let text = render_table(&rows);
    match &a.out {
        Some(p) => std::fs::write(p, &text).with_context(|| format!("writing {}", p.display()))?,
        None => print!("{text}"),
    }
    Ok(())
}
