//! `launch delay`: the sine-injection measurement recovers known loops (a discrete loop
//! in closed form, and the notch-free nominal loop from this file's own state space),
//! and on the emulated drive the margins fall with D, more so for a controller not told D.

// The state-space oracle indexes small matrices; index loops read as the equations do.
#![allow(clippy::needless_range_loop)]

use std::f64::consts::PI;
use std::sync::OnceLock;

use lab::delay::loopgain::{
    log_grid, margins, measure_loop, measure_tone, unwrap_phase, Injection, LoopPoint, Path,
};
use lab::delay::{run, DelayReport, DelaySetup, SeekOutcome};
use lab::paper::{reproduce, PaperSetup};
use plant_node::{Complex, DriveConfig};
use servo_node::{Controller, ControllerConfig};

type C = Complex<f64>;

const TS: f64 = 25e-6;
const TD: f64 = 10e-6;

fn report() -> &'static DelayReport {
    static R: OnceLock<DelayReport> = OnceLock::new();
    R.get_or_init(|| run(&DelaySetup::default()).expect("the default study runs"))
}

/// The discrete loop u_ctrl,k = a·u_ctrl,k−1 − K·u_total,k−3, u_total = u_ctrl + w:
/// L(z) = K z⁻³/(1 − a z⁻¹), closed-loop poles the roots of z³ − a z² + K.
struct Lag3 {
    a: f64,
    k: f64,
    u_ctrl: f64,
    total: [f64; 3],
}

impl Lag3 {
    fn new(a: f64, k: f64) -> Self {
        Self {
            a,
            k,
            u_ctrl: 0.0,
            total: [0.0; 3],
        }
    }
    fn step(&mut self, w: f64) -> (f64, f64) {
        self.u_ctrl = self.a * self.u_ctrl - self.k * self.total[2];
        let t = self.u_ctrl + w;
        self.total = [t, self.total[0], self.total[1]];
        (self.u_ctrl, t)
    }
    fn l(&self, f_hz: f64) -> C {
        let zi = C::from_polar(1.0, -2.0 * PI * f_hz * TS);
        self.k * zi * zi * zi / (1.0 - self.a * zi)
    }
}

#[test]
fn the_tone_measurement_recovers_a_discrete_loop_in_closed_form() {
    // a = 0.9, K = 0.5: |L| = 5 at DC, crossover where |1 − a e^{−jθ}| = K, i.e.
    // cos θ = (1 + a² − K²)/(2a); closed-loop poles of z³ − 0.9 z² + 0.5 inside the unit
    // circle (largest |z| ≈ 0.87; otherwise no run would be steady). A linear loop, whole
    // periods in the window, the transient decayed by 0.87^4000: L comes back to rounding
    // (sums of 4000 terms of order 1: 1e-12; 1e-9 leaves room).
    let inj = Injection {
        amplitude_v: 0.1,
        settle_samples: 4000,
        window_samples: 4000,
    };
    let freqs = log_grid(200.0, 15_000.0, 120, inj.bin_hz(TS));
    let oracle = Lag3::new(0.9, 0.5);
    let mut points: Vec<LoopPoint> = freqs
        .iter()
        .map(|&f| {
            let mut sys = Lag3::new(0.9, 0.5);
            let tone = measure_tone(|w| sys.step(w), f, TS, &inj);
            assert!(tone.steady, "{f} Hz");
            let exact = oracle.l(f);
            assert!(
                (tone.l - exact).norm() < 1e-9 * exact.norm(),
                "{f} Hz: {} vs {exact}",
                tone.l
            );
            LoopPoint {
                freq_hz: f,
                re: tone.l.re,
                im: tone.l.im,
                mag_db: 20.0 * tone.l.norm().log10(),
                phase_deg: 0.0,
                steady: true,
            }
        })
        .collect();
    unwrap_phase(&mut points);

    // The margins against the closed form: crossover θc from the cosine above, PM =
    // 180° + arg L(θc); the phase crossover by bisection on arg L = −180°. On a grid 3.7 %
    // apart, linear interpolation of smooth dB and degrees against log f errs by
    // (Δ ln f)²/8 times their curvature: under 0.5 % in frequency, 0.3° and 0.05 dB here.
    let m = margins(&points);
    assert!(m.stable && m.points_left_out == 0);
    let (a, k) = (0.9_f64, 0.5_f64);
    let theta_c = ((1.0 + a * a - k * k) / (2.0 * a)).acos();
    let fc = theta_c / (2.0 * PI * TS);
    let pm = 180.0 + oracle.l(fc).arg().to_degrees();
    let fc_meas = m.crossover_hz.unwrap();
    assert!((fc_meas / fc - 1.0).abs() < 5e-3, "fc {fc_meas} vs {fc}");
    assert!(
        (m.phase_margin_deg.unwrap() - pm).abs() < 0.3,
        "PM {:?} vs {pm}",
        m.phase_margin_deg
    );
    // arg L falls monotonically from 0 at DC: bisect for −180° between 1 Hz and Nyquist.
    let phase = |f: f64| {
        let zi = C::from_polar(1.0, -2.0 * PI * f * TS);
        -3.0 * 2.0 * PI * f * TS - (1.0 - a * zi).arg()
    };
    let (mut lo, mut hi) = (1.0, 0.5 / TS);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if phase(mid) > -PI {
            lo = mid
        } else {
            hi = mid
        }
    }
    let gm = -20.0 * oracle.l(lo).norm().log10();
    let gm_meas = m.gain_margin_db.unwrap();
    assert!((gm_meas - gm).abs() < 0.05, "GM {gm_meas} vs {gm} dB");
    assert!((m.phase_crossover_hz.unwrap() / lo - 1.0).abs() < 5e-3);
}

/// x' = A x + B u of one 2-state block sampled over `t`: (e^{At}, ∫_0^t e^{Aτ}dτ B), in
/// closed form (this file's own, not the library's).
fn zoh2(a1: f64, a2: f64, b: f64, t: f64) -> ([[f64; 2]; 2], [f64; 2]) {
    if a1 == 0.0 && a2 == 0.0 {
        return ([[1.0, t], [0.0, 1.0]], [0.5 * b * t * t, b * t]);
    }
    // Underdamped ÿ = a1 y + a2 ẏ + b u: e^{At} = e^{−σt}[cos ωd t I + sin ωd t/ωd (A + σI)].
    let sigma = -0.5 * a2;
    let wd = (-a1 - sigma * sigma).sqrt();
    let (c, s, k) = ((wd * t).cos(), (wd * t).sin(), (-sigma * t).exp());
    let q = s / wd;
    let e = [
        [k * (c + q * sigma), k * q],
        [k * q * a1, k * (c + q * (a2 + sigma))],
    ];
    let (v0, v1) = (b * e[0][1], b * (e[1][1] - 1.0));
    (e, [(a2 * v0 - v1) / -a1, v0])
}

fn mul2(a: &[[f64; 2]; 2], b: &[[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let mut r = [[0.0; 2]; 2];
    for i in 0..2 {
        for j in 0..2 {
            r[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j];
        }
    }
    r
}

/// One block's exact delayed sampling: Φ = E(Ts−Td) E(Td), Γ_old = E(Ts−Td) g(Td),
/// Γ_new = g(Ts−Td), and E(Td), g(Td) for the prediction.
struct Block {
    phi: [[f64; 2]; 2],
    g_old: [f64; 2],
    g_new: [f64; 2],
    e_td: [[f64; 2]; 2],
    g_td: [f64; 2],
}

fn block(a1: f64, a2: f64, b: f64) -> Block {
    let (e_td, g_td) = zoh2(a1, a2, b, TD);
    let (e_new, g_new) = zoh2(a1, a2, b, TS - TD);
    Block {
        phi: mul2(&e_new, &e_td),
        g_old: [
            e_new[0][0] * g_td[0] + e_new[0][1] * g_td[1],
            e_new[1][0] * g_td[0] + e_new[1][1] * g_td[1],
        ],
        g_new,
        e_td,
        g_td,
    }
}

/// y/u of a block at z: [1 0](zI − Φ)⁻¹(Γ_old z⁻¹ + Γ_new).
fn block_response(b: &Block, z: C) -> C {
    let g = [b.g_old[0] / z + b.g_new[0], b.g_old[1] / z + b.g_new[1]];
    let (m00, m01, m10, m11) = (z - b.phi[0][0], -b.phi[0][1], -b.phi[1][0], z - b.phi[1][1]);
    (m11 * g[0] - m01 * g[1]) / (m00 * m11 - m01 * m10)
}

/// Gaussian elimination with partial pivoting on an n×n complex system.
fn solve<const N: usize>(mut a: [[C; N]; N], mut b: [C; N]) -> [C; N] {
    for col in 0..N {
        let p = (col..N)
            .max_by(|&i, &j| a[i][col].norm().total_cmp(&a[j][col].norm()))
            .unwrap();
        a.swap(col, p);
        b.swap(col, p);
        for row in col + 1..N {
            let f = a[row][col] / a[col][col];
            for k in col..N {
                let v = a[col][k];
                a[row][k] -= f * v;
            }
            let v = b[col];
            b[row] -= f * v;
        }
    }
    let mut x = [C::new(0.0, 0.0); N];
    for i in (0..N).rev() {
        let s: C = (i + 1..N).map(|k| a[i][k] * x[k]).sum();
        x[i] = (b[i] - s) / a[i][i];
    }
    x
}

/// The PZT loop broken at the PZT command, at D = 0, γ = 1, yr = 0, in the linear region,
/// from the state space: the controller (current estimator x̂ = x̄ + M(y − C x̄),
/// prediction x_p = e^{A Td} x̂ + g(Td) u_{k−1}, u = K x_p, time update x̄' = Φ x̂ +
/// Γ_old u_{k−1} + Γ_new u_k) gives C(z) = U/Y for both commands; with the plant's P_V, P_P,
/// L = −C_P P_P/(1 − P_V C_V).
fn nominal_pzt_loop(cfg: &ControllerConfig, f_hz: f64) -> C {
    let p = &cfg.plant;
    let v = block(0.0, 0.0, p.b1_um_per_v_s2);
    let z_blk = block(p.a1_per_s2, p.a2_per_s, p.b2_um_per_v_s2);
    let g = *Controller::new(cfg).unwrap().gains();
    // u1 = k2((k1/k2)(0 − x0) − x1); u2 = F [x2, x3] + 1·H [x0 − 0, x1].
    let k = [[-g.k1, -g.k2, 0.0, 0.0], [g.h[0], g.h[1], g.f[0], g.f[1]]];
    let m = g.estimator_m;
    let c = [1.0, 0.0, 1.0, 0.0];
    // 4×4 and 4×2 matrices of the block-diagonal model.
    let mut phi = [[0.0; 4]; 4];
    let mut e_td = [[0.0; 4]; 4];
    let mut g_old = [[0.0; 2]; 4];
    let mut g_new = [[0.0; 2]; 4];
    let mut g_td = [[0.0; 2]; 4];
    for (j, b) in [&v, &z_blk].into_iter().enumerate() {
        for r in 0..2 {
            for s in 0..2 {
                phi[2 * j + r][2 * j + s] = b.phi[r][s];
                e_td[2 * j + r][2 * j + s] = b.e_td[r][s];
            }
            g_old[2 * j + r][j] = b.g_old[r];
            g_new[2 * j + r][j] = b.g_new[r];
            g_td[2 * j + r][j] = b.g_td[r];
        }
    }
    // A_x = I − M C.
    let mut ax = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            ax[i][j] = f64::from(i == j) - m[i] * c[j];
        }
    }
    let mat = |a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]| {
        let mut r = [[0.0; 4]; 4];
        for i in 0..4 {
            for j in 0..4 {
                r[i][j] = (0..4).map(|l| a[i][l] * b[l][j]).sum();
            }
        }
        r
    };
    let phi_ax = mat(&phi, &ax);
    let etd_ax = mat(&e_td, &ax);
    let z = C::from_polar(1.0, 2.0 * PI * f_hz * TS);
    let zero = C::new(0.0, 0.0);
    let mut a = [[zero; 6]; 6];
    let mut rhs = [zero; 6];
    // Rows 0..4: (zI − Φ A_x) X̄ − (Γ_old z⁻¹ + Γ_new) U = Φ M Y.
    for i in 0..4 {
        for j in 0..4 {
            a[i][j] = C::from(-phi_ax[i][j]) + if i == j { z } else { zero };
        }
        for j in 0..2 {
            a[i][4 + j] = -(g_old[i][j] / z + g_new[i][j]);
        }
        rhs[i] = C::from((0..4).map(|l| phi[i][l] * m[l]).sum::<f64>());
    }
    // Rows 4..6: (I − K g(Td) z⁻¹) U − K e_td A_x X̄ = K e_td M Y.
    for r in 0..2 {
        for j in 0..4 {
            a[4 + r][j] = C::from(-(0..4).map(|l| k[r][l] * etd_ax[l][j]).sum::<f64>());
        }
        for j in 0..2 {
            let kg: f64 = (0..4).map(|l| k[r][l] * g_td[l][j]).sum();
            a[4 + r][4 + j] = C::from(f64::from(r == j)) - kg / z;
        }
        let ketd_m: f64 = (0..4)
            .map(|l| k[r][l] * (0..4).map(|q| e_td[l][q] * m[q]).sum::<f64>())
            .sum();
        rhs[4 + r] = C::from(ketd_m);
    }
    let x = solve(a, rhs);
    let (c_v, c_p) = (x[4], x[5]);
    let (p_v, p_p) = (block_response(&v, z), block_response(&z_blk, z));
    -c_p * p_p / (1.0 - p_v * c_v)
}

#[test]
fn on_the_notch_free_nominal_drive_the_measured_pzt_loop_is_the_state_space_one() {
    // The drive without resonances, runout, noise or ADC quantization, the controller
    // without notches: everything linear (0.1 V of injection keeps the laws far from
    // saturation and PTOS in its ±9 µm linear region), so the measurement must give the
    // loop of the state space above. Both sides sample exactly (the drive by its matrix
    // exponential, this file by the closed forms), the transient has decayed by far more
    // than 1e-9 over 4000 samples (the slowest closed-loop pole is above 300 Hz), and the
    // window holds whole periods: what is left is rounding (1e-13 of |L| here), and 1e-9
    // is far below what any modelling slip gives (3 % on one gain fails it; a sample of
    // delay at 2 kHz is 18°).
    let mut drive = DriveConfig::default().without_disturbances();
    drive.vcm.resonances.clear();
    drive.pzt.resonances.clear();
    drive.sensor.adc_step_nm = 0.0;
    let mut ctrl = ControllerConfig::default();
    ctrl.notches.vcm.clear();
    ctrl.notches.pzt.clear();
    let setup = DelaySetup::default();
    let freqs = [300.0, 1000.0, 2000.0, 2880.0, 6000.0, 12000.0];
    let pts = measure_loop(&drive, &ctrl, 0, Path::Pzt, &freqs, &setup.pzt).unwrap();
    for p in &pts {
        assert!(p.steady, "{} Hz", p.freq_hz);
        let exact = nominal_pzt_loop(&ctrl, p.freq_hz);
        let got = C::new(p.re, p.im);
        assert!(
            (got - exact).norm() < 1e-9 * exact.norm(),
            "{} Hz: measured {got}, state space {exact}",
            p.freq_hz
        );
    }
}

#[test]
fn told_the_delay_every_loop_margin_shrinks_with_every_period() {
    // On the emulated drive the told controller's loops lose phase and gain margin at
    // each added period (its prediction is exact on the nominal model, not on the drive
    // behind its notches, and the loop at the actuator sees the whole delay). The steps
    // measured are ≥ 2.8° and ≥ 0.7 dB (PZT) and ≥ 1.6° (VCM); the measurement repeats to
    // far better than 0.1° (quantization noise averaged over 4000 samples), so a strict
    // decrease is a property of the loops, not of the noise.
    let r = report();
    for w in r.rows.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let d = b.delay_periods;
        for (what, x, y) in [
            (
                "PZT PM",
                a.pzt.told.phase_margin_deg,
                b.pzt.told.phase_margin_deg,
            ),
            (
                "PZT GM",
                a.pzt.told.gain_margin_db,
                b.pzt.told.gain_margin_db,
            ),
            (
                "VCM PM",
                a.vcm.told.phase_margin_deg,
                b.vcm.told.phase_margin_deg,
            ),
        ] {
            let (x, y) = (x.expect(what), y.expect(what));
            assert!(y < x, "{what} at D = {d}: {y} not below {x}");
        }
        assert!(b.pzt.told.stable && b.vcm.told.stable, "D = {d}");
    }
}

#[test]
fn not_told_the_delay_the_loops_are_worse_than_told_from_one_period_on() {
    // Not told, the estimator predicts over Td only: D·Ts of delay it does not know
    // about. At D = 0 the two are the same controller and must measure the same (to the
    // bit: the same runs); from D = 1 every loop has less phase margin, or none.
    let r = report();
    let worse = |told: &lab::delay::loopgain::Margins, not: &lab::delay::loopgain::Margins| {
        !not.stable || not.phase_margin_deg.unwrap() < told.phase_margin_deg.unwrap()
    };
    assert_eq!(r.rows[0].pzt.told, r.rows[0].pzt.not_told);
    assert_eq!(r.rows[0].vcm.told, r.rows[0].vcm.not_told);
    for row in &r.rows[1..] {
        assert!(
            worse(&row.pzt.told, &row.pzt.not_told),
            "PZT, D = {}",
            row.delay_periods
        );
        assert!(
            worse(&row.vcm.told, &row.vcm.not_told),
            "VCM, D = {}",
            row.delay_periods
        );
    }
    // And not knowing D destabilises the PZT loop within the study, knowing it does not.
    assert!(r.not_told.pzt_unstable.is_some());
    assert!(r.told.pzt_unstable.is_none());
}

#[test]
fn at_d_zero_the_study_runs_what_launch_paper_runs() {
    // The PES and the settling times are `launch paper`'s own runs and the monitor's
    // figures, not a copy: at D = 0 they must be its numbers exactly.
    let paper = reproduce(&PaperSetup::default()).unwrap();
    let row = &report().rows[0];
    assert_eq!(
        row.pes_3sigma_nm,
        Some(paper.track_following.pes_3sigma_dual_nm)
    );
    for (o, s) in row.seeks.iter().zip(&paper.seek) {
        assert_eq!(
            *o,
            SeekOutcome::Settled {
                ms: s.proposed_ms.unwrap()
            },
            "{} µm",
            s.length_um
        );
    }
}
