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
//! | `each_resonance_shift_pct` | random families: each series resonance and flexible mode shifted on its own, one draw per resonance and member (adds to the actuator's shift) |
//! | `each_resonance_damping_factor` | random families: each resonance's pole damping ×its own log-uniform draw (multiplies the common factor) |
//!
//! Real resonances do not move together: the VCM's butterfly mode and the PZT's modes
//! drift with temperature by different amounts, and their dampings differ from unit to
//! unit. The one-by-one axes draw a population of such drives (`drives/family-independent.toml`).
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

mod file;
mod variation;

use std::path::Path;

use node_runtime::config_file::{self, LoadError};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::DriveConfig;

use file::{axis, out_of_range, DAMPING_FACTOR_RANGE, GAIN_RANGE_PCT, MAX_SHIFT_PCT};
pub use file::{AxisFile, ExpansionKind, FamilyError, FamilyFile, MAX_MEMBERS};
pub use variation::{resonance_count, Axis, EachResonance, Expansion, Variation, MAX_EACH};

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
    /// Each resonance on its own (random families only); `None`: not varied one by one.
    pub each: Option<EachAxes>,
}

/// The one-by-one axes of a random family: every resonance of the base drive gets its own
/// draw on each.
#[derive(Clone, Debug, PartialEq)]
pub struct EachAxes {
    /// Resonances of the base drive varied one by one ([`variation::resonance_count`]).
    pub count: usize,
    /// Further shift of each resonance, percent.
    pub shift_pct: Axis,
    /// Further factor on each resonance's pole damping (geometric).
    pub damping_factor: Axis,
}

impl DriveFamily {
    /// Parses and validates a family from TOML text. A relative `base` is taken relative
    /// to `dir` (the family file's directory; the working directory when `None`).
    ///
    /// # Errors
    /// [`FamilyError`] naming the key at fault.
    pub fn from_toml_str(text: &str, dir: Option<&Path>) -> Result<Self, FamilyError> {
        let file: FamilyFile =
            config_file::parse_str(text, None).map_err(|e| FamilyError::Parse(Box::new(e)))?;
        Self::from_file(&file, dir)
    }

    /// Reads, parses and validates a family file.
    ///
    /// # Errors
    /// [`FamilyError`] naming the key at fault.
    pub fn load(path: &Path) -> Result<Self, FamilyError> {
        let file: FamilyFile = config_file::load(path).map_err(|e| match e {
            LoadError::Io { path, source } => FamilyError::Io { path, source },
            LoadError::Parse(e) => FamilyError::Parse(Box::new(e)),
        })?;
        Self::from_file(&file, path.parent())
    }

    /// Validates a parsed family file (see [`DriveFamily::from_toml_str`]).
    ///
    /// # Errors
    /// [`FamilyError`] naming the key at fault.
    pub fn from_file(f: &FamilyFile, dir: Option<&Path>) -> Result<Self, FamilyError> {
        let base = base_drive(f, dir)?;
        let kind = f.expansion;
        let expansion = expansion_of(f)?;
        let shift = (-MAX_SHIFT_PCT, MAX_SHIFT_PCT);
        let pct = |name: &str, a: &Option<AxisFile>, range| {
            axis(name, a.as_ref(), 0.0, range, "%", false, kind)
        };
        let factor = |name: &str, a: &Option<AxisFile>| {
            axis(
                name,
                a.as_ref(),
                1.0,
                DAMPING_FACTOR_RANGE,
                "(factor)",
                true,
                kind,
            )
        };
        let family = Self {
            expansion,
            resonance_shift_pct: pct("resonance_shift_pct", &f.resonance_shift_pct, shift)?,
            vcm_resonance_shift_pct: pct(
                "vcm_resonance_shift_pct",
                &f.vcm_resonance_shift_pct,
                shift,
            )?,
            pzt_resonance_shift_pct: pct(
                "pzt_resonance_shift_pct",
                &f.pzt_resonance_shift_pct,
                shift,
            )?,
            resonance_damping_factor: factor(
                "resonance_damping_factor",
                &f.resonance_damping_factor,
            )?,
            vcm_gain_pct: pct("vcm_gain_pct", &f.vcm_gain_pct, GAIN_RANGE_PCT)?,
            pzt_gain_pct: pct("pzt_gain_pct", &f.pzt_gain_pct, GAIN_RANGE_PCT)?,
            td_us: td_axis(f, &base)?,
            each: each_axes(f, &base)?,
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
            each: EachResonance::default(),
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
                        // Then, for a family that varies each resonance on its own,
                        // 2·MAX_EACH more whatever the drive (a family without those
                        // axes draws exactly what it drew before they existed).
                        let each_u: Option<[f64; 2 * MAX_EACH]> = self
                            .each
                            .as_ref()
                            .map(|_| std::array::from_fn(|_| rng.gen::<f64>()));
                        if i == 0 && *include_nominal {
                            return Variation::default();
                        }
                        let v: [f64; 6] = std::array::from_fn(|k| axes[k].at(u[k]));
                        let td = self.td_us.as_ref().map(|a| a.at(u[6]));
                        let mut variation = self.variation(v, td);
                        if let (Some(e), Some(w)) = (&self.each, each_u) {
                            let mut each = EachResonance {
                                len: e.count,
                                ..EachResonance::default()
                            };
                            for k in 0..e.count {
                                each.shift_pct[k] = e.shift_pct.at(w[2 * k]);
                                each.damping_factor[k] = e.damping_factor.at(w[2 * k + 1]);
                            }
                            variation.each = each;
                        }
                        variation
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

/// The base drive of a family file: the default drive, or its `base` file (relative to
/// `dir`).
fn base_drive(f: &FamilyFile, dir: Option<&Path>) -> Result<DriveConfig, FamilyError> {
    match &f.base {
        None => Ok(DriveConfig::default()),
        Some(p) => {
            let p = match dir {
                Some(d) => config_file::rebase(d, p),
                None => p.clone(),
            };
            DriveConfig::load(&p).map_err(FamilyError::Base)
        }
    }
}

fn invalid(field: &str, reason: impl Into<String>) -> FamilyError {
    FamilyError::Invalid {
        field: field.to_owned(),
        reason: reason.into(),
    }
}

/// The expansion and its keys: a grid has none of the random draw's keys, a random
/// family needs `samples` and `seed`.
fn expansion_of(f: &FamilyFile) -> Result<Expansion, FamilyError> {
    match f.expansion {
        ExpansionKind::Grid => {
            for (key, given) in [
                ("samples", f.samples.is_some()),
                ("seed", f.seed.is_some()),
                ("include_nominal", f.include_nominal.is_some()),
                (
                    "each_resonance_shift_pct",
                    f.each_resonance_shift_pct.is_some(),
                ),
                (
                    "each_resonance_damping_factor",
                    f.each_resonance_damping_factor.is_some(),
                ),
            ] {
                if given {
                    return Err(invalid(key, "only for `expansion = \"random\"`"));
                }
            }
            Ok(Expansion::Grid)
        }
        ExpansionKind::Random => {
            let samples = f.samples.ok_or_else(|| {
                invalid(
                    "samples",
                    "missing: a random family needs `samples` (members to draw)",
                )
            })?;
            if samples == 0 || samples as usize > MAX_MEMBERS {
                return Err(out_of_range(
                    "samples",
                    f64::from(samples),
                    format!("1 ..= {MAX_MEMBERS}"),
                ));
            }
            let seed = f.seed.ok_or_else(|| {
                invalid(
                    "seed",
                    "missing: a random family needs `seed` (the draw repeats with it)",
                )
            })?;
            Ok(Expansion::Random {
                samples,
                seed,
                include_nominal: f.include_nominal.unwrap_or(true),
            })
        }
    }
}

/// The Td axis: 0 <= Td < Ts of the base drive.
fn td_axis(f: &FamilyFile, base: &DriveConfig) -> Result<Option<Axis>, FamilyError> {
    let Some(a) = &f.td_us else {
        return Ok(None);
    };
    let ts_us = base.timing.ts_s * 1e6;
    // Td < Ts strictly; the upper end is checked against the base drive's Ts.
    let t = axis(
        "td_us",
        Some(a),
        0.0,
        (0.0, ts_us),
        "µs",
        false,
        f.expansion,
    )?;
    if t.max >= ts_us {
        return Err(out_of_range(
            "td_us.max",
            t.max,
            format!("< Ts = {ts_us} µs of the base drive"),
        ));
    }
    Ok(Some(t))
}

/// The one-by-one axes (random families only, see [`expansion_of`]): `None` when neither
/// is given; the base drive must have at most [`MAX_EACH`] resonances.
fn each_axes(f: &FamilyFile, base: &DriveConfig) -> Result<Option<EachAxes>, FamilyError> {
    if f.each_resonance_shift_pct.is_none() && f.each_resonance_damping_factor.is_none() {
        return Ok(None);
    }
    let count = resonance_count(base);
    if count > MAX_EACH {
        return Err(invalid(
            "each_resonance_shift_pct",
            format!(
                "the base drive has {count} resonances and flexible modes; one by one, at most {MAX_EACH}"
            ),
        ));
    }
    let kind = f.expansion;
    Ok(Some(EachAxes {
        count,
        shift_pct: axis(
            "each_resonance_shift_pct",
            f.each_resonance_shift_pct.as_ref(),
            0.0,
            (-MAX_SHIFT_PCT, MAX_SHIFT_PCT),
            "%",
            false,
            kind,
        )?,
        damping_factor: axis(
            "each_resonance_damping_factor",
            f.each_resonance_damping_factor.as_ref(),
            1.0,
            DAMPING_FACTOR_RANGE,
            "(factor)",
            true,
            kind,
        )?,
    }))
}
