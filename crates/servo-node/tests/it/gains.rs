//! The controller's gains against the values decoded in `docs/paper-notes.md`.

use std::f64::consts::PI;

use approx::assert_relative_eq;
use nalgebra::{Matrix4, RowVector4, Vector4};
use servo_node::{Controller, ControllerConfig, Mode};

type C64 = servo_node::Complex<f64>;

/// |det(M)| relative to Hadamard's bound Π‖row_i‖ (the largest it could be): a root of
/// the characteristic polynomial makes this vanish to rounding, ~1e-15 per term.
fn relative_det(m: &Matrix4<C64>) -> f64 {
    let bound: f64 = (0..4)
        .map(|i| m.row(i).iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt())
        .product();
    m.determinant().norm() / bound
}

fn freq_hz_and_zeta(s: servo_node::Complex<f64>) -> (f64, f64) {
    (s.norm() / (2.0 * PI), -s.re / s.norm())
}

#[test]
fn ptos_and_cnf_gains_match_the_decoded_values_for_every_scheduled_damping() {
    // Decoded values carry 3–4 significant digits: 0.3 % relative covers the last one.
    let mut ctl = Controller::new(&ControllerConfig::default()).unwrap();
    for len in [0.5, 2.0, 10.0] {
        let yr = ctl.reference_um() + len;
        ctl.seek(yr).unwrap();
        let g = *ctl.gains();
        let z = g.zeta1;
        assert_relative_eq!(g.k1, 0.334, max_relative = 3e-3);
        assert_relative_eq!(g.k2, 8.87e-5 * z, max_relative = 3e-3);
        assert_relative_eq!(g.yl_um, 8.97, max_relative = 3e-3);
        assert_relative_eq!(g.alpha, 1.0 / (2.0 * z * z), max_relative = 1e-12);
        assert_relative_eq!(g.f[0], -0.2795, max_relative = 5e-4);
        assert_relative_eq!(g.f[1], -7.14e-5, max_relative = 1e-3);
        assert_relative_eq!(g.h[0], -2.47, max_relative = 3e-3);
        assert_relative_eq!(g.h[1], -1.435e-4 + 3.51e-5 * z, max_relative = 3e-3);
    }
}

#[test]
fn pzt_closed_loop_a2_plus_b2_f_sits_at_5_33_khz_with_damping_0_92() {
    let cfg = ControllerConfig::default();
    let g = *Controller::new(&cfg).unwrap().gains();
    let p = &cfg.plant;
    let w2 = -(p.a1_per_s2 + p.b2_um_per_v_s2 * g.f[0]);
    let two_zeta_w = -(p.a2_per_s + p.b2_um_per_v_s2 * g.f[1]);
    // Notes: 5.33 kHz, ζ 0.92 (3 digits): 0.2 % and ±0.005.
    assert_relative_eq!(w2.sqrt() / (2.0 * PI), 5330.0, max_relative = 2e-3);
    assert!((two_zeta_w / (2.0 * w2.sqrt()) - 0.92).abs() < 5e-3);
}

#[test]
fn estimator_continuous_poles_are_at_3_14_and_5_76_khz() {
    let g = *Controller::new(&ControllerConfig::default())
        .unwrap()
        .gains();
    let p = g.estimator_poles_s;
    // Sorted by modulus: the 3.14 kHz pair first. Quoted to 3 digits: 0.3 %, ±0.005.
    for (s, (f0, z0)) in p.iter().zip([
        (3140.0, 0.92),
        (3140.0, 0.92),
        (5760.0, 0.89),
        (5760.0, 0.89),
    ]) {
        let (f, z) = freq_hz_and_zeta(*s);
        assert_relative_eq!(f, f0, max_relative = 3e-3);
        assert!((z - z0).abs() < 5e-3, "ζ = {z} for {s}");
    }
    // Conjugate pairs.
    assert_relative_eq!(p[0].im, -p[1].im, max_relative = 1e-9);
    assert_relative_eq!(p[2].im, -p[3].im, max_relative = 1e-9);
}

#[test]
fn estimator_poles_are_the_eigenvalues_of_a_d_minus_l_c_d_by_the_characteristic_polynomial() {
    // Independent oracle: det(sI − (A − L C)) evaluated at each reported pole, relative to
    // Hadamard's bound: it must vanish to rounding; 1e-9 leaves room for the eigenvalue
    // solver's backward error (~1e-15 ‖A‖ on entries up to 5e8).
    let cfg = ControllerConfig::default();
    let g = *Controller::new(&cfg).unwrap().gains();
    let p = &cfg.plant;
    let l = Vector4::from(cfg.estimator.l_continuous);
    #[rustfmt::skip]
    let a = Matrix4::new(
        0.0, 1.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
        0.0, 0.0, p.a1_per_s2, p.a2_per_s,
    );
    let acl = a - l * RowVector4::new(1.0, 0.0, 1.0, 0.0);
    let acl_c = acl.map(|v| servo_node::Complex::new(v, 0.0));
    for s in g.estimator_poles_s {
        let m = Matrix4::<C64>::identity() * s - acl_c;
        let r = relative_det(&m);
        assert!(r < 1e-9, "relative det {r} at {s}");
    }
}

#[test]
fn discrete_estimator_poles_are_exp_s_ts_and_are_the_error_poles_of_the_current_estimator() {
    let cfg = ControllerConfig::default();
    let ctl = Controller::new(&cfg).unwrap();
    let g = *ctl.gains();
    let ts = cfg.timing.ts_s;
    for (s, z) in g.estimator_poles_s.iter().zip(g.estimator_poles_z) {
        let expected = (s * ts).exp();
        assert!((z - expected).norm() < 1e-15, "{z} vs {expected}");
    }
    // The error of the prior x̄ evolves as e ← (Φ − Φ M C) e. Build Φ independently (the
    // tests' closed-form sampler) and check that the characteristic polynomial of
    // Φ − Φ M C vanishes at each z, relative to Hadamard's bound below 1e-9 (the two
    // samplers agree to ~1e-14; Ackermann's rounding on this well-scaled 4×4 is similar).
    let sim = super::common::NominalSim::new(&{
        let mut c = cfg.clone();
        c.timing.td_s = 0.0;
        c
    });
    let (v, pz) = (sim.vcm[1], sim.pzt[1]);
    let mut phi = Matrix4::zeros();
    for i in 0..2 {
        for j in 0..2 {
            phi[(i, j)] = v.e[i][j];
            phi[(2 + i, 2 + j)] = pz.e[i][j];
        }
    }
    let m = Vector4::from(g.estimator_m);
    let err = phi - phi * m * RowVector4::new(1.0, 0.0, 1.0, 0.0);
    let err_c = err.map(|v| servo_node::Complex::new(v, 0.0));
    for z in g.estimator_poles_z {
        let r = relative_det(&(Matrix4::<C64>::identity() * z - err_c));
        assert!(r < 1e-9, "relative det {r} at {z}");
    }
    // L_p = Φ M.
    let lp = phi * m;
    for i in 0..4 {
        assert_relative_eq!(lp[i], g.estimator_lp[i], max_relative = 1e-9);
    }
}

#[test]
fn h_follows_zeta1_on_each_seek_and_track_following_uses_its_own_damping() {
    let cfg = ControllerConfig::default();
    let mut ctl = Controller::new(&cfg).unwrap();
    assert_eq!(ctl.gains().zeta1, cfg.schedule.track_following_zeta1);
    assert_eq!(ctl.gains().beta_per_um, cfg.cnf.beta_small_per_um);
    assert_eq!(cfg.mode, Mode::Proposed);
    ctl.seek(2.0).unwrap();
    let z = ctl.gains().zeta1;
    let w = 2.0 * PI * cfg.ptos.omega1_hz;
    let p = &cfg.plant;
    let k2 = 2.0 * w * z / p.b1_um_per_v_s2;
    let h2 = (p.a2_per_s + p.b2_um_per_v_s2 * ctl.gains().f[1] + p.b1_um_per_v_s2 * k2)
        / p.b2_um_per_v_s2;
    assert_relative_eq!(ctl.gains().h[1], h2, max_relative = 1e-12);
    assert_eq!(ctl.gains().beta_per_um, cfg.cnf.beta_large_per_um);
}
