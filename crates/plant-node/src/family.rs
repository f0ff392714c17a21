//! Drive families: variations around a drive, expanded into drive cases.
//!
//! A real drive is never the nominal one. Its resonance frequencies move with
//! temperature (a few percent over the operating range), its modes' damping varies from
//! unit to unit, its actuator gains spread (VCM torque constant, PZT coefficient) and the
//! controller's computation delay depends on the firmware build. A family file names
//! ranges of those variations around a base drive; [`DriveFamily::members`] expands it
//! into concrete [`DriveConfig`]s, on a grid (every combination) or as seeded random
//! samples (the same seed gives the same members, on every machine).
//!
//! What a variation does to a drive ([`Variation::apply`]):
//!
//! | axis | acts on |
//! |---|---|
//! | `resonance_shift_pct`, `vcm_/pzt_resonance_shift_pct` | the frequency of every series resonance and every flexible (> 0 Hz) mode of the actuator: ×(1 + shift/100); the common and the per-actuator shifts add |
//! | `resonance_damping_factor` | the pole damping of every series resonance and the damping of every flexible mode: ×factor (zeros untouched) |
//! | `vcm_gain_pct`, `pzt_gain_pct` | the actuator's nominal gain (b1, b2) and every modal gain: ×(1 + gain/100) |
//! | `td_us` | the computation delay Td (the controller is told: the sweep gives it the same Td) |
//!
//! The controller's notches and its nominal model do not move: a shifted resonance is
//! one its notch misses, as on a real drive.
//!
//! ```
//! use plant_node::family::DriveFamily;
//!
//! let family = DriveFamily::from_toml_str(
//!     r#"
//!     expansion = "grid"
//!     [resonance_shift_pct]
//!     min = -2.0
//!     max = 2.0
//!     points = 3
//!     "#,
//!     None,
//! )?;
//! let members = family.members()?;
//! assert_eq!(members.len(), 3);
//! // The middle member is the base drive (the default drive here).
//! assert_eq!(members[1].variation.vcm_resonance_shift_pct, 0.0);
//! assert_eq!(members[1].drive.vcm.resonances[0].freq_hz, 4200.0);
//! assert!((members[0].drive.vcm.resonances[0].freq_hz - 4116.0).abs() < 1e-9);
//! # Ok::<(), plant_node::family::FamilyError>(())
//! ```

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::DriveConfig;
use crate::error::DriveModelError;

/// Largest resonance shift accepted, percent (a 50 % shift is another drive).
const MAX_SHIFT_PCT: f64 = 50.0;
/// Accepted damping factors (a factor of 100 on ζ = 0.004 is still below 1).
const DAMPING_FACTOR_RANGE: (f64, f64) = (0.01, 100.0);
/// Accepted gain variations, percent (−90 % keeps a tenth of the actuator).
const GAIN_RANGE_PCT: (f64, f64) = (-90.0, 100.0);
/// Most members a family may expand to (a grid of 7 axes multiplies quickly).
pub const MAX_MEMBERS: usize = 100_000;

/// One axis of a family file: a range, and for a grid the number of points on it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisFile {
    /// Lower end of the range (in the axis' unit).
    pub min: f64,
    /// Upper end (>= min).
    pub max: f64,
    /// Grid expansion only: points from min to max inclusive (1 when min == max, >= 2
    /// otherwise); evenly spaced, geometrically for the damping factor.
    #[serde(default)]
    pub points: Option<u32>,
}

/// How a family expands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExpansionKind {
    /// Every combination of every axis' points.
    Grid,
    /// `samples` members drawn uniformly (log-uniformly for the damping factor) in the
    /// ranges from a ChaCha8 stream seeded with `seed`.
    Random,
}

/// A family file as written in TOML (`drives/family-nominal.toml`). Every axis is
/// optional; a missing axis stays at the base drive's value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FamilyFile {
    /// The base drive: a drive TOML file, relative to the family file's directory;
    /// absent: the default drive ([`DriveConfig::default`]).
    #[serde(default)]
    pub base: Option<PathBuf>,
    /// `grid` or `random`.
    pub expansion: ExpansionKind,
    /// Random expansion only: members to draw (1 ..= [`MAX_MEMBERS`]).
    #[serde(default)]
    pub samples: Option<u32>,
    /// Random expansion only: seed of the draw.
    #[serde(default)]
    pub seed: Option<u64>,
    /// Random expansion only: make member 0 the base drive itself (default true).
    #[serde(default)]
    pub include_nominal: Option<bool>,
    /// Shift of every resonance of both actuators, percent.
    #[serde(default)]
    pub resonance_shift_pct: Option<AxisFile>,
    /// Further shift of the VCM's resonances, percent (adds to the common shift).
    #[serde(default)]
    pub vcm_resonance_shift_pct: Option<AxisFile>,
    /// Further shift of the PZT's resonances, percent (adds to the common shift).
    #[serde(default)]
    pub pzt_resonance_shift_pct: Option<AxisFile>,
    /// Factor on the pole damping of every resonance and flexible mode.
    #[serde(default)]
    pub resonance_damping_factor: Option<AxisFile>,
    /// VCM gain variation, percent.
    #[serde(default)]
    pub vcm_gain_pct: Option<AxisFile>,
    /// PZT gain variation, percent.
    #[serde(default)]
    pub pzt_gain_pct: Option<AxisFile>,
    /// Computation delay Td, µs (0 <= Td < Ts).
    #[serde(default)]
    pub td_us: Option<AxisFile>,
}

/// Why a family could not be read, validated or expanded. Each variant that concerns a
/// value names the field, the value and the allowed range.
#[derive(Debug, thiserror::Error)]
pub enum FamilyError {
    /// The family file could not be read.
    #[error("cannot read drive family {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// Not a family file (syntax, unknown or missing key, wrong type: the message names it).
    #[error("drive family{}: {message}", path.as_ref().map(|p| format!(" {}", p.display())).unwrap_or_default())]
    Parse {
        /// The file, if any.
        path: Option<PathBuf>,
        /// The TOML parser's message.
        message: String,
    },
    /// A value is outside its allowed range.
    #[error("drive family: {field} = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        /// The key, e.g. `resonance_shift_pct.points`.
        field: String,
        /// The value.
        value: f64,
        /// The allowed range.
        allowed: String,
    },
    /// A key that does not fit the rest of the file.
    #[error("drive family: {field}: {reason}")]
    Invalid {
        /// The key.
        field: String,
        /// What is wrong and what would be accepted.
        reason: String,
    },
    /// The base drive is not a valid drive.
    #[error("drive family: base drive: {0}")]
    Base(#[source] DriveModelError),
    /// A member of the family is not a valid drive (a damping factor that makes a pole
    /// damping reach 1, say).
    #[error("drive family: member {member} ({variation}): {source}")]
    Member {
        /// Index of the member.
        member: usize,
        /// Its variation, in words.
        variation: String,
        /// Why the drive was refused.
        #[source]
        source: DriveModelError,
    },
}

/// One validated axis: its range and grid points.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Axis {
    /// Lower end.
    pub min: f64,
    /// Upper end.
    pub max: f64,
    /// Grid points (1 when min == max).
    pub points: u32,
    /// Whether the points (and random draws) are spaced geometrically.
    pub geometric: bool,
}

impl Axis {
    fn fixed(v: f64, geometric: bool) -> Self {
        Self {
            min: v,
            max: v,
            points: 1,
            geometric,
        }
    }

    /// Point `i` of the grid (0-based, `i < points`); the ends are exactly min and max.
    pub fn grid_point(&self, i: u32) -> f64 {
        if self.points <= 1 || i == 0 {
            return self.min;
        }
        if i + 1 == self.points {
            return self.max;
        }
        let u = f64::from(i) / f64::from(self.points - 1);
        self.at(u)
    }

    /// The value at fraction `u` ∈ [0, 1] of the range (geometric or linear).
    pub fn at(&self, u: f64) -> f64 {
        if self.min == self.max {
            self.min
        } else if self.geometric {
            self.min * (self.max / self.min).powf(u)
        } else {
            self.min + u * (self.max - self.min)
        }
    }
}

/// How a validated family expands.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Expansion {
    /// Every combination.
    Grid,
    /// Seeded random samples.
    Random {
        /// Members drawn.
        samples: u32,
        /// Seed of the draw.
        seed: u64,
        /// Member 0 is the base drive.
        include_nominal: bool,
    },
}

/// What one member changes in the base drive. `Variation::default()` changes nothing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Variation {
    /// Total shift of the VCM's resonances (common + VCM), percent.
    pub vcm_resonance_shift_pct: f64,
    /// Total shift of the PZT's resonances (common + PZT), percent.
    pub pzt_resonance_shift_pct: f64,
    /// Factor on every pole damping.
    pub resonance_damping_factor: f64,
    /// VCM gain variation, percent.
    pub vcm_gain_pct: f64,
    /// PZT gain variation, percent.
    pub pzt_gain_pct: f64,
    /// The computation delay, s; `None`: the base drive's.
    pub td_s: Option<f64>,
}

impl Default for Variation {
    fn default() -> Self {
        Self {
            vcm_resonance_shift_pct: 0.0,
            pzt_resonance_shift_pct: 0.0,
            resonance_damping_factor: 1.0,
            vcm_gain_pct: 0.0,
            pzt_gain_pct: 0.0,
            td_s: None,
        }
    }
}

impl std::fmt::Display for Variation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "resonances VCM {:+} %, PZT {:+} %, damping ×{}, gains VCM {:+} %, PZT {:+} %",
            self.vcm_resonance_shift_pct,
            self.pzt_resonance_shift_pct,
            self.resonance_damping_factor,
            self.vcm_gain_pct,
            self.pzt_gain_pct
        )?;
        if let Some(td) = self.td_s {
            write!(f, ", Td {} µs", td * 1e6)?;
        }
        Ok(())
    }
}

impl Variation {
    /// The base drive with this variation (see the module docs), validated.
    ///
    /// # Errors
    /// [`DriveModelError`] if the varied drive is not a valid drive.
    pub fn apply(&self, base: &DriveConfig) -> Result<DriveConfig, DriveModelError> {
        let mut d = base.clone();
        let vf = 1.0 + self.vcm_resonance_shift_pct / 100.0;
        let pf = 1.0 + self.pzt_resonance_shift_pct / 100.0;
        let zf = self.resonance_damping_factor;
        let vg = 1.0 + self.vcm_gain_pct / 100.0;
        let pg = 1.0 + self.pzt_gain_pct / 100.0;
        // A factor of exactly 1 leaves a value's bits alone, so the nominal member is
        // the base drive bit for bit.
        for r in &mut d.vcm.resonances {
            r.freq_hz *= vf;
            r.damping *= zf;
        }
        for m in d.vcm.modes.iter_mut() {
            if m.freq_hz > 0.0 {
                m.freq_hz *= vf;
                m.damping *= zf;
            }
            m.gain *= vg;
        }
        if let Some(n) = d.vcm.nominal.as_mut() {
            n.b1 *= vg;
        }
        for r in &mut d.pzt.resonances {
            r.freq_hz *= pf;
            r.damping *= zf;
        }
        for m in d.pzt.modes.iter_mut() {
            if m.freq_hz > 0.0 {
                m.freq_hz *= pf;
                m.damping *= zf;
            }
            m.gain *= pg;
        }
        if let Some(n) = d.pzt.nominal.as_mut() {
            n.b2 *= pg;
        }
        if let Some(td) = self.td_s {
            d.timing.td_s = td;
        }
        d.validate()?;
        Ok(d)
    }
}

/// One drive of a family.
#[derive(Clone, Debug, PartialEq)]
pub struct FamilyMember {
    /// Its index in the expansion (0-based).
    pub index: usize,
    /// What it changes in the base drive.
    pub variation: Variation,
    /// The drive.
    pub drive: DriveConfig,
}

/// A validated drive family.
#[derive(Clone, Debug, PartialEq)]
pub struct DriveFamily {
    /// The base drive.
    pub base: DriveConfig,
    /// How it expands.
    pub expansion: Expansion,
    /// Common resonance shift, percent.
    pub resonance_shift_pct: Axis,
    /// Further VCM resonance shift, percent.
    pub vcm_resonance_shift_pct: Axis,
    /// Further PZT resonance shift, percent.
    pub pzt_resonance_shift_pct: Axis,
    /// Damping factor (geometric).
    pub resonance_damping_factor: Axis,
    /// VCM gain, percent.
    pub vcm_gain_pct: Axis,
    /// PZT gain, percent.
    pub pzt_gain_pct: Axis,
    /// Td, µs; `None`: the base drive's.
    pub td_us: Option<Axis>,
}

fn out_of_range(field: &str, value: f64, allowed: impl Into<String>) -> FamilyError {
    FamilyError::OutOfRange {
        field: field.to_owned(),
        value,
        allowed: allowed.into(),
    }
}

/// Validates one axis: finite ends inside `[lo, hi]`, min <= max, and the grid points.
fn axis(
    name: &str,
    file: Option<&AxisFile>,
    nominal: f64,
    (lo, hi): (f64, f64),
    unit: &str,
    geometric: bool,
    expansion: ExpansionKind,
) -> Result<Axis, FamilyError> {
    let Some(a) = file else {
        return Ok(Axis::fixed(nominal, geometric));
    };
    let allowed = format!("{lo} ..= {hi} {unit}");
    for (key, v) in [("min", a.min), ("max", a.max)] {
        if !(v.is_finite() && v >= lo && v <= hi) {
            return Err(out_of_range(&format!("{name}.{key}"), v, allowed.clone()));
        }
    }
    if a.max < a.min {
        return Err(out_of_range(
            &format!("{name}.max"),
            a.max,
            format!(">= {name}.min = {}", a.min),
        ));
    }
    let points = match (expansion, a.points) {
        (ExpansionKind::Random, Some(_)) => {
            return Err(FamilyError::Invalid {
                field: format!("{name}.points"),
                reason: "points are for `expansion = \"grid\"`; a random family draws \
                         `samples` members in [min, max]"
                    .to_owned(),
            })
        }
        (ExpansionKind::Random, None) => 1,
        (ExpansionKind::Grid, None) if a.min == a.max => 1,
        (ExpansionKind::Grid, None) => {
            return Err(FamilyError::Invalid {
                field: format!("{name}.points"),
                reason: format!(
                    "missing: a grid over {} ..= {} needs `points` (>= 2)",
                    a.min, a.max
                ),
            })
        }
        (ExpansionKind::Grid, Some(p)) => {
            let ok = if a.min == a.max { p == 1 } else { p >= 2 };
            if !ok {
                return Err(out_of_range(
                    &format!("{name}.points"),
                    f64::from(p),
                    if a.min == a.max {
                        "1 (min == max)".to_owned()
                    } else {
                        ">= 2 (min < max)".to_owned()
                    },
                ));
            }
            p
        }
    };
    Ok(Axis {
        min: a.min,
        max: a.max,
        points,
        geometric,
    })
}

impl DriveFamily {
    /// Parses and validates a family from TOML text. A relative `base` is taken relative
    /// to `dir` (the family file's directory; the working directory when `None`).
    ///
    /// # Errors
    /// [`FamilyError`] naming the key at fault.
    pub fn from_toml_str(text: &str, dir: Option<&Path>) -> Result<Self, FamilyError> {
        let file: FamilyFile = toml::from_str(text).map_err(|e| FamilyError::Parse {
            path: None,
            message: e.to_string(),
        })?;
        Self::from_file(&file, dir)
    }

    /// Reads, parses and validates a family file.
    ///
    /// # Errors
    /// [`FamilyError`] naming the key at fault.
    pub fn load(path: &Path) -> Result<Self, FamilyError> {
        let text = std::fs::read_to_string(path).map_err(|source| FamilyError::Io {
            path: path.to_owned(),
            source,
        })?;
        let file: FamilyFile = toml::from_str(&text).map_err(|e| FamilyError::Parse {
            path: Some(path.to_owned()),
            message: e.to_string(),
        })?;
        Self::from_file(&file, path.parent())
    }

    /// Validates a parsed family file (see [`DriveFamily::from_toml_str`]).
    ///
    /// # Errors
    /// [`FamilyError`] naming the key at fault.
    pub fn from_file(f: &FamilyFile, dir: Option<&Path>) -> Result<Self, FamilyError> {
        let base = match &f.base {
            None => DriveConfig::default(),
            Some(p) => {
                let p = match dir {
                    Some(d) if p.is_relative() => d.join(p),
                    _ => p.clone(),
                };
                DriveConfig::load(&p).map_err(FamilyError::Base)?
            }
        };
        let kind = f.expansion;
        let expansion = match kind {
            ExpansionKind::Grid => {
                for (key, given) in [
                    ("samples", f.samples.is_some()),
                    ("seed", f.seed.is_some()),
                    ("include_nominal", f.include_nominal.is_some()),
                ] {
                    if given {
                        return Err(FamilyError::Invalid {
                            field: key.to_owned(),
                            reason: "only for `expansion = \"random\"`".to_owned(),
                        });
                    }
                }
                Expansion::Grid
            }
            ExpansionKind::Random => {
                let samples = f.samples.ok_or_else(|| FamilyError::Invalid {
                    field: "samples".to_owned(),
                    reason: "missing: a random family needs `samples` (members to draw)".to_owned(),
                })?;
                if samples == 0 || samples as usize > MAX_MEMBERS {
                    return Err(out_of_range(
                        "samples",
                        f64::from(samples),
                        format!("1 ..= {MAX_MEMBERS}"),
                    ));
                }
                let seed = f.seed.ok_or_else(|| FamilyError::Invalid {
                    field: "seed".to_owned(),
                    reason: "missing: a random family needs `seed` (the draw repeats with it)"
                        .to_owned(),
                })?;
                Expansion::Random {
                    samples,
                    seed,
                    include_nominal: f.include_nominal.unwrap_or(true),
                }
            }
        };
        let shift = (-MAX_SHIFT_PCT, MAX_SHIFT_PCT);
        let ts_us = base.timing.ts_s * 1e6;
        let td_us = match &f.td_us {
            None => None,
            Some(a) => {
                // Td < Ts strictly; the upper end is checked against the base drive's Ts.
                let t = axis("td_us", Some(a), 0.0, (0.0, ts_us), "µs", false, kind)?;
                if t.max >= ts_us {
                    return Err(out_of_range(
                        "td_us.max",
                        t.max,
                        format!("< Ts = {ts_us} µs of the base drive"),
                    ));
                }
                Some(t)
            }
        };
        let family = Self {
            expansion,
            resonance_shift_pct: axis(
                "resonance_shift_pct",
                f.resonance_shift_pct.as_ref(),
                0.0,
                shift,
                "%",
                false,
                kind,
            )?,
            vcm_resonance_shift_pct: axis(
                "vcm_resonance_shift_pct",
                f.vcm_resonance_shift_pct.as_ref(),
                0.0,
                shift,
                "%",
                false,
                kind,
            )?,
            pzt_resonance_shift_pct: axis(
                "pzt_resonance_shift_pct",
                f.pzt_resonance_shift_pct.as_ref(),
                0.0,
                shift,
                "%",
                false,
                kind,
            )?,
            resonance_damping_factor: axis(
                "resonance_damping_factor",
                f.resonance_damping_factor.as_ref(),
                1.0,
                DAMPING_FACTOR_RANGE,
                "(factor)",
                true,
                kind,
            )?,
            vcm_gain_pct: axis(
                "vcm_gain_pct",
                f.vcm_gain_pct.as_ref(),
                0.0,
                GAIN_RANGE_PCT,
                "%",
                false,
                kind,
            )?,
            pzt_gain_pct: axis(
                "pzt_gain_pct",
                f.pzt_gain_pct.as_ref(),
                0.0,
                GAIN_RANGE_PCT,
                "%",
                false,
                kind,
            )?,
            td_us,
            base,
        };
        if let Expansion::Grid = family.expansion {
            let n = family.grid_len();
            if n > MAX_MEMBERS as u128 {
                return Err(out_of_range(
                    "points",
                    n as f64,
                    format!("a grid of at most {MAX_MEMBERS} members (the product of every axis' points)"),
                ));
            }
        }
        Ok(family)
    }

    /// The axes in expansion order (the last one varies fastest on a grid).
    fn axes(&self) -> [&Axis; 6] {
        [
            &self.resonance_shift_pct,
            &self.vcm_resonance_shift_pct,
            &self.pzt_resonance_shift_pct,
            &self.resonance_damping_factor,
            &self.vcm_gain_pct,
            &self.pzt_gain_pct,
        ]
    }

    fn grid_len(&self) -> u128 {
        let td = self.td_us.as_ref().map_or(1, |a| u128::from(a.points));
        self.axes()
            .iter()
            .map(|a| u128::from(a.points))
            .product::<u128>()
            * td
    }

    /// How many members the family expands to.
    pub fn len(&self) -> usize {
        match &self.expansion {
            Expansion::Grid => self.grid_len() as usize,
            Expansion::Random { samples, .. } => *samples as usize,
        }
    }

    /// Whether the family has no member (never: validation requires one).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn variation(&self, v: [f64; 6], td_us: Option<f64>) -> Variation {
        Variation {
            vcm_resonance_shift_pct: v[0] + v[1],
            pzt_resonance_shift_pct: v[0] + v[2],
            resonance_damping_factor: v[3],
            vcm_gain_pct: v[4],
            pzt_gain_pct: v[5],
            // µs to s by division: 10 µs gives exactly the 10e-6 of a drive file.
            td_s: td_us.map(|t| t / 1e6),
        }
    }

    /// The variations of every member, in order, without building the drives.
    pub fn variations(&self) -> Vec<Variation> {
        match &self.expansion {
            Expansion::Grid => {
                let axes = self.axes();
                let td_points = self.td_us.as_ref().map_or(1, |a| a.points);
                let mut out = Vec::with_capacity(self.len());
                let mut idx = [0u32; 7];
                let sizes = [
                    axes[0].points,
                    axes[1].points,
                    axes[2].points,
                    axes[3].points,
                    axes[4].points,
                    axes[5].points,
                    td_points,
                ];
                'outer: loop {
                    let mut v = [0.0; 6];
                    for (k, a) in axes.iter().enumerate() {
                        v[k] = a.grid_point(idx[k]);
                    }
                    let td = self.td_us.as_ref().map(|a| a.grid_point(idx[6]));
                    out.push(self.variation(v, td));
                    // Odometer: the last axis fastest.
                    for k in (0..7).rev() {
                        idx[k] += 1;
                        if idx[k] < sizes[k] {
                            continue 'outer;
                        }
                        idx[k] = 0;
                    }
                    break;
                }
                out
            }
            Expansion::Random {
                samples,
                seed,
                include_nominal,
            } => {
                let mut rng = ChaCha8Rng::seed_from_u64(*seed);
                let axes = self.axes();
                (0..*samples as usize)
                    .map(|i| {
                        // Seven draws per member whatever the axes, so that fixing one
                        // axis leaves the others' draws where they were.
                        let u: [f64; 7] = std::array::from_fn(|_| rng.gen::<f64>());
                        if i == 0 && *include_nominal {
                            return Variation::default();
                        }
                        let v: [f64; 6] = std::array::from_fn(|k| axes[k].at(u[k]));
                        let td = self.td_us.as_ref().map(|a| a.at(u[6]));
                        self.variation(v, td)
                    })
                    .collect()
            }
        }
    }

    /// Every member of the family, in order, each a validated drive.
    ///
    /// # Errors
    /// [`FamilyError::Member`] for the first member that is not a valid drive.
    pub fn members(&self) -> Result<Vec<FamilyMember>, FamilyError> {
        self.variations()
            .into_iter()
            .enumerate()
            .map(|(index, variation)| {
                let drive = variation
                    .apply(&self.base)
                    .map_err(|source| FamilyError::Member {
                        member: index,
                        variation: variation.to_string(),
                        source,
                    })?;
                Ok(FamilyMember {
                    index,
                    variation,
                    drive,
                })
            })
            .collect()
    }
}
