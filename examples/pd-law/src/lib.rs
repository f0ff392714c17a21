//! A control law of your own, in about 100 lines: a dual-stage PD.
//!
//! With e = yr − y (µm) and Ts the sample period:
//!
//! - **VCM**, a PD with the derivative on the measurement (no kick at a seek), filtered
//!   by a first-order low-pass at `derivative_cutoff_hz` (a = exp(−2π·fc·Ts)):
//!   ẏ_k = a·ẏ_{k−1} + (1 − a)·(y_k − y_{k−1}) / ((g + 1)·Ts), where g is the number of
//!   samples coasted over since the last step; u_vcm = clamp(kp·e − kd·ẏ, ±u_vcm_max).
//! - **PZT**, proportional on the same error: u_pzt = clamp(kp_pzt·e, ±u_pzt_max).
//!   At rest e → 0, so the PZT returns to the middle of its stroke on its own.
//! - **Coast** (a sample without a measurement): g += 1, nothing else.
//! - **Resync** to (y, v): y_{k−1} = y, ẏ = v, g = 0.
//!
//! The first step after construction has no previous measurement: ẏ's input is 0 there.
//! Every parameter comes from the controller file's `[user_law]` table (names below,
//! each checked, a misspelt one refused), its timing from `[timing]`.
//!
//! The same law in Python (`examples/python/pd_servo.py`) answers the same samples with
//! the same commands to 1e-12 V: the equations above, in the same order.

use node_runtime::timing::LoopDelay;
use servo_node::law::{BuildLaw, ControlLaw, LawInput};
use servo_node::{ControlOutput, ControllerConfig, ControllerConfigError, SeekError, Telemetry};

/// The `[user_law]` parameters and their defaults (tuned for the default drive).
pub const PARAMETERS: [(&str, f64); 6] = [
    ("kp_v_per_um", 0.03),
    ("kd_v_s_per_um", 1.8e-5),
    ("derivative_cutoff_hz", 2000.0),
    ("kp_pzt_v_per_um", 0.3),
    ("u_vcm_max_v", 3.0),
    ("u_pzt_max_v", 1.0),
];

/// The dual-stage PD.
#[derive(Clone, Debug)]
pub struct PdLaw {
    kp: f64,
    kd: f64,
    a: f64,
    kp_pzt: f64,
    u_vcm_max: f64,
    u_pzt_max: f64,
    timing: LoopDelay,
    yr_um: f64,
    y_prev_um: Option<f64>,
    dy_um_per_s: f64,
    gap: u32,
}

impl BuildLaw for PdLaw {
    const NAME: &'static str = "pd-law";

    fn build(cfg: &ControllerConfig) -> Result<Self, ControllerConfigError> {
        let names = PARAMETERS.map(|(n, _)| n);
        cfg.check_user_law_names(Self::NAME, &names)?;
        let nyquist_hz = 0.5 / cfg.timing.ts_s;
        let [kp, kd, fc, kp_pzt, u_vcm_max, u_pzt_max] = PARAMETERS.map(|(name, default)| {
            let (ok, allowed): (&dyn Fn(f64) -> bool, String) = match name {
                "derivative_cutoff_hz" => (
                    &|v| v > 0.0 && v < nyquist_hz,
                    format!("in (0, {nyquist_hz}) Hz, below Nyquist"),
                ),
                _ => (&|v| v >= 0.0, ">= 0".to_owned()),
            };
            cfg.user_law_value(name, default, ok, &allowed)
        });
        Ok(Self {
            kp: kp?,
            kd: kd?,
            a: (-2.0 * std::f64::consts::PI * fc? * cfg.timing.ts_s).exp(),
            kp_pzt: kp_pzt?,
            u_vcm_max: u_vcm_max?,
            u_pzt_max: u_pzt_max?,
            timing: cfg.timing.loop_delay(),
            yr_um: 0.0,
            y_prev_um: None,
            dy_um_per_s: 0.0,
            gap: 0,
        })
    }
}

impl ControlLaw for PdLaw {
    fn loop_delay(&self) -> LoopDelay {
        self.timing
    }

    fn wire_mode(&self) -> u32 {
        wire::MODE_USER
    }

    fn seek(&mut self, yr_um: f64) -> Result<(), SeekError> {
        if !yr_um.is_finite() {
            return Err(SeekError::NotFinite { yr_um });
        }
        self.yr_um = yr_um;
        Ok(())
    }

    fn reference_um(&self) -> f64 {
        self.yr_um
    }

    fn step(&mut self, input: &LawInput) -> ControlOutput {
        let y = input.y_meas_um;
        let e = self.yr_um - y;
        let dy_in = match self.y_prev_um {
            Some(y_prev) => (y - y_prev) / ((f64::from(self.gap) + 1.0) * self.timing.ts_s),
            None => 0.0,
        };
        self.dy_um_per_s = self.a * self.dy_um_per_s + (1.0 - self.a) * dy_in;
        let u_vcm =
            (self.kp * e - self.kd * self.dy_um_per_s).clamp(-self.u_vcm_max, self.u_vcm_max);
        let u_pzt = (self.kp_pzt * e).clamp(-self.u_pzt_max, self.u_pzt_max);
        self.y_prev_um = Some(y);
        self.gap = 0;
        let mut t = Telemetry::of_reference(self.yr_um);
        (t.yv_hat_um, t.vv_hat_um_per_s, t.u1_law_v, t.u2_law_v) =
            (y, self.dy_um_per_s, u_vcm, u_pzt);
        ControlOutput {
            u_vcm_v: u_vcm,
            u_pzt_v: u_pzt,
            telemetry: t,
        }
    }

    fn coast(&mut self) {
        self.gap = self.gap.saturating_add(1);
    }

    fn resync(&mut self, y_um: f64, v_um_per_s: f64) {
        (self.y_prev_um, self.dy_um_per_s, self.gap) = (Some(y_um), v_um_per_s, 0);
    }
}
