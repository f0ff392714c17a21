//! Validation of a [`DriveConfig`] into the continuous model the drive is built from.
//!
//! The checks name each field by its dotted TOML path; the numbers are converted here
//! once (Hz → rad/s, nm → µm, rpm → Hz, degrees → radians).

use std::f64::consts::PI;
use std::path::Path;

use nalgebra::{Complex, DMatrix};

use crate::config::{DriveConfig, ModeConfig, NrroConfig, RroConfig};
use crate::error::DriveModelError;
use crate::zoh::{self, Block, Segment};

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

fn finish_actuator(
    name: &str,
    limit_v: f64,
    blocks: Vec<Block>,
    notches: Vec<Notch>,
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
    Ok(ActuatorModel {
        limit_v,
        blocks,
        notches,
    })
}

impl DriveModel {
    pub fn from_config(cfg: &DriveConfig) -> Result<Self, DriveModelError> {
        let ts_s = positive("timing.ts_s", cfg.timing.ts_s)?;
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
        let vcm = finish_actuator("vcm", limit, blocks, notches)?;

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
        let pzt = finish_actuator("pzt", limit, blocks, notches)?;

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
