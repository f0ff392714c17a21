//! The discretized plant against closed forms: rigid body, Td split, exact ZOH of a mode
//! above Nyquist, PZT DC gain, amplifier clip, DAC and the force input.

use std::f64::consts::PI;

use nalgebra::{DMatrix, DVector};
use plant_node::{DriveConfig, ModeConfig};

use crate::{drive, quiet_config};

const B1: f64 = 1.7e8;

/// VCM = rigid body b1/s² only (the default resonance removed), disturbances and ADC off.
fn rigid_body_config(td_s: f64) -> DriveConfig {
    let mut cfg = quiet_config();
    cfg.vcm.modes.clear();
    cfg.vcm.resonances.clear();
    cfg.timing.td_s = td_s;
    cfg
}

fn rel_err(got: f64, want: f64) -> f64 {
    (got - want).abs() / want.abs()
}

#[test]
fn a_vcm_step_on_the_rigid_body_gives_the_parabola_delayed_by_td() {
    // y(t_k) = b1 u (t_k − Td)²/2 for k >= 1: the step acts from t_0 + Td. The ZOH of a
    // double integrator is exact, so only rounding remains (1e-9 relative is generous
    // against ~1e-13 accumulated over 400 samples).
    let u = 0.5;
    let mut d = drive(&rigid_body_config(10e-6));
    let (ts, td) = (d.ts_s(), d.td_s());
    for k in 0..400u64 {
        let s = d.sample();
        assert_eq!(s.k, k);
        assert_eq!(s.t_s, k as f64 * ts);
        if k >= 1 {
            let t = s.t_s - td;
            let want = B1 * u * t * t / 2.0;
            assert!(rel_err(s.y_um, want) < 1e-9, "k={k}: {} vs {want}", s.y_um);
            assert_eq!(s.yp_um, 0.0);
            assert_eq!(s.y_meas_um, s.y_um);
        } else {
            assert_eq!(s.y_um, 0.0);
        }
        d.step(u, 0.0);
    }
}

#[test]
fn the_td_split_holds_the_old_command_until_tk_plus_td() {
    // One pulse of u at sample 5, 0 before and after. The acceleration acts exactly on
    // [t_5 + Td, t_6 + Td), so (closed form of a double integrator from rest):
    //   y(t_5) = 0, y(t_6) = b1 u (Ts − Td)²/2,
    //   y(t_7) = b1 u Ts²/2 + b1 u Ts (Ts − Td), y(t_8) = y(t_7) + b1 u Ts².
    // Checked for Td = 0 and Td = 10 µs to 1e-9 relative (exact ZOH, rounding only).
    let u = 1.25;
    for &td in &[0.0, 10e-6] {
        let mut d = drive(&rigid_body_config(td));
        let ts = d.ts_s();
        let mut y = Vec::new();
        for k in 0..9 {
            y.push(d.sample().y_um);
            d.step(if k == 5 { u } else { 0.0 }, 0.0);
        }
        assert_eq!(
            y[5], 0.0,
            "Td={td}: the command of sample 5 must not act before t_5"
        );
        let y6 = B1 * u * (ts - td).powi(2) / 2.0;
        let y7 = B1 * u * ts * ts / 2.0 + B1 * u * ts * (ts - td);
        let y8 = y7 + B1 * u * ts * ts;
        assert!(rel_err(y[6], y6) < 1e-9, "Td={td}: y6 {} vs {y6}", y[6]);
        assert!(rel_err(y[7], y7) < 1e-9, "Td={td}: y7 {} vs {y7}", y[7]);
        assert!(rel_err(y[8], y8) < 1e-9, "Td={td}: y8 {} vs {y8}", y[8]);
    }
}

#[test]
fn a_100_hz_sine_on_the_vcm_with_its_resonance_has_the_rigid_body_amplitude() {
    // Rigid-body amplitude b1 A/(2π·100)²; the 4.2 kHz resonance changes the gain at
    // 100 Hz by (2ζz·f/f0)² ≈ 1e-5, the ZOH and Td shift the amplitude by (ωTs)²-order
    // terms (1e-4), so 2 % only has to absorb the fit. The double integrator integrates
    // the sine's mean into a ramp: least squares on [sin, cos, 1, t] over the last 5 of 10
    // cycles (the 4.2 kHz ringing decays with τ = 1/(ζp ω) = 9.5 ms and is excited by
    // 2(ζz − ζp) of the input only).
    let a_v = 0.002;
    let f = 100.0;
    let w = 2.0 * PI * f;
    let mut d = drive(&quiet_config());
    let ts = d.ts_s();
    let n = (10.0 / (f * ts)) as usize;
    let mut t = Vec::new();
    let mut y = Vec::new();
    for k in 0..n {
        let s = d.sample();
        if k >= n / 2 {
            t.push(s.t_s);
            y.push(s.y_um);
        }
        d.step(a_v * (w * k as f64 * ts).sin(), 0.0);
    }
    let m = DMatrix::from_fn(t.len(), 4, |i, j| match j {
        0 => (w * t[i]).sin(),
        1 => (w * t[i]).cos(),
        2 => 1.0,
        _ => t[i],
    });
    let coef = m
        .clone()
        .svd(true, true)
        .solve(&DVector::from_vec(y), 1e-12)
        .unwrap();
    let amp = coef[0].hypot(coef[1]);
    let want = B1 * a_v / (w * w);
    assert!(rel_err(amp, want) < 0.02, "amplitude {amp} vs {want}");
}

#[test]
fn the_pzt_dc_gain_is_0_43_um_per_v_and_1_25_v_holds_the_head_0_54_um_off() {
    // After 100 ms the slowest PZT transient (the 6.8 kHz resonance, τ = 1/(ζp ω) =
    // 5.9 ms) is e^-17 of its start; the resonances have unit DC gain, so y = 0.43·u up
    // to 1 % (the acceptance band of the brief; the real error is rounding).
    for &(u, want) in &[(1.0, 0.43), (1.25, 0.5375)] {
        let mut d = drive(&quiet_config());
        for _ in 0..4000 {
            d.step(0.0, u);
        }
        let s = d.sample();
        assert!(
            rel_err(s.yp_um, want) < 0.01,
            "u={u}: {} vs {want}",
            s.yp_um
        );
        assert_eq!(s.yv_um, 0.0);
    }
}

#[test]
fn a_command_beyond_the_amplifier_limit_moves_the_head_no_further_than_the_limit() {
    let mut at_limit = drive(&quiet_config());
    let mut beyond = drive(&quiet_config());
    for _ in 0..400 {
        let a = at_limit.step(3.5, -1.5);
        let b = beyond.step(50.0, f64::NEG_INFINITY);
        assert_eq!(a, b);
        assert_eq!(b.u_vcm_v, 3.5);
        assert_eq!(b.u_pzt_v, -1.5);
        assert_eq!(at_limit.sample(), beyond.sample());
    }
}

#[test]
fn stepping_with_the_held_command_repeats_it_as_on_a_deadline_miss() {
    let mut d = drive(&quiet_config());
    d.step(9.0, 0.3);
    assert_eq!(d.held_command_v(), (3.5, 0.3));
    let (v, p) = d.held_command_v();
    let a = d.step(v, p);
    assert_eq!((a.u_vcm_v, a.u_pzt_v), (3.5, 0.3));
}

#[test]
fn a_nan_command_is_taken_as_zero_volts() {
    let mut d = drive(&quiet_config());
    let a = d.step(f64::NAN, f64::NAN);
    assert_eq!((a.u_vcm_v, a.u_pzt_v), (0.0, 0.0));
    assert!(d.sample().y_um.is_finite());
}

#[test]
fn the_dac_quantizes_to_codes_of_two_limits_over_two_to_the_bits() {
    // 8 bits over ±3.5 V: step 7/256 V, codes −128..=127.
    let mut cfg = quiet_config();
    cfg.dac.enabled = true;
    cfg.dac.bits = 8;
    let mut d = drive(&cfg);
    let q = 7.0 / 256.0;
    let a = d.step(0.1, 0.0);
    assert_eq!(a.u_vcm_v, 4.0 * q); // 0.1/q = 3.66 → code 4
    let a = d.step(3.5, 0.0);
    assert_eq!(a.u_vcm_v, 127.0 * q); // top code is 2^(bits−1) − 1
    let a = d.step(-3.5, -1.5);
    assert_eq!(a.u_vcm_v, -128.0 * q);
    assert_eq!(a.u_pzt_v, -1.5); // PZT: step 3/256, −1.5 is code −128 exactly
}

#[test]
fn the_force_disturbance_acts_over_the_whole_sample_and_is_not_clipped() {
    // A 5 V force bias (beyond the 3.5 V driver limit) on the rigid body, no command:
    // y(t_k) = b1·5·t_k²/2 from t_0 (a force is not delayed by Td), to 1e-9 relative.
    let mut cfg = rigid_body_config(10e-6);
    cfg.disturbance.vcm_force.enabled = true;
    cfg.disturbance.vcm_force.bias_v = 5.0;
    let mut d = drive(&cfg);
    for k in 1..50u64 {
        let a = d.step(0.0, 0.0);
        assert_eq!(a.force_v, 5.0);
        let t = k as f64 * d.ts_s();
        assert!(rel_err(d.sample().y_um, B1 * 5.0 * t * t / 2.0) < 1e-9);
    }
}

#[test]
fn a_mode_above_nyquist_is_sampled_exactly_from_its_continuous_step_response() {
    // A VCM made of one 30 kHz mode (above the 20 kHz Nyquist frequency). Step u acting
    // from Td: y(t_k) = S(t_k − Td) with S the continuous step response
    // g u/ω² (1 − e^{−σt}(cos ω_d t + σ/ω_d sin ω_d t)). Tolerance 1e-9 of the static value:
    // the exponential is computed to ~1e-13 and 200 steps accumulate ~1e-12.
    let (f, zeta, g, u) = (30e3, 0.02, 5e9, 0.7);
    let mut cfg = quiet_config();
    cfg.vcm.nominal = None;
    cfg.vcm.resonances.clear();
    cfg.vcm.modes = vec![ModeConfig {
        freq_hz: f,
        damping: zeta,
        gain: g,
    }];
    let mut d = drive(&cfg);
    let (ts, td) = (d.ts_s(), d.td_s());
    let w = 2.0 * PI * f;
    let (sigma, wd) = (zeta * w, w * (1.0 - zeta * zeta).sqrt());
    let y_static = g * u / (w * w);
    for k in 0..200u64 {
        let s = d.sample();
        let t = k as f64 * ts - td;
        let want = if k == 0 {
            0.0
        } else {
            y_static * (1.0 - (-sigma * t).exp() * ((wd * t).cos() + sigma / wd * (wd * t).sin()))
        };
        assert!(
            (s.y_um - want).abs() < 1e-9 * y_static,
            "k={k}: {} vs {want}",
            s.y_um
        );
        d.step(u, 0.0);
    }
}
