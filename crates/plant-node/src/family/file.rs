//! A family file as written (a raw serde struct, every key optional), its errors, and
//! the checks that turn its axes into [`super::Axis`]es.

use std::path::PathBuf;

use node_runtime::config_file::TomlError;
use serde::{Deserialize, Serialize};

use super::Axis;
use crate::error::DriveModelError;

/// Largest resonance shift accepted, percent (a 50 % shift is another drive).
pub(super) const MAX_SHIFT_PCT: f64 = 50.0;
/// Accepted damping factors (a factor of 100 on ζ = 0.004 is still below 1).
pub(super) const DAMPING_FACTOR_RANGE: (f64, f64) = (0.01, 100.0);
/// Accepted gain variations, percent (−90 % keeps a tenth of the actuator).
pub(super) const GAIN_RANGE_PCT: (f64, f64) = (-90.0, 100.0);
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
    /// absent: the default drive ([`DriveConfig::default`](crate::DriveConfig::default)).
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
    /// Random expansion only: a further shift of each resonance on its own, percent (one
    /// draw per resonance and member; adds to the common and per-actuator shifts).
    #[serde(default)]
    pub each_resonance_shift_pct: Option<AxisFile>,
    /// Random expansion only: a further factor on each resonance's pole damping on its
    /// own (one log-uniform draw per resonance and member; multiplies the common factor).
    #[serde(default)]
    pub each_resonance_damping_factor: Option<AxisFile>,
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
    /// The error keeps the file, the line and the column (boxed: it is the largest
    /// variant, and this error travels inside others).
    #[error("drive family {0}")]
    Parse(#[source] Box<TomlError>),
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

pub(super) fn out_of_range(field: &str, value: f64, allowed: impl Into<String>) -> FamilyError {
    FamilyError::OutOfRange {
        field: field.to_owned(),
        value,
        allowed: allowed.into(),
    }
}

/// Validates one axis: finite ends inside `[lo, hi]`, min <= max, and the grid points.
pub(super) fn axis(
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
