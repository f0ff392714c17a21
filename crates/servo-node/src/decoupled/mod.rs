//! servo-node's second built-in law: the linear **decoupled master–slave** dual-stage
//! loop, the design the industry uses as its baseline (`mode = "decoupled"`, its own
//! `[decoupled]` section).
//!
//! # Where it comes from
//!
//! - The master–slave structure: K. Mori, T. Munemoto, H. Otsuki, Y. Yamaguchi and
//!   K. Akagi, "A dual-stage magnetic disk drive actuator using a piezoelectric device
//!   for a high track density", IEEE Trans. Magn. 27(6), 1991: the PZT (slave) is
//!   servoed on the position error, the VCM (master) follows the PZT so that the PZT
//!   returns to the centre of its stroke.
//! - The decoupled form of it, where the VCM loop is closed on the PES plus a model's
//!   estimate of the PZT displacement, so that the VCM loop sees the VCM's own position
//!   and the sensitivity is the product S = S_V·S_P of two loops designed one at a
//!   time: L. Guo, D. Martin and D. Brunnett, "Dual-stage actuator servo control for
//!   high density disk drives", Proc. IEEE/ASME AIM 1999; surveyed, with Li and
//!   Horowitz's designs of it, in R. Horowitz, Y. Li, K. Oldham,
//!   S. Kon and X. Huang, "Dual-stage servo systems and vibration compensation in
//!   computer hard disk drives", Control Engineering Practice 15(3), 2007, and in
//!   A. Al Mamun, G. Guo and C. Bi, *Hard Disk Drive: Mechatronics and Control*
//!   (CRC 2007), §3.7, whose design rules this tuning follows: the VCM takes the low
//!   frequencies, the PZT the high ones, and at the hand-off frequency (|L_V| = |L_P|)
//!   the two branches differ in phase by at most 120°.
//!
//! Why this one rather than the PQ method (S. J. Schroeck and W. C. Messner, "On
//! controller design for linear time-invariant dual-input single-output systems", ACC
//! 1999): the PQ method shapes the ratio of the two branches to keep them from
//! cancelling, and needs the two designed together; the decoupled design needs only
//! two SISO loops, each with its own crossover and margins, its stability is the two
//! loops' (1 + L = (1 + L_V)(1 + L_P)), and its PZT model is the same nominal
//! second-order model (`[plant]` a1, a2, b2) that the paper's estimator uses, so the
//! two laws compete on the same knowledge of the drive. It is also the structure the
//! survey and the textbook above present as the common industrial one.
//!
//! # The law, one sample
//!
//! With the reference r (the seek target), the measured head position y_k, the
//! saturation sat_ū(u) = sgn(u) min(ū, |u|):
//!
//! - (D1) e_k = r − y_k, the PES the servo sees;
//! - (D2) u_P,k = sat_ū_P(C_P e_k), C_P(s) = K_P (s/ω_a + 1)/(s/ω_b + 1) ·
//!   ω_f²/(s² + 2ζ_f ω_f s + ω_f²): a gain with a lead–lag and a roll-off before the
//!   PZT's phase reaches −180° (no integrator: the PZT's stroke is spent on what the
//!   VCM cannot follow, and returns to 0 when e does);
//! - (D3) the PZT model x̂_P,k+1 = Φ_P x̂_P,k + Γ_old u_P,k−D−1 + Γ_new u_P,k−D,
//!   ŷ_P,k = [1 0] x̂_P,k: the nominal b2/(s² − a2 s − a1) sampled exactly with the
//!   computation delay Td and the link delay D (the estimator's discretization, eq. 8),
//!   driven by the saturated u_P, which is what reaches the drive: the decoupling holds
//!   while the PZT saturates;
//! - (D4) u_V,k = sat_ū_V(C_V (e_k + ŷ_P,k)), C_V(s) = K_V (s + ω_i)/s ·
//!   (s/ω_z + 1)/(s/ω_p + 1) · 1/(s/ω_l + 1): a PI with a lead centred at the VCM
//!   crossover, K_V set so that |L_V| = 1 there; e + ŷ_P = r − ŷ_V, the VCM's own
//!   error;
//! - (D5) u_vcm = F_V(z) u_V, u_pzt = F_P(z) u_P: the resonance notches of
//!   `[notches]` (eq. 1 of the paper, [`crate::notch::NotchCascade`], the paper's law's),
//!   after the saturation, as in the paper's Fig. 3;
//! - (D6) with the model exact, e = S_V S_P (r − d): S_V = 1/(1 + C_V G_V),
//!   S_P = 1/(1 + C_P G_P), and the loop broken at the sensor is
//!   L = L_V + L_P + L_V L_P ([`design::LoopResponse`]).
//!
//! Linear but for the two saturations: a seek is a step of r taken by the same loop
//! ([`crate::config::DecoupledSeek::Step`]), the industry's baseline for short seeks,
//! without the paper's PTOS, CNF or damping schedule.
//!
//! What the law reports: `yv_hat_um` = y − ŷ_P, `yp_hat_um` and `vp_hat_um_per_s` the
//! model's state, `vv_hat_um_per_s`, `gamma` and `zeta1` 0 (it has none of them),
//! `u1_law_v` and `u2_law_v` the saturated u_V and u_P.
//!
//! ```
//! use servo_node::{ControllerConfig, Mode};
//! use servo_node::decoupled::DecoupledLaw;
//! use servo_node::law::{ControlLaw, LawInput};
//!
//! let cfg = ControllerConfig { mode: Mode::Decoupled, ..ControllerConfig::default() };
//! let mut law = DecoupledLaw::new(&cfg)?;
//! law.seek(1.0)?;
//! let timing = cfg.timing.loop_delay();
//! let input = LawInput { seq: 0, y_meas_um: 0.0, yr_um: 1.0, timing,
//!     effective_delay_s: timing.effective_delay_s(), held_before: false };
//! let out = law.step(&input);
//! // A 1 µm error: both stages push towards the target, the PZT to its limit.
//! assert!(out.u_vcm_v > 0.0);
//! assert_eq!(out.telemetry.u2_law_v, cfg.decoupled.pzt_limit_v);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod design;

use nalgebra::{Matrix2, Vector2};
use node_runtime::timing::LoopDelay;

use crate::config::{ControllerConfig, ControllerConfigError, Mode};
use crate::law::{ControlLaw, LawInput};
use crate::notch::NotchCascade;
use crate::ptos::saturate;
use crate::{ControlOutput, SeekError, Telemetry};

use design::{LoopResponse, NominalPlant, PztCompensator, VcmCompensator};

/// The law's name in its errors.
pub(crate) const LAW: &str = "the decoupled law";

/// The PZT commands still in flight to the drive, newest first: `u[j]` = u_P,k−1−j for
/// j = 0..=D (a fixed array: a step allocates nothing).
#[derive(Clone, Copy, Debug, PartialEq)]
struct InFlight {
    u: [f64; node_runtime::MAX_DELAY_PERIODS as usize + 1],
    d: usize,
}

impl InFlight {
    fn new(delay_periods: u32) -> Self {
        Self {
            u: [0.0; node_runtime::MAX_DELAY_PERIODS as usize + 1],
            d: delay_periods as usize,
        }
    }

    /// u_P,k−D−1, acting on [t_k, t_k + Td); and u_P,k−D, from t_k + Td (`new` itself
    /// with D = 0).
    #[inline]
    fn acting_and_next(&self, new: f64) -> (f64, f64) {
        let next = if self.d == 0 { new } else { self.u[self.d - 1] };
        (self.u[self.d], next)
    }

    /// u_k was sent: it becomes u[0], the oldest leaves.
    #[inline]
    fn push(&mut self, u: f64) {
        self.u.copy_within(0..self.d, 1);
        self.u[0] = u;
    }
}

/// The PZT model of eq. D3: the nominal second-order PZT, sampled with the delay.
#[derive(Clone, Copy, Debug, PartialEq)]
struct PztModel {
    phi: Matrix2<f64>,
    gamma_old: Vector2<f64>,
    gamma_new: Vector2<f64>,
    /// [ŷ_P µm, dŷ_P/dt µm/s] at the coming sample.
    x: Vector2<f64>,
    in_flight: InFlight,
}

impl PztModel {
    /// The model's state advanced over one period, `u` the command sent now.
    #[inline]
    fn advance(&mut self, u: f64) {
        let (old, new) = self.in_flight.acting_and_next(u);
        self.x = self.phi * self.x + self.gamma_old * old + self.gamma_new * new;
        self.in_flight.push(u);
    }
}

/// The decoupled master–slave law (see the [module documentation](self)).
///
/// Built from a controller file with `mode = "decoupled"` by [`DecoupledLaw::new`];
/// [`crate::law::BuiltinLaw`] builds it from the file's mode. A step allocates nothing
/// and takes no lock.
#[derive(Clone, Debug)]
pub struct DecoupledLaw {
    cfg: ControllerConfig,
    plant: NominalPlant,
    c_v: VcmCompensator,
    c_p: PztCompensator,
    model: PztModel,
    notch_vcm: NotchCascade,
    notch_pzt: NotchCascade,
    /// The notches as built (memories empty), for a resync.
    fresh_notches: (NotchCascade, NotchCascade),
    yr_um: f64,
}

impl DecoupledLaw {
    /// Validates `cfg` ([`ControllerConfig::validate`], `mode = "decoupled"`, no
    /// `[user_law]` parameters) and builds the law at rest at yr = 0: the PZT model at
    /// rest, every compensator and notch memory empty.
    pub fn new(cfg: &ControllerConfig) -> Result<Self, ControllerConfigError> {
        cfg.validate()?;
        cfg.check_mode(LAW, &[Mode::Decoupled])?;
        cfg.check_user_law_names(LAW, &[])?;
        let t = &cfg.timing;
        let plant = NominalPlant::new(&cfg.plant, t.ts_s, t.td_s, t.delay_periods);
        let (c_v, c_p) = design::compensators(cfg, &plant);
        let (phi, gamma_old, gamma_new) = plant.pzt_block();
        let model = PztModel {
            phi,
            gamma_old,
            gamma_new,
            x: Vector2::zeros(),
            in_flight: InFlight::new(t.delay_periods),
        };
        let method = cfg.notches.method;
        let notch_vcm = NotchCascade::new(&cfg.notches.vcm, t.ts_s, method);
        let notch_pzt = NotchCascade::new(&cfg.notches.pzt, t.ts_s, method);
        Ok(Self {
            cfg: cfg.clone(),
            plant,
            c_v,
            c_p,
            model,
            notch_vcm,
            notch_pzt,
            fresh_notches: (notch_vcm, notch_pzt),
            yr_um: 0.0,
        })
    }

    /// The configuration the law was built from.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// K_V of eq. D4, V/µm: the gain that puts the VCM loop's crossover at
    /// `decoupled.vcm_crossover_hz` on the nominal model.
    pub fn vcm_gain_v_per_um(&self) -> f64 {
        self.c_v.gain()
    }

    /// The nominal loops at `freq_hz` (eq. D6): L_V, L_P and L, the compensators as
    /// discretized, the plant the sampled nominal model with the loop's delay. Behind
    /// the default drive's notches the drive is that model, so these are what a sine
    /// injection measures on it (`lab::decoupled`).
    pub fn loop_response(&self, freq_hz: f64) -> LoopResponse {
        let ts = self.cfg.timing.ts_s;
        let [g_v, g_p] = self.plant.response(freq_hz);
        let vcm = self.c_v.frequency_response(freq_hz, ts) * g_v;
        let pzt = self.c_p.frequency_response(freq_hz, ts) * g_p;
        LoopResponse {
            freq_hz,
            vcm,
            pzt,
            total: vcm + pzt + vcm * pzt,
        }
    }
}

impl ControlLaw for DecoupledLaw {
    #[inline]
    fn loop_delay(&self) -> LoopDelay {
        self.cfg.timing.loop_delay()
    }

    #[inline]
    fn wire_mode(&self) -> u32 {
        wire::MODE_DECOUPLED
    }

    /// A new target, as a step of the reference (D1): the same linear loop takes it.
    /// A non-finite target is refused and changes nothing.
    fn seek(&mut self, yr_um: f64) -> Result<(), SeekError> {
        if !yr_um.is_finite() {
            return Err(SeekError::NotFinite { yr_um });
        }
        self.yr_um = yr_um;
        Ok(())
    }

    #[inline]
    fn reference_um(&self) -> f64 {
        self.yr_um
    }

    /// D1–D5 on the measured position.
    #[inline]
    fn step(&mut self, input: &LawInput) -> ControlOutput {
        let d = &self.cfg.decoupled;
        let e = self.yr_um - input.y_meas_um; // D1
        let yp_hat = self.model.x[0];
        let vp_hat = self.model.x[1];
        let u_p = saturate(self.c_p.process(e), d.pzt_limit_v); // D2
        let u_v = saturate(self.c_v.process(e + yp_hat), d.vcm_limit_v); // D4
        self.model.advance(u_p); // D3
        ControlOutput {
            u_vcm_v: self.notch_vcm.process(u_v), // D5
            u_pzt_v: self.notch_pzt.process(u_p),
            telemetry: Telemetry {
                yr_um: self.yr_um,
                yv_hat_um: input.y_meas_um - yp_hat,
                vv_hat_um_per_s: 0.0,
                yp_hat_um: yp_hat,
                vp_hat_um_per_s: vp_hat,
                gamma: 0.0,
                zeta1: 0.0,
                u1_law_v: u_v,
                u2_law_v: u_p,
            },
        }
    }

    /// No measurement: the drive holds both commands, the PZT model advances with the
    /// one it holds, the compensators keep their memories (no new error to act on).
    fn coast(&mut self) {
        let held = self.model.in_flight.u[0];
        self.model.advance(held);
    }

    /// The PZT model at rest with nothing in flight, every compensator and notch memory
    /// empty: the next step acts on e = r − y as on a new step of the reference. The
    /// velocity is not used: the law's state is its filters' memory, which one velocity
    /// does not determine; the lead picks the motion up from the next samples. The
    /// reference stays.
    fn resync(&mut self, _y_um: f64, _v_um_per_s: f64) {
        self.model.x = Vector2::zeros();
        self.model.in_flight = InFlight::new(self.cfg.timing.delay_periods);
        self.c_v.reset();
        self.c_p.reset();
        (self.notch_vcm, self.notch_pzt) = self.fresh_notches;
    }
}

#[cfg(test)]
mod tests;
