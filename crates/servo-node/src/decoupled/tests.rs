//! The decoupled law on its own: a step's output against closed forms, the PZT model
//! against the estimator's discretization, coast, resync, seeks, the refused modes.

use std::f64::consts::PI;

use super::*;
use crate::estimator::{nominal_model, DelayedZoh};

/// K_V of the default tuning, as `controllers/decoupled.toml` states it.
const KV_DEFAULT_V_PER_UM: f64 = 0.0260;

fn cfg() -> ControllerConfig {
    ControllerConfig {
        mode: Mode::Decoupled,
        ..ControllerConfig::default()
    }
}

fn input(cfg: &ControllerConfig, seq: u64, y_meas_um: f64, yr_um: f64) -> LawInput {
    let timing = cfg.timing.loop_delay();
    LawInput {
        seq,
        y_meas_um,
        yr_um,
        timing,
        effective_delay_s: timing.effective_delay_s(),
        held_before: false,
    }
}

/// A continuous first-order section (n1 s + n0)/(d1 s + d0) at s.
fn first(n: [f64; 2], d: [f64; 2], s: f64) -> f64 {
    (n[0] * s + n[1]) / (d[0] * s + d[1])
}

/// Tustin's s for z → ∞ (the direct feedthrough) pre-warped at `hz`.
fn c_of(hz: f64, ts: f64) -> f64 {
    let w = 2.0 * PI * hz;
    w / (0.5 * w * ts).tan()
}

#[test]
fn the_first_step_is_each_continuous_section_at_the_tustin_feedthrough() {
    // From rest, a step's first output is the compensators' direct feedthrough: each
    // Tustin section at z → ∞ is its continuous H(s) at s = c (its pre-warp constant),
    // an independent closed form of every coefficient. 1e-12 relative: a few roundings.
    let cfg = cfg();
    let d = &cfg.decoupled;
    let ts = cfg.timing.ts_s;
    let mut law = DecoupledLaw::new(&cfg).unwrap();
    let e = 0.01; // small: neither command saturates
    law.seek(e).unwrap();
    let out = law.step(&input(&cfg, 0, 0.0, e));
    let w = |hz: f64| 2.0 * PI * hz;
    let fc = d.vcm_crossover_hz;
    let c_fc = c_of(fc, ts);
    let h_v = first([1.0, w(d.vcm_integrator_hz)], [1.0, 0.0], c_fc)
        * first(
            [1.0 / w(fc / d.vcm_lead_ratio), 1.0],
            [1.0 / w(fc * d.vcm_lead_ratio), 1.0],
            c_fc,
        )
        * first(
            [0.0, 1.0],
            [1.0 / w(d.vcm_lowpass_hz), 1.0],
            c_of(d.vcm_lowpass_hz, ts),
        );
    let k_v = law.vcm_gain_v_per_um();
    // The default K_V, as decoupled.toml says it (0.1 %: the file's three digits).
    if d.vcm_crossover_hz == 820.0 {
        approx::assert_relative_eq!(k_v, KV_DEFAULT_V_PER_UM, max_relative = 1e-3);
    }
    // The PZT model is at rest: the VCM sees e alone.
    approx::assert_relative_eq!(out.telemetry.u1_law_v, k_v * h_v * e, max_relative = 1e-12);
    let c_lag = c_of((d.pzt_zero_hz * d.pzt_pole_hz).sqrt(), ts);
    let c_f = c_of(d.pzt_lowpass_hz, ts);
    let wf = w(d.pzt_lowpass_hz);
    let h_p = first(
        [1.0 / w(d.pzt_zero_hz), 1.0],
        [1.0 / w(d.pzt_pole_hz), 1.0],
        c_lag,
    ) / (c_f * c_f / (wf * wf) + 2.0 * d.pzt_lowpass_zeta * c_f / wf + 1.0);
    approx::assert_relative_eq!(
        out.telemetry.u2_law_v,
        d.pzt_dc_gain_v_per_um * h_p * e,
        max_relative = 1e-12
    );
    assert!(out.u_vcm_v > 0.0 && out.u_pzt_v > 0.0);
    assert_eq!(out.telemetry.yr_um, e);
    assert_eq!(out.telemetry.yp_hat_um, 0.0);
    assert_eq!(out.telemetry.gamma, 0.0);
}

#[test]
fn k_v_puts_the_vcm_crossover_where_the_file_says() {
    // |L_V| = 1 at decoupled.vcm_crossover_hz by construction (1e-12: one division).
    for (fc, d_periods) in [(700.0, 0), (450.0, 0), (900.0, 2)] {
        let mut c = cfg();
        c.decoupled.vcm_crossover_hz = fc;
        c.timing.delay_periods = d_periods;
        let law = DecoupledLaw::new(&c).unwrap();
        approx::assert_relative_eq!(law.loop_response(fc).vcm.norm(), 1.0, max_relative = 1e-12);
    }
}

#[test]
fn a_constant_error_settles_the_pzt_command_at_k_p_e_and_the_model_at_its_dc_gain() {
    // e held constant (the measurement fixed, below both limits): C_P has no integrator,
    // so u_P → K_P·e (C_P's DC gain is K_P: the lead–lag and the low-pass are 1 at DC),
    // and the PZT model, driven by it, → b2/(−a1)·u_P (the nominal DC gain, 0.43 µm/V).
    // 8000 samples (0.2 s) leave the slowest pole (the lag's, 1.4 kHz) at e^-1700: the
    // limit to rounding, 1e-9 relative.
    let cfg = cfg();
    let mut law = DecoupledLaw::new(&cfg).unwrap();
    let e = 0.2;
    law.seek(e).unwrap();
    let mut out = law.step(&input(&cfg, 0, 0.0, e));
    let mut u_v_7000 = 0.0;
    for k in 1..8000 {
        out = law.step(&input(&cfg, k, 0.0, e));
        if k == 6999 {
            u_v_7000 = out.telemetry.u1_law_v;
        }
    }
    let k_p = cfg.decoupled.pzt_dc_gain_v_per_um;
    approx::assert_relative_eq!(out.telemetry.u2_law_v, k_p * e, max_relative = 1e-9);
    let p = &cfg.plant;
    approx::assert_relative_eq!(
        out.telemetry.yp_hat_um,
        p.b2_um_per_v_s2 / -p.a1_per_s2 * k_p * e,
        max_relative = 1e-9
    );
    // y − ŷ_P: the VCM's estimated position (y is 0 here).
    assert_eq!(out.telemetry.yv_hat_um, -out.telemetry.yp_hat_um);
    // The VCM's PI integrates e + ŷ_P without end: a ramp of slope K_V·ω_i·(e + ŷ_P)
    // (the lead and the low-pass are 1 at DC), times 2/(c·Ts) for the Tustin integrator
    // pre-warped at the crossover (c = ω/tan(ωTs/2), 0.14 % off 2/Ts). 1e-7 relative: the
    // lead's and low-pass's transients are gone, the model settled to 1e-9.
    let d = &cfg.decoupled;
    let ts = cfg.timing.ts_s;
    let slope = (out.telemetry.u1_law_v - u_v_7000) / (1000.0 * ts);
    let w_i = 2.0 * PI * d.vcm_integrator_hz;
    let expected = law.vcm_gain_v_per_um()
        * w_i
        * (2.0 / (c_of(d.vcm_crossover_hz, ts) * ts))
        * (e + out.telemetry.yp_hat_um);
    approx::assert_relative_eq!(slope, expected, max_relative = 1e-7);
    assert!(out.telemetry.u1_law_v < d.vcm_limit_v);
}

#[test]
fn both_commands_stop_at_their_limits() {
    let cfg = cfg();
    let d = &cfg.decoupled;
    for e in [25.0, -25.0] {
        let mut law = DecoupledLaw::new(&cfg).unwrap();
        law.seek(e).unwrap();
        let out = law.step(&input(&cfg, 0, 0.0, e));
        assert_eq!(out.telemetry.u1_law_v, d.vcm_limit_v.copysign(e));
        assert_eq!(out.telemetry.u2_law_v, d.pzt_limit_v.copysign(e));
    }
}

/// The PZT model's state after the commands `u` (u[k] sent at sample k, the model at
/// rest before), from the estimator's own discretization of the nominal model.
fn model_after(cfg: &ControllerConfig, u: &[f64]) -> f64 {
    let (a, b, _) = nominal_model(&cfg.plant);
    let z = DelayedZoh::new(&a, &b, cfg.timing.ts_s, cfg.timing.td_s);
    let mut x = nalgebra::Vector4::zeros();
    let mut prev = 0.0;
    for &uk in u {
        let old = nalgebra::Vector2::new(0.0, prev);
        let new = nalgebra::Vector2::new(0.0, uk);
        x = z.phi * x + z.gamma_old * old + z.gamma_new * new;
        prev = uk;
    }
    x[2]
}

#[test]
fn coasting_advances_the_pzt_model_with_the_held_command_and_nothing_else() {
    // A sample without a measurement: the drive holds u_P; the model advances as if it
    // acted (the estimator's Φ, Γ on the 4-state model agree to rounding with the 2-state
    // block: 1e-12), and C_P, which sees only e, is untouched: after the coast the same
    // measurement gives the same u_P, bit for bit, as without it.
    let cfg = cfg();
    let mut coasted = DecoupledLaw::new(&cfg).unwrap();
    let mut plain = DecoupledLaw::new(&cfg).unwrap();
    for law in [&mut coasted, &mut plain] {
        law.seek(0.05).unwrap();
    }
    let u0 = coasted.step(&input(&cfg, 0, 0.0, 0.05)).telemetry.u2_law_v;
    plain.step(&input(&cfg, 0, 0.0, 0.05));
    coasted.coast();
    let a = coasted.step(&input(&cfg, 2, 0.01, 0.05));
    let b = plain.step(&input(&cfg, 1, 0.01, 0.05));
    assert_eq!(
        a.telemetry.u2_law_v.to_bits(),
        b.telemetry.u2_law_v.to_bits()
    );
    approx::assert_relative_eq!(
        a.telemetry.yp_hat_um,
        model_after(&cfg, &[u0, u0]),
        max_relative = 1e-12
    );
    approx::assert_relative_eq!(
        b.telemetry.yp_hat_um,
        model_after(&cfg, &[u0]),
        max_relative = 1e-12
    );
    assert!(a.telemetry.yp_hat_um > b.telemetry.yp_hat_um);
}

#[test]
fn a_link_delay_delays_the_pzt_model_by_whole_samples() {
    // With D = 2 the model's response to the same commands is the D = 0 one two samples
    // later, bit for bit (the same arithmetic on the same numbers); u_P does not depend
    // on the model, so both laws send the same PZT commands.
    let c0 = cfg();
    let mut c2 = cfg();
    c2.timing.delay_periods = 2;
    let mut l0 = DecoupledLaw::new(&c0).unwrap();
    let mut l2 = DecoupledLaw::new(&c2).unwrap();
    l0.seek(0.05).unwrap();
    l2.seek(0.05).unwrap();
    let mut y0 = Vec::new();
    let mut y2 = Vec::new();
    for k in 0..50 {
        let y = 0.001 * (k % 7) as f64;
        let a = l0.step(&input(&c0, k, y, 0.05));
        let b = l2.step(&input(&c2, k, y, 0.05));
        assert_eq!(
            a.telemetry.u2_law_v.to_bits(),
            b.telemetry.u2_law_v.to_bits()
        );
        y0.push(a.telemetry.yp_hat_um);
        y2.push(b.telemetry.yp_hat_um);
    }
    assert_eq!(&y2[..2], &[0.0, 0.0]);
    for k in 0..48 {
        assert_eq!(y2[k + 2].to_bits(), y0[k].to_bits(), "sample {k}");
    }
}

#[test]
fn a_resync_is_the_law_at_rest_with_its_reference() {
    // After any history, resync then a step is a fresh law's first step at the same
    // reference and measurement, bit for bit: the model at rest, nothing in flight,
    // every compensator and notch memory empty.
    let cfg = cfg();
    let mut used = DecoupledLaw::new(&cfg).unwrap();
    used.seek(3.0).unwrap();
    for k in 0..300 {
        used.step(&input(&cfg, k, 0.01 * k as f64, 3.0));
        if k % 50 == 7 {
            used.coast();
        }
    }
    used.resync(1.234, 5000.0);
    assert_eq!(used.reference_um(), 3.0);
    let mut fresh = DecoupledLaw::new(&cfg).unwrap();
    fresh.seek(3.0).unwrap();
    for k in 0..3 {
        let y = 1.234 + 0.001 * k as f64;
        let a = used.step(&input(&cfg, 300 + k, y, 3.0));
        let b = fresh.step(&input(&cfg, k, y, 3.0));
        assert_eq!(a, b, "step {k} after the resync");
    }
}

#[test]
fn a_non_finite_seek_is_refused_and_changes_nothing() {
    let cfg = cfg();
    let mut law = DecoupledLaw::new(&cfg).unwrap();
    law.seek(2.0).unwrap();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let e = law.seek(bad).unwrap_err();
        assert!(matches!(e, SeekError::NotFinite { .. }), "{e}");
        assert_eq!(law.reference_um(), 2.0);
    }
    assert_eq!(law.wire_mode(), wire::MODE_DECOUPLED);
    assert_eq!(law.loop_delay(), cfg.timing.loop_delay());
}

#[test]
fn each_law_refuses_the_others_mode_naming_both() {
    let paper_mode = ControllerConfig::default();
    let e = DecoupledLaw::new(&paper_mode).unwrap_err();
    assert_eq!(e.field(), Some("mode"));
    assert_eq!(
        e.to_string(),
        "mode = \"proposed\" is not a mode of the decoupled law (allowed: decoupled)"
    );
    let e = crate::Controller::new(&cfg()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "mode = \"decoupled\" is not a mode of the paper's controller \
         (allowed: proposed, conventional, vcm-only)"
    );
    let mut user = cfg();
    user.user_law.insert("kp".to_owned(), 1.0);
    let e = DecoupledLaw::new(&user).unwrap_err();
    assert_eq!(e.field(), Some("user_law.kp"));
}

#[test]
fn the_builtin_law_is_the_one_of_the_files_mode() {
    use crate::law::BuiltinLaw;
    for mode in Mode::ALL {
        let c = ControllerConfig {
            mode,
            ..ControllerConfig::default()
        };
        let law = BuiltinLaw::new(&c).unwrap();
        assert_eq!(law.mode(), mode);
        assert_eq!(law.wire_mode(), mode.wire_code());
        assert_eq!(law.paper().is_some(), mode != Mode::Decoupled);
        assert_eq!(law.config(), &c);
    }
}
