//! The `[decoupled]` section of a controller file: the compensators and limits of the
//! decoupled master–slave law ([`crate::decoupled`]), and their validation.
//!
//! The law also reads `[timing]`, `[plant]` (the nominal b1 for its VCM gain, a1, a2, b2
//! for its PZT model) and `[notches]` of the same file; it ignores the paper's `ptos`,
//! `cnf`, `schedule` and `estimator`.

use serde::{Deserialize, Serialize};

use super::error::{check, ControllerConfigError};

/// How a seek reaches the decoupled law ([`DecoupledConfig::seek`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DecoupledSeek {
    /// The reference steps to the target and the linear loop takes the step, each
    /// command clipped at its limit: the track-following loop used for short seeks, the
    /// industry's baseline (no reference shaping, no feedforward).
    Step,
}

/// `[decoupled]`: the decoupled master–slave law (see [`crate::decoupled`] for the
/// equations D1–D6 named here). The defaults are this project's tuning for the default
/// drive (`crates/servo-node/controllers/decoupled.toml` writes them out, commented).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DecoupledConfig {
    /// Crossover of the VCM loop L_V = C_V·G_V on the nominal sampled model, Hz
    /// (> 0, below Nyquist/4): K_V of eq. D4 is set so that |L_V| = 1 there.
    pub vcm_crossover_hz: f64,
    /// Lead of C_V (eq. D4): its zero at `vcm_crossover_hz`/ratio, its pole at
    /// `vcm_crossover_hz`·ratio, so that its phase peaks at the crossover (1 < ratio <= 20).
    pub vcm_lead_ratio: f64,
    /// Corner ω_i/2π of the VCM's proportional–integral part (1 + ω_i/s) of eq. D4, Hz
    /// (>= 0, below `vcm_crossover_hz`; 0: no integrator).
    pub vcm_integrator_hz: f64,
    /// First-order low-pass of C_V (eq. D4), Hz (> `vcm_crossover_hz`·`vcm_lead_ratio`,
    /// below Nyquist): the VCM's high-frequency roll-off.
    pub vcm_lowpass_hz: f64,
    /// Gain of C_P at DC, K_P of eq. D2, V/µm (> 0): L_P(0) = K_P·b2/(−a1).
    pub pzt_dc_gain_v_per_um: f64,
    /// Zero ω_a/2π of C_P's first-order section (eq. D2), Hz (> 0, below Nyquist).
    pub pzt_zero_hz: f64,
    /// Pole ω_b/2π of that section, Hz (> 0, below Nyquist): below the zero a lag (the
    /// gain falls from K_P to K_P·pole/zero), above it a lead; equal: neither.
    pub pzt_pole_hz: f64,
    /// Second-order low-pass of C_P (eq. D2), Hz (> 0, below Nyquist).
    pub pzt_lowpass_hz: f64,
    /// Its damping ratio (> 0, <= 2).
    pub pzt_lowpass_zeta: f64,
    /// Limit of the VCM command before its notch, ū_V of eq. D4, V (> 0). Default 3, the
    /// paper's ū1 (eq. 7; the drive's amplifier clips at 3.5 V).
    pub vcm_limit_v: f64,
    /// Limit of the PZT command before its notches, ū_P of eq. D2, V (> 0). Default 1.25,
    /// the paper's ū2 (eq. 7; the drive's amplifier clips at 1.5 V).
    pub pzt_limit_v: f64,
    /// How a seek is taken: `step` (default; see [`DecoupledSeek`]).
    pub seek: DecoupledSeek,
}

impl Default for DecoupledConfig {
    /// This project's tuning for the default drive (docs/results.md, "The decoupled
    /// law"): the VCM loop at 820 Hz (phase margin 60°), the hand-off at about 1 kHz,
    /// the whole loop at 1.5 kHz with 80° of phase margin, 6.9 dB of gain margin and a
    /// sensitivity peak of 6 dB, on the nominal model.
    fn default() -> Self {
        Self {
            vcm_crossover_hz: 820.0,
            vcm_lead_ratio: 6.0,
            vcm_integrator_hz: 42.0,
            vcm_lowpass_hz: 16_000.0,
            pzt_dc_gain_v_per_um: 2.45,
            pzt_zero_hz: 1300.0,
            pzt_pole_hz: 750.0,
            pzt_lowpass_hz: 19_000.0,
            pzt_lowpass_zeta: 0.65,
            vcm_limit_v: 3.0,
            pzt_limit_v: 1.25,
            seek: DecoupledSeek::Step,
        }
    }
}

/// Checks `decoupled.*` against the sampling period `ts_s` (validated).
pub(super) fn validate(c: &DecoupledConfig, ts_s: f64) -> Result<(), ControllerConfigError> {
    let nyquist_hz = 0.5 / ts_s;
    let below_nyquist = |v: f64| v > 0.0 && v < nyquist_hz;
    check(
        "decoupled.vcm_crossover_hz",
        c.vcm_crossover_hz,
        |v| v > 0.0 && v < nyquist_hz / 4.0,
        format!("0 < vcm_crossover_hz < Nyquist/4 = {} Hz", nyquist_hz / 4.0),
    )?;
    check(
        "decoupled.vcm_lead_ratio",
        c.vcm_lead_ratio,
        |v| v > 1.0 && v <= 20.0,
        "1 < vcm_lead_ratio <= 20",
    )?;
    check(
        "decoupled.vcm_integrator_hz",
        c.vcm_integrator_hz,
        |v| v >= 0.0 && v < c.vcm_crossover_hz,
        format!(
            "0 <= vcm_integrator_hz < decoupled.vcm_crossover_hz = {}",
            c.vcm_crossover_hz
        ),
    )?;
    let lead_pole_hz = c.vcm_crossover_hz * c.vcm_lead_ratio;
    check(
        "decoupled.vcm_lowpass_hz",
        c.vcm_lowpass_hz,
        |v| v > lead_pole_hz && v < nyquist_hz,
        format!(
            "vcm_crossover_hz·vcm_lead_ratio = {lead_pole_hz} < vcm_lowpass_hz < Nyquist {nyquist_hz} Hz"
        ),
    )?;
    check(
        "decoupled.pzt_dc_gain_v_per_um",
        c.pzt_dc_gain_v_per_um,
        |v| v > 0.0,
        "> 0",
    )?;
    check(
        "decoupled.pzt_zero_hz",
        c.pzt_zero_hz,
        below_nyquist,
        format!("0 < pzt_zero_hz < Nyquist {nyquist_hz} Hz"),
    )?;
    check(
        "decoupled.pzt_pole_hz",
        c.pzt_pole_hz,
        below_nyquist,
        format!("0 < pzt_pole_hz < Nyquist {nyquist_hz} Hz"),
    )?;
    check(
        "decoupled.pzt_lowpass_hz",
        c.pzt_lowpass_hz,
        below_nyquist,
        format!("0 < pzt_lowpass_hz < Nyquist {nyquist_hz} Hz"),
    )?;
    check(
        "decoupled.pzt_lowpass_zeta",
        c.pzt_lowpass_zeta,
        |v| v > 0.0 && v <= 2.0,
        "0 < pzt_lowpass_zeta <= 2",
    )?;
    check("decoupled.vcm_limit_v", c.vcm_limit_v, |v| v > 0.0, "> 0")?;
    check("decoupled.pzt_limit_v", c.pzt_limit_v, |v| v > 0.0, "> 0")?;
    Ok(())
}
