//! Validation of a [`DriveConfig`] into the continuous model the drive is built from.
//!
//! The checks name each field by its dotted TOML path; the numbers are converted here
//! once (Hz → rad/s, nm → µm, rpm → Hz, degrees → radians).
//!
//! Longer than this project's ~600 lines (about 700, a third of them tests) on purpose:
//! validation and conversion are one pass over the drive file, field by field, and a
//! split would name every dotted field path in two places.

use std::f64::consts::PI;
use std::path::Path;

use nalgebra::{Complex, DMatrix};

use crate::config::{DriveConfig, ModeConfig, NrroConfig, ResonanceConfig, RroConfig};
use crate::error::DriveModelError;
use crate::protection::Protection;
use crate::zoh::{self, Block, Segment};

impl DriveConfig {
    /// Checks every field (see [`DriveModelError`]); reads the RRO table if one is named.
    /// (Defined beside the model it builds, so that the raw file's module does not
    /// import the model's.)
    pub fn validate(&self) -> Result<(), DriveModelError> {
        DriveModel::from_config(self).map(|_| ())
    }
}

/// Highest accepted spindle speed, rpm (a 1 kHz spindle is far beyond any drive).
const RPM_MAX: f64 = 60_000.0;
/// Accepted DAC resolutions, bits.
const DAC_BITS: std::ops::RangeInclusive<u32> = 1..=24;

/// One compensation notch (s² + 2ζ1 ω s + ω²)/(s² + 2ζ2 ω s + ω²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Notch {
    pub omega_rad_s: f64,
    pub zeta1: f64,
    pub zeta2: f64,
}

impl Notch {
    pub fn response(&self, s: Complex<f64>) -> Complex<f64> {
        let w2 = self.omega_rad_s * self.omega_rad_s;
        (s * s + s * (2.0 * self.zeta1 * self.omega_rad_s) + w2)
            / (s * s + s * (2.0 * self.zeta2 * self.omega_rad_s) + w2)
    }
}

/// One actuator: its parallel blocks, amplifier limit and compensation notches.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ActuatorModel {
    pub limit_v: f64,
    pub blocks: Vec<Block>,
    pub notches: Vec<Notch>,
}

/// The repeatable runout, in µm.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum RroModel {
    Off,
    /// (harmonic frequency in Hz, amplitude in µm, phase in rad).
    Harmonics(Vec<(f64, f64, f64)>),
    /// Spindle frequency in Hz and one value per sector in µm.
    Table {
        rev_hz: f64,
        values_um: Vec<f64>,
    },
}

/// The NRRO shaping filter, already discretized and scaled to the configured std.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct NrroModel {
    /// Per-section transitions, Γ scaled so the stationary std of Σ x₁ is `std_um`.
    pub segments: Vec<Segment>,
    /// Stationary covariance of the stacked state (2n × 2n), for the initial draw.
    pub covariance: DMatrix<f64>,
}

/// A validated drive.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct DriveModel {
    pub ts_s: f64,
    pub td_s: f64,
    pub vcm: ActuatorModel,
    pub pzt: ActuatorModel,
    pub noise_std_um: f64,
    pub adc_step_um: f64,
    pub dac_bits: Option<u32>,
    pub rro: RroModel,
    pub nrro: Option<NrroModel>,
    /// (bias_v, std_v) when enabled.
    pub force: Option<(f64, f64)>,
    /// Crash stops and the amplifier watchdog.
    pub protection: Protection,
}

fn finite(field: &str, v: f64) -> Result<f64, DriveModelError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(DriveModelError::range(field, v, "a finite number"))
    }
}

fn non_negative(field: &str, v: f64) -> Result<f64, DriveModelError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(DriveModelError::range(field, v, "finite and >= 0"))
    }
}

/// The longest sample period, s: u32 nanoseconds, as every node and message carries it.
pub(crate) const MAX_TS_S: f64 = u32::MAX as f64 * 1e-9;
/// The shortest sample period, s: one nanosecond.
pub(crate) const MIN_TS_S: f64 = 1e-9;

fn positive(field: &str, v: f64) -> Result<f64, DriveModelError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(DriveModelError::range(field, v, "finite and > 0"))
    }
}

fn modes(
    name: &str,
    modes: &[ModeConfig],
    notch_damping: f64,
    blocks: &mut Vec<Block>,
    notches: &mut Vec<Notch>,
) -> Result<(), DriveModelError> {
    for (i, m) in modes.iter().enumerate() {
        let f = non_negative(&format!("{name}.modes[{i}].freq_hz"), m.freq_hz)?;
        let zeta = non_negative(&format!("{name}.modes[{i}].damping"), m.damping)?;
        let gain = finite(&format!("{name}.modes[{i}].gain"), m.gain)?;
        let omega = 2.0 * PI * f;
        blocks.push(Block::mode(omega, zeta, gain));
        if f > 0.0 {
            notches.push(Notch {
                omega_rad_s: omega,
                zeta1: zeta,
                zeta2: notch_damping,
            });
        }
    }
    Ok(())
}

/// One resonance in series form, R(s) = (s² + 2ζz ω s + ω²)/(s² + 2ζp ω s + ω²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Resonance {
    pub omega_rad_s: f64,
    pub zeta_p: f64,
    pub zeta_z: f64,
}

impl Resonance {
    fn quadratic(&self, zeta: f64, s: Complex<f64>) -> Complex<f64> {
        let w = self.omega_rad_s;
        s * s + s * (2.0 * zeta * w) + w * w
    }

    fn poles(&self, s: Complex<f64>) -> Complex<f64> {
        self.quadratic(self.zeta_p, s)
    }

    fn zeros(&self, s: Complex<f64>) -> Complex<f64> {
        self.quadratic(self.zeta_z, s)
    }

    fn response(&self, s: Complex<f64>) -> Complex<f64> {
        self.zeros(s) / self.poles(s)
    }

    /// dR/ds = (z' p − z p')/p².
    fn derivative(&self, s: Complex<f64>) -> Complex<f64> {
        let w = self.omega_rad_s;
        let dz = s * 2.0 + 2.0 * self.zeta_z * w;
        let dp = s * 2.0 + 2.0 * self.zeta_p * w;
        let p = self.poles(s);
        (dz * p - self.zeros(s) * dp) / (p * p)
    }
}

fn resonances(
    name: &str,
    cfg: &[ResonanceConfig],
    notch_damping: f64,
    out: &mut Vec<Resonance>,
    notches: &mut Vec<Notch>,
) -> Result<(), DriveModelError> {
    for (i, r) in cfg.iter().enumerate() {
        let f_field = format!("{name}.resonances[{i}].freq_hz");
        let f = positive(&f_field, r.freq_hz)?;
        let field = format!("{name}.resonances[{i}].damping");
        if !(r.damping.is_finite() && (0.0..1.0).contains(&r.damping)) {
            return Err(DriveModelError::range(field, r.damping, "0 <= damping < 1"));
        }
        // The series expansion needs the pole pair to be two distinct roots (its test in
        // `expand_series`); at a vanishing frequency (1e-300 Hz) they round to one double
        // root, which only a block (the rigid body) may have.
        let omega = 2.0 * PI * f;
        if 2.0 * omega * (1.0 - r.damping * r.damping).sqrt() <= 1e-12 * omega.max(1.0) {
            return Err(DriveModelError::range(
                f_field,
                f,
                "a frequency whose two poles are distinct (above about 1e-13 Hz)",
            ));
        }
        let zeta_z = non_negative(
            &format!("{name}.resonances[{i}].zero_damping"),
            r.zero_damping,
        )?;
        out.push(Resonance {
            omega_rad_s: omega,
            zeta_p: r.damping,
            zeta_z,
        });
        notches.push(Notch {
            omega_rad_s: omega,
            zeta1: r.damping,
            zeta2: notch_damping,
        });
    }
    Ok(())
}

/// The two roots of s² + p s + q.
fn roots(p: f64, q: f64) -> [Complex<f64>; 2] {
    let d = Complex::new(p * p - 4.0 * q, 0.0).sqrt();
    [(-p + d) * 0.5, (-p - d) * 0.5]
}

/// Expands (Σ blocks) × Π resonances into parallel blocks (c1 s + c0)/(s² − a22 s − a21),
/// one per block and one per resonance, by partial fractions (the product is strictly
/// proper: every block is, every resonance is biproper). Each block's denominator keeps
/// its poles; each resonance contributes its pole pair. A repeated root (the rigid body
/// s²) is expanded with the derivative of the cover-up term. All the denominators' roots
/// must be distinct from one another.
fn expand_series(
    name: &str,
    has_nominal: bool,
    blocks: &[Block],
    res: &[Resonance],
) -> Result<Vec<Block>, DriveModelError> {
    // (a21, a22) of every denominator s² − a22 s − a21: the blocks', then the resonances'.
    let dens: Vec<(f64, f64)> = blocks
        .iter()
        .map(|b| (b.a[(1, 0)], b.a[(1, 1)]))
        .chain(res.iter().map(|r| {
            (
                -r.omega_rad_s * r.omega_rad_s,
                -2.0 * r.zeta_p * r.omega_rad_s,
            )
        }))
        .collect();
    let all_roots: Vec<[Complex<f64>; 2]> =
        dens.iter().map(|&(a21, a22)| roots(-a22, -a21)).collect();
    let label = |j: usize| match (j, has_nominal) {
        (0, true) => "nominal".to_owned(),
        _ if j < blocks.len() => format!("modes[{}]", j - usize::from(has_nominal)),
        _ => format!("resonances[{}]", j - blocks.len()),
    };
    for (i, ri) in all_roots.iter().enumerate() {
        for (j, rj) in all_roots.iter().enumerate().skip(i + 1) {
            for a in ri {
                for b in rj {
                    let scale = a.norm().max(b.norm()).max(1.0);
                    if (a - b).norm() <= 1e-9 * scale {
                        return Err(DriveModelError::invalid(
                            name,
                            format!(
                                "{name}.{} and {name}.{} share a pole at {a} rad/s: a series resonance needs poles distinct from every other part's",
                                label(i),
                                label(j)
                            ),
                        ));
                    }
                }
            }
        }
    }
    let product = |s: Complex<f64>, skip: Option<usize>| {
        res.iter()
            .enumerate()
            .filter(|(k, _)| Some(*k) != skip)
            .fold(Complex::new(1.0, 0.0), |acc, (_, r)| acc * r.response(s))
    };
    let mut out = Vec::with_capacity(dens.len());
    for (j, (&(a21, a22), [r1, r2])) in dens.iter().zip(&all_roots).enumerate() {
        // H(s) = G(s)·d_j(s) at the roots of d_j (the other terms vanish there).
        let h = |s: Complex<f64>| {
            if j < blocks.len() {
                blocks[j].numerator(s) * product(s, None)
            } else {
                let i = j - blocks.len();
                let rest: Complex<f64> = blocks.iter().map(|b| b.response(s)).sum();
                rest * res[i].zeros(s) * product(s, Some(i))
            }
        };
        let (c0, c1) = if (r1 - r2).norm() > 1e-12 * r1.norm().max(1.0) {
            let c1 = (h(*r1) - h(*r2)) / (r1 - r2);
            (h(*r1) - c1 * r1, c1)
        } else {
            // Repeated root of a block's denominator: c1 = H'(r), and H' = (n_j ΠR)' there.
            let r = *r1;
            // Only a block (the rigid body s²) may have a double root; `resonances`
            // refuses a resonance whose two poles round to one.
            let Some(b) = blocks.get(j) else {
                return Err(DriveModelError::invalid(
                    format!("{name}.{}", label(j)),
                    "its two poles round to one double pole: raise freq_hz",
                ));
            };
            let d_product: Complex<f64> = (0..res.len())
                .map(|k| res[k].derivative(r) * product(r, Some(k)))
                .sum();
            let c1 =
                Complex::new(b.b[1] * b.c[1], 0.0) * product(r, None) + b.numerator(r) * d_product;
            (h(r) - c1 * r, c1)
        };
        out.push(Block::with_zero(a21, a22, c0.re, c1.re));
    }
    Ok(out)
}

fn finish_actuator(
    name: &str,
    limit_v: f64,
    has_nominal: bool,
    blocks: Vec<Block>,
    notches: Vec<Notch>,
    res: &[Resonance],
) -> Result<ActuatorModel, DriveModelError> {
    if blocks.is_empty() {
        return Err(DriveModelError::invalid(
            name,
            format!("no dynamics: give `{name}.nominal` or at least one `[[{name}.modes]]`"),
        ));
    }
    if blocks.iter().all(|b| b.b[1] == 0.0) {
        return Err(DriveModelError::invalid(
            name,
            "every gain is zero: the actuator would not move the head (need at least one non-zero gain)",
        ));
    }
    let blocks = if res.is_empty() {
        blocks
    } else {
        expand_series(name, has_nominal, &blocks, res)?
    };
    Ok(ActuatorModel {
        limit_v,
        blocks,
        notches,
    })
}

impl DriveModel {
    pub fn from_config(cfg: &DriveConfig) -> Result<Self, DriveModelError> {
        let ts_s = positive("timing.ts_s", cfg.timing.ts_s)?;
        // The nodes carry Ts as u32 nanoseconds: a shorter period rounds to 0 ns (and
        // the analysis of the run refuses it), a longer one (1e300 s) only overflows the
        // discretization into a stranger error about another field.
        if !(MIN_TS_S..=MAX_TS_S).contains(&ts_s) {
            return Err(DriveModelError::range(
                "timing.ts_s",
                ts_s,
                format!("{MIN_TS_S} ..= {MAX_TS_S} s (u32 nanoseconds)"),
            ));
        }
        let td_s = cfg.timing.td_s;
        if !(td_s.is_finite() && td_s >= 0.0 && td_s < ts_s) {
            return Err(DriveModelError::range(
                "timing.td_s",
                td_s,
                format!("0 <= td_s < ts_s = {ts_s}"),
            ));
        }

        // VCM.
        let limit = positive("vcm.amplifier_limit_v", cfg.vcm.amplifier_limit_v)?;
        let nd = positive("vcm.notch_damping", cfg.vcm.notch_damping)?;
        let mut blocks = Vec::new();
        let mut notches = Vec::new();
        if let Some(n) = &cfg.vcm.nominal {
            let b1 = finite("vcm.nominal.b1", n.b1)?;
            blocks.push(Block::mode(0.0, 0.0, b1));
        }
        modes("vcm", &cfg.vcm.modes, nd, &mut blocks, &mut notches)?;
        let mut res = Vec::new();
        resonances("vcm", &cfg.vcm.resonances, nd, &mut res, &mut notches)?;
        let vcm = finish_actuator(
            "vcm",
            limit,
            cfg.vcm.nominal.is_some(),
            blocks,
            notches,
            &res,
        )?;

        // PZT.
        let limit = positive("pzt.amplifier_limit_v", cfg.pzt.amplifier_limit_v)?;
        let nd = positive("pzt.notch_damping", cfg.pzt.notch_damping)?;
        let mut blocks = Vec::new();
        let mut notches = Vec::new();
        if let Some(n) = &cfg.pzt.nominal {
            let a1 = finite("pzt.nominal.a1", n.a1)?;
            let a2 = finite("pzt.nominal.a2", n.a2)?;
            let b2 = finite("pzt.nominal.b2", n.b2)?;
            blocks.push(Block::companion(a1, a2, b2));
        }
        modes("pzt", &cfg.pzt.modes, nd, &mut blocks, &mut notches)?;
        let mut res = Vec::new();
        resonances("pzt", &cfg.pzt.resonances, nd, &mut res, &mut notches)?;
        let pzt = finish_actuator(
            "pzt",
            limit,
            cfg.pzt.nominal.is_some(),
            blocks,
            notches,
            &res,
        )?;

        let noise_std_um = non_negative("sensor.noise_std_nm", cfg.sensor.noise_std_nm)? * 1e-3;
        let adc_step_um = non_negative("sensor.adc_step_nm", cfg.sensor.adc_step_nm)? * 1e-3;
        if !DAC_BITS.contains(&cfg.dac.bits) {
            return Err(DriveModelError::range(
                "dac.bits",
                cfg.dac.bits as f64,
                format!("{}..={}", DAC_BITS.start(), DAC_BITS.end()),
            ));
        }
        let dac_bits = cfg.dac.enabled.then_some(cfg.dac.bits);

        let rro = rro_model(&cfg.disturbance.rro)?;
        let nrro = nrro_model(&cfg.disturbance.nrro, ts_s)?;

        let f = &cfg.disturbance.vcm_force;
        let bias_v = finite("disturbance.vcm_force.bias_v", f.bias_v)?;
        let std_v = non_negative("disturbance.vcm_force.std_v", f.std_v)?;
        let force = f.enabled.then_some((bias_v, std_v));
        let protection = Protection::from_config(&cfg.protection, vcm.limit_v)?;

        Ok(DriveModel {
            ts_s,
            td_s,
            vcm,
            pzt,
            noise_std_um,
            adc_step_um,
            dac_bits,
            rro,
            nrro,
            force,
            protection,
        })
    }
}

fn rro_model(cfg: &RroConfig) -> Result<RroModel, DriveModelError> {
    let rpm = cfg.rpm;
    if !(rpm.is_finite() && rpm > 0.0 && rpm <= RPM_MAX) {
        return Err(DriveModelError::range(
            "disturbance.rro.rpm",
            rpm,
            format!("0 < rpm <= {RPM_MAX}"),
        ));
    }
    let rev_hz = rpm / 60.0;
    let mut harmonics = Vec::with_capacity(cfg.harmonics.len());
    for (i, h) in cfg.harmonics.iter().enumerate() {
        if h.harmonic == 0 {
            return Err(DriveModelError::range(
                format!("disturbance.rro.harmonics[{i}].harmonic"),
                0.0,
                "an integer >= 1",
            ));
        }
        let a = non_negative(
            &format!("disturbance.rro.harmonics[{i}].amplitude_nm"),
            h.amplitude_nm,
        )?;
        let p = finite(
            &format!("disturbance.rro.harmonics[{i}].phase_deg"),
            h.phase_deg,
        )?;
        harmonics.push((h.harmonic as f64 * rev_hz, a * 1e-3, p.to_radians()));
    }
    let table = match &cfg.table_csv {
        Some(path) => {
            if !harmonics.is_empty() {
                return Err(DriveModelError::invalid(
                    "disturbance.rro",
                    "give either `harmonics` or `table_csv`, not both",
                ));
            }
            Some(read_rro_table(path)?)
        }
        None => None,
    };
    if !cfg.enabled {
        return Ok(RroModel::Off);
    }
    Ok(match table {
        Some(values_um) => RroModel::Table { rev_hz, values_um },
        None => RroModel::Harmonics(harmonics),
    })
}

/// Reads the per-revolution table: one value in nm per line, optional `rro_nm` header,
/// `#` comments and blank lines ignored; returns the values in µm.
pub(crate) fn read_rro_table(path: &Path) -> Result<Vec<f64>, DriveModelError> {
    let text = std::fs::read_to_string(path).map_err(|source| DriveModelError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |line: usize, reason: String| DriveModelError::RroTable {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let mut values = Vec::new();
    let mut lines = 0;
    let mut seen_content = false;
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        lines = line;
        let cell = raw.trim();
        if cell.is_empty() || cell.starts_with('#') {
            continue;
        }
        let first = !seen_content;
        seen_content = true;
        if first && cell == "rro_nm" {
            continue;
        }
        if cell.contains(',') {
            return Err(bad(
                line,
                format!("`{cell}`: expected one value (nm) per line"),
            ));
        }
        let v: f64 = cell
            .parse()
            .map_err(|_| bad(line, format!("`{cell}` is not a number (nm)")))?;
        if !v.is_finite() {
            return Err(bad(line, format!("{v} is not finite")));
        }
        values.push(v * 1e-3);
    }
    if values.len() < 2 {
        return Err(bad(
            lines.max(1),
            format!("{} value(s); at least 2 sectors are needed", values.len()),
        ));
    }
    Ok(values)
}

fn nrro_model(cfg: &NrroConfig, ts_s: f64) -> Result<Option<NrroModel>, DriveModelError> {
    let std_um = non_negative("disturbance.nrro.std_nm", cfg.std_nm)? * 1e-3;
    let mut blocks = Vec::with_capacity(cfg.sections.len());
    for (i, s) in cfg.sections.iter().enumerate() {
        let f = positive(
            &format!("disturbance.nrro.sections[{i}].freq_hz"),
            s.freq_hz,
        )?;
        let zeta = positive(
            &format!("disturbance.nrro.sections[{i}].damping"),
            s.damping,
        )?;
        let w = finite(&format!("disturbance.nrro.sections[{i}].weight"), s.weight)?;
        let omega = 2.0 * PI * f;
        blocks.push(Block::mode(omega, zeta, w * omega * omega));
    }
    if !cfg.enabled || std_um == 0.0 {
        return Ok(None);
    }
    if blocks.is_empty() {
        return Err(DriveModelError::invalid(
            "disturbance.nrro.sections",
            "no shaping section: give at least one `[[disturbance.nrro.sections]]` (or std_nm = 0)",
        ));
    }
    let segments: Vec<Segment> = blocks.iter().map(|b| zoh::zoh(b, ts_s)).collect();
    let n = 2 * segments.len();
    let mut phi = DMatrix::zeros(n, n);
    let mut gamma = DMatrix::zeros(n, 1);
    for (i, s) in segments.iter().enumerate() {
        phi.view_mut((2 * i, 2 * i), (2, 2)).copy_from(&s.phi);
        gamma.view_mut((2 * i, 0), (2, 1)).copy_from(&s.gamma);
    }
    let p = zoh::stationary_covariance(&phi, &gamma).ok_or_else(|| {
        DriveModelError::invalid(
            "disturbance.nrro.sections",
            "the shaping filter has no stationary variance (discretized filter not stable)",
        )
    })?;
    let var_unit: f64 = (0..segments.len())
        .flat_map(|i| (0..segments.len()).map(move |j| (i, j)))
        .map(|(i, j)| p[(2 * i, 2 * j)])
        .sum();
    if var_unit.is_nan() || var_unit <= 0.0 {
        return Err(DriveModelError::invalid(
            "disturbance.nrro.sections",
            "the weights give zero output variance (need a non-zero total weight)",
        ));
    }
    let scale = std_um / var_unit.sqrt();
    let segments = segments
        .into_iter()
        .map(|s| Segment {
            phi: s.phi,
            gamma: s.gamma * scale,
        })
        .collect();
    Ok(Some(NrroModel {
        segments,
        covariance: p * (scale * scale),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s_at(f_hz: f64) -> Complex<f64> {
        Complex::new(0.0, 2.0 * PI * f_hz)
    }

    #[test]
    fn the_series_expansion_equals_the_product_it_expands() {
        // Rigid body (a repeated root at 0), an overdamped real-pole block, a lightly damped
        // parallel mode and three series resonances, one of them with zeros less damped
        // than its poles (an anti-resonance dip): the parallel blocks' sum equals
        // (Σ parts) × Π R at every frequency to 1e-9 relative (rounding of the roots).
        let parts = [
            Block::mode(0.0, 0.0, 1.7e8),
            Block::mode(2.0 * PI * 3000.0, 1.5, 2e8),
            Block::mode(2.0 * PI * 11_000.0, 0.02, -4e7),
        ];
        let res = [
            Resonance {
                omega_rad_s: 2.0 * PI * 4200.0,
                zeta_p: 0.004,
                zeta_z: 0.05,
            },
            Resonance {
                omega_rad_s: 2.0 * PI * 7000.0,
                zeta_p: 0.3,
                zeta_z: 0.01,
            },
            Resonance {
                omega_rad_s: 2.0 * PI * 30_000.0,
                zeta_p: 0.0,
                zeta_z: 0.2,
            },
        ];
        let blocks = expand_series("vcm", false, &parts, &res).unwrap();
        assert_eq!(blocks.len(), parts.len() + res.len());
        for i in 0..=300 {
            let f = 10.0 * 4000.0_f64.powf(f64::from(i) / 300.0);
            if (f / 30_000.0 - 1.0).abs() < 1e-3 {
                continue; // the undamped 30 kHz pole itself
            }
            let s = s_at(f);
            let want: Complex<f64> = parts.iter().map(|b| b.response(s)).sum::<Complex<f64>>()
                * res.iter().map(|r| r.response(s)).product::<Complex<f64>>();
            let got: Complex<f64> = blocks.iter().map(|b| b.response(s)).sum();
            assert!(
                (got - want).norm() <= 1e-9 * want.norm(),
                "{f} Hz: {got} vs {want}"
            );
        }
    }

    #[test]
    fn a_resonance_with_equal_pole_and_zero_damping_vanishes() {
        // R = 1: the expansion keeps the parts and gives the resonance a zero residue.
        let parts = [Block::companion(-1.0e9, -3.1e4, 4.3e8)];
        let res = [Resonance {
            omega_rad_s: 2.0 * PI * 6800.0,
            zeta_p: 0.01,
            zeta_z: 0.01,
        }];
        let blocks = expand_series("pzt", true, &parts, &res).unwrap();
        for f in [100.0, 5000.0, 6800.0, 15_000.0] {
            let s = s_at(f);
            let want = parts[0].response(s);
            let got: Complex<f64> = blocks.iter().map(|b| b.response(s)).sum();
            assert!((got - want).norm() <= 1e-9 * want.norm(), "{f} Hz");
        }
        assert!(blocks[1].c.norm() <= 1e-9 * blocks[0].c.norm());
    }
}
