//! The decoupled law's compensators C_V (eq. D4) and C_P (eq. D2) as discrete sections,
//! the PZT model of eq. D3, and the nominal loops' frequency responses (eq. D6).
//!
//! Every section is the Tustin map of a continuous one ([`Biquad::tustin`], the map the
//! notches use), pre-warped at the frequency where it matters: the PI and the lead at
//! the VCM crossover (so that C_V there is the continuous one), each low-pass at its
//! corner, the PZT's lead–lag at the geometric mean of its zero and pole.
//!
//! The plant of the design is the nominal model of the controller file's `[plant]`
//! (eq. 2–7), sampled exactly with the delay Td + D·Ts ([`DelayedZoh`], the estimator's
//! discretization): G(z) = C (zI − Φ)⁻¹ (Γ_new + Γ_old z⁻¹) z⁻ᴰ.

use std::f64::consts::PI;

use nalgebra::{Complex, Matrix2, Matrix4, RowVector4, Vector2};

use crate::config::{ControllerConfig, DecoupledConfig, NominalPlantConfig};
use crate::estimator::{nominal_model, DelayedZoh};
use crate::notch::Biquad;

/// Sections in series behind a gain: a compensator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Compensator<const N: usize> {
    gain: f64,
    sections: [Biquad; N],
    /// The sections as built (their memories empty), for a reset.
    fresh: [Biquad; N],
}

impl<const N: usize> Compensator<N> {
    fn new(gain: f64, sections: [Biquad; N]) -> Self {
        Self {
            gain,
            sections,
            fresh: sections,
        }
    }

    /// One sample through the gain and every section.
    #[inline]
    pub fn process(&mut self, x: f64) -> f64 {
        let mut y = self.gain * x;
        for s in &mut self.sections {
            y = s.process(y);
        }
        y
    }

    /// Empties every section's memory.
    pub fn reset(&mut self) {
        self.sections = self.fresh;
    }

    /// The compensator's discrete frequency response at `freq_hz`.
    pub fn frequency_response(&self, freq_hz: f64, ts_s: f64) -> Complex<f64> {
        self.sections
            .iter()
            .fold(Complex::new(self.gain, 0.0), |h, s| {
                h * s.frequency_response(freq_hz, ts_s)
            })
    }

    /// The gain in front of the sections (K_V or K_P).
    pub fn gain(&self) -> f64 {
        self.gain
    }
}

/// C_V of eq. D4: K_V · (s + ω_i)/s · (s/ω_z + 1)/(s/ω_p + 1) · 1/(s/ω_l + 1).
pub type VcmCompensator = Compensator<3>;
/// C_P of eq. D2: K_P · (s/ω_a + 1)/(s/ω_b + 1) · ω_f²/(s² + 2ζ_f ω_f s + ω_f²).
pub type PztCompensator = Compensator<2>;

fn w(hz: f64) -> f64 {
    2.0 * PI * hz
}

/// The nominal model sampled with the loop's delay, and its frequency responses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NominalPlant {
    zoh: DelayedZoh,
    c: RowVector4<f64>,
    ts_s: f64,
    delay_periods: u32,
}

impl NominalPlant {
    /// The plant of `plant` sampled at `ts_s` with the delay `td_s` + `delay_periods`·Ts.
    pub fn new(plant: &NominalPlantConfig, ts_s: f64, td_s: f64, delay_periods: u32) -> Self {
        let (a, b, c) = nominal_model(plant);
        Self {
            zoh: DelayedZoh::new(&a, &b, ts_s, td_s),
            c,
            ts_s,
            delay_periods,
        }
    }

    /// [G_V, G_P] at `freq_hz` [µm/V]: the head's response to each command before its
    /// notches (behind the notches the drive is this model).
    pub fn response(&self, freq_hz: f64) -> [Complex<f64>; 2] {
        let z = Complex::from_polar(1.0, w(freq_hz) * self.ts_s);
        let m: Matrix4<Complex<f64>> =
            Matrix4::from_diagonal_element(z) - self.zoh.phi.map(|v| Complex::new(v, 0.0));
        let Some(inv) = m.try_inverse() else {
            // z is an open-loop pole on the unit circle (the VCM's at DC): infinite gain.
            return [Complex::new(f64::INFINITY, 0.0); 2];
        };
        let c = self.c.map(|v| Complex::new(v, 0.0));
        let delay = z.powi(-(self.delay_periods as i32));
        let mut out = [Complex::new(0.0, 0.0); 2];
        for (j, g) in out.iter_mut().enumerate() {
            let gamma = self.zoh.gamma_new.column(j).map(|v| Complex::new(v, 0.0))
                + self.zoh.gamma_old.column(j).map(|v| Complex::new(v, 0.0)) / z;
            *g = (c * inv * gamma)[0] * delay;
        }
        out
    }

    /// The PZT block of the sampled model: (Φ_P, Γ_old,P, Γ_new,P), exact because A_D is
    /// block diagonal (eq. 2–4).
    pub fn pzt_block(&self) -> (Matrix2<f64>, Vector2<f64>, Vector2<f64>) {
        let z = &self.zoh;
        (
            z.phi.fixed_view::<2, 2>(2, 2).into_owned(),
            z.gamma_old.fixed_view::<2, 1>(2, 1).into_owned(),
            z.gamma_new.fixed_view::<2, 1>(2, 1).into_owned(),
        )
    }
}

/// The two compensators of `cfg.decoupled`, K_V set for |L_V| = 1 at
/// `decoupled.vcm_crossover_hz` on `plant`.
pub fn compensators(
    cfg: &ControllerConfig,
    plant: &NominalPlant,
) -> (VcmCompensator, PztCompensator) {
    let d: &DecoupledConfig = &cfg.decoupled;
    let ts = cfg.timing.ts_s;
    let fc = d.vcm_crossover_hz;
    let pi = Biquad::tustin([0.0, 1.0, w(d.vcm_integrator_hz)], [0.0, 1.0, 0.0], ts, fc);
    let lead = Biquad::tustin(
        [0.0, 1.0 / w(fc / d.vcm_lead_ratio), 1.0],
        [0.0, 1.0 / w(fc * d.vcm_lead_ratio), 1.0],
        ts,
        fc,
    );
    let lowpass = Biquad::tustin(
        [0.0, 0.0, 1.0],
        [0.0, 1.0 / w(d.vcm_lowpass_hz), 1.0],
        ts,
        d.vcm_lowpass_hz,
    );
    let unit = VcmCompensator::new(1.0, [pi, lead, lowpass]);
    let l_unit = unit.frequency_response(fc, ts) * plant.response(fc)[0];
    let vcm = VcmCompensator::new(1.0 / l_unit.norm(), [pi, lead, lowpass]);

    let lead_lag = Biquad::tustin(
        [0.0, 1.0 / w(d.pzt_zero_hz), 1.0],
        [0.0, 1.0 / w(d.pzt_pole_hz), 1.0],
        ts,
        (d.pzt_zero_hz * d.pzt_pole_hz).sqrt(),
    );
    let wf = w(d.pzt_lowpass_hz);
    let filter = Biquad::tustin(
        [0.0, 0.0, 1.0],
        [1.0 / (wf * wf), 2.0 * d.pzt_lowpass_zeta / wf, 1.0],
        ts,
        d.pzt_lowpass_hz,
    );
    let pzt = PztCompensator::new(d.pzt_dc_gain_v_per_um, [lead_lag, filter]);
    (vcm, pzt)
}

/// The nominal loops at one frequency (eq. D6), the model exact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopResponse {
    /// Frequency, Hz.
    pub freq_hz: f64,
    /// The VCM loop L_V = C_V G_V (the loop broken at the VCM command).
    pub vcm: Complex<f64>,
    /// The PZT loop L_P = C_P G_P (the loop broken at the PZT command, the VCM loop open).
    pub pzt: Complex<f64>,
    /// The whole loop L = L_V + L_P + L_V L_P (the loop broken at the sensor), with
    /// 1 + L = (1 + L_V)(1 + L_P).
    pub total: Complex<f64>,
}

impl LoopResponse {
    /// The sensitivity S = 1/(1 + L) = S_V·S_P from track runout to PES.
    pub fn sensitivity(&self) -> Complex<f64> {
        1.0 / (1.0 + self.total)
    }
}
