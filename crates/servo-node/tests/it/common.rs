//! A nominal-plant simulator written for the tests, independent of the library's
//! discretization: closed-form matrix exponentials of the double integrator and of the
//! damped second-order PZT, with the drive's delay split (old command on [t_k, t_k+Td),
//! new one on [t_k+Td, t_{k+1})).

use servo_node::{ControlOutput, Controller, ControllerConfig};

/// A 2-state block: x' = A x + B u, exactly sampled over a fixed interval.
#[derive(Clone, Copy, Debug)]
pub struct Zoh2 {
    /// e^{A t}.
    pub e: [[f64; 2]; 2],
    /// ∫_0^t e^{Aτ}dτ B.
    pub g: [f64; 2],
}

impl Zoh2 {
    /// Double integrator ÿ = b u over `t`.
    pub fn double_integrator(b: f64, t: f64) -> Self {
        Self {
            e: [[1.0, t], [0.0, 1.0]],
            g: [0.5 * b * t * t, b * t],
        }
    }

    /// ÿ = a1 y + a2 ẏ + b u (underdamped, a1 < 0) over `t`:
    /// e^{At} = e^{−σt}[cos(ωd t) I + sin(ωd t)/ωd (A + σ I)], σ = −a2/2,
    /// ∫ e^{Aτ}dτ B = A⁻¹ (e^{At} − I) B.
    pub fn second_order(a1: f64, a2: f64, b: f64, t: f64) -> Self {
        let sigma = -0.5 * a2;
        let wd = (-a1 - sigma * sigma).sqrt();
        let (c, s) = ((wd * t).cos(), (wd * t).sin());
        let k = (-sigma * t).exp();
        let q = s / wd;
        let e = [
            [k * (c + q * sigma), k * q],
            [k * q * a1, k * (c + q * (a2 + sigma))],
        ];
        // A⁻¹ = [[a2, −1], [−a1, 0]]/(−a1); (e − I) B = b [e01, e11 − 1].
        let (v0, v1) = (b * e[0][1], b * (e[1][1] - 1.0));
        let g = [(a2 * v0 - v1) / -a1, (-a1 * v0) / -a1];
        Self { e, g }
    }

    /// x ← e x + g u.
    pub fn apply(&self, x: [f64; 2], u: f64) -> [f64; 2] {
        [
            self.e[0][0] * x[0] + self.e[0][1] * x[1] + self.g[0] * u,
            self.e[1][0] * x[0] + self.e[1][1] * x[1] + self.g[1] * u,
        ]
    }
}

/// The nominal compensated plant of eq. 2–7 with the computation delay.
#[derive(Clone, Debug)]
pub struct NominalSim {
    /// VCM over Td and over Ts − Td.
    pub vcm: [Zoh2; 2],
    /// PZT over Td and over Ts − Td.
    pub pzt: [Zoh2; 2],
    /// [yV, ẏV].
    pub x1: [f64; 2],
    /// [yP, ẏP].
    pub x2: [f64; 2],
    /// The commands in force (applied at the previous t_k + Td).
    pub u_applied: [f64; 2],
    /// The link delay D: the command answering sample k acts at t_k + Td + D·Ts.
    pub delay_periods: usize,
    /// Commands sent and not yet acting, oldest first.
    pub in_flight: std::collections::VecDeque<[f64; 2]>,
}

impl NominalSim {
    /// The nominal plant of `cfg`, at rest.
    pub fn new(cfg: &ControllerConfig) -> Self {
        let (ts, td) = (cfg.timing.ts_s, cfg.timing.td_s);
        let p = &cfg.plant;
        let vcm = [
            Zoh2::double_integrator(p.b1_um_per_v_s2, td),
            Zoh2::double_integrator(p.b1_um_per_v_s2, ts - td),
        ];
        let pzt = [
            Zoh2::second_order(p.a1_per_s2, p.a2_per_s, p.b2_um_per_v_s2, td),
            Zoh2::second_order(p.a1_per_s2, p.a2_per_s, p.b2_um_per_v_s2, ts - td),
        ];
        Self {
            vcm,
            pzt,
            x1: [0.0; 2],
            x2: [0.0; 2],
            u_applied: [0.0; 2],
            delay_periods: 0,
            in_flight: std::collections::VecDeque::new(),
        }
    }

    /// The same plant behind a link delay of `d` periods (the first `d` samples hold 0 V,
    /// as a board with nothing due yet does).
    pub fn with_delay_periods(mut self, d: usize) -> Self {
        self.delay_periods = d;
        self
    }

    /// The head position y = yV + yP [µm] at this sample.
    pub fn y(&self) -> f64 {
        self.x1[0] + self.x2[0]
    }

    /// Advances one sample: the old command acts for Td, then for Ts − Td the one due now:
    /// `u` with D = 0, else the one sent D samples ago (held while none is due).
    pub fn advance(&mut self, u_vcm_v: f64, u_pzt_v: f64) {
        self.in_flight.push_back([u_vcm_v, u_pzt_v]);
        let due = if self.in_flight.len() > self.delay_periods {
            self.in_flight.pop_front().unwrap()
        } else {
            self.u_applied
        };
        let x1 = self.vcm[0].apply(self.x1, self.u_applied[0]);
        let x2 = self.pzt[0].apply(self.x2, self.u_applied[1]);
        self.x1 = self.vcm[1].apply(x1, due[0]);
        self.x2 = self.pzt[1].apply(x2, due[1]);
        self.u_applied = due;
    }
}

/// One closed-loop sample record.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    /// Head position measured at t_k [µm].
    pub y_um: f64,
    /// True plant state at t_k: [yV, ẏV, yP, ẏP].
    pub x: [f64; 4],
    /// The controller's answer.
    pub out: ControlOutput,
}

/// Closes the loop for `n` samples; `before(k, ctl)` runs before each step (seeks).
pub fn run_loop(
    ctl: &mut Controller,
    sim: &mut NominalSim,
    n: usize,
    mut before: impl FnMut(usize, &mut Controller),
) -> Vec<Sample> {
    let mut trace = Vec::with_capacity(n);
    for k in 0..n {
        before(k, ctl);
        let y = sim.y();
        let x = [sim.x1[0], sim.x1[1], sim.x2[0], sim.x2[1]];
        let out = ctl.step(y);
        sim.advance(out.u_vcm_v, out.u_pzt_v);
        trace.push(Sample { y_um: y, x, out });
    }
    trace
}

/// The paper's controller without notches: the nominal simulator has no resonances to
/// compensate, so the loop is then exactly the nominal one.
pub fn notch_free() -> ControllerConfig {
    let mut cfg = ControllerConfig::default();
    cfg.notches.vcm.clear();
    cfg.notches.pzt.clear();
    cfg
}

/// Step response of ωn²/(s² + 2ζωn s + ωn²) (ζ < 1) at `t`, for a unit step.
pub fn second_order_step(wn: f64, zeta: f64, t: f64) -> f64 {
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let k = (-zeta * wn * t).exp();
    1.0 - k * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin())
}
