//! The linear loops: γ = 0 and γ = 1 give G1 and G2 (eq. 32–34), and the cost of not
//! predicting across the computation delay.

use std::f64::consts::PI;

use servo_node::{Complex, Controller, ControllerConfig};

use super::common::{notch_free, run_loop, second_order_step, NominalSim};

const STEP_UM: f64 = 0.1;
const SAMPLES: usize = 80; // 2 ms: both loops have settled to well under 1e-3

/// The exact discrete closed loop under state feedback on the true state predicted to
/// t_k + Td, assembled from the tests' own ZOH matrices and the reported gains, in the
/// linear region: u1 = k1 (yr − yV) − k2 ẏV (eq. 9–10), u2 = F x2 + γ H [yV − yr, ẏV]ᵀ
/// (eq. 23). Returns y at every sample.
fn state_feedback_oracle(cfg: &ControllerConfig, ctl: &Controller, gamma: f64) -> Vec<f64> {
    let g = ctl.gains();
    let sim = NominalSim::new(cfg);
    let (mut x1, mut x2, mut u_old) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    let yr = STEP_UM;
    (0..SAMPLES)
        .map(|_| {
            let y = x1[0] + x2[0];
            let p1 = sim.vcm[0].apply(x1, u_old[0]);
            let p2 = sim.pzt[0].apply(x2, u_old[1]);
            let u1 = g.k1 * (yr - p1[0]) - g.k2 * p1[1];
            let u2 =
                g.f[0] * p2[0] + g.f[1] * p2[1] + gamma * (g.h[0] * (p1[0] - yr) + g.h[1] * p1[1]);
            x1 = sim.vcm[1].apply(p1, u1);
            x2 = sim.pzt[1].apply(p2, u2);
            u_old = [u1, u2];
            y
        })
        .collect()
}

fn closed_loop_step(gamma: f64) -> (ControllerConfig, Controller, Vec<super::common::Sample>) {
    let cfg = notch_free();
    let mut ctl = Controller::new(&cfg).unwrap();
    ctl.set_gamma_override(Some(gamma));
    let mut sim = NominalSim::new(&cfg);
    let trace = run_loop(&mut ctl, &mut sim, SAMPLES, |k, c| {
        if k == 0 {
            c.seek(STEP_UM).unwrap()
        }
    });
    (cfg, ctl, trace)
}

type LoopPoles = fn(&Controller, &ControllerConfig) -> (f64, f64);

/// ωn and ζ of G1 (eq. 33): b1k1/(s² + b1k2 s + b1k1).
fn g1_poles(ctl: &Controller, cfg: &ControllerConfig) -> (f64, f64) {
    let g = ctl.gains();
    let b1 = cfg.plant.b1_um_per_v_s2;
    let w = (b1 * g.k1).sqrt();
    (w, b1 * g.k2 / (2.0 * w))
}

/// ωn and ζ of G2 (eq. 34): −(a1+b2f1)/(s² − (a2+b2f2)s − (a1+b2f1)).
fn g2_poles(ctl: &Controller, cfg: &ControllerConfig) -> (f64, f64) {
    let g = ctl.gains();
    let p = &cfg.plant;
    let w = (-(p.a1_per_s2 + p.b2_um_per_v_s2 * g.f[0])).sqrt();
    (w, -(p.a2_per_s + p.b2_um_per_v_s2 * g.f[1]) / (2.0 * w))
}

fn check_loop(gamma: f64, wn: LoopPoles, other: LoopPoles, tol_cont: f64) {
    let (cfg, ctl, trace) = closed_loop_step(gamma);
    let g = *ctl.gains();
    // Linear region throughout: no saturation, |e1| inside yl.
    for s in &trace {
        let t = s.out.telemetry;
        assert!(t.u1_law_v.abs() < cfg.ptos.u1_max_v && t.u2_law_v.abs() < cfg.cnf.u2_max_v);
        assert!((t.yr_um - t.yv_hat_um).abs() <= g.yl_um);
    }
    // (a) Against the exact discrete closed loop: the estimator starts exact on an exact
    // model, so only rounding separates them (the two samplers agree to ~1e-14): 1e-9 of
    // the step.
    let oracle = state_feedback_oracle(&cfg, &ctl, gamma);
    for (k, (s, o)) in trace.iter().zip(&oracle).enumerate() {
        assert!(
            (s.y_um - o).abs() < 1e-9 * STEP_UM,
            "γ={gamma} k={k}: {} vs {o}",
            s.y_um
        );
    }
    // (b) Against the continuous loop's step response at the sample instants. The law is
    // computed on the exact state at t_k + Td (prediction), so Td costs nothing inside the
    // loop, but the zero-order hold acts like a delay of Ts/2 there: to first order it
    // lowers the damping by Δζ ≈ ωn Ts/4 and so raises the overshoot. `tol_cont` is argued
    // per loop from that (see the callers), and must stay well below the gap between G1
    // and G2 so the check tells the two loops apart (checked below).
    let (w, z) = wn(&ctl, &cfg);
    let mut worst = 0.0f64;
    for (k, s) in trace.iter().enumerate() {
        let t = k as f64 * cfg.timing.ts_s;
        let err = (s.y_um / STEP_UM - second_order_step(w, z, t)).abs();
        worst = worst.max(err);
    }
    assert!(
        worst < tol_cont,
        "γ={gamma}: worst deviation {worst} ≥ {tol_cont}"
    );
    // The other loop's continuous response is far from this one: at least 3 tol_cont.
    let (w_other, z_other) = other(&ctl, &cfg);
    let gap = trace
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let t = k as f64 * cfg.timing.ts_s;
            (s.y_um / STEP_UM - second_order_step(w_other, z_other, t)).abs()
        })
        .fold(0.0, f64::max);
    assert!(
        gap > 3.0 * tol_cont,
        "γ={gamma}: G1 and G2 not told apart ({gap})"
    );
}

#[test]
fn gamma_zero_gives_the_vcm_loop_g1() {
    // ωn = 2π·1200, ζ1 = 0.3 (0.1 µm seek): Δζ ≈ ωn Ts/4 = 0.047 raises the overshoot
    // exp(−πζ/√(1−ζ²)) from 0.372 to 0.440, 6.8 % of the step; 8 % leaves room for the
    // second-order terms (measured: 6.1 %).
    check_loop(0.0, g1_poles, g2_poles, 0.08);
}

#[test]
fn gamma_one_gives_the_pzt_loop_g2() {
    // ωn = 2π·5330, ζ = 0.92: ωn Ts/2 = 0.42 rad is no longer small, Δζ ≈ 0.21 takes the
    // loop to ζ ≈ 0.71 (overshoot 0.06 % → 4.2 %) and the hold also slows the rise by
    // about Ts/2 against a 60 µs rise time, ~8 % of the step: 15 % (measured: 10.4 %).
    check_loop(1.0, g2_poles, g1_poles, 0.15);
}

/// The PZT loop gain at `freq_hz`, broken at the PZT input: the plant's PZT input is an
/// injected sinusoid, the controller's PZT command is measured, L = −U2/Uin. The VCM loop
/// stays closed; γ is fixed at 0 so the loop is linear.
fn pzt_loop_gain(cfg: &ControllerConfig, freq_hz: f64) -> Complex<f64> {
    let mut ctl = Controller::new(cfg).unwrap();
    ctl.set_gamma_override(Some(0.0));
    let mut sim = NominalSim::new(cfg);
    let w = 2.0 * PI * freq_hz * cfg.timing.ts_s;
    let (settle, measure) = (800, 800);
    let (mut u_in_dft, mut u2_dft) = (Complex::new(0.0, 0.0), Complex::new(0.0, 0.0));
    for k in 0..settle + measure {
        let out = ctl.step(sim.y());
        let u_in = 0.1 * (w * k as f64).sin();
        sim.advance(out.u_vcm_v, u_in);
        if k >= settle {
            let phasor = Complex::from_polar(1.0, -w * k as f64);
            u_in_dft += phasor * u_in;
            u2_dft += phasor * out.u_pzt_v;
        }
    }
    -u2_dft / u_in_dft
}

#[test]
fn without_delay_prediction_the_pzt_loop_loses_about_20_degrees_at_5_khz() {
    let on = notch_free();
    let mut off = on.clone();
    off.predict_delay = false;
    let l_on = pzt_loop_gain(&on, 5000.0);
    let l_off = pzt_loop_gain(&off, 5000.0);
    let lag_deg = (l_on / l_off).arg().to_degrees();
    // A pure delay Td costs ω Td = 18° at 5 kHz. The predictor works through the
    // estimator (poles at 3.1–5.8 kHz), whose own response at 5 kHz moves the figure by a
    // few degrees (measured: 22.2°). [12°, 28°] is "about 20°" and fails both if the
    // prediction did nothing (0°) and if it made things worse (negative).
    assert!(
        (12.0..28.0).contains(&lag_deg),
        "extra lag without prediction {lag_deg}°"
    );
    // The measurement is not degenerate: |L| is of order 0.1 (measured 0.10 with
    // prediction), well inside [0.05, 0.5].
    assert!(
        l_on.norm() > 0.05 && l_on.norm() < 0.5,
        "|L| = {}",
        l_on.norm()
    );
}
