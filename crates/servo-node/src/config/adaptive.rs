//! `[adaptive]`: the adaptive notches (not the paper's; off by default). See
//! [`crate::adaptive`] for what they do.

use serde::{Deserialize, Serialize};

use super::error::check;
use super::ControllerConfigError;

/// The identification of the resonances and the notches placed on them
/// ([`crate::adaptive`]). Every entry of `notches.vcm` and `notches.pzt` stands for one
/// resonance, identified in a band around its `freq_hz`; until it is identified its notch
/// is the entry as written (a robust one, say split), and once identified it becomes one
/// notch whose zeros are the identified poles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdaptiveConfig {
    /// Whether the resonances are identified at all. Default false: the notches are the
    /// file's and never move.
    pub enabled: bool,
    /// Spin-up identification: white noise is added to both commands for this long after
    /// the controller starts (or is reset) while it holds the track, ms (0 ..= 1000).
    /// Default 40.
    pub spin_up_id_ms: f64,
    /// Then the identified notches are placed and the noise stops; the controller keeps
    /// the track this long before it is ready for seeks, so that the ringing the noise
    /// left decays (a mode of ζ 0.002 at 4 kHz decays by e in 20 ms), ms (0 ..= 1000).
    /// Default 100.
    pub spin_up_quiet_ms: f64,
    /// Peak of the uniform white noise on the VCM command during the identification, V
    /// (0 ..= 1). Default 0.05.
    pub excitation_vcm_v: f64,
    /// Peak of the uniform white noise on the PZT command, V (0 ..= 1). Default 0.05.
    pub excitation_pzt_v: f64,
    /// Half-width of each resonance's search band around its notch's design frequency,
    /// percent (1 ..= 30): an estimate outside it is refused. Default 12 (the resonances
    /// drift by up to ±6 % with temperature).
    pub band_pct: f64,
    /// Damping ζ2 of the poles of an adapted notch (0 < ζ2 < 1): the resonance's zero
    /// damping, which the family leaves alone. Default 0.05 (the default drive's).
    pub zeta2: f64,
    /// Pole dampings of the identification (0 < min < max < 1): an estimate damped more
    /// than max is refused, one damped less than min is taken as min (the notch then
    /// leaves a dip, never a peak). Default [0.001, 0.05].
    pub zeta_range: [f64; 2],
    /// Forgetting factor of the recursive least squares (0.99 ..= 1). Default 0.9999 (a
    /// memory of 10 000 samples, 250 ms): with a shorter memory the covariance of the
    /// directions the band-limited noise leaves unexcited grows over a long spin-up until
    /// a fit that had converged jumps out of its band (0.9995 over 600 ms: 24 of the
    /// 512 drives of `drives/family-independent.toml`).
    pub forgetting: f64,
    /// Watch the resonances while following the track after the spin-up, and identify
    /// them again (with the noise, the notches back to the file's meanwhile) when one
    /// shows itself. Default true.
    pub track_following: bool,
    /// A band whose RMS of y (through its unit band-pass, over about 5 ms) passes this
    /// starts a new identification, nm (> 0). Default 60: twice what the default drive's
    /// runout gives in the VCM's band (about 32 nm; 13 and 9 nm in the PZT's).
    pub trigger_nm: f64,
    /// No new identification within this of a seek (its own transient is in the bands),
    /// ms (0 ..= 1000). Default 10.
    pub hold_ms: f64,
}

impl Default for AdaptiveConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            spin_up_id_ms: 40.0,
            spin_up_quiet_ms: 100.0,
            excitation_vcm_v: 0.05,
            excitation_pzt_v: 0.05,
            band_pct: 12.0,
            zeta2: 0.05,
            zeta_range: [0.001, 0.05],
            forgetting: 0.9999,
            track_following: true,
            trigger_nm: 60.0,
            hold_ms: 10.0,
        }
    }
}

impl AdaptiveConfig {
    /// Samples of the spin-up (identification and quiet), 0 when disabled: a runner that
    /// seeks from rest lets the controller run this long first.
    pub fn spin_up_samples(&self, ts_s: f64) -> usize {
        if self.enabled {
            self.id_samples(ts_s) + ((self.spin_up_quiet_ms * 1e-3) / ts_s).round() as usize
        } else {
            0
        }
    }

    /// Samples of the identification with noise.
    pub fn id_samples(&self, ts_s: f64) -> usize {
        ((self.spin_up_id_ms * 1e-3) / ts_s).round() as usize
    }
}

fn within(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), ControllerConfigError> {
    check(
        field,
        v,
        |x| (lo..=hi).contains(&x),
        format!("{lo} ..= {hi}"),
    )
}

/// Checks `[adaptive]` (every value, even when disabled).
pub(super) fn validate(a: &AdaptiveConfig) -> Result<(), ControllerConfigError> {
    within("adaptive.spin_up_id_ms", a.spin_up_id_ms, 0.0, 1000.0)?;
    within("adaptive.spin_up_quiet_ms", a.spin_up_quiet_ms, 0.0, 1000.0)?;
    within("adaptive.excitation_vcm_v", a.excitation_vcm_v, 0.0, 1.0)?;
    within("adaptive.excitation_pzt_v", a.excitation_pzt_v, 0.0, 1.0)?;
    within("adaptive.band_pct", a.band_pct, 1.0, 30.0)?;
    check(
        "adaptive.zeta2",
        a.zeta2,
        |v| v > 0.0 && v < 1.0,
        "0 < zeta2 < 1",
    )?;
    check(
        "adaptive.zeta_range[0]",
        a.zeta_range[0],
        |v| v > 0.0 && v < 1.0,
        "0 < min < 1",
    )?;
    check(
        "adaptive.zeta_range[1]",
        a.zeta_range[1],
        |v| v > a.zeta_range[0] && v < 1.0,
        format!("adaptive.zeta_range[0] = {} < max < 1", a.zeta_range[0]),
    )?;
    within("adaptive.forgetting", a.forgetting, 0.99, 1.0)?;
    check("adaptive.trigger_nm", a.trigger_nm, |v| v > 0.0, "> 0")?;
    within("adaptive.hold_ms", a.hold_ms, 0.0, 1000.0)
}
