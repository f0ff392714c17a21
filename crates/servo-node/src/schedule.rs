//! The VCM damping schedule ζ1(yr) (eq. 36) and the choice of β (eq. 40).
//!
//! Proposed control: ζ1 = 0.3 for a seek length L ≤ 0.5 µm, otherwise
//! ζ1 = 1.3 (ln L + 0.7)/√(π² + (ln L + 0.7)²): the damping whose step overshoot
//! L·exp(−πζ/√(1−ζ²)) equals the 0.5 µm PZT stroke (0.7 ≈ ln 2 = −ln 0.5), times 1.3.
//! Conventional control: ζ1 = 0.9 for every seek.

use std::f64::consts::PI;

use crate::config::{CnfConfig, Mode, ScheduleConfig};

/// ζ1 for a seek of length `seek_len_um` (≥ 0) under `mode`.
///
/// [`Mode::VcmOnly`] uses the conventional damping: without a second stage there is
/// nothing to take up an overshoot.
pub fn zeta1(cfg: &ScheduleConfig, mode: Mode, seek_len_um: f64) -> f64 {
    match mode {
        Mode::Proposed => proposed_zeta1(cfg, seek_len_um),
        Mode::Conventional | Mode::VcmOnly => cfg.conventional_zeta1,
    }
}

/// ζ1 of the proposed control (eq. 36).
pub fn proposed_zeta1(cfg: &ScheduleConfig, seek_len_um: f64) -> f64 {
    if seek_len_um <= cfg.switch_um {
        cfg.zeta1_small
    } else {
        let x = seek_len_um.ln() + cfg.log_offset;
        cfg.overshoot_factor * x / (PI * PI + x * x).sqrt()
    }
}

/// β of γ = exp(−β|y − yr|) for a seek of length `seek_len_um` (eq. 40).
pub fn beta_per_um(cfg: &CnfConfig, seek_len_um: f64) -> f64 {
    if seek_len_um <= cfg.beta_switch_um {
        cfg.beta_small_per_um
    } else {
        cfg.beta_large_per_um
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proposed_schedule_gives_the_decoded_values() {
        // 0.5 µm is on the short side of the switch: exactly ζ1_small. The formula at 2 and
        // 10 µm gives 0.52697 and 0.89785; the quoted ≈0.527/≈0.898 are 3 digits: 5e-4.
        let s = ScheduleConfig::default();
        assert_eq!(zeta1(&s, Mode::Proposed, 0.5), 0.3);
        assert!((zeta1(&s, Mode::Proposed, 2.0) - 0.527).abs() < 5e-4);
        assert!((zeta1(&s, Mode::Proposed, 10.0) - 0.898).abs() < 5e-4);
    }

    #[test]
    fn the_proposed_damping_makes_the_vcm_overshoot_about_the_stroke() {
        // With ζ/1.3 the overshoot L·exp(−πζ/√(1−ζ²)) is 0.5 µm up to the 0.7 vs ln 2
        // offset: exp(0.007) − 1 = 0.7 % relative, so 1 %.
        let s = ScheduleConfig::default();
        for len in [2.0, 3.0, 5.0, 10.0] {
            let z = zeta1(&s, Mode::Proposed, len) / 1.3;
            let overshoot = len * (-PI * z / (1.0 - z * z).sqrt()).exp();
            approx::assert_relative_eq!(overshoot, 0.5, max_relative = 1e-2);
        }
    }

    #[test]
    fn conventional_and_vcm_only_use_the_same_damping_for_every_seek() {
        let s = ScheduleConfig::default();
        for len in [0.1, 0.5, 0.6, 2.0, 10.0, 100.0] {
            assert_eq!(zeta1(&s, Mode::Conventional, len), 0.9);
            assert_eq!(zeta1(&s, Mode::VcmOnly, len), 0.9);
        }
    }

    #[test]
    fn beta_switches_at_half_a_micrometre() {
        let c = CnfConfig::default();
        assert_eq!(beta_per_um(&c, 0.5), 0.5);
        assert_eq!(beta_per_um(&c, 0.51), 5.0);
    }
}
