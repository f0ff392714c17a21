//! The drive description as it is written in TOML: raw serde structs, their defaults (the
//! paper's drive) and loading. Validation into the model is the crate's `model` module
//! (what [`Drive::new`](crate::Drive::new) checks, each error a [`DriveModelError`]).
//!
//! Every struct denies unknown fields, so a misspelt key is an error naming the key, and
//! every field without a documented default is required, so a forgotten key is an error
//! naming the key too. `crates/plant-node/drives/paper.toml` is [`DriveConfig::default`]
//! written out with a comment on every field.

use std::path::{Path, PathBuf};

use node_runtime::config_file;
use serde::{Deserialize, Serialize};

use crate::error::DriveModelError;

/// A complete drive: timing, both actuators, sensor, DAC and disturbances.
///
/// `Default` is the drive of the paper (`docs/paper-notes.md`, eq. 2–7) with reconstructed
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
    /// The drive's own protections: crash stops, the amplifier watchdog and its safe
    /// output. Optional in a file (a drive file without it gets the defaults).
    #[serde(default)]
    pub protection: ProtectionConfig,
}

/// Which crash stop the retract drives the arm to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ParkAt {
    /// The inner stop (`stroke_inner_um`), as drives that park at the inner diameter.
    #[default]
    Inner,
    /// The outer stop (`stroke_outer_um`), as drives with a load/unload ramp at the outer
    /// diameter.
    Outer,
}

/// `[protection]`: what keeps the drive safe when the servo fails.
///
/// The VCM arm moves between two crash stops: it cannot pass them; an impact is
/// inelastic (the arm stops dead at the stop) and counted. The power amplifiers have a
/// watchdog: after `trip_after_misses` consecutive ticks without a valid command they
/// apply `safe_output` (node_runtime::safety) instead of holding the last command.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProtectionConfig {
    /// Inner crash stop: the lowest VCM position yV, µm (finite, below 0 and below the
    /// outer stop: the run starts at yV = 0). Default −30000 (a 60 mm stroke, a 3.5-inch
    /// drive's arm travel at the head).
    pub stroke_inner_um: f64,
    /// Outer crash stop: the highest VCM position yV, µm (finite, above 0). Default 30000.
    pub stroke_outer_um: f64,
    /// Missed commands in a row at which the amplifier watchdog trips (1..=40000 ticks).
    /// Default 4 (100 µs at 40 kHz).
    pub trip_after_misses: u32,
    /// `hold` (keep the last command: no protection, for comparison), `coast` (0 V on
    /// both amplifiers until commands return; the default) or `retract` (the VCM at
    /// `retract_v` toward the parking stop, latched until a command with the reset flag).
    pub safe_output: node_runtime::safety::SafeOutput,
    /// The parking stop of a retract: `inner` (the default) or `outer`.
    pub park_at: ParkAt,
    /// Retract voltage on the VCM, V (> 0 and within the VCM amplifier limit). Default
    /// 0.05: with the paper's b1 = 1.7e8 µm/(V·s²) a retract from the centre reaches a
    /// stop 30 mm away in about 84 ms, at about 0.7 m/s.
    pub retract_v: f64,
}

impl Default for ProtectionConfig {
    fn default() -> Self {
        Self {
            stroke_inner_um: -30_000.0,
            stroke_outer_um: 30_000.0,
            trip_after_misses: node_runtime::safety::DEFAULT_TRIP_AFTER_MISSES,
            safe_output: node_runtime::safety::SafeOutput::Coast,
            park_at: ParkAt::Inner,
            retract_v: 0.05,
        }
    }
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

/// One resonance in series (cascade) form, multiplying the whole actuator path:
/// R(s) = (s² + 2 ζz ω s + ω²)/(s² + 2 ζp ω s + ω²), ω = 2π freq_hz, unit gain at DC and
/// far above ω. The lightly damped poles (ζp) make the peak, ζz/ζp above the rest of the
/// path at ω; the zeros at the same frequency (ζz) bring the response back to the rest
/// of the path on both sides (a pole–zero pair, the form in which a resonance is
/// identified on top of an already identified low-order model).
///
/// A notch of eq. 1 with ζ1 = ζp and ζ2 = ζz cancels it exactly: behind its notch the
/// actuator is exactly the rest of its path, which is how the paper's Fig. 2 describes the
/// compensated drive (its identified low-order model matches the measured compensated
/// response "precisely in the frequency range of interest").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResonanceConfig {
    /// Frequency of the pole and zero pairs, Hz (> 0).
    pub freq_hz: f64,
    /// Damping ratio ζp of the poles (0 <= ζp < 1).
    pub damping: f64,
    /// Damping ratio ζz of the zeros (>= 0, and != ζp unless the resonance is to vanish).
    pub zero_damping: f64,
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
    /// a1, 1/s² (the stiffness term of `A2 = [[0,1],[a1,a2]]`). Paper: −1.0e9.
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
    /// ζ2 of the compensation notches used by `bode --compensated` (> 0), one per mode
    /// and per resonance. Default 0.05, the same as the controller's default VCM notch in
    /// crates/servo-node (and the default resonances' zero damping).
    pub notch_damping: f64,
    /// Optional nominal part b1/s².
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nominal: Option<VcmNominalConfig>,
    /// Parallel modes (may include the rigid body as a 0 Hz mode).
    #[serde(default)]
    pub modes: Vec<ModeConfig>,
    /// Resonances in series form (pole–zero pairs), multiplying the nominal part plus
    /// the modes. Default: the paper's, reconstructed (see `DriveConfig::default`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub resonances: Vec<ResonanceConfig>,
}

/// `[pzt]`: the fine actuator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PztConfig {
    /// PZT amplifier output limit, V (> 0); commands are clipped to ±this. Default 1.5.
    pub amplifier_limit_v: f64,
    /// ζ2 of the compensation notches used by `bode --compensated` (> 0), one per mode
    /// and per resonance. Default 0.05, the same as the controller's default PZT notches in
    /// crates/servo-node (and the default resonances' zero damping).
    pub notch_damping: f64,
    /// Optional nominal part b2/(s² − a2 s − a1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nominal: Option<PztNominalConfig>,
    /// Parallel modes.
    #[serde(default)]
    pub modes: Vec<ModeConfig>,
    /// Resonances in series form (pole–zero pairs), multiplying the nominal part plus
    /// the modes. Default: the paper's, reconstructed (see `DriveConfig::default`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub resonances: Vec<ResonanceConfig>,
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

/// A reconstructed resonance of the default drive at `freq_hz` (the paper's 4.2, 6.8 and
/// 8.8 kHz), in series form (see [`ResonanceConfig`]): poles ζp = 0.004, zeros ζz = 0.05.
///
/// RECONSTRUCTED, not in the paper. The paper gives the frequencies and says (§II-A,
/// Fig. 2) that its identified low-order models (eq. 2–7) match the measured responses
/// *with the resonance compensator* "precisely in the frequency range of interest": the
/// nominal model is the compensated drive. The series form honours that exactly: the
/// compensator's notch (ζ1 = ζp, ζ2 = ζz: the controller's default notches) cancels the
/// pole–zero pair and leaves the nominal model. The lightly damped poles make a peak of
/// ζz/ζp = 12.5 (22 dB) over the nominal response, as deep as the notch. A parallel
/// (modal) reconstruction, nominal + κ/(s² + 2ζωs + ω²), cannot do this: its notch also
/// multiplies the nominal part, and behind the notches the drive then differs from the
/// identified model by 12° at 5 kHz (PZT) and by 6 dB and 44° at 4 kHz (VCM), which is
/// what cost the proposed control two samples at the 0.5 µm seek of Table I.
fn default_resonance(freq_hz: f64) -> ResonanceConfig {
    ResonanceConfig {
        freq_hz,
        damping: 0.004,
        zero_damping: 0.05,
    }
}

impl Default for DriveConfig {
    /// The paper's drive. The nominal parts are the paper's (eq. 2–7); the resonances'
    /// frequencies are the paper's (§II-A) but their form and damping are RECONSTRUCTED
    /// (not printed in the paper; series pole–zero pairs that the default notches cancel,
    /// so that the compensated drive is the paper's identified model, as its Fig. 2
    /// says); the disturbance amplitudes are placeholders calibrated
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
                modes: vec![],
                // RECONSTRUCTED: 4.2 kHz is the paper's; the form and dampings are not
                // printed. See `default_resonance`: behind the default notch the VCM is
                // exactly the paper's identified double integrator b1/s².
                resonances: vec![default_resonance(4200.0)],
            },
            pzt: PztConfig {
                amplifier_limit_v: 1.5,
                notch_damping: 0.05,
                nominal: Some(PztNominalConfig {
                    a1: -1.0e9,
                    a2: -3.1e4,
                    b2: 4.3e8,
                }),
                modes: vec![],
                // RECONSTRUCTED: 6.8 and 8.8 kHz are the paper's; see `default_resonance`.
                // Behind the default notches the PZT is exactly the paper's identified
                // second-order model (DC gain 0.43 µm/V).
                resonances: vec![default_resonance(6800.0), default_resonance(8800.0)],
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
            protection: ProtectionConfig::default(),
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
                // both stages lower it by about 22 % (paper 14 %). A broadband part
                // (Butterworth low-pass at 1.5 kHz) plus a band near 4 kHz (air-flow
                // excitation of the arm and disk, which a real drive's NRRO shows); the
                // 4 kHz band is above the dual-stage crossover, where the dual stage is
                // slightly worse (the paper's waterbed), and sets the improvement.
                nrro: NrroConfig {
                    enabled: true,
                    std_nm: 50.7,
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
        let cfg: DriveConfig =
            config_file::parse_str(s, None).map_err(|e| DriveModelError::Parse(Box::new(e)))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads, parses and validates a drive TOML file. A relative
    /// `disturbance.rro.table_csv` is resolved against the file's directory and stored
    /// resolved in the returned config.
    pub fn load(path: &Path) -> Result<Self, DriveModelError> {
        let mut cfg: DriveConfig = config_file::load(path)?;
        if let Some(table) = cfg.disturbance.rro.table_csv.as_mut() {
            *table = config_file::rebase(config_file::dir_of(path), table);
        }
        cfg.validate()?;
        Ok(cfg)
    }

    /// The drive a [`Source`](config_file::Source) names: the built-in `paper` (the
    /// [`Default`]; it is the only built-in drive) or a file ([`DriveConfig::load`]).
    ///
    /// # Errors
    /// [`DriveModelError::UnknownBuiltin`] for any other name; as [`DriveConfig::load`].
    pub fn from_source(source: &config_file::Source) -> Result<Self, DriveModelError> {
        match source {
            config_file::Source::Builtin(name) => {
                config_file::Source::lookup("drive", name, &[(config_file::Source::PAPER, "")])?;
                Ok(Self::default())
            }
            config_file::Source::File(p) => Self::load(p),
        }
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_resonances_are_cancelled_by_the_default_notches() {
        // The notch's ζ1 is the resonance's pole damping (ζp) and its ζ2 the zeros'
        // (ζz = `notch_damping`), exactly: the compensated drive is the nominal model.
        let cfg = DriveConfig::default();
        for (res, nd) in [
            (&cfg.vcm.resonances, cfg.vcm.notch_damping),
            (&cfg.pzt.resonances, cfg.pzt.notch_damping),
        ] {
            assert!(!res.is_empty());
            for r in res {
                assert_eq!(r.zero_damping, nd, "{r:?}");
                assert!(r.damping < r.zero_damping, "{r:?}");
            }
        }
        assert!(cfg.vcm.modes.is_empty() && cfg.pzt.modes.is_empty());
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
