//! The grid of a sweep: the sweep file as written (a raw serde struct, every key
//! optional), the command line's overrides, and the resolved [`Plan`] that numbers the
//! cases.
//!
//! Case order (the order of `cases.csv`): controller, mode, drive case (a drive file, or
//! each member of a family), Td, seed, then seek length, the last varying fastest. Case
//! `i` is the same case whatever the shard that runs it.
//!
//! Longer than ~600 lines (about 530 of code, the rest tests) on purpose: the raw file,
//! the overrides and their resolution are one schema read three ways, each key's check
//! stands beside its field, and the case numbering that sharding relies on must be read
//! in one place.

use std::path::{Path, PathBuf};

use node_runtime::config_file::{self, LoadError, Source, TomlError};
use plant_node::family::{DriveFamily, FamilyError, Variation};
use plant_node::{DriveConfig, DriveModelError};
use serde::{Deserialize, Serialize};
use servo_node::{ControllerConfig, ControllerConfigError, Mode};

use crate::law::LabLaw;
use crate::paper::TABLE1_LENGTHS_UM;

/// Shortest default seek length, µm.
pub const DEFAULT_LOG_MIN_UM: f64 = 0.05;
/// Longest default seek length, µm.
pub const DEFAULT_LOG_MAX_UM: f64 = 20.0;
/// Log-spaced default lengths per direction (the Table I lengths come on top; one of
/// them, 2 µm, is also on the log grid: 45 lengths per direction).
pub const DEFAULT_LOG_POINTS: u32 = 40;
/// Samples of quiet track following before the seek: the loop at rest, as `launch paper`
/// (the one seek protocol's).
pub use crate::seek::PRE_SEEK_SAMPLES;
/// Default record after the seek instant, ms: 5 ms, as `launch paper` (ten times the
/// slowest settling time of Table I, so that a late re-exit of the band is seen).
pub const DEFAULT_RECORD_MS: f64 = 5.0;
/// Longest record accepted, ms.
pub const MAX_RECORD_MS: f64 = 1000.0;
/// Most cases one sweep may hold.
pub const MAX_CASES: usize = 50_000_000;
/// The name under which the default drive and the default (paper) controller are given
/// ([`Source::PAPER`]).
pub const PAPER: &str = Source::PAPER;

/// Which way the head seeks from rest at 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Directions {
    /// +L only.
    Forward,
    /// −L only.
    Backward,
    /// +L and −L (the default).
    Both,
}

/// `[lengths]` of a sweep file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LengthsFile {
    /// Explicit seek lengths, µm (each > 0; the directions give the signs). Excludes the
    /// `log_*` keys.
    #[serde(default)]
    pub values_um: Option<Vec<f64>>,
    /// Shortest of the log-spaced lengths, µm (> 0). Default 0.05.
    #[serde(default)]
    pub log_min_um: Option<f64>,
    /// Longest of the log-spaced lengths, µm (> log_min_um). Default 20.
    #[serde(default)]
    pub log_max_um: Option<f64>,
    /// Number of log-spaced lengths (>= 2), each rounded to 3 significant digits.
    /// Default 40.
    #[serde(default)]
    pub log_points: Option<u32>,
    /// Add the six lengths of the paper's Table I (0.5, 2, 3, 5, 7, 10 µm). Default true
    /// with the log-spaced lengths, false with `values_um`.
    #[serde(default)]
    pub table1: Option<bool>,
    /// `forward`, `backward` or `both` (default).
    #[serde(default)]
    pub directions: Option<Directions>,
}

/// A sweep file (TOML; `launch/sweeps/*.toml`). Every key is optional; the command line
/// overrides any of them.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// The seek lengths.
    #[serde(default)]
    pub lengths: LengthsFile,
    /// Modes (`proposed`, `conventional`, `vcm-only`, `decoupled`). Default all four, in
    /// that order (the paper's three, then the decoupled law's cases after theirs).
    #[serde(default)]
    pub modes: Option<Vec<Mode>>,
    /// Controller files, or built-in names (`"paper"` for the default controller,
    /// `"tuned"`, `"adaptive"`, ...: servo-node's `ControllerConfig::BUILTIN`). Default
    /// `["paper"]`. Paths are relative to the sweep file.
    #[serde(default)]
    pub controllers: Option<Vec<String>>,
    /// Drive files, or `"paper"` for the default drive. Default `["paper"]` unless
    /// `families` is given.
    #[serde(default)]
    pub drives: Option<Vec<String>>,
    /// Drive family files (`crates/plant-node/drives/family-nominal.toml`); each member
    /// is a drive case, after the `drives`.
    #[serde(default)]
    pub families: Option<Vec<String>>,
    /// Computation delays Td, µs (0 <= Td < Ts), given to the drive and the controller
    /// alike. Default: each drive case's own Td.
    #[serde(default)]
    pub td_us: Option<Vec<f64>>,
    /// Seeds of the drive's disturbances. Default `[1]`. On a quiet drive (the default)
    /// nothing is random and every seed gives the same result.
    #[serde(default)]
    pub seeds: Option<Vec<u64>>,
    /// Record after the seek instant, ms (0 < record_ms <= 1000). Default 5.
    #[serde(default)]
    pub record_ms: Option<f64>,
    /// Keep the drive's runout and sensor noise during the seeks (settling is then
    /// measured on y − d, against the moving track). Default false: the quiet drive of the
    /// paper's Table I.
    #[serde(default)]
    pub disturbances: Option<bool>,
}

/// Why a sweep could not be planned.
#[derive(Debug, thiserror::Error)]
pub enum GridError {
    /// A file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The sweep file is not valid TOML for a sweep (the message names the key).
    /// The error keeps the file, the line and the column.
    #[error("sweep file {0}")]
    Parse(#[source] TomlError),
    /// A value is out of its range.
    #[error("sweep: {field} = {value} is out of range (allowed: {allowed})")]
    OutOfRange {
        /// The key (`lengths.log_points`, `--td-us`).
        field: String,
        /// The value.
        value: String,
        /// The allowed range.
        allowed: String,
    },
    /// Keys that do not go together.
    #[error("sweep: {field}: {reason}")]
    Invalid {
        /// The key.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// A controller file was refused.
    #[error("sweep: controller {label}: {source}")]
    Controller {
        /// The controller as given.
        label: String,
        /// Why.
        #[source]
        source: ControllerConfigError,
    },
    /// A drive file was refused.
    #[error("sweep: drive {label}: {source}")]
    Drive {
        /// The drive as given.
        label: String,
        /// Why.
        #[source]
        source: DriveModelError,
    },
    /// A family file was refused.
    #[error("sweep: family {label}: {source}")]
    Family {
        /// The family as given.
        label: String,
        /// Why.
        #[source]
        source: FamilyError,
    },
}

fn out_of_range(field: &str, value: impl ToString, allowed: impl Into<String>) -> GridError {
    GridError::OutOfRange {
        field: field.to_owned(),
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

impl SweepFile {
    /// Reads a sweep file. Relative paths in it are made relative to its directory.
    ///
    /// # Errors
    /// [`GridError::Io`] or [`GridError::Parse`] (naming the key).
    pub fn load(path: &Path) -> Result<Self, GridError> {
        let mut f: SweepFile = config_file::load(path).map_err(|e| match e {
            LoadError::Io { path, source } => GridError::Io { path, source },
            LoadError::Parse(e) => GridError::Parse(e),
        })?;
        let dir = config_file::dir_of(path);
        let rebase = |v: &mut Option<Vec<String>>| {
            if let Some(list) = v.as_mut() {
                for s in list.iter_mut() {
                    *s = Source::parse(s).resolve(dir).to_string();
                }
            }
        };
        rebase(&mut f.controllers);
        rebase(&mut f.drives);
        rebase(&mut f.families);
        Ok(f)
    }
}

/// Rounds to 3 significant digits (the log-spaced lengths print as 0.0583, not
/// 0.058318...).
fn round3(v: f64) -> f64 {
    let e = v.abs().log10().floor() as i32 - 2;
    let scale = 10f64.powi(-e);
    (v * scale).round() / scale
}

/// The signed seek lengths of `[lengths]`, in case order: magnitudes ascending, each
/// +L before −L.
///
/// # Errors
/// [`GridError`] naming the key at fault.
pub fn resolve_lengths(l: &LengthsFile) -> Result<Vec<f64>, GridError> {
    let mut mags: Vec<f64> = Vec::new();
    match &l.values_um {
        Some(values) => {
            for key in [
                ("lengths.log_min_um", l.log_min_um.is_some()),
                ("lengths.log_max_um", l.log_max_um.is_some()),
                ("lengths.log_points", l.log_points.is_some()),
            ] {
                if key.1 {
                    return Err(GridError::Invalid {
                        field: key.0.to_owned(),
                        reason: "give either `values_um` or the log-spaced lengths, not both"
                            .to_owned(),
                    });
                }
            }
            if values.is_empty() {
                return Err(out_of_range(
                    "lengths.values_um",
                    "[]",
                    "at least one length",
                ));
            }
            for (i, &v) in values.iter().enumerate() {
                if !(v.is_finite() && v > 0.0) {
                    return Err(out_of_range(
                        &format!("lengths.values_um[{i}]"),
                        v,
                        "finite and > 0 µm (`directions` gives the sign)",
                    ));
                }
            }
            mags.extend(values);
            if l.table1.unwrap_or(false) {
                mags.extend(TABLE1_LENGTHS_UM);
            }
        }
        None => {
            let lo = l.log_min_um.unwrap_or(DEFAULT_LOG_MIN_UM);
            let hi = l.log_max_um.unwrap_or(DEFAULT_LOG_MAX_UM);
            let n = l.log_points.unwrap_or(DEFAULT_LOG_POINTS);
            if !(lo.is_finite() && lo > 0.0) {
                return Err(out_of_range("lengths.log_min_um", lo, "finite and > 0 µm"));
            }
            if !(hi.is_finite() && hi > lo) {
                return Err(out_of_range(
                    "lengths.log_max_um",
                    hi,
                    format!("finite and > lengths.log_min_um = {lo} µm"),
                ));
            }
            if n < 2 {
                return Err(out_of_range("lengths.log_points", n, ">= 2"));
            }
            for i in 0..n {
                let u = f64::from(i) / f64::from(n - 1);
                let v = if i == 0 {
                    lo
                } else if i + 1 == n {
                    hi
                } else {
                    round3(lo * (hi / lo).powf(u))
                };
                mags.push(v);
            }
            if l.table1.unwrap_or(true) {
                mags.extend(TABLE1_LENGTHS_UM);
            }
        }
    }
    mags.sort_by(f64::total_cmp);
    mags.dedup();
    let dirs = l.directions.unwrap_or(Directions::Both);
    let mut out = Vec::with_capacity(mags.len() * 2);
    for m in mags {
        if dirs != Directions::Backward {
            out.push(m);
        }
        if dirs != Directions::Forward {
            out.push(-m);
        }
    }
    Ok(out)
}

/// A 64-bit FNV-1a digest, as 16 hex digits: two shards that ran different files (or
/// different builds' defaults) are told apart by it.
pub fn fingerprint(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

fn config_fingerprint<T: Serialize>(v: &T) -> String {
    fingerprint(
        serde_json::to_string(v)
            .expect("configs serialize to JSON")
            .as_bytes(),
    )
}

/// One controller of the grid, as `sweep.json` records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControllerSpec {
    /// `paper` or the file as given.
    pub label: String,
    /// Digest of the parsed configuration.
    pub fingerprint: String,
}

/// One drive source of the grid (a drive file or a family), as `sweep.json` records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DriveSpec {
    /// `paper` or the file as given.
    pub label: String,
    /// `drive` or `family`.
    pub kind: String,
    /// Drive cases it gives (the family's members, 1 for a drive).
    pub cases: usize,
    /// Digest of every drive case's parsed configuration.
    pub fingerprint: String,
}

/// The resolved grid: what `sweep.json` records and what two shards must share.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// Signed seek lengths, µm, in case order.
    pub lengths_um: Vec<f64>,
    /// Modes.
    pub modes: Vec<Mode>,
    /// Controllers.
    pub controllers: Vec<ControllerSpec>,
    /// Drive sources.
    pub drives: Vec<DriveSpec>,
    /// Td values, µs, or `None`: each drive case's own.
    pub td_us: Option<Vec<f64>>,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// Samples at rest before each seek.
    pub pre_seek_samples: usize,
    /// Samples recorded from the seek instant on.
    pub record_samples: usize,
    /// Whether runout and noise act during the seeks.
    pub disturbances: bool,
    /// Number of cases.
    pub cases: usize,
}

/// One drive case of the plan.
#[derive(Clone, Debug)]
pub struct DriveCase {
    /// The source's label.
    pub label: String,
    /// The member index within its family, `None` for a drive file.
    pub member: Option<usize>,
    /// What the member changes in its family's base (nothing for a drive file).
    pub variation: Variation,
    /// The drive.
    pub config: DriveConfig,
}

/// One controller of the plan.
#[derive(Clone, Debug)]
pub struct ControllerCase {
    /// `paper` or the file as given.
    pub label: String,
    /// The configuration (its mode is overridden per case).
    pub config: ControllerConfig,
}

/// A resolved sweep: the grid and the loaded configurations.
#[derive(Clone, Debug)]
pub struct Plan {
    /// What `sweep.json` records.
    pub grid: Grid,
    /// The controllers, in order.
    pub controllers: Vec<ControllerCase>,
    /// The drive cases, in order.
    pub drives: Vec<DriveCase>,
    /// The law every case runs ([`Plan::resolve`]: the built-in one; [`Plan::with_law`]).
    pub law: LabLaw,
}

/// One case of a plan, by index.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CaseIndex {
    /// Its number in the sweep.
    pub case: usize,
    /// Index into [`Plan::controllers`].
    pub controller: usize,
    /// The mode.
    pub mode: Mode,
    /// Index into [`Plan::drives`].
    pub drive: usize,
    /// Td, µs, when the grid sets it.
    pub td_us: Option<f64>,
    /// Seed.
    pub seed: u64,
    /// Signed seek length, µm.
    pub length_um: f64,
}

impl Plan {
    /// Resolves a sweep file (already merged with the command line's overrides): reads
    /// every controller, drive and family, expands the families and numbers the cases.
    ///
    /// # Errors
    /// [`GridError`] naming the key or the file at fault.
    pub fn resolve(f: &SweepFile) -> Result<Self, GridError> {
        let lengths_um = resolve_lengths(&f.lengths)?;
        let modes = f.modes.clone().unwrap_or_else(|| Mode::ALL.to_vec());
        if modes.is_empty() {
            return Err(out_of_range("modes", "[]", "at least one mode"));
        }
        let controllers = resolve_controllers(f)?;
        let (drives, drive_specs) = resolve_drives(f)?;
        check_td(f, &drives)?;
        let seeds = f.seeds.clone().unwrap_or_else(|| vec![1]);
        if seeds.is_empty() {
            return Err(out_of_range("seeds", "[]", "at least one seed"));
        }
        let record_samples = record_samples(f, &drives)?;
        let per_td = f.td_us.as_ref().map_or(1, Vec::len);
        let cases = [
            modes.len(),
            drives.len(),
            per_td,
            seeds.len(),
            lengths_um.len(),
        ]
        .into_iter()
        .try_fold(controllers.len(), usize::checked_mul)
        .filter(|&n| n <= MAX_CASES)
        .ok_or_else(|| {
            out_of_range(
                "cases",
                "(the product of every axis)",
                format!("at most {MAX_CASES}"),
            )
        })?;
        let grid = Grid {
            lengths_um,
            modes,
            controllers: controllers
                .iter()
                .map(|c| ControllerSpec {
                    label: c.label.clone(),
                    fingerprint: config_fingerprint(&c.config),
                })
                .collect(),
            drives: drive_specs,
            td_us: f.td_us.clone(),
            seeds,
            pre_seek_samples: PRE_SEEK_SAMPLES,
            record_samples,
            disturbances: f.disturbances.unwrap_or(false),
            cases,
        };
        Ok(Plan {
            grid,
            controllers,
            drives,
            law: LabLaw::builtin(),
        })
    }

    /// The plan with `law` in every case instead of the built-in one. A law of your own
    /// ignores the cases' mode, and its rows are named by the law's label of each
    /// controller file ([`LabLaw::label`]): two files of the same label are refused, as
    /// their rows could not be told apart.
    ///
    /// # Errors
    /// [`GridError::Invalid`] naming `controllers` for two controllers of one label.
    pub fn with_law(mut self, law: LabLaw) -> Result<Self, GridError> {
        if !law.builtin {
            let labels: Vec<String> = self
                .controllers
                .iter()
                .map(|c| (law.label)(&c.config))
                .collect();
            for (i, a) in labels.iter().enumerate() {
                if let Some(j) = labels[..i].iter().position(|b| b == a) {
                    return Err(GridError::Invalid {
                        field: "controllers".to_owned(),
                        reason: format!(
                            "{} and {} are both {a:?} to {}: their rows could not be told apart \
                             (give each its own label, or sweep them one at a time)",
                            self.controllers[j].label, self.controllers[i].label, law.name
                        ),
                    });
                }
            }
        }
        self.law = law;
        Ok(self)
    }

    /// How `cases.csv` names the controller of case `idx`: the file as given (`paper`,
    /// a path) for the built-in law, the law's label of the file for a law of your own.
    pub fn controller_label(&self, idx: &CaseIndex) -> String {
        let c = &self.controllers[idx.controller];
        if self.law.builtin {
            c.label.clone()
        } else {
            (self.law.label)(&c.config)
        }
    }

    /// Case `i` (< `grid.cases`), by mixed radix in the documented order.
    pub fn case(&self, i: usize) -> CaseIndex {
        let g = &self.grid;
        let mut r = i;
        let mut take = |n: usize| {
            let v = r % n;
            r /= n;
            v
        };
        let length = take(g.lengths_um.len());
        let seed = take(g.seeds.len());
        let td = take(g.td_us.as_ref().map_or(1, Vec::len));
        let drive = take(self.drives.len());
        let mode = take(g.modes.len());
        let controller = take(self.controllers.len());
        CaseIndex {
            case: i,
            controller,
            mode: g.modes[mode],
            drive,
            td_us: g.td_us.as_ref().map(|v| v[td]),
            seed: g.seeds[seed],
            length_um: g.lengths_um[length],
        }
    }
}

/// The controllers of a sweep file (`paper` or files), each validated.
fn resolve_controllers(f: &SweepFile) -> Result<Vec<ControllerCase>, GridError> {
    let labels = f
        .controllers
        .clone()
        .unwrap_or_else(|| vec![PAPER.to_owned()]);
    if labels.is_empty() {
        return Err(out_of_range("controllers", "[]", "at least one controller"));
    }
    labels
        .into_iter()
        .map(|label| {
            let config = ControllerConfig::from_source(&Source::parse(&label))
                .and_then(|c| c.validate().map(|()| c))
                .map_err(|source| GridError::Controller {
                    label: label.clone(),
                    source,
                })?;
            Ok(ControllerCase { label, config })
        })
        .collect()
}

/// The drive cases of a sweep file: its drive files, then every member of each family.
fn resolve_drives(f: &SweepFile) -> Result<(Vec<DriveCase>, Vec<DriveSpec>), GridError> {
    let drive_labels = match (&f.drives, &f.families) {
        (Some(d), _) => d.clone(),
        (None, Some(_)) => Vec::new(),
        (None, None) => vec![PAPER.to_owned()],
    };
    let family_labels = f.families.clone().unwrap_or_default();
    if drive_labels.is_empty() && family_labels.is_empty() {
        return Err(out_of_range("drives", "[]", "at least one drive or family"));
    }
    let mut drives = Vec::new();
    let mut specs = Vec::new();
    for label in drive_labels {
        let config = DriveConfig::from_source(&Source::parse(&label)).map_err(|source| {
            GridError::Drive {
                label: label.clone(),
                source,
            }
        })?;
        specs.push(DriveSpec {
            label: label.clone(),
            kind: "drive".to_owned(),
            cases: 1,
            fingerprint: config_fingerprint(&config),
        });
        drives.push(DriveCase {
            label,
            member: None,
            variation: Variation::default(),
            config,
        });
    }
    for label in family_labels {
        let fam_err = |source| GridError::Family {
            label: label.clone(),
            source,
        };
        let family = DriveFamily::load(Path::new(&label)).map_err(fam_err)?;
        let members = family.members().map_err(fam_err)?;
        let configs: Vec<&DriveConfig> = members.iter().map(|m| &m.drive).collect();
        specs.push(DriveSpec {
            label: label.clone(),
            kind: "family".to_owned(),
            cases: members.len(),
            fingerprint: config_fingerprint(&configs),
        });
        drives.extend(members.into_iter().map(|m| DriveCase {
            label: label.clone(),
            member: Some(m.index),
            variation: m.variation,
            config: m.drive,
        }));
    }
    Ok((drives, specs))
}

/// `td_us`: given once (not also by a family), each value 0 <= Td < Ts of every drive.
fn check_td(f: &SweepFile, drives: &[DriveCase]) -> Result<(), GridError> {
    let Some(tds) = &f.td_us else {
        return Ok(());
    };
    if tds.is_empty() {
        return Err(out_of_range("td_us", "[]", "at least one Td"));
    }
    if drives.iter().any(|d| d.variation.td_s.is_some()) {
        return Err(GridError::Invalid {
            field: "td_us".to_owned(),
            reason: "a family of the sweep varies Td itself (its `td_us` axis); give Td \
                     in one place"
                .to_owned(),
        });
    }
    for (i, &td) in tds.iter().enumerate() {
        for d in drives {
            let ts_us = d.config.timing.ts_s * 1e6;
            if !(td.is_finite() && td >= 0.0 && td < ts_us) {
                return Err(out_of_range(
                    &format!("td_us[{i}]"),
                    td,
                    format!("0 <= Td < Ts = {ts_us} µs of drive {}", d.label),
                ));
            }
        }
    }
    Ok(())
}

/// The record in samples; every drive case must share one sample period.
fn record_samples(f: &SweepFile, drives: &[DriveCase]) -> Result<usize, GridError> {
    let record_ms = f.record_ms.unwrap_or(DEFAULT_RECORD_MS);
    if !(record_ms.is_finite() && record_ms > 0.0 && record_ms <= MAX_RECORD_MS) {
        return Err(out_of_range(
            "record_ms",
            record_ms,
            format!("0 < record_ms <= {MAX_RECORD_MS}"),
        ));
    }
    let ts_s = drives[0].config.timing.ts_s;
    if let Some(d) = drives.iter().find(|d| d.config.timing.ts_s != ts_s) {
        return Err(GridError::Invalid {
            field: "drives".to_owned(),
            reason: format!(
                "drive {} samples every {} s, drive {} every {} s: one sweep, one Ts",
                d.label, d.config.timing.ts_s, drives[0].label, ts_s
            ),
        });
    }
    Ok(((record_ms * 1e-3) / ts_s).round().max(1.0) as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_lengths_are_forty_log_spaced_plus_table1_in_both_directions() {
        let l = resolve_lengths(&LengthsFile::default()).unwrap();
        // 40 log-spaced + 6 Table I lengths; the log grid's 24th point rounds to 2.00,
        // Table I's 2 µm, so 45 lengths in each direction.
        assert_eq!(l.len(), 2 * 45);
        assert_eq!(l.iter().filter(|&&v| v == 2.0).count(), 1);
        assert_eq!(l[0], 0.05);
        assert_eq!(l[1], -0.05);
        assert_eq!(*l.last().unwrap(), -20.0);
        for t in TABLE1_LENGTHS_UM {
            assert!(l.contains(&t) && l.contains(&-t), "{t}");
        }
    }

    #[test]
    fn explicit_lengths_and_log_lengths_do_not_mix() {
        let l = LengthsFile {
            values_um: Some(vec![1.0]),
            log_points: Some(3),
            ..LengthsFile::default()
        };
        let e = resolve_lengths(&l).unwrap_err().to_string();
        assert!(e.contains("lengths.log_points"), "{e}");
        let l = LengthsFile {
            values_um: Some(vec![1.0, -2.0]),
            ..LengthsFile::default()
        };
        let e = resolve_lengths(&l).unwrap_err().to_string();
        assert!(e.contains("lengths.values_um[1] = -2"), "{e}");
    }

    #[test]
    fn case_numbers_run_through_every_axis_with_the_length_fastest() {
        let f = SweepFile {
            lengths: LengthsFile {
                values_um: Some(vec![1.0, 2.0]),
                directions: Some(Directions::Forward),
                ..LengthsFile::default()
            },
            modes: Some(vec![Mode::Proposed, Mode::Conventional]),
            seeds: Some(vec![1, 2, 3]),
            ..SweepFile::default()
        };
        let p = Plan::resolve(&f).unwrap();
        assert_eq!(p.grid.cases, 2 * 3 * 2);
        // 9 = 1 (length) + 2·(1 (seed) + 3·1 (mode)).
        let c = p.case(9);
        assert_eq!((c.mode, c.seed, c.length_um), (Mode::Conventional, 2, 2.0));
        let c = p.case(7);
        assert_eq!((c.mode, c.seed, c.length_um), (Mode::Conventional, 1, 2.0));
    }

    #[test]
    fn mode_names_are_those_the_files_spell() {
        for m in Mode::ALL {
            let name = m.as_str();
            assert_eq!(Mode::from_name(name), Some(m));
            assert!(wire::mode_code(name).is_some(), "{name}");
        }
        assert_eq!(Mode::from_name("vcm_only"), None);
    }
}
