//! One member's variation around the base drive, and the axes it is drawn from.

use serde::Serialize;

use crate::config::DriveConfig;
use crate::error::DriveModelError;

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
    pub(super) fn fixed(v: f64, geometric: bool) -> Self {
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

/// Most resonances a family varies one by one ([`EachResonance`]): the series resonances
/// and flexible modes of both actuators together (the default drive has 3).
pub const MAX_EACH: usize = 8;

/// What a member changes in each resonance on its own, on top of the common and
/// per-actuator shift and the common damping factor: slot `i` is the i-th resonance in the
/// order VCM series resonances, VCM flexible modes, PZT series resonances, PZT flexible
/// modes. `len` is 0 (nothing varied one by one) or the base drive's resonance count.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct EachResonance {
    /// How many slots are in use (0 ..= [`MAX_EACH`]).
    pub len: usize,
    /// Further frequency shift of each resonance, percent (adds to its actuator's).
    pub shift_pct: [f64; MAX_EACH],
    /// Further factor on each resonance's pole damping (multiplies the common one).
    pub damping_factor: [f64; MAX_EACH],
}

impl Default for EachResonance {
    fn default() -> Self {
        Self {
            len: 0,
            shift_pct: [0.0; MAX_EACH],
            damping_factor: [1.0; MAX_EACH],
        }
    }
}

impl EachResonance {
    /// The slots in use: (shift %, damping factor) per resonance.
    pub fn iter(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.shift_pct[..self.len]
            .iter()
            .copied()
            .zip(self.damping_factor[..self.len].iter().copied())
    }

    /// Slot `i` (0 shift, factor 1 beyond `len`).
    fn at(&self, i: usize) -> (f64, f64) {
        if i < self.len {
            (self.shift_pct[i], self.damping_factor[i])
        } else {
            (0.0, 1.0)
        }
    }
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
    /// What each resonance changes on its own (nothing for most families).
    pub each: EachResonance,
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
            each: EachResonance::default(),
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
        for (i, (shift, factor)) in self.each.iter().enumerate() {
            write!(f, ", resonance {i} {shift:+} % ×{factor}")?;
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
        let zf = self.resonance_damping_factor;
        let vg = 1.0 + self.vcm_gain_pct / 100.0;
        let pg = 1.0 + self.pzt_gain_pct / 100.0;
        // Slot order of `each`: VCM resonances, VCM flexible modes, PZT resonances, PZT
        // flexible modes. A factor of exactly 1 (a shift of exactly 0) leaves a value's
        // bits alone, so the nominal member is the base drive bit for bit.
        let mut slot = 0;
        let mut next = |actuator_shift_pct: f64| {
            let (shift, factor) = self.each.at(slot);
            slot += 1;
            (1.0 + (actuator_shift_pct + shift) / 100.0, zf * factor)
        };
        for r in &mut d.vcm.resonances {
            let (f, z) = next(self.vcm_resonance_shift_pct);
            r.freq_hz *= f;
            r.damping *= z;
        }
        for m in d.vcm.modes.iter_mut().filter(|m| m.freq_hz > 0.0) {
            let (f, z) = next(self.vcm_resonance_shift_pct);
            m.freq_hz *= f;
            m.damping *= z;
        }
        for r in &mut d.pzt.resonances {
            let (f, z) = next(self.pzt_resonance_shift_pct);
            r.freq_hz *= f;
            r.damping *= z;
        }
        for m in d.pzt.modes.iter_mut().filter(|m| m.freq_hz > 0.0) {
            let (f, z) = next(self.pzt_resonance_shift_pct);
            m.freq_hz *= f;
            m.damping *= z;
        }
        for m in d.vcm.modes.iter_mut() {
            m.gain *= vg;
        }
        if let Some(n) = d.vcm.nominal.as_mut() {
            n.b1 *= vg;
        }
        for m in d.pzt.modes.iter_mut() {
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

/// How many resonances of `drive` a family varies one by one: its series resonances and
/// flexible (> 0 Hz) modes, both actuators.
pub fn resonance_count(drive: &DriveConfig) -> usize {
    let flexible =
        |modes: &[crate::config::ModeConfig]| modes.iter().filter(|m| m.freq_hz > 0.0).count();
    drive.vcm.resonances.len()
        + flexible(&drive.vcm.modes)
        + drive.pzt.resonances.len()
        + flexible(&drive.pzt.modes)
}
