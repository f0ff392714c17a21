//! The drive description as it is written in TOML: raw serde structs, their defaults (the
//! paper's drive) and loading. Validation into the model lives in [`crate::model`].
//!
//! Every struct denies unknown fields, so a misspelt key is an error naming the key, and
//! every field without a documented default is required, so a forgotten key is an error
//! naming the key too. `crates/plant-node/drives/paper.toml` is [`DriveConfig::default`]
//! written out with a comment on every field.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::DriveModelError;

/// A complete drive: timing, both actuators, sensor, DAC and disturbances.
///
/// `Default` is the drive of the paper (PAPER-NOTES.md, eq. 2–7) with reconstructed
/// resonances and disturbance amplitudes (see the field docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveConfig {
    /// Sample period and computation delay.
    pub timing: TimingConfig,
    /// Voice-coil motor (coarse stage).
    pub vcm: VcmConfig,
    /// Piezo-electric micro-actuator (fine stage).
    pub pzt: PztConfig,
    /// Position sensor (the servo-sector demodulator).
    pub sensor: SensorConfig,
    /// Optional quantization of both commands by the DAC.
    pub dac: DacConfig,
    /// Runout and force disturbances.
    pub disturbance: DisturbanceConfig,
}

/// `[timing]`: the sampling of the servo loop.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimingConfig {
    /// Sample period Ts, s (> 0). Default 25e-6 (40 kHz, the paper's DSP rate).
    pub ts_s: f64,
    /// Computation delay Td, s, 0 <= Td < Ts: the command computed for sample k acts from
    /// t_k + Td; the previous command is held on [t_k, t_k + Td). Default 10e-6.
    pub td_s: f64,
}

/// One lightly damped (or rigid-body) mode: G(s) = gain / (s² + 2 ζ ω s + ω²), ω = 2π freq_hz.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeConfig {
    /// Natural frequency, Hz (>= 0; 0 with damping 0 is the rigid body 1/s²). Frequencies
    /// above the Nyquist frequency are accepted: the exact discretization aliases them as a
    /// real sampler would.
    pub freq_hz: f64,
    /// Damping ratio ζ (>= 0).
    pub damping: f64,
    /// Modal gain κ, µm/(V·s²) (the numerator of the mode).
    pub gain: f64,
}

/// The paper's nominal VCM: a double integrator b1/s² (eq. 2–3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VcmNominalConfig {
    /// Rigid-body gain b1, µm/(V·s²). Paper: 1.7e8.
    pub b1: f64,
}

/// The paper's nominal PZT: b2/(s² − a2 s − a1) (eq. 4–5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PztNominalConfig {
    /// a1, 1/s² (the stiffness term of A2 = [[0,1],[a1,a2]]). Paper: −1.0e9.
    pub a1: f64,
    /// a2, 1/s (the damping term). Paper: −3.1e4.
    pub a2: f64,
    /// b2, µm/(V·s²). Paper: 4.3e8 (DC gain b2/−a1 = 0.43 µm/V).
    pub b2: f64,
}

/// `[vcm]`: the coarse actuator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VcmConfig {
    /// VCM driver output limit, V (> 0); commands are clipped to ±this. Default 3.5.
    pub amplifier_limit_v: f64,
    /// ζ2 of the compensation notches used by `bode --compensated` (> 0). Default 0.05,
    /// the same as the controller's default VCM notch in crates/servo-node.
    pub notch_damping: f64,
    /// Optional nominal part b1/s².
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nominal: Option<VcmNominalConfig>,
    /// Parallel modes (may include the rigid body as a 0 Hz mode).
    #[serde(default)]
    pub modes: Vec<ModeConfig>,
}

/// `[pzt]`: the fine actuator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PztConfig {
    /// PZT amplifier output limit, V (> 0); commands are clipped to ±this. Default 1.5.
    pub amplifier_limit_v: f64,
    /// ζ2 of the compensation notches used by `bode --compensated` (> 0). Default 0.05,
    /// the same as the controller's default PZT notches in crates/servo-node.
    pub notch_damping: f64,
    /// Optional nominal part b2/(s² − a2 s − a1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nominal: Option<PztNominalConfig>,
    /// Parallel modes.
    #[serde(default)]
    pub modes: Vec<ModeConfig>,
}

/// `[sensor]`: y_meas = round_to_step(y − d + noise).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Standard deviation of the white Gaussian measurement noise, nm (>= 0; 0 = off).
    /// Default 3 (calibrated against the paper's track-following PES, see launch).
    pub noise_std_nm: f64,
    /// ADC quantization step, nm (>= 0; 0 = off): the measurement is rounded to the
    /// nearest multiple. Default 1.
    pub adc_step_nm: f64,
}

/// `[dac]`: quantization of both commands over their amplifier ranges.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DacConfig {
    /// Whether commands are quantized. Default false.
    pub enabled: bool,
    /// Resolution, bits (1..=24): step = 2·limit / 2^bits, codes −2^(bits−1) ..= 2^(bits−1) − 1.
    /// Checked even when disabled. Default 16.
    pub bits: u32,
}

/// `[disturbance]`: what moves the track under the head, and a force on the VCM.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceConfig {
    /// Repeatable runout (locked to the spindle).
    pub rro: RroConfig,
    /// Non-repeatable runout (coloured noise).
    pub nrro: NrroConfig,
    /// Force disturbance at the VCM input (bias plus white noise).
    pub vcm_force: VcmForceConfig,
}

/// One RRO harmonic: amplitude_nm · sin(2π · harmonic · f_spindle · t + phase).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RroHarmonicConfig {
    /// Harmonic number of the spindle frequency (>= 1).
    pub harmonic: u32,
    /// Amplitude, nm (>= 0).
    pub amplitude_nm: f64,
    /// Phase at t = 0, degrees.
    pub phase_deg: f64,
}

/// `[disturbance.rro]`: repeatable runout, either harmonics or a per-revolution table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RroConfig {
    /// Whether the RRO is added to the runout d.
    pub enabled: bool,
    /// Spindle speed, rpm (0 < rpm <= 60000). Default 7200 (120 Hz).
    pub rpm: f64,
    /// Harmonics of the spindle frequency. Must be empty when `table_csv` is given.
    #[serde(default)]
    pub harmonics: Vec<RroHarmonicConfig>,
    /// A per-revolution table instead of harmonics: a CSV file with one value (nm) per
    /// servo sector, one per line, optional header line `rro_nm`, lines starting with `#`
    /// ignored; at least 2 values. It is read when the drive is validated; it is
    /// interpolated linearly and periodically at the sample instants from the rotation
    /// angle. A relative path is relative to the TOML file's directory when the config is
    /// loaded with [`DriveConfig::load`] (which stores the resolved path here), and to the
    /// working directory otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table_csv: Option<PathBuf>,
}

/// One shaping section of the NRRO filter: weight · ω² / (s² + 2 ζ ω s + ω²).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NrroSectionConfig {
    /// Corner (or resonance) frequency, Hz (> 0).
    pub freq_hz: f64,
    /// Damping ratio (> 0, so the stationary variance exists): 0.707 is a second-order
    /// Butterworth low-pass, small values a resonant peak.
    pub damping: f64,
    /// Relative weight of this section (finite; the sum is rescaled to `std_nm`).
    pub weight: f64,
}

/// `[disturbance.nrro]`: unit white Gaussian noise per sample through the sum of the
/// sections (all driven by the same noise, each ZOH-discretized exactly like the plant),
/// scaled so that the stationary standard deviation is exactly `std_nm`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NrroConfig {
    /// Whether the NRRO is added to the runout d.
    pub enabled: bool,
    /// Stationary standard deviation, nm (>= 0).
    pub std_nm: f64,
    /// Shaping sections, in parallel (at least one when enabled).
    pub sections: Vec<NrroSectionConfig>,
}

/// `[disturbance.vcm_force]`: bias_v + std_v · white noise added to the VCM input after
/// the amplifier clip (a force, expressed in equivalent volts; held over each sample).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VcmForceConfig {
    /// Whether the force acts. Default false.
    pub enabled: bool,
    /// Constant part, V (e.g. flex-cable bias).
    pub bias_v: f64,
    /// Standard deviation of the white part, V (>= 0).
    pub std_v: f64,
}

/// Modal gain of the reconstructed 8.8 kHz PZT mode: chosen so the static contributions of
/// the two PZT modes cancel, −1.5e7 · (8800/6800)² (RECONSTRUCTED, not in the paper).
fn pzt_mode_2_gain() -> f64 {
    -1.5e7 * (8800.0_f64 / 6800.0).powi(2)
}

impl Default for DriveConfig {
    /// The paper's drive. The nominal parts are the paper's (eq. 2–7); the resonances'
    /// frequencies are the paper's (§II-A) but their damping and gains are RECONSTRUCTED
    /// (not printed in the paper); the disturbance amplitudes are placeholders calibrated
    /// against the paper's track-following PES, see launch.
    fn default() -> Self {
        DriveConfig {
            timing: TimingConfig {
                ts_s: 25e-6,
                td_s: 10e-6,
            },
            vcm: VcmConfig {
                amplifier_limit_v: 3.5,
                notch_damping: 0.05,
                nominal: Some(VcmNominalConfig { b1: 1.7e8 }),
                // RECONSTRUCTED: 4.2 kHz is the paper's; ζ and gain are not printed. The
                // damping is light (0.4 %) so that a notch of ζ2 = 0.05 both removes the
                // mode by 22 dB and costs the 1.2 kHz VCM loop little phase: a wide notch
                // (ζ2 = 0.25) slowed the proposed seeks by 0.2–0.3 ms (see launch).
                modes: vec![ModeConfig {
                    freq_hz: 4200.0,
                    damping: 0.004,
                    gain: -3.4e7,
                }],
            },
            pzt: PztConfig {
                amplifier_limit_v: 1.5,
                notch_damping: 0.05,
                nominal: Some(PztNominalConfig {
                    a1: -1.0e9,
                    a2: -3.1e4,
                    b2: 4.3e8,
                }),
                // RECONSTRUCTED: 6.8 and 8.8 kHz are the paper's; ζ and gains are chosen
                // so the two modes' DC contributions cancel (PZT DC gain stays 0.43 µm/V),
                // the peaks stand about 11 dB and 16 dB over the nominal part, and a
                // narrow notch (ζ2 = 0.05) removes them without costing the 5.3 kHz PZT
                // loop the tens of degrees a wide one does.
                modes: vec![
                    ModeConfig {
                        freq_hz: 6800.0,
                        damping: 0.004,
                        gain: 1.5e7,
                    },
                    ModeConfig {
                        freq_hz: 8800.0,
                        damping: 0.004,
                        gain: pzt_mode_2_gain(),
                    },
                ],
            },
            // Calibrated against the paper's track-following PES, see launch.
            sensor: SensorConfig {
                noise_std_nm: 3.0,
                adc_step_nm: 1.0,
            },
            dac: DacConfig {
                enabled: false,
                bits: 16,
            },
            disturbance: DisturbanceConfig {
                // Calibrated against the paper's track-following PES, see launch.
                rro: RroConfig {
                    enabled: true,
                    rpm: 7200.0,
                    harmonics: DEFAULT_RRO_NM
                        .iter()
                        .zip(DEFAULT_RRO_PHASE_DEG)
                        .enumerate()
                        .map(|(i, (&amplitude_nm, phase_deg))| RroHarmonicConfig {
                            harmonic: i as u32 + 1,
                            amplitude_nm,
                            phase_deg,
                        })
                        .collect(),
                    table_csv: None,
                },
                // RECONSTRUCTED and calibrated against the paper's track following
                // (`launch paper`): with these, VCM-only PES 3σ is 167 nm (paper 167.1) and
                // both stages lower it by about 19 % (paper 14 %). A broadband part
                // (Butterworth low-pass at 1.5 kHz) plus a band near 4 kHz (air-flow
                // excitation of the arm and disk, which a real drive's NRRO shows); the
                // 4 kHz band is above the dual-stage crossover, where the dual stage is
                // slightly worse (the paper's waterbed), and sets the improvement.
                nrro: NrroConfig {
                    enabled: true,
                    std_nm: 48.5,
                    sections: vec![
                        NrroSectionConfig {
                            freq_hz: 1500.0,
                            damping: std::f64::consts::FRAC_1_SQRT_2,
                            weight: 1.0,
                        },
                        NrroSectionConfig {
                            freq_hz: 4000.0,
                            damping: 0.2,
                            weight: 0.2,
                        },
                    ],
                },
                vcm_force: VcmForceConfig {
                    enabled: false,
                    bias_v: 0.0,
                    std_v: 0.0,
                },
            },
        }
    }
}

/// Default RRO amplitudes of harmonics 1×..8× of the spindle, nm (RECONSTRUCTED,
/// calibrated against the paper's track-following PES, see launch).
const DEFAULT_RRO_NM: [f64; 8] = [40.0, 25.0, 15.0, 12.0, 10.0, 8.0, 6.0, 5.0];
/// Default RRO phases, degrees (arbitrary but fixed).
const DEFAULT_RRO_PHASE_DEG: [f64; 8] = [0.0, 30.0, 75.0, 120.0, 200.0, 260.0, 310.0, 350.0];

impl DriveConfig {
    /// Parses a drive from TOML text and validates it (see [`DriveConfig::validate`]). A
    /// relative `disturbance.rro.table_csv` is taken relative to the working directory.
    pub fn from_toml_str(s: &str) -> Result<Self, DriveModelError> {
        let cfg: DriveConfig = toml::from_str(s).map_err(|e| DriveModelError::Parse {
            path: None,
            message: e.to_string(),
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads, parses and validates a drive TOML file. A relative
    /// `disturbance.rro.table_csv` is resolved against the file's directory and stored
    /// resolved in the returned config.
    pub fn load(path: &Path) -> Result<Self, DriveModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| DriveModelError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut cfg: DriveConfig = toml::from_str(&text).map_err(|e| DriveModelError::Parse {
            path: Some(path.to_path_buf()),
            message: e.to_string(),
        })?;
        if let Some(table) = cfg.disturbance.rro.table_csv.as_mut() {
            if table.is_relative() {
                let dir = path.parent().unwrap_or_else(|| Path::new(""));
                *table = dir.join(&*table);
            }
        }
        cfg.validate()?;
        Ok(cfg)
    }

    /// The same drive without RRO, NRRO, VCM force and measurement noise, for seek
    /// experiments. ADC (and DAC) quantization is kept: it belongs to the hardware.
    pub fn without_disturbances(mut self) -> Self {
        self.disturbance.rro.enabled = false;
        self.disturbance.nrro.enabled = false;
        self.disturbance.vcm_force.enabled = false;
        self.sensor.noise_std_nm = 0.0;
        self
    }

    /// Checks every field (see [`DriveModelError`]); reads the RRO table if one is named.
    pub fn validate(&self) -> Result<(), DriveModelError> {
        crate::model::DriveModel::from_config(self).map(|_| ())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reconstructed_pzt_modes_cancel_at_dc() {
        // Static contribution of a mode is gain/ω²; the two must cancel to rounding.
        let cfg = DriveConfig::default();
        let dc: f64 = cfg
            .pzt
            .modes
            .iter()
            .map(|m| m.gain / (2.0 * std::f64::consts::PI * m.freq_hz).powi(2))
            .sum();
        assert!(dc.abs() < 1e-15, "DC of the PZT modes {dc}");
    }

    #[test]
    fn without_disturbances_keeps_the_adc_and_turns_off_everything_else() {
        let cfg = DriveConfig::default().without_disturbances();
        assert!(!cfg.disturbance.rro.enabled);
        assert!(!cfg.disturbance.nrro.enabled);
        assert!(!cfg.disturbance.vcm_force.enabled);
        assert_eq!(cfg.sensor.noise_std_nm, 0.0);
        assert_eq!(
            cfg.sensor.adc_step_nm,
            DriveConfig::default().sensor.adc_step_nm
        );
    }
}
