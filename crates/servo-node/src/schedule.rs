//! The VCM damping schedule ζ1(yr) (eq. 36) and the choice of β (eq. 40).
//!
//! Proposed control: ζ1 = 0.3 for a seek length L ≤ 0.5 µm, otherwise
//! ζ1 = 1.3 (ln L + 0.7)/√(π² + (ln L + 0.7)²): the damping whose step overshoot
//! L·exp(−πζ/√(1−ζ²)) equals the 0.5 µm PZT stroke (0.7 ≈ ln 2 = −ln 0.5), times 1.3.
//! Conventional control: ζ1 = 0.9 for every seek.
//!
//! A tuned schedule (`schedule.table`, e.g. `controllers/tuned.toml`) replaces both eq. 36
//! and eq. 40 for the proposed control: rows of (L, ζ1, β), interpolated linearly in ln L
//! and held constant beyond the first and the last row ([`for_seek`]).

use std::f64::consts::PI;

use crate::config::{CnfConfig, Mode, ScheduleConfig, ScheduleRow};

/// ζ1 and β for a seek of length `seek_len_um` (≥ 0) under `mode`: from the tuned table
/// when `schedule.table` is not empty and the mode is [`Mode::Proposed`], otherwise
/// [`zeta1`] (eq. 36) and [`beta_per_um`] (eq. 40).
pub fn for_seek(
    schedule: &ScheduleConfig,
    cnf: &CnfConfig,
    mode: Mode,
    seek_len_um: f64,
) -> (f64, f64) {
    match mode {
        Mode::Proposed if !schedule.table.is_empty() => table_lookup(&schedule.table, seek_len_um),
        _ => (
            zeta1(schedule, mode, seek_len_um),
            beta_per_um(cnf, seek_len_um),
        ),
    }
}

/// (ζ1, β) of a non-empty table with strictly increasing lengths at `len_um`: linear in
/// ln L between the two rows around it, the end row's values outside the table (a zero
/// length included).
pub fn table_lookup(table: &[ScheduleRow], len_um: f64) -> (f64, f64) {
    let first = table.first().expect("a non-empty schedule table");
    let last = table.last().expect("a non-empty schedule table");
    if len_um <= first.length_um {
        return (first.zeta1, first.beta_per_um);
    }
    if len_um >= last.length_um {
        return (last.zeta1, last.beta_per_um);
    }
    // The first row longer than the seek; the one before it is shorter or equal.
    let j = table.partition_point(|r| r.length_um <= len_um);
    let (a, b) = (&table[j - 1], &table[j]);
    let u = (len_um.ln() - a.length_um.ln()) / (b.length_um.ln() - a.length_um.ln());
    (
        a.zeta1 + u * (b.zeta1 - a.zeta1),
        a.beta_per_um + u * (b.beta_per_um - a.beta_per_um),
    )
}

/// ζ1 for a seek of length `seek_len_um` (≥ 0) under `mode`.
///
/// [`Mode::VcmOnly`] uses the conventional damping: without a second stage there is
/// nothing to take up an overshoot. [`Mode::Decoupled`] is not the paper's law (its
/// controller refuses the mode); it is given the conventional damping too.
pub fn zeta1(cfg: &ScheduleConfig, mode: Mode, seek_len_um: f64) -> f64 {
    match mode {
        Mode::Proposed => proposed_zeta1(cfg, seek_len_um),
        Mode::Conventional | Mode::VcmOnly | Mode::Decoupled => cfg.conventional_zeta1,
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

    fn table() -> Vec<ScheduleRow> {
        vec![
            ScheduleRow {
                length_um: 0.1,
                zeta1: 0.4,
                beta_per_um: 1.0,
            },
            ScheduleRow {
                length_um: 1.0,
                zeta1: 0.6,
                beta_per_um: 3.0,
            },
            ScheduleRow {
                length_um: 10.0,
                zeta1: 0.9,
                beta_per_um: 2.0,
            },
        ]
    }

    #[test]
    fn a_table_gives_its_rows_exactly_and_holds_its_ends() {
        let t = table();
        assert_eq!(table_lookup(&t, 0.1), (0.4, 1.0));
        assert_eq!(table_lookup(&t, 1.0), (0.6, 3.0));
        assert_eq!(table_lookup(&t, 10.0), (0.9, 2.0));
        assert_eq!(table_lookup(&t, 0.0), (0.4, 1.0));
        assert_eq!(table_lookup(&t, 0.01), (0.4, 1.0));
        assert_eq!(table_lookup(&t, 500.0), (0.9, 2.0));
    }

    #[test]
    fn a_table_interpolates_linearly_in_the_log_of_the_length() {
        // √10 µm is half-way between 1 and 10 µm in ln L: the mean of the two rows, to
        // rounding of the logarithms (1e-12).
        let (z, b) = table_lookup(&table(), 10f64.sqrt());
        approx::assert_relative_eq!(z, 0.75, max_relative = 1e-12);
        approx::assert_relative_eq!(b, 2.5, max_relative = 1e-12);
    }

    #[test]
    fn a_table_changes_only_the_proposed_control() {
        let s = ScheduleConfig {
            table: table(),
            ..ScheduleConfig::default()
        };
        let c = CnfConfig::default();
        assert_eq!(for_seek(&s, &c, Mode::Proposed, 1.0), (0.6, 3.0));
        for mode in [Mode::Conventional, Mode::VcmOnly] {
            assert_eq!(for_seek(&s, &c, mode, 1.0), (0.9, 5.0));
        }
        // Without a table, the paper's eq. 36 and 40.
        let paper = ScheduleConfig::default();
        assert_eq!(for_seek(&paper, &c, Mode::Proposed, 0.5), (0.3, 0.5));
        assert_eq!(
            for_seek(&paper, &c, Mode::Proposed, 2.0),
            (zeta1(&paper, Mode::Proposed, 2.0), 5.0)
        );
    }

    #[test]
    fn beta_switches_at_half_a_micrometre() {
        let c = CnfConfig::default();
        assert_eq!(beta_per_um(&c, 0.5), 0.5);
        assert_eq!(beta_per_um(&c, 0.51), 5.0);
    }
}
